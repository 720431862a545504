"""Interstellar dispersion.  Transforms: pure; jit, vmap, jacfwd safe."""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import DM_CONST

__all__ = ["dispersion_delay", "barycentric_frequency"]


def barycentric_frequency(freq_mhz, ssb_obs_vel_c, n_hat):
    """Observing frequency Doppler-shifted to the SSB frame: f (1 − v·n̂/c) [MHz]."""
    return freq_mhz * (1.0 - jnp.sum(ssb_obs_vel_c * n_hat, axis=-1))


def dispersion_delay(params, dt_dm_yr, freq_bary_mhz):
    """Cold-plasma dispersion delay [s]: DM(t)·K / f², K = 1/2.41e-4 MHz² s cm³ pc⁻¹.

    DM(t) = DM + DM1·t + DM2·t²/2 with t = (time − DMEPOCH) in Julian years (a Taylor
    series, PINT's convention).  Infinite frequency gives zero delay.
    """
    dm = params.get("DM", 0.0) + params.get("DM1", 0.0) * dt_dm_yr + 0.5 * params.get("DM2", 0.0) * dt_dm_yr**2
    inv_f2 = jnp.where(jnp.isfinite(freq_bary_mhz), 1.0 / freq_bary_mhz**2, 0.0)
    return DM_CONST * dm * inv_f2
