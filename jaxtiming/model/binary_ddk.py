"""DDK (Kopeikin-corrected DD) and Tempo2-T2 binary delays, and the DD-family dispatcher.

The dispatcher over every model (ELL1, ELL1H, BT, DDH too) is
:func:`jaxtiming.model.binary.binary_delay`.

Parameters: the DD set (see :mod:`jaxtiming.model.binary_dd`) plus KIN [deg], KOM [deg],
PX [mas], PMRA [mas/yr] (= μ_α cos δ), PMDEC [mas/yr].  SINI is not used by DDK/T2 (it is
sin KIN there).  Absent optional keys mean 0.

Angle conventions
-----------------
* ``"DDK"`` (PINT ``BinaryDDK``, tempo): Damour & Taylor (1992) convention.  KIN = 180°
  means the orbital angular momentum points toward the Earth; KOM is measured from east,
  increasing clockwise on the sky ("east through north" in PINT's words).
* ``"T2"`` (Tempo2): IAU convention.  KIN_T2 = 180° − KIN_DDK, KOM_T2 = 90° − KOM_DDK.

The delay is the amount subtracted from the barycentric time (PINT's ``binarymodel_delay``).

Transforms: pure; ``jit``, ``vmap`` and ``jacfwd`` safe.  ``model`` and the set of keys in
``params``/``geom`` are static.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import DEG_RAD, KPC_M, MAS_RAD, YEAR_S, C
from jaxtiming.errors import ModelError
from jaxtiming.model.binary_dd import dd_delay, dd_delay_components

__all__ = ["BINARY_MODELS", "binary_delay", "ddk_delay", "ddk_kopeikin_terms",
           "t2_delay", "t2_to_ddk", "ddk_to_t2"]

#: Values accepted by ``binary_delay(..., model=...)``.
BINARY_MODELS = ("DD", "DDK", "T2")

_KPC_LS = KPC_M / C      # 1 kpc in light-seconds; distance d = 1 kpc / PX[mas]


def _get(p, key):
    return p.get(key, 0.0)


def ddk_kopeikin_terms(tt0_s, params, geom):
    """Kopeikin-corrected a1, ω correction and inclination of the DDK model.

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time minus T0 [s] (also the time since T0 of the proper-motion terms,
        as in PINT).
    params : dict
        A1 [lt-s], XDOT [lt-s/s], KIN, KOM [deg] (DT92 convention), PX [mas],
        PMRA, PMDEC [mas/yr].
    geom : dict
        ``ssb_obs_pos_ls`` (N, 3) SSB → observatory [lt-s]; ``east``, ``north`` (3,) unit
        vectors of the sky plane at the pulsar (increasing RA, increasing Dec).

    Returns
    -------
    dict of (N,) arrays
        ``a1`` [lt-s], ``d_omega`` [rad] (added to the DD ω), ``kin`` [rad] (so
        s = sin kin), and the separate parts ``d_kin_pm``, ``d_a1_pm``, ``d_a1_px``,
        ``d_omega_pm``, ``d_omega_px``.

    Notes
    -----
    With μ_α, μ_δ the proper motion [rad/s], Ω = KOM, t = tt0:

    * Kopeikin (1996) eqs. 8–10 (proper motion):
      δi = (−μ_α sin Ω + μ_δ cos Ω) t,  i = KIN + δi,
      δx_μ = x₀ cot(i) δi  with x₀ = A1 + XDOT·t,
      δω_μ = csc(i) (μ_α cos Ω + μ_δ sin Ω) t.
    * Kopeikin (1995) eq. 17 (annual-orbital parallax; eqs. 18–19 in PINT's docstrings),
      with Δ_I0 = r·east, Δ_J0 = r·north and d = 1 kpc / PX:
      δx_π = (x₀ + δx_μ) cot(i) (Δ_I0 sin Ω − Δ_J0 cos Ω)/d,
      δω_π = −csc(i) (Δ_I0 cos Ω + Δ_J0 sin Ω)/d.

    x = x₀ + δx_μ + δx_π, ω correction δω_μ + δω_π, s = sin i.  This is PINT 1.1.8's
    ``DDKmodel`` with K96 on; the pure orbital parallax (Kopeikin 1995 eq. 14) is not
    included.  PINT evaluates Δ_I0/Δ_J0 with the proper-motion-moved direction at each TOA;
    using one (POSEPOCH) sky basis changes the delay by < 1e-12 s for J0437-like values.

    References
    ----------
    Kopeikin (1995), ApJ 439, L5; Kopeikin (1996), ApJ 467, L93; Damour & Taylor (1992),
    PRD 45, 1840 (angle convention).
    """
    if "KIN" not in params:
        raise ModelError("the DDK/T2 Kopeikin terms need KIN (the orbital inclination, deg); "
                         "use model='DD' with SINI for a model without it")
    kin0 = params["KIN"] * DEG_RAD
    kom = _get(params, "KOM") * DEG_RAD
    sk, ck = jnp.sin(kom), jnp.cos(kom)
    mu_a = _get(params, "PMRA") * MAS_RAD / YEAR_S
    mu_d = _get(params, "PMDEC") * MAS_RAD / YEAR_S

    d_kin = (-mu_a * sk + mu_d * ck) * tt0_s                     # K96 eq. 10
    kin = kin0 + d_kin
    sin_i, cos_i = jnp.sin(kin), jnp.cos(kin)
    cot_i = cos_i / sin_i

    a1_0 = params["A1"] + _get(params, "XDOT") * tt0_s
    d_a1_pm = a1_0 * cot_i * d_kin                               # K96 eq. 8
    d_om_pm = (mu_a * ck + mu_d * sk) * tt0_s / sin_i            # K96 eq. 9

    r = geom["ssb_obs_pos_ls"]
    delta_i0 = r @ geom["east"]                                  # K95 Δ_I0 [lt-s]
    delta_j0 = r @ geom["north"]                                 # K95 Δ_J0 [lt-s]
    inv_d = _get(params, "PX") / _KPC_LS                         # 1/d [1/lt-s]
    a1_pm = a1_0 + d_a1_pm
    d_a1_px = a1_pm * cot_i * inv_d * (delta_i0 * sk - delta_j0 * ck)   # K95 eq. 17
    d_om_px = -inv_d / sin_i * (delta_i0 * ck + delta_j0 * sk)          # K95 eq. 17

    return dict(a1=a1_pm + d_a1_px, d_omega=d_om_pm + d_om_px, kin=kin,
                d_kin_pm=d_kin, d_a1_pm=d_a1_pm, d_a1_px=d_a1_px,
                d_omega_pm=d_om_pm, d_omega_px=d_om_px)


def ddk_delay(tt0_s, params, geom):
    """DDK binary delay [s]: DD with s = sin(KIN + δi) and Kopeikin-corrected x and ω.

    Parameters
    ----------
    tt0_s : (N,) array
        Binary-model time minus T0 [s].
    params : dict
        DD parameters (SINI ignored) plus KIN, KOM [deg, DT92 convention], PX [mas],
        PMRA, PMDEC [mas/yr].
    geom : dict
        ``ssb_obs_pos_ls`` (N, 3) [lt-s], ``east``, ``north`` (3,); see
        :func:`ddk_kopeikin_terms`.

    Returns
    -------
    (N,) array
        The delay [s].

    Notes
    -----
    See :func:`ddk_kopeikin_terms` for the corrections and
    :func:`jaxtiming.model.binary_dd.dd_delay_components` for the DD delay they enter.

    Transforms: jit, vmap, jacfwd safe.
    """
    k = ddk_kopeikin_terms(tt0_s, params, geom)
    return dd_delay_components(tt0_s, params, a1=k["a1"], d_omega=k["d_omega"],
                               sini=jnp.sin(k["kin"]))["total"]


def t2_to_ddk(params):
    """Return a copy of ``params`` with KIN/KOM converted from Tempo2-T2 (IAU) to DDK (DT92).

    KIN_DDK = 180° − KIN_T2,  KOM_DDK = 90° − KOM_T2.

    * T2 (Tempo2, IAU convention): KIN is the angle between the orbital angular momentum
      and the line of sight from the pulsar to the observer (KIN = 0: angular momentum
      toward the Earth); KOM is the position angle of
      the ascending node, measured from north through east.
    * DDK (PINT/tempo, Damour & Taylor 1992): KIN = 180° means the orbital angular momentum
      points toward the Earth, KIN = 0 away from it; KOM is 0 toward the east and increases
      clockwise on the sky.

    Only the keys present are converted; everything else is passed through unchanged.
    Works on Python floats, numpy or JAX values (differentiable; the map is its own inverse).
    """
    out = dict(params)
    if "KIN" in out:
        out["KIN"] = 180.0 - out["KIN"]
    if "KOM" in out:
        out["KOM"] = 90.0 - out["KOM"]
    return out


def ddk_to_t2(params):
    """Return a copy of ``params`` with KIN/KOM converted from DDK (DT92) to T2 (IAU).

    KIN_T2 = 180° − KIN_DDK,  KOM_T2 = 90° − KOM_DDK: the map is its own inverse, so this is
    :func:`t2_to_ddk` (see it for both conventions).
    """
    return t2_to_ddk(params)


def t2_delay(tt0_s, params, geom):
    """Tempo2 T2 binary delay [s] for DD-type orbits, KIN/KOM in the IAU convention.

    Implemented as :func:`ddk_delay` of :func:`t2_to_ddk` ``(params)``.  Without KIN in
    ``params`` (a T2 par file that gives SINI instead) it is the plain DD delay with SINI,
    as in Tempo2.  The Kopeikin terms are PINT's DDK ones (see :func:`ddk_kopeikin_terms`),
    not Tempo2's own DK0xx delay-form implementation, and no pure orbital parallax.

    Transforms: jit, vmap, jacfwd safe.
    """
    if "KIN" not in params:
        return dd_delay(tt0_s, params)
    return ddk_delay(tt0_s, t2_to_ddk(params), geom)


def binary_delay(tt0_s, params, geom=None, *, model: str):
    """Binary delay [s] for ``model`` in {"DD", "DDK", "T2"} (static).

    Parameters
    ----------
    tt0_s : (N,) float64 array
        (barycentric time − all delays computed before the binary) − T0 [s].  The caller
        builds it from params['T0'], so a T0 derivative flows through it.
    params : dict[str, float]
        Par-file names and units (see the module docstrings of ``binary_dd`` and this module).
    geom : dict of arrays, optional for "DD"
        ``ssb_obs_pos_ls`` (N, 3) SSB → observatory [lt-s], ``psr_dir`` (3,) unit vector to
        the pulsar (ICRS), ``east``/``north`` (3,) sky-plane unit vectors (increasing RA /
        Dec).  ``psr_dir`` is part of the interface but not needed by these formulas.
    model : str, keyword-only
        "DD" (Damour & Deruelle 1986, SINI), "DDK" (PINT 1.1.8's Kopeikin-corrected DD,
        DT92 KIN/KOM) or "T2" (Tempo2, IAU KIN/KOM, converted to DDK).

    Returns
    -------
    (N,) array
        The amount subtracted from the barycentric time [s] (PINT's ``binarymodel_delay``).

    Raises
    ------
    ModelError
        Unknown ``model``, DDK without KIN, or DDK/T2 (with KIN) without ``geom``.

    Transforms: jit (with ``model`` static), vmap, jacfwd safe.
    """
    if model == "DD":
        return dd_delay(tt0_s, params)
    if model not in ("DDK", "T2"):
        raise ModelError(f"unknown binary model {model!r}; expected one of {BINARY_MODELS}")
    if geom is None and (model == "DDK" or "KIN" in params):
        raise ModelError(f"binary model {model} needs geom (ssb_obs_pos_ls, east, north)")
    if model == "DDK":
        return ddk_delay(tt0_s, params, geom)
    return t2_delay(tt0_s, params, geom)
