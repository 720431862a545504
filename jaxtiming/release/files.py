"""A data release in one call: every par/tim pair of a directory, checked, loaded and fitted.

:func:`find_pairs` pairs the files, :func:`check_release` reads every par file and refuses the
whole release at once (one message listing every pulsar) when a model is not supported or a
named ephemeris is missing — before any TOA is read or barycentred — and :func:`load_release`
loads, barycentres and fits each pulsar (one linearised weighted least-squares fit), returning
per pulsar its NTOA, pre/post-fit weighted rms (post-fit: the model re-evaluated at the fitted
values, as PINT's ``WLSFitter`` reports it), reduced χ² (of the linearised fit) and the warnings
it raised.

:func:`read_noise_file` reads the white-noise lines of a NANOGrav release ``PSR_noise.txt``
(``efac-<f>``, ``equad-<f>``) and :func:`apply_white_noise` scales the TOA uncertainties with
them.  ECORR (``jitter_q-``) and red-noise lines are read and reported, not applied: a WLS fit
has no place for correlated noise.

Host-side Python/numpy: no JAX transforms apply.
"""

from __future__ import annotations

import os
import pathlib
import warnings
from dataclasses import dataclass

from jaxtiming.errors import ModelError
from jaxtiming.io.array_spec import pair_files
from jaxtiming.io.par import read_par
from jaxtiming.model.timing import SUPPORTED_BINARIES
from jaxtiming.toas.ephemeris import EphemerisError, resolve_ephemeris_name

__all__ = ["PulsarFiles", "find_pairs", "check_release"]


@dataclass(frozen=True)
class PulsarFiles:
    """The files of one pulsar of a release."""

    stem: str
    par: pathlib.Path
    tim: pathlib.Path
    noise: pathlib.Path | None = None


def find_pairs(directory, *, noise_dir=None, par_suffix=None) -> list[PulsarFiles]:
    """The par/tim pairs of ``directory`` (:func:`jaxtiming.io.array_spec.pair_files`: flat
    ``DIR/*.par`` + ``DIR/*.tim``, or a release's own ``DIR/par/`` + ``DIR/tim/``; a file's stem
    is its name up to the first dot; ``STEM*.par`` pairs with the one ``STEM*.tim``; of several par
    files of one stem the one that is not a tempo2 alternate (``X.gls.par`` over ``X.gls.t2.par``),
    or with ``par_suffix`` the one named as the tim file without ``.tim`` plus ``par_suffix``, the
    choice reported in one :class:`~jaxtiming.io.array_spec.ParChoiceWarning`; anything unpaired or
    ambiguous is one error naming the files), sorted by stem.  With ``noise_dir``, the
    noise file of a pulsar is ``noise_dir/PSR_noise.txt`` where PSR is the stem up to its first
    ``_`` (the NANOGrav layout); a missing one leaves that pulsar's uncertainties as they are (and
    says so in its warnings).
    """

    out = []
    for s, par, tim in pair_files(directory, par_suffix=par_suffix):
        noise = None
        if noise_dir is not None:
            cand = pathlib.Path(noise_dir) / f"{s.split('_', 1)[0]}_noise.txt"
            noise = cand if cand.is_file() else None
        out.append(PulsarFiles(stem=s, par=par, tim=tim, noise=noise))
    return out


def check_release(files, *, ephem=None, warnings_out=None) -> list:
    """Read every par file and check that its model can be built, before any barycentring.

    Every unsupported ``BINARY`` and every named-but-missing ephemeris (when ``ephem`` is not
    given) is collected; one :class:`~jaxtiming.errors.ModelError` lists them all.

    Returns
    -------
    list of ParFile, in the order of ``files``.  The warnings raised while reading each par file
    are appended to ``warnings_out`` (one list of messages per file) when it is given, else
    re-issued.
    """

    pars, bad_binary, bad_ephem = [], [], []
    for f in files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pars.append(read_par(os.fspath(f.par)))
        msgs = list(dict.fromkeys(str(w.message) for w in caught))
        if warnings_out is not None:
            warnings_out.append(msgs)
        else:
            for m in msgs:
                warnings.warn(m, stacklevel=2)
    for f, par in zip(files, pars):
        b = (par.binary or "").upper()
        if b and b not in SUPPORTED_BINARIES:
            bad_binary.append(f"{par.psr} ({f.par.name}: BINARY {par.binary})")
    if ephem is None:
        missing = {}
        for par in pars:
            try:
                resolve_ephemeris_name(par.ephem or "DE421")
            except EphemerisError:
                missing.setdefault(str(par.ephem).upper(), []).append(par.psr)
        bad_ephem = [f"EPHEM {e} ({len(v)}: {', '.join(v)})" for e, v in sorted(missing.items())]
    else:
        resolve_ephemeris_name(ephem)
    msg = []
    if bad_binary:
        msg.append(f"{len(bad_binary)} of {len(files)} pulsars have a binary model that is not supported "
                   f"(supported: {', '.join(SUPPORTED_BINARIES)}): {', '.join(bad_binary)}")
    if bad_ephem:
        msg.append(f"ephemerides named by the par files are not installed: {'; '.join(bad_ephem)} "
                   "(give the SPK kernel path, or an installed ephemeris explicitly, with ephem= / --ephem)")
    if msg:
        raise ModelError("; ".join(msg))
    return pars


