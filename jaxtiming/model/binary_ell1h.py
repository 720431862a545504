"""ELL1H: the ELL1 orbit with the orthometric Shapiro delay of Freire & Wex (2010).

Parameters: those of :mod:`jaxtiming.model.binary_ell1` without M2/SINI, plus H3 [s] and
either H4 [s] or STIG (ς, the orthometric ratio; par aliases STIGMA, VARSIGMA).  Which form
is used follows PINT 1.1.8's ``BinaryELL1H``/``ELL1Hmodel`` and is decided by the keys present
(static under jit):

* H3 alone: ς = 0 in the harmonic series from k = 3 (FW10 eq. 19), i.e.
  Δ_S = −(4/3) h₃ sin 3Φ; ``nharms`` has no effect (the higher terms carry ς^(k−3) = 0).
* H3 and H4: ς = H4/H3, harmonics k = 3 … max(``nharms``, 7) of FW10 eq. 19 (PINT raises
  NHARMS to at least 7 when H4 is given; the default when NHARMS is absent is 7).
* H3 and STIG: the exact, all-harmonic form Δ_S = −2 (h₃/ς³) ln(1 + ς² − 2ς sin Φ)
  (FW10 eq. 29; PINT's default ``ell1h_shapiro="full"``).  ``nharms`` is ignored.

Transforms: pure; jit, vmap and jacfwd safe (``nharms`` static).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.errors import ModelError
from jaxtiming.model.binary_ell1 import ell1_inverse_delay

__all__ = ["ell1h_shapiro_delay", "ell1h_delay", "ELL1H_MIN_NHARMS_WITH_H4"]

#: PINT's NHARMS floor (and default) when H4 is given.
ELL1H_MIN_NHARMS_WITH_H4 = 7


def _harmonic(k, phi, stigma):
    """FW10 eq. 13 coefficient of harmonic k ≥ 1 with ς³ factored out, times its basis."""
    if k % 2:
        sign = (-1.0) ** ((k + 1) // 2)
        return sign * 2.0 / k * stigma ** (k - 3) * jnp.sin(k * phi)
    sign = (-1.0) ** ((k + 2) // 2)
    return sign * 2.0 / k * stigma ** (k - 3) * jnp.cos(k * phi)


def ell1h_shapiro_delay(phi, params, *, nharms=None):
    """Orthometric Shapiro delay of ELL1H [s].

    Parameters
    ----------
    phi : (N,) array
        ELL1 orbital phase from the ascending node [rad].
    params : dict
        H3 [s] and optionally H4 [s] or STIG [1] (not both).
    nharms : int, optional
        Highest harmonic of the H3/H4 series (raised to 7 as PINT does).

    Returns
    -------
    (N,) array [s]

    Notes
    -----
    FW10 eq. 19 (with h₃ = T☉M2 ς³): Δ_S^(3+) = −2 h₃ Σ_{k≥3} c_k(ς) basis_k(kΦ), with
    c_k = (−1)^((k+1)/2) (2/k) ς^(k−3) and basis sin for odd k, c_k = (−1)^((k+2)/2) (2/k) ς^(k−3)
    and basis cos for even k (FW10 eq. 13).  Exact form with STIG: FW10 eq. 29.

    References
    ----------
    Freire & Wex (2010), MNRAS 409, 199, eqs. 12–13, 19–21, 29; PINT ``ELL1Hmodel``.
    """
    h3 = params["H3"]
    if "H4" in params and "STIG" in params:
        raise ModelError("ELL1H can use H4 or STIG but not both")
    if "STIG" in params:
        s = params["STIG"]
        return -2.0 * h3 / s**3 * jnp.log(1.0 + s * s - 2.0 * s * jnp.sin(phi))
    if "H4" in params:
        stigma = params["H4"] / h3
        kmax = max(int(nharms) if nharms is not None else ELL1H_MIN_NHARMS_WITH_H4,
                   ELL1H_MIN_NHARMS_WITH_H4)
        return -2.0 * h3 * sum(_harmonic(k, phi, stigma) for k in range(3, kmax + 1))
    return -2.0 * h3 * _harmonic(3, phi, 0.0)


def ell1h_delay(ttasc_s, params, *, nharms=None):
    """ELL1H binary delay [s] (subtracted from the barycentric time): ELL1 Δ_I + orthometric Δ_S.

    Parameters
    ----------
    ttasc_s : (N,) array
        Binary-model time minus TASC [s].
    params : dict
        ELL1 orbit parameters (see :mod:`jaxtiming.model.binary_ell1`) and H3, H4 or STIG.
    nharms : int, optional, static
        NHARMS of the par file (used with H4 only).

    Transforms: jit, vmap, jacfwd safe.
    """
    inv, phi = ell1_inverse_delay(ttasc_s, params)
    return inv + ell1h_shapiro_delay(phi, params, nharms=nharms)
