"""Plane-wave (Tempo2 GWbkgrd) generator: draws, the formula, the reduced form, the fast sums,
the mean-square / post-fit / Hellings-Downs statistics, and transform invariance.

Statistical tolerances.  Every Monte-Carlo check compares a sample mean with its expectation,
with the standard error estimated from the same sample (CLT; thousands of realisations), and
allows Z = 4.5 standard errors: P(|N(0,1)| > 4.5) = 7e-6 per check, so the ~40 statistical checks
of this file and test_gwb_fourier.py have a family-wise false-alarm rate < 3e-4.  KS tests use
p >= P_MIN = 6.3e-5 (two-sided 4 sigma).  All seeds are fixed, so the suite is deterministic.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, stats

import jaxtiming  # noqa: F401
from jaxtiming.constants import F_YR, KPC_M, YEAR_S, C
from jaxtiming.gwb import planewave as pw
from jaxtiming.gwb.fourier import sum_sinusoids
from jaxtiming.gwb.orf import hd
from jaxtiming.gwb.spectra import Spectrum, band_from

Z = 4.5
P_MIN = 6.3e-5
EPS = np.finfo(float).eps
A15 = 1e-15
T = 10 * YEAR_S
PSR = np.array([0.6, 0.0, 0.8])
SPEC = Spectrum()


def times(n, span=T):
    return (np.arange(n) + 0.5) / n * span


def psd(f):
    return np.asarray(SPEC.psd(f, A15))


def pulsar_factor(f, dist):
    """3 E_c[(1-c)^2/4 (1 - cos k(1+c))], c ~ U(-1,1), k = 2 pi f D / c (closed form of the
    cos mu average of the earth-pulsar bracket squared; -> 1 for k >> 1)."""
    k = 2 * np.pi * f * dist / C
    return 1 - 1.5 / k**2 + 0.75 * np.sin(2 * k) / k**3


def simulate(n_real, band, t, *, seed, pulsar_term=True, method="auto", chunk=2000, reduced=False,
             dist=KPC_M):
    f = jax.jit(jax.vmap(lambda k: pw.simulate_planewave(
        k, t, PSR, dist, SPEC, A15, band=band, pulsar_term=pulsar_term, method=method,
        reduced=reduced, subtract_mean=False)))
    keys = jax.random.split(jax.random.key(seed), n_real)
    return np.concatenate([np.asarray(f(keys[i:i + chunk])) for i in range(0, n_real, chunk)])


def mc_close(samples, expected):
    """sample mean within Z standard errors of ``expected``; returns (mean, standard error)."""
    m, se = samples.mean(), samples.std(ddof=1) / np.sqrt(len(samples))
    assert abs(m - expected) <= Z * se, (m, expected, se)
    return m, se


# ----------------------------------------------------------------------------------- draws
def test_draw_distributions():
    n, band = 200_000, (1e-9, 1e-7)
    s = pw.draw_sources(jax.random.key(1), n, band, SPEC, A15)
    lr = np.log(band[1] / band[0])
    std = np.asarray(SPEC.hc(s.f, A15)) * np.sqrt(lr / n)
    checks = {
        "cos theta": stats.kstest(np.asarray(s.cos_theta), stats.uniform(-1, 2).cdf),
        "phi": stats.kstest(np.asarray(s.phi), stats.uniform(0, 2 * np.pi).cdf),
        "phase": stats.kstest(np.asarray(s.phase), stats.uniform(0, 2 * np.pi).cdf),
        "log f": stats.kstest(np.log(np.asarray(s.f)), stats.uniform(np.log(band[0]), lr).cdf),
        "A+": stats.kstest(np.asarray(s.a_plus) / std, "norm"),
        "Ax": stats.kstest(np.asarray(s.a_cross) / std, "norm"),
    }
    lin = pw.draw_sources(jax.random.key(2), n, band, SPEC, A15, spacing="linear")
    std_lin = np.asarray(SPEC.hc(lin.f, A15)) * np.sqrt((band[1] - band[0]) / (n * np.asarray(lin.f)))
    checks["linear f"] = stats.kstest(np.asarray(lin.f), stats.uniform(band[0], band[1] - band[0]).cdf)
    checks["linear A+"] = stats.kstest(np.asarray(lin.a_plus) / std_lin, "norm")
    for name, res in checks.items():
        assert res.pvalue > P_MIN, (name, res)
    with pytest.raises(ValueError):
        pw.draw_sources(jax.random.key(0), 10, band, SPEC, A15, spacing="cubic")


def test_sky_average_of_responses():
    """F+^2 + Fx^2 = (1 - cos mu)^2/4 for every direction; its sky mean is 1/3.  Var of
    X = (1-c)^2/4 with c ~ U(-1,1): E[X^2] - 1/9 = 1/5 - 1/9 = 4/45."""
    n = 200_000
    s = pw.draw_sources(jax.random.key(3), n, (1e-9, 1e-7), SPEC, A15)
    fp, fx, cmu = (np.asarray(x) for x in pw.antenna_patterns(s.cos_theta, s.phi, PSR))
    x = fp**2 + fx**2
    np.testing.assert_allclose(x, 0.25 * (1 - cmu) ** 2, atol=1e-12)
    assert abs(x.mean() - 1 / 3) <= Z * np.sqrt(4 / 45 / n)
    assert stats.kstest(cmu, stats.uniform(-1, 2).cdf).pvalue > P_MIN


# --------------------------------------------------------------------- formula and rewrites
def _tempo2_numpy(s, t, kp, dist, pulsar_term=True):
    """gwb.md Sect. 1 written out with explicit 3x3 polarisation tensors, in numpy."""
    s = jax.tree.map(np.asarray, s)
    st = np.sqrt(1 - s.cos_theta**2)
    ct, cp, sp = s.cos_theta, np.cos(s.phi), np.sin(s.phi)
    kg = np.stack([st * cp, st * sp, ct], 1)
    th = np.stack([ct * cp, ct * sp, -st], 1)
    ph = np.stack([-sp, cp, 0 * sp], 1)
    H = (s.a_plus[:, None, None] * (th[:, :, None] * th[:, None, :] - ph[:, :, None] * ph[:, None, :])
         + s.a_cross[:, None, None] * (th[:, :, None] * ph[:, None, :] + ph[:, :, None] * th[:, None, :]))
    kp = kp / np.linalg.norm(kp)
    cmu = kg @ kp
    F = np.einsum("i,kij,j->k", kp, H, kp) / (2 * (1 + cmu))
    w = 2 * np.pi * s.f
    a = s.phase[:, None] + w[:, None] * t[None, :]
    br = np.sin(a) - (np.sin(a - (w * dist * (1 + cmu) / C)[:, None]) if pulsar_term else 0.0)
    r = (F[:, None] * br / w[:, None]).sum(0)
    return r - r.mean()


@pytest.mark.parametrize("pulsar_term", [True, False])
def test_direct_is_the_tempo2_formula(pulsar_term):
    t = times(300)
    s = pw.draw_sources(jax.random.key(4), 500, (1e-9, 1e-7), SPEC, A15)
    ref = _tempo2_numpy(s, t, PSR, KPC_M, pulsar_term)
    got = np.asarray(pw.planewave_residuals(s, t, PSR, KPC_M, pulsar_term=pulsar_term))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    if pulsar_term:                                   # D = 0 switches the pulsar term off
        np.testing.assert_allclose(pw.planewave_residuals(s, t, PSR, 0.0),
                                   pw.planewave_residuals(s, t, PSR, KPC_M, pulsar_term=False), atol=1e-20)


def _rounding_bound(s, t, dist):
    """Sum_k |amp_k| x 4 eps x (max |w t| + |Delta|): the float64 argument-rounding difference
    allowed between two exact rewrites of the same sum (the phases themselves carry it)."""
    w = 2 * np.pi * np.asarray(s.f)
    amp = 2 * (np.abs(np.asarray(s.a_plus)) + np.abs(np.asarray(s.a_cross))) / w
    arg = w * np.abs(t).max() + 2 * w * dist / C + 2 * np.pi
    return 4 * EPS * np.sum(amp * arg)


@pytest.mark.parametrize("band", [(1e-9, 1e-7), (0.01 / T, 1 / 86400)])
@pytest.mark.parametrize("pulsar_term", [True, False])
def test_reduced_form_is_an_exact_rewrite(band, pulsar_term):
    """F = (1 - cos mu)/2 (A+ cos 2b + Ax sin 2b) and the bracket identity reproduce the Tempo2
    sum to 1e-12 of the rms (measured <= 1.8e-13; the float64 phases themselves are only good to
    eps x |phase| ~ 1e-12 rad at w D / c ~ 1e5 rad, ``_rounding_bound``), at 2847 TOAs in both
    bands, with and without the pulsar term."""
    t = times(2847)
    s = pw.draw_sources(jax.random.key(5), 1000, band, SPEC, A15)
    ref = np.asarray(pw.planewave_residuals(s, t, PSR, KPC_M, pulsar_term=pulsar_term))
    for m in ("bracket", "polycos"):
        got = np.asarray(pw.planewave_residuals_reduced(s, t, PSR, KPC_M, pulsar_term=pulsar_term, method=m))
        err = np.abs(got - ref).max()
        assert err <= 1e-12 * ref.std(), (m, err / ref.std())
        assert err <= _rounding_bound(s, t, KPC_M if pulsar_term else 0.0)


def test_reduced_draw_has_the_same_distribution():
    """draw_reduced_sources (proved equivalent in its docstring) vs draw_sources: two-sample KS
    on three residual statistics, 2000 realisations each."""
    t, band, n = times(64), (1e-9, 1e-7), 2000
    full = simulate(n, band, t, seed=6)
    red = simulate(n, band, t, seed=7, reduced=True)
    for stat in (lambda r: r[:, 0], lambda r: r[:, 40] - r[:, 20],
                 lambda r: ((r - r.mean(1, keepdims=True)) ** 2).mean(1)):
        res = stats.ks_2samp(stat(full), stat(red))
        assert res.pvalue > P_MIN, res


# ----------------------------------------------------------------------- fast sum methods
@pytest.mark.parametrize("band", [(1e-9, 1e-7), (0.01 / T, 1 / 86400)])
def test_fast_paths_agree_with_the_reference(band):
    """polycos / chebyshev / auto vs the XLA-cos 'bracket' reference at 2847 TOAs: within
    tol x sum|amp| (chebyshev's proven interpolation bound, tol = 1e-13) plus argument rounding."""
    t = times(2847)
    s = pw.draw_sources(jax.random.key(8), 1000, band, SPEC, 1e-14)
    ref = np.asarray(pw.planewave_residuals_reduced(s, t, PSR, KPC_M, method="bracket", subtract_mean=False))
    w = 2 * np.pi * np.asarray(s.f)
    sum_amp = np.sum(2 * (np.abs(np.asarray(s.a_plus)) + np.abs(np.asarray(s.a_cross))) / w)
    bound = 1e-13 * sum_amp + _rounding_bound(s, t, 0.0)
    for m in ("polycos", "chebyshev", "auto"):
        got = np.asarray(pw.planewave_residuals_reduced(s, t, PSR, KPC_M, method=m, fmax=band[1],
                                                        subtract_mean=False))
        err = np.abs(got - ref).max()
        print(f"{band} {m}: max |fast - reference| = {err * 1e9:.2e} ns (rms {ref.std() * 1e9:.0f} ns)")
        assert err <= bound, (m, err, bound)


def test_sum_sinusoids_against_numpy():
    rng = np.random.default_rng(9)
    t = np.sort(rng.uniform(0, T, 500))
    w = 2 * np.pi * 10 ** rng.uniform(-9, -6, 300)
    amp, psi = rng.standard_normal(300), rng.uniform(-np.pi, np.pi, 300)
    ref = np.cos(t[:, None] * w[None, :] + psi[None, :]) @ amp
    for m in ("bracket", "polycos", "chebyshev", "auto"):
        got = np.asarray(sum_sinusoids(jnp.asarray(amp), jnp.asarray(w), jnp.asarray(psi), t, method=m))
        np.testing.assert_allclose(got, ref, atol=1e-11 * np.abs(amp).sum())
    with pytest.raises(ValueError, match="known"):
        sum_sinusoids(jnp.asarray(amp), jnp.asarray(w), jnp.asarray(psi), t, method="float16")


# ------------------------------------------------------------------ mean square vs spectrum
@pytest.mark.parametrize("pulsar_term", [True, False])
def test_mean_square_matches_the_spectrum(pulsar_term):
    """Before the mean is removed E[R(t)^2] = int P g df with the pulsar term (g = ``pulsar_factor``
    ~ 1), half of int P df without; after removal int P g (1 - |D(f)|^2) df, D = TOA average of
    e^{2 pi i f t} (-> sinc(pi f T) for dense even sampling).  6000 realisations."""
    band, t = (1e-9, 1e-7), times(64)
    r = simulate(6000, band, t, seed=10 if pulsar_term else 11, pulsar_term=pulsar_term)
    g = (lambda f: pulsar_factor(f, KPC_M)) if pulsar_term else (lambda f: 0.5)
    expect_raw = integrate.quad(lambda f: psd(f) * g(f), *band, limit=400)[0]
    mc_close((r**2).mean(1), expect_raw)

    def dirichlet2(f):
        return np.abs(np.exp(2j * np.pi * f * t).mean()) ** 2
    expect_dm = integrate.quad(lambda f: psd(f) * g(f) * (1 - dirichlet2(f)), *band, limit=800)[0]
    sinc = integrate.quad(lambda f: psd(f) * g(f) * (1 - np.sinc(f * T) ** 2), *band, limit=800)[0]
    assert expect_dm == pytest.approx(sinc, rel=0.01)
    mc_close(((r - r.mean(1, keepdims=True)) ** 2).mean(1), expect_dm)


def postfit_ms(r, t):
    """Mean square after a plain least-squares fit of (offset, t, t^2), per realisation."""
    M = np.vstack([np.ones_like(t), t / T, (t / T) ** 2]).T
    post = r - (M @ np.linalg.lstsq(M, r.T, rcond=None)[0]).T
    return (post**2).mean(1)


def postfit_expectation(t, band):
    """int P(f) T(f) df with T(f) the post-fit mean square of unit-variance sin + cos at f
    (both quadratures counted), for these TOAs: the exact expectation of ``postfit_ms``."""
    M = np.vstack([np.ones_like(t), t / T, (t / T) ** 2]).T
    Q = np.linalg.qr(M)[0]

    def trans(f):
        x = np.stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
        x = x - (x @ Q) @ Q.T
        return (x**2).sum() / len(t)
    lnf = np.linspace(np.log(band[0]), np.log(band[1]), 8001)
    f = np.exp(lnf)
    return integrate.simpson(psd(f) * np.array([trans(x) for x in f]) * f * pulsar_factor(f, KPC_M), x=lnf)


def test_postfit_rms_coefficient():
    """Quadratic fitted out, even sampling: sqrt(E[post-fit mean square]) = 1.60 ns A_-15 T_yr^(5/3)
    within 3 % for flo = 0.01/T and 0.001/T (independent of flo once flo << 1/T).  8000
    realisations per flo: the relative standard error of the rms is ~0.6 %, so Z = 4.5 of them
    (2.7 %) plus the 0.4 % by which 1.60 rounds the exact 1.594 stays inside the 3 % band; each
    estimate must also lie within Z standard errors of the exact quadrature expectation for these
    64 TOAs (the coefficient changes by < 0.01 % between 256 and 2000 TOAs)."""
    t = times(64)
    coefs = []
    for i, flo in enumerate((0.01 / T, 0.001 / T)):
        band = (flo, 1e-7)
        y = postfit_ms(simulate(8000, band, t, seed=20 + i), t)
        m, se = mc_close(y, postfit_expectation(t, band))
        coef = np.sqrt(m) / 1e-9 / 10 ** (5 / 3)
        coefs.append((coef, 0.5 * se / m * coef))
        print(f"plane wave flo = {flo * T:.3g}/T: post-fit rms = {coef:.4f} ns A_-15 T_yr^5/3 "
              f"(+- {coefs[-1][1]:.4f})")
        assert coef == pytest.approx(1.60, rel=0.03)
    (c1, e1), (c2, e2) = coefs
    assert abs(c1 - c2) <= Z * np.hypot(e1, e2)


# ---------------------------------------------------------------------- Hellings-Downs
def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    th, ph = np.arccos(1 - 2 * i / n), np.pi * (1 + 5**0.5) * i
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], 1)


def check_hd(cov, dirs, groups=50):
    """cov (n_real, P, P) of mean-removed residuals.  Gamma_ab = sum C_ab / sqrt(sum C_aa sum C_bb)
    against hd(zeta_ab) for every pair, jackknife standard errors over ``groups`` groups.
    Per pair |t| <= 5 (Student t, 49 dof: 8e-6 per pair, 1.5e-3 for 190 pairs) and the slope of
    the estimates on HD equal to 1 within Z jackknife errors."""
    p = dirs.shape[0]
    iu = np.triu_indices(p, 1)
    h = np.asarray(hd(np.clip(dirs @ dirs.T, -1, 1)))[iu]

    def est(c):
        s = c.sum(0)
        d = np.sqrt(np.diag(s))
        g = (s / np.outer(d, d))[iu]
        return g, g @ h / (h @ h)
    full, slope = est(cov)
    idx = np.arange(len(cov)) % groups
    jk = [est(cov[idx != j]) for j in range(groups)]
    jg, js = np.array([x[0] for x in jk]), np.array([x[1] for x in jk])
    sg = np.sqrt((groups - 1) / groups * ((jg - jg.mean(0)) ** 2).sum(0))
    ss = np.sqrt((groups - 1) / groups * ((js - js.mean()) ** 2).sum())
    z = (full - h) / sg
    print(f"HD: max |z| = {np.abs(z).max():.2f}, chi2/pair = {np.mean(z**2):.2f}, "
          f"median sigma = {np.median(sg):.4f}, slope = {slope:.4f} +- {ss:.4f}")
    assert np.abs(z).max() <= 5.0
    assert abs(slope - 1) <= Z * ss
    return full, h, sg


def test_hellings_downs_planewave():
    """20 pulsars sharing one source set (distances 0.5-2 kpc, pulsar terms on), 1200
    realisations of 1000 sources: cross-correlations follow Gamma(zeta)."""
    P, t = 20, times(32)
    dirs, dists = fibonacci_sphere(P), np.linspace(0.5, 2.0, P) * KPC_M
    tt = np.broadcast_to(t, (P, len(t)))

    def one(k):
        s = pw.draw_sources(k, 1000, (1e-9, 1e-7), SPEC, A15)
        r = pw.planewave_residuals_array(s, tt, dirs, dists, method="polycos")
        return r @ r.T / len(t)
    f = jax.jit(jax.vmap(one))
    keys = jax.random.split(jax.random.key(30), 1200)
    cov = np.concatenate([np.asarray(f(keys[i:i + 400])) for i in range(0, 1200, 400)])
    check_hd(cov, dirs)


# ---------------------------------------------------------------------- array and transforms
@pytest.mark.parametrize("method", ["direct", "polycos", "chebyshev"])
def test_array_matches_single_pulsar(method):
    dirs = fibonacci_sphere(3)
    dists = np.array([0.5, 1.0, 0.0]) * KPC_M          # the last one without pulsar term
    rng = np.random.default_rng(12)
    t = np.sort(rng.uniform(0, T, (3, 200)), axis=1)
    s = pw.draw_sources(jax.random.key(13), 300, (1e-9, 1e-7), SPEC, A15)
    arr = np.asarray(pw.planewave_residuals_array(s, t, dirs, dists, method=method))
    for p in range(3):
        one = np.asarray(pw.planewave_residuals(s, t[p], dirs[p], dists[p], method=method))
        np.testing.assert_allclose(arr[p], one, rtol=0, atol=1e-13 * np.abs(one).max())
    mask = np.ones_like(t)
    mask[0, 150:] = 0
    masked = np.asarray(pw.planewave_residuals_array(s, t, dirs, dists, method=method, mask=mask))
    raw = np.asarray(pw.planewave_residuals_array(s, t, dirs, dists, method=method, subtract_mean=False))
    np.testing.assert_allclose(masked[0, :150], raw[0, :150] - raw[0, :150].mean(), atol=1e-22)
    assert np.all(masked[0, 150:] == 0)


def test_vmap_jit_and_linearity():
    t = times(100)
    band = (1e-9, 1e-7)

    def sim(key, amp, method="direct"):
        return pw.simulate_planewave(key, t, PSR, KPC_M, SPEC, amp, band=band, n_sources=200, method=method)
    keys = jax.random.split(jax.random.key(14), 3)
    amps = jnp.array([1e-15, 3e-15, 1e-14])
    for m in ("direct", "polycos"):
        jitted = jax.jit(lambda k, a: sim(k, a, m))
        loop = np.array([[np.asarray(jitted(k, a)) for k in keys] for a in amps])
        vm = np.asarray(jax.jit(jax.vmap(lambda a: jax.vmap(lambda k: sim(k, a, m))(keys)))(amps))
        np.testing.assert_allclose(vm, loop, rtol=0, atol=1e-12 * np.abs(loop).max())
        if m == "polycos":                      # eager dispatch compiles op by op: once is enough
            eager = np.asarray(sim(keys[0], amps[0], m))
            np.testing.assert_allclose(loop[0, 0], eager, rtol=0, atol=1e-12 * np.abs(eager).max())
        # exactly linear in the amplitude for a fixed key
        np.testing.assert_allclose(loop[2], 10 * loop[0], rtol=0, atol=1e-13 * np.abs(loop[2]).max())
    # differentiable in amplitude (linear) and in the pulsar distance
    g = jax.jit(jax.grad(lambda a: jnp.sum(sim(keys[0], a, "polycos") ** 2)))(1e-15)
    assert float(g) == pytest.approx(2 * float(jnp.sum(loop[0, 0] ** 2)) / 1e-15, rel=1e-9)
    s = pw.draw_sources(keys[2], 200, band, SPEC, A15)
    ss = jax.jit(lambda d: jnp.sum(pw.planewave_residuals(s, t, PSR, d, method="polycos") ** 2))
    h = 1e-6 * KPC_M
    fd = (float(ss(KPC_M + h)) - float(ss(KPC_M - h))) / (2 * h)
    assert float(jax.jit(jax.grad(ss))(KPC_M)) == pytest.approx(fd, rel=1e-4)


def test_errors_and_defaults():
    band = (1e-9, 1e-7)
    s = pw.draw_sources(jax.random.key(15), 50, band, SPEC, A15)
    t = times(40)
    with pytest.raises(ValueError, match="known"):
        pw.planewave_residuals(s, t, PSR, KPC_M, method="fft")
    with pytest.raises(ValueError, match="concrete"):
        jax.jit(lambda tt: pw.planewave_residuals(s, tt, PSR, KPC_M, method="chebyshev", fmax=1e-7))(t)
    keys2 = jax.random.split(jax.random.key(0), 2)
    with pytest.raises(ValueError, match="fmax"):
        jax.jit(jax.vmap(lambda k: pw.planewave_residuals(
            pw.draw_sources(k, 50, band, SPEC, A15), t, PSR, KPC_M, method="chebyshev")))(keys2)
    # traced TOAs are fine for the broadcast methods; fast=True is 'auto' (concrete sources: fmax
    # defaults to their largest frequency)
    r = jax.jit(lambda tt: pw.planewave_residuals(s, tt, PSR, KPC_M, method="polycos"))(t)
    fast = jax.jit(lambda: pw.planewave_residuals(s, t, PSR, KPC_M, fast=True))()
    np.testing.assert_allclose(r, fast, atol=1e-12 * float(jnp.abs(r).max()))
    assert band_from(None, float(np.ptp(t))) == (0.01 / float(np.ptp(t)), 1 / 86400)

    def sim(spec, band):
        return jax.jit(lambda k: pw.simulate_planewave(k, t, PSR, KPC_M, spec, A15, band=band,
                                                       n_sources=20))(jax.random.key(0))
    # band=None: the spectrum's preset if it has one (here 'ultralow'), else Tempo2's default
    np.testing.assert_allclose(sim("ultralow", None), sim("powerlaw", (1e-12, 1e-9)), atol=1e-25)
    assert F_YR == 1 / YEAR_S


def test_sweep_config_from_toml_and_validation(tmp_path):
    """SweepConfig (which absorbed the former GWBConfig) reads a [sweep] TOML table, is
    hashable, and rejects every bad value when it is built."""
    from jaxtiming.montecarlo import SweepConfig

    p = tmp_path / "run.toml"
    p.write_text('[sweep]\ngenerator = "planewave"\nspectrum = "broken:svc08"\nband = [1e-9, 1e-7]\n'
                 'sources = 50\namplitudes = "1e-15:1e-14:3"\n')
    cfg = SweepConfig.from_toml(p)
    assert cfg.spectrum == "broken:svc08" and cfg.band == (1e-9, 1e-7) and cfg.sources == 50
    np.testing.assert_allclose(cfg.amplitudes, (1e-15, 10**-14.5, 1e-14), rtol=1e-15)
    assert hash(cfg) == hash(SweepConfig.from_toml(p))
    assert SweepConfig(spectrum="ultralow").resolved().band == (1e-12, 1e-9)
    bads = (dict(generator="x"), dict(sources=0), dict(band=(2, 1)), dict(amplitudes=(float("inf"),)),
            dict(realisations=-3), dict(spectrum="powerlaw:nan"), dict(distance_kpc=0.0), dict(seed=-1))
    for bad in bads:
        with pytest.raises(ValueError):
            SweepConfig(**bad)
    with pytest.raises(ValueError, match="unknown"):
        SweepConfig.from_dict({"colour": "red"})

