"""Equatorial astrometry: pulsar direction with proper motion, Roemer and parallax delay.

Parameters in par-file units: RAJ [hour angle], DECJ [deg], PMRA [mas/yr] (μ_α cos δ),
PMDEC [mas/yr], PX [mas].  Transforms: pure; jit, vmap, jacfwd safe (``xp=numpy``: the same
formula on the host, for set-up code that should not compile an XLA program per TOA count).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import DEG_RAD, HOUR_RAD, KPC_M, MAS_RAD, C

__all__ = ["pulsar_direction", "tangent_basis", "roemer_parallax_delay"]


def pulsar_direction(params, dt_pos_yr, xp=jnp):
    """Unit vector(s) SSB → pulsar, ICRS axes, moved by the proper motion.

    Parameters
    ----------
    params : dict
        RAJ [h], DECJ [deg], optional PMRA, PMDEC [mas/yr].
    dt_pos_yr : array
        Time since POSEPOCH [Julian yr] (scalar 0 gives the POSEPOCH direction).

    Notes
    -----
    Linear space motion with zero radial velocity, n(t) ∝ n₀ + t (μ_α* ê + μ_δ n̂_N), as
    astropy's ``apply_space_motion`` (used by PINT 1.x); the linear motion in (α, δ) of older
    codes differs from it by up to ~3 ns of Roemer delay for J0437-4715 over 10 yr.
    """
    n0, east, north = tangent_basis(params, xp)
    t = xp.asarray(dt_pos_yr)[..., None] * MAS_RAD
    v = n0 + t * (params.get("PMRA", 0.0) * east + params.get("PMDEC", 0.0) * north)
    return v / xp.sqrt(xp.sum(v * v, axis=-1, keepdims=True))


def tangent_basis(params, xp=jnp):
    """Unit vectors (n, east, north) at the POSEPOCH position: east along increasing RA,
    north along increasing Dec."""
    ra = params["RAJ"] * HOUR_RAD
    dec = params["DECJ"] * DEG_RAD
    n = xp.stack([xp.cos(dec) * xp.cos(ra), xp.cos(dec) * xp.sin(ra), xp.sin(dec)])
    east = xp.stack([-xp.sin(ra), xp.cos(ra), xp.zeros_like(ra)])
    north = xp.stack([-xp.sin(dec) * xp.cos(ra), -xp.sin(dec) * xp.sin(ra), xp.cos(dec)])
    return n, east, north


def roemer_parallax_delay(ssb_obs_pos_ls, n_hat, px_mas):
    """Solar-system Roemer delay plus the parallax (wavefront-curvature) term [s].

    Δ = −r·n̂ + |r|² (1 − (r̂·n̂)²) / (2 d),  d = 1 kpc / PX[mas]  (all in light-seconds).

    Parameters
    ----------
    ssb_obs_pos_ls : (N, 3) SSB → observatory [lt-s]
    n_hat : (N, 3) or (3,) unit vector to the pulsar
    px_mas : parallax [mas]; 0 switches the parallax term off.

    References
    ----------
    Edwards, Hobbs & Manchester 2006, eq. 26 (the first two terms); PINT ``solar_system_geometric_delay``.
    """
    r_dot_n = jnp.sum(ssb_obs_pos_ls * n_hat, axis=-1)
    r2 = jnp.sum(ssb_obs_pos_ls * ssb_obs_pos_ls, axis=-1)
    inv_d_ls = px_mas * C / KPC_M          # 1/d in 1/lt-s (PX in mas ↔ d in kpc)
    return -r_dot_n + 0.5 * (r2 - r_dot_n**2) * inv_d_ls
