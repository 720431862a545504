"""ELL1 binary delay (Lange et al. 2001) for near-circular orbits, as PINT 1.1.8's ``ELL1model``.

Parameters (par-file units): PB [day] (or FB0 [Hz], FB1, …), PBDOT [s/s], A1 [lt-s],
XDOT (= A1DOT) [lt-s/s], EPS1, EPS2 [1], EPS1DOT, EPS2DOT [1/s], M2 [M_sun], SINI [1].
TASC is not read here: the caller passes ``ttasc_s`` = (binary-model time − TASC) [s], so a
TASC gradient flows through it.  Absent optional keys mean 0.

The delay returned is the amount *subtracted* from the barycentric time (PINT's
``binarymodel_delay``).  Transforms: pure; jit, vmap (over TOAs or parameter dicts) and
jacfwd safe; the set of keys in ``params`` is static.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxtiming.constants import T_SUN_S
from jaxtiming.model.binary_orbit import orbit_count

__all__ = ["ell1_phase", "ell1_roemer_factor", "ell1_inverse_delay", "ell1_shapiro_delay",
           "ell1_delay"]

_TWO_PI = 2.0 * math.pi


def ell1_phase(ttasc_s, params):
    """Orbital phase Φ = 2π frac(orbits) [rad] and instantaneous period P_b(t) [s].

    Φ = 0 at the ascending node (TASC); see :func:`~jaxtiming.model.binary_orbit.orbit_count`.
    """
    orbits, pb_s, _ = orbit_count(ttasc_s, params)
    return _TWO_PI * (orbits - jnp.floor(orbits)), pb_s


def ell1_roemer_factor(phi, eps1, eps2):
    """ELL1 Roemer delay divided by x = a1 sin i / c, to third order in e [1].

    Notes
    -----
    With η = ε₁ = e sin ω, κ = ε₂ = e cos ω (Lange et al. 2001, eq. A5; e³ terms from
    Zhu et al. 2019 eq. 1 and Fiore et al. 2023 eq. 4, as PINT and tempo's ``bnryell1.f``):

        R(Φ) = sin Φ + ½(κ sin 2Φ − η cos 2Φ)
               − ⅛(5κ² sin Φ − 3κ² sin 3Φ − 2κη cos Φ + 6κη cos 3Φ + 3η² sin Φ + 3η² sin 3Φ)
               − 1/12 (5κ³ sin 2Φ + 3η²κ sin 2Φ − 6ηκ² cos 2Φ − 4η³ cos 2Φ
                       − 4κ³ sin 4Φ + 12η²κ sin 4Φ + 12ηκ² cos 4Φ − 4η³ cos 4Φ)

    References
    ----------
    Lange et al. (2001), MNRAS 326, 274, eq. A5; Zhu et al. (2019), MNRAS 482, 3249, eq. 1;
    Fiore et al. (2023), ApJ 956, 40, eq. 4.
    """
    s1, c1 = jnp.sin(phi), jnp.cos(phi)
    s2, c2 = jnp.sin(2 * phi), jnp.cos(2 * phi)
    s3, c3 = jnp.sin(3 * phi), jnp.cos(3 * phi)
    s4, c4 = jnp.sin(4 * phi), jnp.cos(4 * phi)
    e1, e2 = eps1, eps2
    return (s1 + 0.5 * (e2 * s2 - e1 * c2)
            - (1.0 / 8) * (5 * e2**2 * s1 - 3 * e2**2 * s3 - 2 * e2 * e1 * c1
                           + 6 * e2 * e1 * c3 + 3 * e1**2 * s1 + 3 * e1**2 * s3)
            - (1.0 / 12) * (5 * e2**3 * s2 + 3 * e1**2 * e2 * s2 - 6 * e1 * e2**2 * c2
                            - 4 * e1**3 * c2 - 4 * e2**3 * s4 + 12 * e1**2 * e2 * s4
                            + 12 * e1 * e2**2 * c4 - 4 * e1**3 * c4))


def ell1_inverse_delay(ttasc_s, params):
    """ELL1 Roemer delay after the inverse-timing expansion [s], and the orbital phase.

    Parameters
    ----------
    ttasc_s : (N,) array
        Binary-model time minus TASC [s].
    params : dict
        PB or FB0…, PBDOT, A1, XDOT, EPS1, EPS2, EPS1DOT, EPS2DOT (see the module docstring).

    Returns
    -------
    delay : (N,) array [s]
    phi : (N,) array [rad]

    Notes
    -----
    x(t) = A1 + XDOT·t, ε_i(t) = EPSi + EPSiDOT·t (t = ttasc), D_re = x R(Φ),
    D_re' = x ∂R/∂Φ, D_re'' = x ∂²R/∂Φ² (the Φ-derivatives by forward-mode autodiff of
    :func:`ell1_roemer_factor`), n̂ = 2π/P_b(t), and (DD eq. 52 with e → 0, as PINT):

        Δ_I = D_re [1 − n̂ D_re' + (n̂ D_re')² + ½ n̂² D_re D_re''].

    There is no Einstein term (GAMMA is not part of ELL1).

    References
    ----------
    Lange et al. (2001), eqs. A5–A7; Damour & Deruelle (1986), eq. 52; PINT
    ``ELL1BaseModel.delayI``.
    """
    phi, pb_s = ell1_phase(ttasc_s, params)
    a1 = params["A1"] + params.get("XDOT", 0.0) * ttasc_s
    eps1 = params.get("EPS1", 0.0) + params.get("EPS1DOT", 0.0) * ttasc_s
    eps2 = params.get("EPS2", 0.0) + params.get("EPS2DOT", 0.0) * ttasc_s

    def r(ph):
        return ell1_roemer_factor(ph, eps1, eps2)

    def r_and_rp(ph):
        return jax.jvp(r, (ph,), (jnp.ones_like(ph),))

    (R, Rp), (_, Rpp) = jax.jvp(r_and_rp, (phi,), (jnp.ones_like(phi),))
    dre, drep, drepp = a1 * R, a1 * Rp, a1 * Rpp
    nhat = _TWO_PI / pb_s
    nd = nhat * drep
    return dre * (1.0 - nd + nd * nd + 0.5 * nhat * nhat * dre * drepp), phi


def ell1_shapiro_delay(phi, params):
    """ELL1 Shapiro delay [s]: Δ_S = −2 T☉ M2 ln(1 − s sin Φ) (Lange et al. 2001, eq. A16)."""
    return -2.0 * params.get("M2", 0.0) * T_SUN_S * jnp.log(1.0 - params.get("SINI", 0.0) * jnp.sin(phi))


def ell1_delay(ttasc_s, params):
    """ELL1 binary delay [s] (subtracted from the barycentric time): Δ_I + Δ_S.

    Parameters
    ----------
    ttasc_s : (N,) array
        (barycentric time − the delays applied before the binary) − TASC [s].
    params : dict
        See the module docstring.

    Returns
    -------
    (N,) array [s]

    References
    ----------
    Lange et al. (2001), MNRAS 326, 274; PINT 1.1.8 ``ELL1model.ELL1delay``.

    Transforms: jit, vmap, jacfwd safe.
    """
    inv, phi = ell1_inverse_delay(ttasc_s, params)
    return inv + ell1_shapiro_delay(phi, params)
