"""Damour & Deruelle (1986) binary delay as pure JAX functions.

Parameters are a ``dict[str, float]`` keyed by par-file names, in par-file units:
PB [day], PBDOT [s/s], A1 [lt-s], XDOT [lt-s/s], ECC [1], EDOT [1/s], OM [deg],
OMDOT [deg/yr, yr = 365.25 d], GAMMA [s], M2 [M_sun], SINI [1], A0, B0 [s], DR, DTH [1].
Absent optional keys mean 0.  T0 is not read here: the caller passes ``tt0_s`` =
(binary-model time − T0) in seconds, so a T0 gradient flows through ``tt0_s``.

The delay returned is the amount *subtracted* from the barycentric time (the sign of
PINT's ``binarymodel_delay``).

Transforms: every function here is pure; ``jit``, ``vmap`` (over TOAs or over parameter
dicts) and ``jacfwd`` are safe.  Parameter-dict *keys* are static (their presence is
decided at trace time); values may be traced.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxtiming.constants import DEG_RAD, T_SUN_S, YEAR_S
from jaxtiming.model.binary_orbit import orbit_count
from jaxtiming.model.kepler import eccentric_anomaly

__all__ = ["orbit_anomalies", "dd_delay_components", "dd_delay"]

_TWO_PI = 2.0 * math.pi


def _get(p, key):
    """Optional parameter: absent means 0."""
    return p.get(key, 0.0)


def orbit_anomalies(tt0_s, params):
    """Orbital anomalies of the DD model.

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time minus T0 [s].
    params : dict
        PB [day] and optional PBDOT [s/s] (or FB0, FB1, …, see
        :func:`~jaxtiming.model.binary_orbit.orbit_count`), optional ECC [1], EDOT [1/s].

    Returns
    -------
    dict of (N,) arrays
        ``orbits`` (number of orbits since T0), ``M`` mean anomaly in [0, 2π) [rad],
        ``E`` eccentric anomaly [rad], ``nu`` true anomaly, continuous across orbits
        (2π·floor(orbits) + ν ∈ [0, 2π)) [rad], ``ecc`` eccentricity at t [1],
        ``pb_s`` instantaneous period PB + PBDOT·tt0 [s].

    Notes
    -----
    orbits = tt0/PB − ½ PBDOT (tt0/PB)² (PINT's ``OrbitPB``; or the FB series); M = 2π frac(orbits), so the
    Kepler solve runs on a reduced angle (precision) and the true anomaly is rebuilt
    continuously from floor(orbits).  ν − E = 2 atan2(β sin E, 1 − β cos E) with
    β = e/(1 + √(1 − e²)), an identity equivalent to DD eqs. 17b–c that has no branch cut.

    References
    ----------
    Damour & Deruelle (1986), eqs. 17a–c.
    """
    orbits, pb_t, _ = orbit_count(tt0_s, params)
    norb = jnp.floor(orbits)
    M = _TWO_PI * (orbits - norb)
    ecc = params.get("ECC", 0.0) + _get(params, "EDOT") * tt0_s
    E = eccentric_anomaly(M, ecc)
    beta = ecc / (1.0 + jnp.sqrt(1.0 - ecc * ecc))
    nu = _TWO_PI * norb + E + 2.0 * jnp.arctan2(beta * jnp.sin(E), 1.0 - beta * jnp.cos(E))
    return dict(orbits=orbits, M=M, E=E, nu=nu, ecc=ecc, pb_s=pb_t)


def dd_delay_components(tt0_s, params, *, a1=None, d_omega=0.0, sini=None):
    """The DD binary delay and its parts [s].

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time minus T0 [s].
    params : dict
        See the module docstring.
    a1 : (N,) array, optional
        Projected semi-major axis at each TOA [lt-s].  Default A1 + XDOT·tt0 (plain DD);
        the DDK model passes its Kopeikin-corrected value.
    d_omega : (N,) array or float, optional
        Correction added to ω [rad] (DDK's Kopeikin terms); default 0.
    sini : (N,) array or float, optional
        Sine of the inclination.  Default ``params['SINI']`` (0 if absent).

    Returns
    -------
    dict of (N,) arrays [s]
        ``roemer`` α(cos E − e_r) + β sin E (DD eq. 48 without γ), ``einstein`` γ sin E
        (eq. 25), ``inverse`` the Roemer+Einstein delay after the inverse-timing expansion
        (eq. 52), ``shapiro`` (eq. 26), ``aberration`` (eq. 27) and ``total`` =
        inverse + shapiro + aberration.

    Notes
    -----
    ω = OM + k ν + δω with k = OMDOT/n, n = 2π/P_b(t) (eq. 25; PINT uses the instantaneous
    period).  e_r = e(1 + DR), e_θ = e(1 + DTH).  With α = x sin ω, β = x √(1 − e_θ²) cos ω
    (eqs. 46–47), D_re = α(cos E − e_r) + (β + γ) sin E, D_re' = −α sin E + (β + γ) cos E,
    D_re'' = −α cos E − (β + γ) sin E, n̂ = n/(1 − e cos E) (eqs. 48–51):

        Δ_inv = D_re [1 − n̂ D_re' + (n̂ D_re')² + ½ n̂² D_re D_re''
                      − ½ e sin E/(1 − e cos E) n̂² D_re D_re']
        Δ_S   = −2 T_sun M2 ln[1 − e cos E − s (sin ω (cos E − e) + √(1 − e²) cos ω sin E)]
        Δ_A   = A0 [sin(ω + ν) + e sin ω] + B0 [cos(ω + ν) + e cos ω].

    References
    ----------
    Damour & Deruelle (1986), Ann. Inst. H. Poincaré 44, 263, eqs. 17, 25–27, 46–52.
    """
    an = orbit_anomalies(tt0_s, params)
    E, nu, ecc, pb_s = an["E"], an["nu"], an["ecc"], an["pb_s"]
    sE, cE = jnp.sin(E), jnp.cos(E)

    if a1 is None:
        a1 = params["A1"] + _get(params, "XDOT") * tt0_s
    if sini is None:
        sini = _get(params, "SINI")

    omdot_rad_s = _get(params, "OMDOT") * DEG_RAD / YEAR_S
    k = omdot_rad_s * pb_s / _TWO_PI
    omega = params.get("OM", 0.0) * DEG_RAD + k * nu + d_omega
    sw, cw = jnp.sin(omega), jnp.cos(omega)

    er = ecc * (1.0 + _get(params, "DR"))
    eth = ecc * (1.0 + _get(params, "DTH"))
    gamma = _get(params, "GAMMA")

    alpha = a1 * sw                                   # eq. 46
    beta = a1 * jnp.sqrt(1.0 - eth * eth) * cw        # eq. 47
    bg = beta + gamma
    roemer = alpha * (cE - er) + beta * sE
    einstein = gamma * sE                             # eq. 25
    dre = roemer + einstein                           # eq. 48
    drep = -alpha * sE + bg * cE                      # eq. 49
    drepp = -alpha * cE - bg * sE                     # eq. 50
    one_m_ecE = 1.0 - ecc * cE
    nhat = _TWO_PI / pb_s / one_m_ecE                 # eq. 51
    nd = nhat * drep
    inverse = dre * (1.0 - nd + nd * nd + 0.5 * nhat * nhat * dre * drepp
                     - 0.5 * ecc * sE / one_m_ecE * nhat * nd * dre)   # eq. 52

    tm2 = _get(params, "M2") * T_SUN_S
    brace = one_m_ecE - sini * (sw * (cE - ecc) + jnp.sqrt(1.0 - ecc * ecc) * cw * sE)
    shapiro = -2.0 * tm2 * jnp.log(brace)             # eq. 26

    a0, b0 = _get(params, "A0"), _get(params, "B0")
    aberration = (a0 * (jnp.sin(omega + nu) + ecc * sw)
                  + b0 * (jnp.cos(omega + nu) + ecc * cw))   # eq. 27

    return dict(roemer=roemer, einstein=einstein, inverse=inverse, shapiro=shapiro,
                aberration=aberration, total=inverse + shapiro + aberration)


def dd_delay(tt0_s, params):
    """DD binary delay [s] (subtracted from the barycentric time).

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time (barycentric time minus the delays applied before the binary)
        minus T0 [s].
    params : dict
        PB, A1, and optionally PBDOT, XDOT, ECC, EDOT, OM, OMDOT, GAMMA, M2, SINI, A0, B0,
        DR, DTH (par-file units; see the module docstring).

    Returns
    -------
    (N,) array
        Δ_inv + Δ_S + Δ_A of :func:`dd_delay_components` [s].

    References
    ----------
    Damour & Deruelle (1986), eqs. 17, 25–27, 46–52; PINT ``DD_model.DDdelay``.

    Transforms: jit, vmap, jacfwd safe.
    """
    return dd_delay_components(tt0_s, params)["total"]
