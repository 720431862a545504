"""Wideband TOAs at load: the DM measurements (``-pp_dm``), their noise and the DMJUMPs.

A wideband TOA carries, besides its arrival time, a DM measured from the same observation
(NANOGrav 12.5-year wideband release: ``-pp_dm``, ``-pp_dme`` [pc cm⁻³]).  With ``DMDATA 1`` in
the par file (tempo's switch; PINT's ``DMDATA``) those measurements are data of the fit: the
pulsar then has a second residual block, measured DM − model DM
(:func:`jaxtiming.model.timing.dm_residuals`), with uncertainties scaled by ``DMEFAC``/``DMEQUAD``
(:func:`jaxtiming.noise.apply_dm_white_noise`) and offsets ``DMJUMP`` per receiver.

Host-side numpy; everything that could be wrong is checked here, before any barycentring.
"""

from __future__ import annotations

import warnings

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.tim import wideband_dm
from jaxtiming.noise import apply_dm_white_noise

__all__ = ["wideband_inputs"]


def _line(par, key):
    return next((ln.lineno for ln in par.lines if ln.key.upper() == key), None)


def wideband_inputs(par, tim) -> dict | None:
    """The wideband inputs of a par/tim pair, or None for a narrowband fit.

    Returns ``{"dm": (N,), "dm_error": (N,) the tim's -pp_dme, "dm_sigma": (N,) after
    DMEQUAD/DMEFAC, "dmjumps": {DMJUMPn: mask}, "report": ...}`` when the par file says
    ``DMDATA 1``.  The DM scaling is always the par file's: no noise file or dictionary carries
    DMEFAC/DMEQUAD (``load_pulsar(noise=False)``, for a TOA noise model read elsewhere, leaves
    them in).

    Raises a one-line :class:`~jaxtiming.errors.ParseError` naming file and line for ``DMDATA 1``
    with a tim file that has no ``-pp_dm``, a wideband tim where some TOA lacks ``-pp_dm`` or
    ``-pp_dme`` (:func:`jaxtiming.io.tim.wideband_dm`), and a ``DMJUMP`` that selects no TOA.
    Without ``DMDATA 1``, DM measurements and wideband keys present are warned about once
    (the fit is narrowband: the flags are kept, ``DMEFAC``/``DMEQUAD``/``DMJUMP`` are not used).
    """
    measured = wideband_dm(tim) if par.dmdata else None
    if not par.dmdata:
        has = sum("pp_dm" in f for f in tim.flags)
        keys = sorted({t.kind for t in par.dm_noise} | ({"DMJUMP"} if par.dmjumps else set()))
        if has or keys:
            what = ([f"{has} of {len(tim.flags)} TOAs carry -pp_dm DM measurements"] if has else []) + \
                   ([f"wideband keys {', '.join(keys)}"] if keys else [])
            warnings.warn(f"{par.path}: {' and '.join(what)}, but the par file has no DMDATA 1: a narrowband fit "
                          "(the DM measurements are not used; DMDATA 1 makes them data of the fit)", stacklevel=3)
        return None
    if measured is None:
        raise ParseError(f"DMDATA 1 but {tim.path} has no wideband DM measurements (-pp_dm flags): set DMDATA 0 "
                         "for narrowband TOAs", file=par.path, line=_line(par, "DMDATA"))
    dm, err = measured
    masks = {}
    for j in par.dmjumps:
        m = np.asarray(j.selects(tim), dtype=bool)
        if not m.any():
            raise ParseError(f"{j.name} ({' '.join(j.selector)}) selects no TOA of {tim.path}", file=par.path,
                             line=j.lineno)
        masks[j.name] = m
    sigma, report = apply_dm_white_noise(par, tim, err)
    return {"dm": dm, "dm_error": err, "dm_sigma": sigma, "dmjumps": masks, "report": report}
