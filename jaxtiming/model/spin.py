"""Spin-down phase, kept precise over 1e10 cycles without extended precision.

Transforms: pure; jit, vmap and jacfwd are safe (the split of F0 is a stop-gradient constant).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

__all__ = ["spin_phase", "f0_split_scale", "MAX_DAYS_FROM_PEPOCH"]

#: |TDB − PEPOCH| must stay below 2**16 days (~179 yr) for the exact product below.
MAX_DAYS_FROM_PEPOCH = 2**16


def f0_split_scale(f0: float) -> float:
    """Power of two s such that round(F0·s)/s has at most 20 significant bits.

    Then (round(F0·s)/s)·(n·86400 s) is exact in float64 for any whole number of days
    n < 2**16 (20 + 16 + 17 bits ≤ 53).
    """
    return 2.0 ** (20 - math.ceil(math.log2(abs(f0))))


def spin_phase(params, dt_hi, dt_lo, f0_scale, f0_lo=0.0):
    """Pulse phase φ(t) = F0 Δt + F1 Δt²/2 + F2 Δt³/6, as (integer-like part, small part) [cycles].

    Parameters
    ----------
    params : dict
        ``F0`` [Hz], optional ``F1`` [Hz/s], ``F2`` [Hz/s²].
    dt_hi : (N,) array
        Whole-day part of (emission time − PEPOCH) [s]: an exact multiple of 86400 s.
    dt_lo : (N,) array
        The rest of (emission time − PEPOCH) [s] (day fractions minus all delays), |dt_lo| ≲ 1e5 s.
    f0_scale : float
        From :func:`f0_split_scale` (static per pulsar).
    f0_lo : float
        The par file's decimal F0 minus its nearest float64 ``params["F0"]`` [Hz] (≤ half an ulp,
        ~1e-14 Hz): the phase uses F0 + f0_lo, as Tempo2 and PINT, which hold F0 in extended
        precision (over 10 yr half an ulp of a 200 Hz F0 is ~1e-5 cycles, ~50 ns).  A constant.

    Returns
    -------
    big, small : (N,) arrays
        φ = big + small; ``big`` is computed exactly (F0 rounded to 20 bits times dt_hi) and
        carries no gradient, ``small`` has an absolute error ≲ 1e-9 cycles.

    Notes
    -----
    Writing F0 = F0a + F0b with F0a = round(F0·s)/s makes F0a·dt_hi exact; F0b·dt_hi is
    ~1e4 cycles and F0·dt_lo ~1e7 cycles, each rounded to ~1e-12 and ~1e-9 cycles.
    d φ/d F0 = dt_hi + dt_lo as it should, because F0a is a stop-gradient constant.
    """
    f0 = params["F0"]
    f0a = jax.lax.stop_gradient(jnp.round(f0 * f0_scale) / f0_scale)
    f0b = f0 - f0a
    big = f0a * dt_hi
    dt = dt_hi + dt_lo
    small = f0b * dt_hi + f0 * dt_lo + f0_lo * dt
    small = small + params.get("F1", 0.0) * dt * dt / 2.0 + params.get("F2", 0.0) * dt * dt * dt / 6.0
    return big, small
