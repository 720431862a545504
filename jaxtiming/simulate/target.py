"""The pulsar a command works on: a built-in pulsar by name, or a par and a tim file, with a
description of the inputs (names and SHA-256 checksums) for the results' provenance.

Host side: no JAX transforms apply.
"""

from __future__ import annotations

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.results import file_sha256
from jaxtiming.pulsar import load_pulsar
from jaxtiming.simulate.builtin import builtin_par_path, builtin_pulsar

__all__ = ["load_target", "load_targets"]


def load_target(pulsar=None, par=None, tim=None, *, clock_dir=None, ephem=None, fit=None,
                noise: bool = True) -> tuple:
    """``(Pulsar, inputs)``: the built-in pulsar ``pulsar`` (J0437-4715 or J1713+0747), or the
    pulsar of ``par`` and ``tim``; ``inputs`` names them with their checksums
    (``{"pulsar": "builtin:NAME", "par_sha256"}`` or ``{"par", "par_sha256", "tim", "tim_sha256"}``).

    ``fit`` the fitted columns (default the par file's fit flags); ``noise``: apply the par
    file's white-noise keys to the TOA uncertainties (par/tim input; the built-in pulsars have
    none).  Giving both a name and files, or neither, is an error.
    """
    if pulsar:
        if par or tim:
            raise JaxtimingError("give either --pulsar or --par/--tim, not both")
        if ephem is not None:
            raise JaxtimingError("--ephem applies to --par/--tim (the built-in pulsars use their par file's)")
        psr = builtin_pulsar(pulsar, fit=None if fit is None else tuple(fit), clock_dir=clock_dir)
        return psr, {"pulsar": f"builtin:{pulsar}", "par_sha256": file_sha256(builtin_par_path(pulsar))}
    if not (par and tim):
        raise JaxtimingError("give --pulsar NAME or both --par and --tim")
    psr = load_pulsar(par, tim, clock_dir=clock_dir, ephem=ephem, fit=fit, noise=noise)
    return psr, {"par": str(par), "par_sha256": file_sha256(par), "tim": str(tim), "tim_sha256": file_sha256(tim)}


def load_targets(pairs, *, clock_dir=None, ephem=None, fit=None) -> tuple:
    """``(pulsars, inputs)`` of an array given as (par, tim) pairs: the pulsars in order, and
    ``{"pulsars": [inputs of each, as load_target gives them]}``."""
    pulsars, inputs = [], []
    for par, tim in pairs:
        psr, inp = load_target(par=par, tim=tim, clock_dir=clock_dir, ephem=ephem, fit=fit)
        pulsars.append(psr)
        inputs.append(inp)
    return pulsars, {"pulsars": inputs}
