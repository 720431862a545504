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


def test_decimal_f0_beyond_float64_is_kept_in_the_phase():
    """A par file's F0 that float64 cannot hold: the spin phase uses the exact decimal (as Tempo2
    and PINT in extended precision).  Checked against exact rational arithmetic, Fraction(F0) ·
    Δt, over ±10 years: the fractional phase agrees to 1e-9 cycles (the documented precision of
    spin_phase); with the float64 F0 alone it would be off by |F0 − float64(F0)|·Δt ≈ 3e-6 cycles."""
    from fractions import Fraction

    import numpy as np

    from jaxtiming.io.par import parse_par
    from jaxtiming.model.spin import f0_split_scale, spin_phase
    from jaxtiming.pulsar import f0_remainder

    text = "173.68794581218113"
    pf = parse_par(f"PSRJ X\nRAJ 01:00:00\nDECJ 10:00:00\nF0 {text} 1\nPEPOCH 55000\n")
    lo = f0_remainder(pf)
    assert lo == float(Fraction(text) - Fraction(pf.params["F0"])) and lo != 0.0
    days = np.array([-3652.0, -1000.0, 0.0, 1234.0, 3652.0])
    dt_hi = days * 86400.0
    dt_lo = np.array([0.123456789, 4567.891, 0.0, 86399.5, 12.25])
    big, small = spin_phase({"F0": pf.params["F0"]}, dt_hi, dt_lo, f0_split_scale(pf.params["F0"]), lo)
    for b, s, h, l in zip(np.asarray(big), np.asarray(small), dt_hi, dt_lo):
        exact = Fraction(text) * (Fraction(float(h)) + Fraction(float(l)))
        ours = Fraction(float(b)) + Fraction(float(s))
        assert abs(float(ours - exact)) < 1e-9
    nolo_big, nolo_small = spin_phase({"F0": pf.params["F0"]}, dt_hi, dt_lo, f0_split_scale(pf.params["F0"]))
    drift = abs(float(nolo_small[-1] - small[-1]))
    assert 1e-6 < drift < 1e-5          # what the float64 F0 alone would lose at 10 yr
