"""Solar Shapiro delay.  Transforms: pure; jit, vmap, jacfwd safe."""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import AU_LS, T_SUN_S

__all__ = ["solar_shapiro_delay"]


def solar_shapiro_delay(obs_sun_pos_ls, n_hat):
    """Shapiro delay of the Sun [s]: Δ = −2 T☉ ln[(r − r·n̂)/AU].

    ``obs_sun_pos_ls`` (N, 3) observatory → Sun [lt-s]; ``n_hat`` unit vector to the pulsar.
    Zero where the vector is zero (barycentric TOAs).

    References
    ----------
    Edwards, Hobbs & Manchester 2006, eq. 33 (with the observatory→Sun sign); PINT ``ss_obj_shapiro_delay``.
    """
    r = jnp.sqrt(jnp.sum(obs_sun_pos_ls**2, axis=-1))
    rcos = jnp.sum(obs_sun_pos_ls * n_hat, axis=-1)
    ok = r > 0
    arg = jnp.where(ok, (r - rcos) / AU_LS, 1.0)
    return jnp.where(ok, -2.0 * T_SUN_S * jnp.log(arg), 0.0)
