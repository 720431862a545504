"""Red and DM noise as Fourier-basis Gaussian processes with a power-law spectrum.

The basis has 2n columns sin(2π f_k t), cos(2π f_k t) (alternating, PINT's and enterprise's
order) at f_k = k/T, k = 1..n, T the span of the TOAs; each pair has prior variance
φ_k = P(f_k) Δf with Δf = 1/T and

    P(f) = A² / (12π²) · f_yr^(γ−3) · f^(−γ)   [s² Hz⁻¹],   f_yr = 1/(365.25 d),

the one-sided timing-residual PSD of a power law of characteristic strain amplitude A at 1/yr
(enterprise ``utils.powerlaw``; PINT 1.1.8 ``noise_model.powerlaw`` × ``df`` in
``PLRedNoise.get_noise_weights``, which cites Lentati et al. 2014, MNRAS 437, 3004 and
van Haasteren & Vallisneri 2014, MNRAS 446, 1170).  DM noise
has each row of its basis scaled by (1400 MHz/ν)² (ν the observing frequency).
Covariance C = F diag(φ) Fᵀ; it depends on t only through differences, so the time origin is
free.  Transforms: every function here is pure JAX (jit, vmap, grad safe in A, γ); ``xp=numpy``
evaluates the same formula on the host (a noise model's set-up: no XLA program per TOA count).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.constants import F_YR

__all__ = ["red_noise_basis", "powerlaw_prior", "chromatic_scale", "DM_REF_MHZ"]

#: Reference frequency [MHz] of the DM-noise basis scaling (enterprise ``createfourierdesignmatrix_dm``).
DM_REF_MHZ = 1400.0


def red_noise_basis(t_s, nmodes: int, tspan_s, xp=jnp):
    """Fourier design matrix (N, 2·nmodes) and its frequencies f_k = k/T [Hz] (nmodes,)."""
    f = xp.arange(1, nmodes + 1) / tspan_s
    ph = 2.0 * xp.pi * xp.asarray(t_s)[:, None] * f[None, :]
    F = xp.stack([xp.sin(ph), xp.cos(ph)], axis=-1).reshape(ph.shape[0], 2 * nmodes)
    return F, f


def powerlaw_prior(f, df, log10_A, gamma, xp=jnp):
    """Prior variance [s²] of each Fourier coefficient: A²/(12π²) f_yr^(γ−3) f^(−γ) Δf,
    repeated for the sin and cos of each frequency (2·len(f),)."""
    p = (10.0 ** (2.0 * log10_A) / (12.0 * xp.pi**2) * F_YR ** (gamma - 3.0)
         * f ** (-gamma) * df)
    return xp.repeat(p, 2)


def chromatic_scale(freq_mhz, index: float = 2.0, ref_mhz: float = DM_REF_MHZ, xp=jnp):
    """(ref/ν)^index per TOA: the DM-noise (index 2) row scaling of the Fourier basis."""
    return (ref_mhz / xp.asarray(freq_mhz)) ** index
