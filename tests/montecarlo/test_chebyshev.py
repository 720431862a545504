"""The fast paths' Chebyshev accumulations against a plain numpy reference.

``_kernel._chebyshev_coefficients`` (single pulsar: c_n = Σ_k amp_k e^{iψ_k} T_n(u_k), three-term
recurrence) and ``_array_fast._chebyshev_values`` (array mode: T_n(u) by doubling) on random
inputs, against T_n(u) evaluated by the recurrence in long double (x86: 64-bit mantissa, so the
reference's own error is ~2000x below the bounds) from the same float64 u.

Bounds, ε = float64 epsilon, |u| ≤ 1 so |T_n| ≤ 1 and |U_m| ≤ m + 1 (U: second kind):
  * recurrence: each step rounds by ≤ 3ε and the error of step j reaches T_n multiplied by
    U_{n−j}(u), so |ΔT_n| ≤ 3ε Σ_{m<n} (m + 1) ≤ 1.5 n (n + 1) ε  (RECURRENCE);
  * doubling: T_{a+j} = 2 T_a T_j − T_{a−j} rounds by ≤ 3ε and passes on its inputs' errors at
    most 2 + 2 + 1 times, so after L steps |ΔT| ≤ 3ε (5^L − 1)/4  (DOUBLING);
  * u itself (the functions compute it from ω): the code and the reference both compute it in
    float64; an ulp of it moves T_n by ≤ n² ε (|T_n'| ≤ n² on [−1, 1]), allowed (U_ROUNDING);
  * the sum over K sources: ≤ (K − 1) ε Σ_k |amp_k| (SUMMATION), the phases' sincos
    ≤ 8 ε |amp_k| (:func:`jaxtiming.gwb.fourier.sincos`: 3e-16 + ε|ψ|, ψ < 2π) (SINCOS).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401

EPS = np.finfo(np.float64).eps
SINCOS = 8.0
BAND = (1e-9, 1e-7)


def RECURRENCE(n):
    return 1.5 * n * (n + 1)


def DOUBLING(n):
    steps = max(0, math.ceil(math.log2(n))) if n > 1 else 0
    return 0.75 * (5.0 ** steps - 1.0)


def U_ROUNDING(n):
    return float(n) ** 2


def _inputs(seed, B=3, K=400):
    rng = np.random.default_rng(seed)
    lo, hi = BAND
    f = lo * np.exp(np.log(hi / lo) * rng.uniform(0, 1, (B, K)))
    f[:, :4] = [lo, hi, lo * (1 + 1e-9), hi * (1 - 1e-9)]          # the band's edges, u = ±1
    amp = rng.standard_normal((B, K)) * 1e-7
    psi = rng.uniform(0, 2 * np.pi, (B, K))
    return amp, 2 * np.pi * f, psi


def _u(w):
    lo, hi = BAND
    return np.clip((w - np.pi * (lo + hi)) / (np.pi * (hi - lo)), -1.0, 1.0)


def _reference_T(u, n):
    """T_0..T_{n−1} of u (long double recurrence): (..., n) float64."""
    ul = np.asarray(u, dtype=np.longdouble)
    T = [np.ones_like(ul), ul]
    for _ in range(2, n):
        T.append(2 * ul * T[-1] - T[-2])
    return np.stack(T[:n], -1).astype(np.float64)


def test_reference_is_numpy_chebyshev():
    """The long-double reference is numpy's T_n (cos(n arccos u), chebvander) to their rounding."""
    u = _u(_inputs(0)[1])[0]
    ref = _reference_T(u, 64)
    assert np.max(np.abs(ref - np.polynomial.chebyshev.chebvander(u, 63))) <= RECURRENCE(63) * EPS
    inner = np.abs(u) < 0.99            # arccos is ill-conditioned at ±1
    assert np.max(np.abs(ref[inner] - np.cos(np.arange(64) * np.arccos(u[inner])[:, None]))) <= 64 * 64 * EPS


@pytest.mark.parametrize("K", [400, 40])          # the unrolled recurrence and the scan (SCAN_BELOW_SOURCES)
def test_single_pulsar_coefficients_equal_reference(K):
    from jaxtiming.montecarlo._kernel import _chebyshev_coefficients

    n = 88
    for seed in range(3):
        amp, w, psi = _inputs(seed, K=K)
        band = jnp.asarray(BAND)                           # traced, as the kernel's band
        x = np.asarray(jax.jit(lambda a, w, p, b: _chebyshev_coefficients(a, w, p, b[0], b[1], n))(
            amp, w, psi, band))
        T = _reference_T(_u(w), n)                         # (B, K, n)
        ref = np.concatenate([np.einsum("bk,bkn->bn", amp * np.cos(psi), T),
                              np.einsum("bk,bkn->bn", amp * np.sin(psi), T)], -1)
        K = amp.shape[1]
        per_n = np.array([RECURRENCE(k) + U_ROUNDING(k) + (K - 1) + SINCOS for k in range(n)])
        bound = np.concatenate([per_n, per_n])[None] * EPS * np.sum(np.abs(amp), -1)[:, None]
        assert np.all(np.abs(x - ref) <= bound), np.max(np.abs(x - ref) / bound)


@pytest.mark.parametrize("K", [40, 10])
def test_scan_and_unrolled_recurrences_agree(monkeypatch, K):
    """Below SCAN_BELOW_SOURCES sources the recurrence runs as a lax.scan: the same recurrence
    and products as the unrolled loop.  At 40 sources the coefficients are identical; at 10 XLA
    sums the unrolled form's rows of 10 in another order, so they may differ by the rounding of
    that sum, ≤ (K − 1) ε Σ|a_k| (SUMMATION; benchmarks/bench_chebyshev.py measured 1.25 ε Σ|a_k|)."""
    import jaxtiming.montecarlo._kernel as kernel

    n = 88
    amp, w, psi = _inputs(7, B=16, K=K)

    def coefficients():
        return np.asarray(jax.jit(lambda a, w, p: kernel._chebyshev_coefficients(a, w, p, *BAND, n))(amp, w, psi))

    assert K < kernel.SCAN_BELOW_SOURCES
    scan = coefficients()
    monkeypatch.setattr(kernel, "SCAN_BELOW_SOURCES", 0)          # the unrolled form at the same K
    unrolled = coefficients()
    if K == 40:
        np.testing.assert_array_equal(unrolled, scan)
    else:
        bound = (K - 1) * EPS * np.sum(np.abs(amp), -1)[:, None]
        assert np.all(np.abs(unrolled - scan) <= bound)


def test_array_chebyshev_values_equal_reference():
    from jaxtiming.montecarlo._array_fast import _chebyshev_values

    for n in (1, 2, 3, 64, 116, 130):
        amp, w, _ = _inputs(n)
        T = np.asarray(jax.jit(lambda w: _chebyshev_values(w, BAND, n))(w))
        assert T.shape == w.shape + (n,)
        ref = _reference_T(_u(w), n)
        bound = np.array([DOUBLING(k) + U_ROUNDING(k) for k in range(n)]) * EPS
        assert np.all(np.abs(T - ref) <= bound), (n, np.max(np.abs(T - ref) / np.maximum(bound, EPS)))


def test_array_term_count_from_the_largest_tau_equals_the_count_over_every_toa():
    """``_array_fast._n_terms`` reads the term count off the TOA of largest |τ| (for n > ω_h max|τ|
    the Jacobi–Anger coefficients ε_n iⁿ J_n(ω_h τ) grow with |τ|); the count from every TOA's
    expansion (what it replaces) is the same, for arrays of several spans, signs and bands."""
    from jaxtiming.montecarlo._array_fast import _n_terms
    from jaxtiming.montecarlo._kernel import _jacobi_anger_basis

    rng = np.random.default_rng(5)
    yr = 365.25 * 86400.0
    yr_band = (0.9 / yr, 1.1 / yr)
    for span_yr, shift in ((5.0, 0.0), (12.0, -0.4), (20.0, 0.3)):
        tau = (rng.uniform(-0.5, 0.5, 3000) + shift) * span_yr * yr
        for band in (BAND, (1e-12, 1e-9), yr_band):
            full = _jacobi_anger_basis(tau, math.pi * (band[1] - band[0])).shape[1]
            assert _n_terms(tau, band) == full, (span_yr, shift, band)
