"""Spin phase: exactness against rational arithmetic; gradient w.r.t. F0, F1."""

from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np

import jaxtiming  # noqa: F401
from jaxtiming.model.spin import f0_split_scale, spin_phase

F0 = 173.68794618476804
F1 = -1.7284079e-15


def _exact_frac(f0, f1, dt_hi, dt_lo):
    dt = Fraction(dt_hi) + Fraction(dt_lo)
    ph = Fraction(f0) * dt + Fraction(f1) * dt * dt / 2
    return float(ph - round(ph)), float(ph)


def test_phase_fraction_exact_to_picoseconds():
    rng = np.random.default_rng(1)
    days = rng.integers(-9000, 9000, 50)
    dt_hi = days.astype(np.float64) * 86400.0
    dt_lo = rng.uniform(-86400.0, 86400.0, 50)
    p = {"F0": jnp.asarray(F0), "F1": jnp.asarray(F1)}
    big, small = spin_phase(p, jnp.asarray(dt_hi), jnp.asarray(dt_lo), f0_split_scale(F0))
    big, small = np.asarray(big), np.asarray(small)
    frac = (big - np.round(big)) + small
    frac = frac - np.round(frac)
    worst = 0.0
    for i in range(50):
        ref, total = _exact_frac(F0, F1, dt_hi[i], dt_lo[i])
        d = (frac[i] - ref + 0.5) % 1.0 - 0.5
        worst = max(worst, abs(d))
        assert abs(total) > 1e6  # the test covers phases of 1e7..1e11 cycles
    # float64 rounding of the ~1e7-cycle small part: ~1e-9 cycles = 6 ps at 173 Hz
    assert worst < 5e-9, worst


def test_phase_gradient_is_time():
    dt_hi = jnp.asarray([86400.0 * 3000, -86400.0 * 1234])
    dt_lo = jnp.asarray([1234.5, -0.25])
    scale = f0_split_scale(F0)

    def total(f0, f1):
        b, s = spin_phase({"F0": f0, "F1": f1}, dt_hi, dt_lo, scale)
        return b + s

    g0 = jax.jacfwd(total, argnums=0)(jnp.asarray(F0), jnp.asarray(F1))
    g1 = jax.jacfwd(total, argnums=1)(jnp.asarray(F0), jnp.asarray(F1))
    dt = np.asarray(dt_hi + dt_lo)
    assert np.allclose(np.asarray(g0), dt, rtol=1e-15)
    assert np.allclose(np.asarray(g1), dt**2 / 2, rtol=1e-15)
