"""DDH: the DD binary delay with the orthometric Shapiro parameters H3, STIG (Freire & Wex 2010).

As PINT 1.1.8's ``DDHmodel``: the full DD delay (:mod:`jaxtiming.model.binary_dd`, all its
parameters except M2 and SINI) with

    s = sin i = 2ς/(1 + ς²),   T☉ M2 = h₃/ς³        (FW10 eqs. 12, 20),

so the Shapiro delay keeps its exact DD form (no harmonic truncation).  H3 [s], STIG [1]
(par aliases STIGMA, VARSIGMA); both are required.

Transforms: pure; jit, vmap and jacfwd safe.
"""

from __future__ import annotations

from jaxtiming.constants import T_SUN_S
from jaxtiming.model.binary_dd import dd_delay_components

__all__ = ["ddh_shapiro_parameters", "ddh_delay"]


def ddh_shapiro_parameters(params):
    """(M2 [M_sun], SINI [1]) from H3 [s] and STIG [1]: M2 = H3/(ς³ T☉), s = 2ς/(1 + ς²)."""
    s = params["STIG"]
    return params["H3"] / s**3 / T_SUN_S, 2.0 * s / (1.0 + s * s)


def ddh_delay(tt0_s, params):
    """DDH binary delay [s] (subtracted from the barycentric time).

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time minus T0 [s].
    params : dict
        DD parameters (M2, SINI ignored) plus H3 [s] and STIG [1].

    References
    ----------
    Freire & Wex (2010), MNRAS 409, 199, eqs. 12, 20; Weisberg & Huang (2016), ApJ 829, 55;
    PINT ``DDHmodel``.

    Transforms: jit, vmap, jacfwd safe.
    """
    m2, sini = ddh_shapiro_parameters(params)
    p = {k: v for k, v in params.items() if k not in ("M2", "SINI")}
    p["M2"] = m2
    return dd_delay_components(tt0_s, p, sini=sini)["total"]
