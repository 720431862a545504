"""Kepler's equation: accuracy, derivatives (custom JVP) and transforms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401  (enables float64)
from jaxtiming.model.kepler import N_NEWTON, eccentric_anomaly

ECCS = np.linspace(0.0, 0.9, 19)
M_WIDE = np.linspace(-10 * np.pi, 10 * np.pi, 20001)

# Residual tolerance: |E − e sin E − M| is evaluated in float64 with |M| up to 10π ≈ 31, where
# one ulp is 3.6e-15; 1e-14 allows a few roundings and nothing more.
RESID_TOL = 1e-14
# Accuracy of E itself on the reduced range (the brief's target for e < 0.9).
E_TOL = 1e-15
# Custom JVP vs Richardson-extrapolated central differences (h = 3e-4, h/2): measured
# truncation+rounding error ≤ 2e-10 relative for e ≤ 0.9, so 1e-8 is a safe bound.
JVP_RTOL = 1e-8


#: Newton steps of the reference stop once every step is below this [rad]: a few longdouble ulps
#: of π (4.3e-19; the iteration then dithers at that level), 1000 times below E_TOL.
REF_STEP = 1e-18


def _reference_longdouble(M, e):
    """Reference root by Newton in numpy longdouble (80-bit on x86-64) from Danby's start: at
    most 20 steps (≤ 9 are needed for e ≤ 0.95 in float64; quadratic convergence does the rest),
    stopping when the largest step is below :data:`REF_STEP`."""
    M = np.asarray(M, dtype=np.longdouble)
    e = np.longdouble(e)
    E = M + np.longdouble(0.85) * e * np.sign(np.sin(M))
    for _ in range(20):
        step = (E - e * np.sin(E) - M) / (1 - e * np.cos(E))
        E = E - step
        if np.max(np.abs(step)) < REF_STEP:
            break
    return E


def test_residual_wide_range():
    solve = jax.jit(eccentric_anomaly)
    worst = 0.0
    for e in ECCS:
        E = np.asarray(solve(M_WIDE, e))
        worst = max(worst, float(np.max(np.abs(E - e * np.sin(E) - M_WIDE))))
    assert worst < RESID_TOL, worst


@pytest.mark.skipif(np.finfo(np.longdouble).eps >= 1e-17,
                    reason="needs an extended-precision numpy longdouble for the reference")
def test_accuracy_against_extended_precision():
    M = np.linspace(-np.pi, np.pi, 40001)
    for e in list(ECCS) + [0.95]:
        E = np.asarray(eccentric_anomaly(M, e)).astype(np.longdouble)
        err = float(np.max(np.abs(E - _reference_longdouble(M, e))))
        assert err < E_TOL, (e, err)


def test_periodicity_and_zero_eccentricity():
    M = np.linspace(-3.0, 3.0, 101)
    E0 = np.asarray(eccentric_anomaly(M, 0.7))
    E1 = np.asarray(eccentric_anomaly(M + 2 * np.pi, 0.7))
    np.testing.assert_allclose(E1 - E0, 2 * np.pi, rtol=0, atol=4 * np.spacing(2 * np.pi + 3))
    np.testing.assert_array_equal(np.asarray(eccentric_anomaly(M, 0.0)), M)
    assert N_NEWTON >= 6


def _richardson(g, h):
    d1 = (g(h) - g(-h)) / (2 * h)
    d2 = (g(h / 2) - g(-h / 2)) / h
    return (4 * d2 - d1) / 3


@pytest.mark.parametrize("e", [0.0, 0.3, 0.6, 0.9])
def test_custom_jvp_matches_finite_differences(e):
    solve = jax.jit(eccentric_anomaly)
    M = np.linspace(-10 * np.pi, 10 * np.pi, 2001)
    es = np.full_like(M, e)
    E, dE_dM = jax.jvp(solve, (M, es), (np.ones_like(M), np.zeros_like(M)))
    _, dE_de = jax.jvp(solve, (M, es), (np.zeros_like(M), np.ones_like(M)))
    E = np.asarray(E)
    # analytic forms of the rule
    np.testing.assert_allclose(dE_dM, 1 / (1 - e * np.cos(E)), rtol=1e-14)
    np.testing.assert_allclose(dE_de, np.sin(E) / (1 - e * np.cos(E)), rtol=1e-13, atol=1e-15)
    h = 3e-4
    fd_M = _richardson(lambda d: np.asarray(solve(M + d, es)), h)
    fd_e = _richardson(lambda d: np.asarray(solve(M, es + d)), h)
    assert np.max(np.abs(fd_M - dE_dM) / np.abs(dE_dM)) < JVP_RTOL
    # dE/de vanishes where sin E = 0, so compare relative to the largest value
    assert np.max(np.abs(fd_e - dE_de)) / np.max(np.abs(dE_de)) < JVP_RTOL


def test_jacfwd_grad_jit_vmap():
    M = jnp.linspace(0.1, 6.0, 7)
    e = 0.4
    E = eccentric_anomaly(M, e)
    J = jax.jacfwd(eccentric_anomaly, argnums=(0, 1))(M, e)
    np.testing.assert_allclose(J[0], np.diag(1 / (1 - e * np.cos(E))), rtol=1e-14, atol=0)
    np.testing.assert_allclose(J[1], np.sin(E) / (1 - e * np.cos(E)), rtol=1e-13)
    g = jax.grad(lambda m: eccentric_anomaly(m, e))(1.3)
    np.testing.assert_allclose(g, 1 / (1 - e * np.cos(eccentric_anomaly(1.3, e))), rtol=1e-14)
    np.testing.assert_array_equal(jax.jit(eccentric_anomaly)(M, e), E)
    es = jnp.array([0.0, 0.2, 0.5, 0.8])
    batched = jax.vmap(eccentric_anomaly, in_axes=(None, 0))(M, es)
    for i, ei in enumerate(es):
        np.testing.assert_array_equal(batched[i], eccentric_anomaly(M, ei))


def test_no_data_dependent_loop():
    jaxpr = str(jax.make_jaxpr(eccentric_anomaly)(jnp.ones(3), 0.5))
    assert "while" not in jaxpr
