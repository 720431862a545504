"""Dispersion: interstellar (DM polynomial, DMX, Tempo2 DMMODEL), solar wind, and the FD
profile-evolution delays.  Transforms: pure; jit, vmap, jacfwd safe.

All delays are evaluated at the Doppler-shifted barycentric frequency, as Tempo2
(``dm_delays.C``) and PINT do; infinite frequency gives zero delay.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import AU_M, DM_CONST, PC_M, C

__all__ = ["dispersion_delay", "barycentric_frequency", "dm_value", "solar_wind_dm",
           "fd_delay", "DM_SERIES"]

#: Conventions for DM1, DM2, …: ``"taylor"`` DM + DM1 t + DM2 t²/2 + … (PINT), ``"tempo2"``
#: DM + DM1 t + DM2 t² + … (a power series: Tempo2's ``dm_delays.C`` says so in a comment).
DM_SERIES = ("taylor", "tempo2")


def barycentric_frequency(freq_mhz, ssb_obs_vel_c, n_hat, xp=jnp):
    """Observing frequency Doppler-shifted to the SSB frame: f (1 − v·n̂/c) [MHz] (``xp=numpy``
    on the host)."""
    return freq_mhz * (1.0 - xp.sum(ssb_obs_vel_c * n_hat, axis=-1))


def dm_value(params, dt_dm_yr, *, series: str = "taylor", max_order: int = 9):
    """DM(t) [pc cm⁻³] of the DM polynomial; ``t`` = (time − DMEPOCH) in Julian years.

    ``series="taylor"``: Σ DMk tᵏ/k! (PINT); ``series="tempo2"``: Σ DMk tᵏ (Tempo2).
    """
    dm = params.get("DM", 0.0) * jnp.ones_like(dt_dm_yr)
    term = jnp.ones_like(dt_dm_yr)
    fact = 1.0
    for k in range(1, max_order + 1):
        term = term * dt_dm_yr
        fact = fact * k if series == "taylor" else 1.0
        key = f"DM{k}"
        if key in params:
            dm = dm + params[key] * term / fact
    return dm


def _inv_f2(freq_bary_mhz):
    return jnp.where(jnp.isfinite(freq_bary_mhz), 1.0 / freq_bary_mhz**2, 0.0)


def dispersion_delay(params, dt_dm_yr, freq_bary_mhz, *, series: str = "taylor", dm=None):
    """Cold-plasma dispersion delay [s]: DM(t)·K / f², K = 1/2.41e-4 MHz² s cm³ pc⁻¹.

    ``dm`` [pc cm⁻³] replaces the DM polynomial (:func:`dm_value`) when given.
    """
    if dm is None:
        dm = dm_value(params, dt_dm_yr, series=series)
    return DM_CONST * dm * _inv_f2(freq_bary_mhz)


def solar_wind_dm(obs_sun_pos_ls, n_hat, ne_sw):
    """Solar-wind DM [pc cm⁻³] of a spherical 1/r² wind with density ``ne_sw`` [cm⁻³] at 1 AU.

    DM = n₀ AU² θ / (r sin θ), θ the pulsar–Sun–observatory angle (π minus the elongation),
    r the observatory–Sun distance.  Zero where ``obs_sun_pos_ls`` is zero (barycentric TOAs).

    References
    ----------
    Edwards, Hobbs & Manchester 2006, eqs. 29–30; Tempo2 ``dm_delays.C`` (SWM 0); PINT
    ``SolarWindDispersion.solar_wind_geometry`` (SWM 0).
    """
    r = jnp.sqrt(jnp.sum(obs_sun_pos_ls**2, axis=-1))
    ok = r > 0
    r_safe = jnp.where(ok, r, 1.0)
    cos_theta = jnp.clip(-jnp.sum(obs_sun_pos_ls * n_hat, axis=-1) / r_safe, -1.0, 1.0)
    theta = jnp.arccos(cos_theta)
    geom_m = AU_M**2 * theta / (r_safe * C * jnp.sin(theta))     # [m]
    return jnp.where(ok, ne_sw * geom_m / PC_M, 0.0)


def fd_delay(params, freq_bary_mhz, names):
    """Profile-evolution delay [s]: Σᵢ FDi · ln(f/1 GHz)ⁱ (Arzoumanian et al. 2015, eq. 2).

    ``names`` are the FD keys present (``("FD1", "FD2", …)``), or one name ``NAME[]`` of a
    vector parameter holding FD1, FD2, … in order; zero at infinite frequency.
    """
    x = jnp.where(jnp.isfinite(freq_bary_mhz), jnp.log(freq_bary_mhz / 1000.0), 0.0)
    out = jnp.zeros_like(x)
    if len(names) == 1 and names[0].endswith("[]"):
        v = params[names[0]]
        for i in range(v.shape[0]):
            out = out + v[i] * x ** (i + 1)
        return out
    for name in names:
        out = out + params[name] * x ** int(name[2:])
    return out
