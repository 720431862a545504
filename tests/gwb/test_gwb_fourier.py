"""Gaussian (Fourier-basis) generator: the grid, its quadrature error, the spectrum, the post-fit
coefficient, Hellings-Downs correlations, agreement with the plane-wave normalisation.

Statistical tolerances as in test_gwb_planewave.py: sample means within Z = 4.5 standard errors
(estimated from the same sample), fixed seeds, deterministic.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

import jaxtiming  # noqa: F401
from jaxtiming.constants import F_YR, YEAR_S
from jaxtiming.gwb import fourier as fo
from jaxtiming.gwb.spectra import load_models

from .test_gwb_planewave import (
    A15,
    PSR,
    SPEC,
    T,
    Z,
    check_hd,
    fibonacci_sphere,
    mc_close,
    postfit_ms,
    psd,
    times,
)


def simulate(n_real, band, t, *, seed, dirs=None, chunk=4000, **kw):
    f = jax.jit(jax.vmap(lambda k: fo.simulate_fourier(k, t, dirs, SPEC, A15, band=band,
                                                       subtract_mean=False, **kw)))
    keys = jax.random.split(jax.random.key(seed), n_real)
    return np.concatenate([np.asarray(f(keys[i:i + chunk])) for i in range(0, n_real, chunk)])


def test_fourier_basis_order():
    t, f = times(10), np.array([1e-9, 3e-9])
    F = np.asarray(fo.fourier_basis(t, f))
    assert F.shape == (10, 4)
    np.testing.assert_allclose(F[:, 0], np.sin(2 * np.pi * f[0] * t), atol=1e-15)
    np.testing.assert_allclose(F[:, 3], np.cos(2 * np.pi * f[1] * t), atol=1e-15)
    assert fo.fourier_basis(np.stack([t, t]), f).shape == (2, 10, 4)


def test_grid_integrates_the_psd():
    band = (0.01 / T, 1e-7)
    g = fo.fourier_grid(band, SPEC, 200)
    assert g.edges[0] == band[0] and g.edges[-1] == band[1]
    assert np.all((g.f_fixed > g.edges[:-1]) & (g.f_fixed < g.edges[1:]))
    # closed form int P df = A^2 f_yr^(4/3) / (12 pi^2) * (3/10) (flo^(-10/3) - fhi^(-10/3))
    exact = A15**2 * F_YR ** (4 / 3) / (12 * np.pi**2) * 0.3 * (band[0] ** (-10 / 3) - band[1] ** (-10 / 3))
    assert A15**2 * g.var_fixed.sum() == pytest.approx(exact, rel=1e-12)
    # power law: the local power law is exact, so the random-mode variance is the bin integral
    np.testing.assert_allclose(g.s_loc, g.var_fixed, rtol=1e-12)
    f, var = fo.draw_frequencies(jax.random.key(0), g, SPEC)
    assert np.all((np.asarray(f) >= g.edges[:-1]) & (np.asarray(f) <= g.edges[1:]))
    np.testing.assert_allclose(var, g.var_fixed, rtol=1e-12)
    # broken power law (a kink at fc): Gauss-Legendre per bin vs adaptive quadrature
    sb = load_models()["svc08"]
    gb = fo.fourier_grid((1e-9, 1e-7), sb, 100)
    ref = integrate.quad(lambda x: float(sb.psd(x, 1.0)), 1e-9, 1e-7, points=[1e-8], limit=200)[0]
    assert gb.var_fixed.sum() == pytest.approx(ref, rel=1e-6)
    with pytest.raises(ValueError):
        fo.fourier_grid(band, SPEC, 0)


def test_random_frequencies_are_unbiased():
    """sampling='random' on the broken law: E[s^2(f)] = integral of P over each bin.  20000 draws;
    the total over bins within Z standard errors, every bin within 6 (100 bins)."""
    sb = load_models()["svc08"]
    g = fo.fourier_grid((1e-9, 1e-7), sb, 100)
    keys = jax.random.split(jax.random.key(1), 20000)
    var = np.asarray(jax.vmap(lambda k: fo.draw_frequencies(k, g, sb)[1])(keys))
    m, se = var.mean(0), var.std(0, ddof=1) / np.sqrt(len(var))
    assert np.all(np.abs(m - g.var_fixed) <= 6 * se + 1e-12 * g.var_fixed)
    mc_close(var.sum(1), g.var_fixed.sum())


def _fit_variances(t, design, f, var):
    """Variance of each fitted parameter and the post-fit mean square for a Gaussian Fourier
    process with variance ``var`` per quadrature at frequencies f (exact linear algebra)."""
    F = np.asarray(fo.fourier_basis(t, f))
    G = np.linalg.lstsq(design, F, rcond=None)[0]
    v2 = np.repeat(var, 2)
    return (G**2 * v2).sum(1), ((F - design @ G) ** 2 * v2).sum() / len(t)


@pytest.mark.parametrize("annual", [False, True])
def test_fixed_grid_quadrature_error(annual):
    """n_freqs = 200 log bins over (0.01/T, 1e-7): every fitted parameter's variance and the
    post-fit mean square within 0.1 % of a 20000-bin grid (measured <= 0.05 %); with 50 bins the
    annual terms are badly resolved (the documented resolution requirement)."""
    t = times(512)
    cols = [np.ones_like(t), t / T, (t / T) ** 2]
    if annual:
        cols += [np.sin(2 * np.pi * t / YEAR_S), np.cos(2 * np.pi * t / YEAR_S)]
    M = np.array(cols).T
    band = (0.01 / T, 1e-7)
    ref = fo.fourier_grid(band, SPEC, 20000)
    pr, mr = _fit_variances(t, M, ref.f_fixed, ref.var_fixed)
    g = fo.fourier_grid(band, SPEC, 200)
    p, m = _fit_variances(t, M, g.f_fixed, g.var_fixed)
    assert np.all(np.abs(p / pr - 1) < 1e-3) and abs(m / mr - 1) < 1e-3
    if annual:
        g50 = fo.fourier_grid(band, SPEC, 50)
        p50, _ = _fit_variances(t, M, g50.f_fixed, g50.var_fixed)
        assert np.abs(p50 / pr - 1).max() > 0.05


@pytest.mark.parametrize("sampling", ["fixed", "random"])
def test_mean_square_matches_the_spectrum(sampling):
    """E[R^2] = int P df (auto-correlation 1, earth + pulsar term) before the mean is removed and
    int P (1 - |D|^2) df after, as for the plane-wave generator; 8000 realisations."""
    band, t = (1e-9, 1e-7), times(64)
    r = simulate(8000, band, t, seed=2, sampling=sampling)
    mc_close((r**2).mean(1), integrate.quad(psd, *band, limit=400)[0])

    def d2(f):
        return np.abs(np.exp(2j * np.pi * f * t).mean()) ** 2
    expect = integrate.quad(lambda f: psd(f) * (1 - d2(f)), *band, limit=800)[0]
    mc_close(((r - r.mean(1, keepdims=True)) ** 2).mean(1), expect)
    # earth term only: half the auto-power
    r2 = simulate(4000, band, t, seed=3, sampling=sampling, pulsar_term=False)
    mc_close((r2**2).mean(1), 0.5 * integrate.quad(psd, *band, limit=400)[0])


def test_postfit_rms_coefficient():
    """Quadratic fitted out, even sampling: sqrt(E[post-fit mean square]) = 1.60 ns A_-15
    T_yr^(5/3) within 3 % for flo = 0.01/T and 0.001/T; 8000 Gaussian realisations each (relative
    standard error of the rms ~0.5 %), each within Z standard errors of the exact expectation of
    this grid (linear algebra, ``_fit_variances``)."""
    t = times(64)
    M = np.vstack([np.ones_like(t), t / T, (t / T) ** 2]).T
    coefs = []
    for i, flo in enumerate((0.01 / T, 0.001 / T)):
        band = (flo, 1e-7)
        g = fo.fourier_grid(band, SPEC, 200)
        exact = A15**2 * _fit_variances(t, M, g.f_fixed, g.var_fixed)[1]
        y = postfit_ms(simulate(8000, band, t, seed=10 + i), t)
        m, se = mc_close(y, exact)
        coef = np.sqrt(m) / 1e-9 / 10 ** (5 / 3)
        coefs.append((coef, 0.5 * se / m * coef))
        print(f"Fourier flo = {flo * T:.3g}/T: post-fit rms = {coef:.4f} ns A_-15 T_yr^5/3 "
              f"(+- {coefs[-1][1]:.4f}); exact for this grid {np.sqrt(exact) / 1e-9 / 10 ** (5 / 3):.4f}")
        assert coef == pytest.approx(1.60, rel=0.03)
    (c1, e1), (c2, e2) = coefs
    assert abs(c1 - c2) <= Z * np.hypot(e1, e2)


def test_hellings_downs_fourier():
    """20 pulsars, HD-correlated Gaussian coefficients (Cholesky of Gamma), 2000 realisations."""
    P, t = 20, times(32)
    dirs = fibonacci_sphere(P)
    tt = np.broadcast_to(t, (P, len(t)))

    def one(k):
        r = fo.simulate_fourier(k, tt, dirs, SPEC, A15, band=(1e-9, 1e-7), n_freqs=100)
        return r @ r.T / len(t)
    cov = np.asarray(jax.jit(jax.vmap(one))(jax.random.split(jax.random.key(20), 2000)))
    check_hd(cov, dirs)


def test_orf_variants_and_mask():
    P, t = 4, times(50)
    dirs = fibonacci_sphere(P)
    tt = np.broadcast_to(t, (P, len(t)))
    key = jax.random.key(4)
    kw = dict(band=(1e-9, 1e-7), n_freqs=50)
    mono = np.asarray(fo.simulate_fourier(key, tt, dirs, SPEC, A15, orf="monopole", **kw))
    np.testing.assert_allclose(mono, np.broadcast_to(mono[0], mono.shape), atol=1e-5 * np.abs(mono).max())
    none = np.asarray(fo.simulate_fourier(key, tt, dirs, SPEC, A15, orf="none", **kw))
    single = np.asarray(fo.simulate_fourier(key, t, None, SPEC, A15, **kw))
    np.testing.assert_allclose(none[0], single, rtol=1e-12)   # identity Cholesky: row 0 = 1 pulsar
    mask = np.ones_like(tt)
    mask[1, 30:] = 0
    masked = np.asarray(fo.simulate_fourier(key, tt, dirs, SPEC, A15, mask=mask, **kw))
    raw = np.asarray(fo.simulate_fourier(key, tt, dirs, SPEC, A15, subtract_mean=False, **kw))
    np.testing.assert_allclose(masked[1, :30], raw[1, :30] - raw[1, :30].mean(), atol=1e-22)
    assert np.all(masked[1, 30:] == 0)
    with pytest.raises(ValueError):
        fo.simulate_fourier(key, tt, None, SPEC, A15, **kw)
    with pytest.raises(ValueError):
        fo.simulate_fourier(key, t, None, SPEC, A15, sampling="sobol", **kw)


def test_vmap_jit_and_linearity():
    t = times(80)

    def sim(key, amp, sampling):
        return fo.simulate_fourier(key, t, PSR, SPEC, amp, band=(1e-9, 1e-7), n_freqs=60, sampling=sampling)
    keys = jax.random.split(jax.random.key(5), 3)
    amps = jnp.array([1e-15, 2e-15, 5e-15])
    for sampling in ("fixed", "random"):
        jitted = jax.jit(lambda k, a: sim(k, a, sampling))
        loop = np.array([[np.asarray(jitted(k, a)) for k in keys] for a in amps])
        vm = np.asarray(jax.jit(jax.vmap(lambda a: jax.vmap(lambda k: sim(k, a, sampling))(keys)))(amps))
        np.testing.assert_allclose(vm, loop, rtol=0, atol=1e-12 * np.abs(loop).max())
        eager = np.asarray(sim(keys[0], amps[0], sampling))
        np.testing.assert_allclose(eager, loop[0, 0], rtol=0, atol=1e-12 * np.abs(eager).max())
        np.testing.assert_allclose(loop[2], 5 * loop[0], rtol=0, atol=1e-13 * np.abs(loop[2]).max())
    g = jax.jit(jax.grad(lambda a: jnp.sum(sim(keys[0], a, "fixed") ** 2)))(1e-15)
    assert float(g) == pytest.approx(2 * float(jnp.sum(sim(keys[0], 1e-15, "fixed") ** 2)) / 1e-15, rel=1e-9)
