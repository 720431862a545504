"""The one rule that turns a noise source (a command's ``--noise``, a library ``noise=``) into a
:class:`~jaxtiming.noise.NoiseSpec`.

=================  ===============================================================================
source             noise model
=================  ===============================================================================
``None``, "par"    the par file's noise keys (T2EFAC/T2EQUAD/TNEF/TNEQ, ECORR, TNRedAmp/RNAMP
                   red noise, TNDMAmp DM noise); a par file without any is white noise at the TOA
                   uncertainties
"white"            white noise at the TOA uncertainties (no par-file term)
``*.json``         an enterprise/discovery noise dictionary (the pulsar's keys)
any other path     a NANOGrav ``PSR_noise.txt``
=================  ===============================================================================

Host side: no JAX transforms apply.
"""

from __future__ import annotations

import os
import re

from jaxtiming.errors import JaxtimingError
from jaxtiming.noise.model import DEFAULT_NMODES, NoiseSpec
from jaxtiming.noise.readers import noise_from_json, noise_from_nanograv, noise_from_par

__all__ = ["resolve_noise", "NOISE_SOURCES"]

#: the named sources of :func:`resolve_noise` (anything else is a file)
NOISE_SOURCES = ("par", "white")


def resolve_noise(source, psr, *, nmodes: int = DEFAULT_NMODES, gw: bool = True, strict: bool = False,
                  option: str = "noise") -> NoiseSpec:
    """The :class:`NoiseSpec` of ``source`` for the pulsar ``psr`` (see the module's table).

    ``gw``: keep a noise dictionary's common-process (``gw_*``) entries.  ``strict``: a
    ``PSR_noise.txt`` named for another pulsar, or a file with no term for this one, is an error
    (a file can only be checked by name, so the check is on its ``PSR_noise.txt`` stem).
    ``option`` names the source in error messages (``--noise``).
    """
    if isinstance(source, NoiseSpec):
        return source
    if source is None or source == "par":
        return noise_from_par(psr.par, nmodes=nmodes)
    if source == "white":
        return NoiseSpec(source="white: the TOA uncertainties")
    src = os.fspath(source)
    if not os.path.isfile(src):
        raise JaxtimingError(f"{option} {src}: no such file (give 'par', 'white' or a noise file)")
    if str(src).endswith(".json"):
        spec = noise_from_json(src, psr.name, nmodes=nmodes, gw=gw)
    else:
        if strict:
            names = {psr.name} | {ln.raw_tokens[0] for ln in psr.par.lines
                                  if ln.key.upper() in ("PSR", "PSRJ", "PSRB") and ln.raw_tokens}
            m = re.match(r"(.+?)_noise\.txt$", os.path.basename(src))
            if m and m.group(1) not in names:
                raise JaxtimingError(f"{option} {src}: a noise file of pulsar {m.group(1)}, not of {psr.name}")
        spec = noise_from_nanograv(src, nmodes=nmodes)
    if strict and not (spec.white or spec.red or spec.dm or spec.gw):
        raise JaxtimingError(f"{option} {src}: no noise terms for pulsar {psr.name} (a file of another pulsar?)")
    return spec
