"""The exact Gaussian prediction: against the Monte Carlo of the Gaussian generator, gradients
against finite differences, CLI."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401


@pytest.fixture(scope="module")
def j1713():
    from jaxtiming.simulate.builtin import builtin_pulsar

    return builtin_pulsar("J1713+0747")


@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_prediction_matches_gaussian_monte_carlo(name):
    """Predicted σ of every fitted parameter (GWB + white) against the standard deviation over
    R = 4000 Gaussian-generator realisations at three amplitudes: the sample σ of a Gaussian has
    relative error 1/sqrt(2R) = 1.1%; with ~25 parameters × 3 amplitudes compared, allow 4σ.
    The expected reduced χ² is compared with the mean over the realisations (4σ of its MC error)."""
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.predict import predict_from_pulsar
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar(name)
    amps = (3e-15, 1e-14, 5e-14)
    pr = predict_from_pulsar(psr, amps)
    R = 4000
    mc = sweep(psr, SweepConfig(amplitudes=amps, realisations=R, generator="fourier", seed=9))
    pred = np.asarray(pr["ratio"]) * np.asarray(pr["formal_error"])
    z = (mc["offset"].std(axis=1) - pred) / (pred / np.sqrt(2 * R))
    print(f"\n{name}: max |z| over {z.size} = {np.abs(z).max():.2f}")
    assert np.all(np.abs(z) < 4), np.abs(z).max()
    dof = len(psr.toas) - len(psr.fit_names)
    c = mc["chi2"] / dof
    assert np.all(np.abs(c.mean(axis=1) - np.asarray(pr["chi2_reduced"])) < 4 * c.std(axis=1) / np.sqrt(R))


def test_gradients_equal_finite_differences(j1713):
    """d(error ratio of PX)/d(A, α, flo) and the per-TOA gradient w.r.t. the TOA uncertainties
    by jax.grad, against central differences with one Richardson step (relative steps 1e-3 and
    5e-4; truncation O(h⁴) ~ 1e-12).  One TOA of 392 moves the ratio by ~1e-5 only, below what a
    finite difference resolves against the ~1e-12 rounding of the prediction, so the per-TOA
    gradient is checked through Σ_i σ_i ∂r/∂σ_i = d r(s σ)/ds at s = 1 (chain rule), and for the
    TOA with the largest effect on its own.  Bound: 1e-6 relative."""
    from jaxtiming.gwb.spectra import as_spectrum
    from jaxtiming.predict import predict

    M = jnp.asarray(j1713.design_matrix())
    t = j1713.data["dt_hi"] + j1713.data["dt_lo"]
    sig = j1713.sigma_s
    j = list(j1713.fit_names).index("PX")
    base = as_spectrum("powerlaw")

    def ratio(A, alpha, flo, s):
        spec = dataclasses.replace(base, alpha=alpha)
        return predict(M, s, t, jnp.atleast_1d(A), spectrum=spec, band=(flo, 1e-7), n_bins=60)["ratio"][0, j]

    x0 = [1e-14, -2.0 / 3.0, 1e-9]
    grads = jax.grad(ratio, argnums=(0, 1, 2, 3))(*x0, sig)

    def richardson(f, x, h):
        d = lambda hh: (f(x + hh) - f(x - hh)) / (2 * hh)  # noqa: E731
        return (4 * d(h / 2) - d(h)) / 3

    for k in range(3):
        def f(v, k=k):
            args = list(x0)
            args[k] = v
            return float(ratio(*args, sig))
        fd = richardson(f, x0[k], abs(x0[k]) * 1e-3)
        assert abs(float(grads[k]) - fd) <= 1e-6 * abs(fd), (k, float(grads[k]), fd)
    fd_scale = richardson(lambda s: float(ratio(*x0, s * sig)), 1.0, 1e-3)
    euler = float(jnp.sum(grads[3] * sig))
    assert abs(euler - fd_scale) <= 1e-6 * abs(fd_scale), (euler, fd_scale)
    # the TOA that matters most moves the ratio enough to be checked on its own (in ln σ_i)
    i = int(jnp.argmax(jnp.abs(grads[3] * sig)))
    fd_i = richardson(lambda x: float(ratio(*x0, sig.at[i].set(sig[i] * np.exp(x)))), 0.0, 1e-3)
    ad_i = float(grads[3][i] * sig[i])
    assert abs(ad_i - fd_i) <= 1e-6 * abs(fd_i), (i, ad_i, fd_i)


def test_predict_cli_json(capsys):
    from jaxtiming.cli import main

    assert main(["predict", "--pulsar", "J1713+0747", "--amplitudes", "1e-15,1e-14", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["amplitudes"] == [1e-15, 1e-14]
    px = out["parameters"]["PX"]
    assert len(px["ratio"]) == 2 and px["ratio"][1] > px["ratio"][0] >= 1.0
    assert main(["predict", "--pulsar", "J1713+0747", "--amplitudes", "1e-14", "--no-white", "--json"]) == 0
    nw = json.loads(capsys.readouterr().out)["parameters"]["PX"]
    assert np.isclose(nw["ratio"][0], nw["gwb_std"][0] / nw["formal_error"])


def test_transfer_functions(j1713, tmp_path):
    """Checks with known answers: a sinusoid far below 1/T is a near-quadratic, absorbed by the
    spin terms (absorbed fraction → 1); the annual sinusoid is absorbed by the position and proper
    motion (> 0.9); the parallax responds most at 2/yr (the parallax delay ∝ |r⊥|² is
    semi-annual): ≥ 10× its response at 1.5/yr and 2.5/yr; an in-band frequency away from the
    model's is mostly not absorbed; the absorbed fraction lies in [0, 1] (a projection's norm)."""
    from jaxtiming.predict import plot_transfer_functions, transfer_functions

    M = jnp.asarray(j1713.design_matrix())
    t = j1713.data["dt_hi"] + j1713.data["dt_lo"]
    yr = 365.25 * 86400.0
    freqs = np.array([1e-12, 1.0 / yr, 1.5 / yr, 2.0 / yr, 2.5 / yr, 1e-7])
    tf = transfer_functions(M, j1713.sigma_s, t, freqs)
    ab = np.asarray(tf["absorbed"])
    # round-off of the projection: κ(W^½M, columns normalised) ε ≈ 3e5 · 2.2e-16 ≈ 7e-11
    assert np.all((ab >= -1e-10) & (ab <= 1 + 1e-10))
    assert ab[0] > 1 - 1e-6 and ab[1] > 0.9 and ab[5] < 0.5
    names = list(j1713.fit_names)
    px = np.asarray(tf["response"])[:, names.index("PX")]
    assert px[3] > 10 * px[2] and px[3] > 10 * px[4]
    fig = plot_transfer_functions(np.geomspace(1e-12, 1e-6, 50),
                                  transfer_functions(M, j1713.sigma_s, t, np.geomspace(1e-12, 1e-6, 50)),
                                  names, path=tmp_path / "tf.png", band=(1e-9, 1e-7), span_s=14 * yr, pb_days=67.8)
    assert (tmp_path / "tf.png").stat().st_size > 10000 and fig is not None


def test_delta_exceedance_probability_against_sampling():
    """The Gaussian P(Δ > 2) against 2e5 samples (binomial error < 1.2e-3; allow 5e-3)."""
    from jaxtiming.predict import delta_exceedance_probability

    rng = np.random.default_rng(0)
    for mu, s in [(0.0, 1.0), (0.3, 0.5), (-1.0, 2.0)]:
        x = mu + s * rng.standard_normal(200000)
        emp = np.mean(np.abs(x) / (0.2 + 0.3) > 2)
        assert abs(float(delta_exceedance_probability(mu, s, 0.2, 0.3)) - emp) < 5e-3


@pytest.mark.slow
def test_upper_limit_gradient_equals_finite_differences(j1713):
    """The exact upper limit (first A where P(Δ > 2) = 0.95, bisection to 1e-13 in ln A) and its
    gradient by the implicit function theorem, against central differences (Richardson) of the
    re-solved limit: with respect to α, ln f_lo and an overall scale of the TOA uncertainties
    (i.e. the observing density: n times the TOAs scales σ by 1/√n).  The root's tolerance
    (1e-13) over the steps (1e-3) bounds the difference's error by ~1e-10; bound 1e-6 relative."""
    from jaxtiming.gwb.spectra import as_spectrum
    from jaxtiming.paper.config import VLBI_PARALLAX
    from jaxtiming.predict import delta_probability, upper_limit, upper_limit_gradient

    M = jnp.asarray(j1713.design_matrix())
    t = j1713.data["dt_hi"] + j1713.data["dt_lo"]
    sig = j1713.sigma_s
    j = list(j1713.fit_names).index("PX")
    v, up, lo = VLBI_PARALLAX["J1713+0747"]
    mu, sref = v - float(j1713.params["PX"]), lo
    base = as_spectrum("powerlaw")

    @jax.jit
    def prob2(la, th):
        spec = dataclasses.replace(base, alpha=th["alpha"])
        return delta_probability(M, sig * th["scale"], t, la, j=j, mu=mu, sigma_ref=sref, spectrum=spec,
                                 band=(jnp.exp(th["lnflo"]), 1e-7), n_bins=60)

    th0 = {"alpha": jnp.asarray(-2.0 / 3.0), "lnflo": jnp.asarray(np.log(1e-9)), "scale": jnp.asarray(1.0)}

    def limit(th):
        return upper_limit(lambda la: prob2(jnp.asarray(la), th), lo=1e-15, hi=1e-12)

    a0 = limit(th0)
    assert a0 is not None and 1e-14 < a0 < 1e-12
    g = upper_limit_gradient(prob2, a0, th0)
    for k, h in (("alpha", 1e-3), ("lnflo", 1e-3), ("scale", 1e-3)):
        def f(x, k=k):
            th = dict(th0)
            th[k] = jnp.asarray(float(th0[k]) + x)
            return np.log(limit(th))
        d = lambda hh: (f(hh) - f(-hh)) / (2 * hh)  # noqa: E731
        fd = (4 * d(h / 2) - d(h)) / 3
        assert abs(float(g[k]) - fd) <= 1e-6 * abs(fd) + 1e-9, (k, float(g[k]), fd)


def test_cached_response_equals_a_fresh_prediction(j1713):
    """predict_from_pulsar with M caches the fit's response per (pulsar, M, band): a second
    spectrum, the pulsar term off and white noise off reuse it and give what a fresh
    predict() gives (same operations, so equal to round-off: 1e-12 relative)."""
    from jaxtiming.gwb.spectra import as_spectrum
    from jaxtiming.predict import wls as P

    M = np.asarray(j1713.design_matrix())
    t = j1713.data["dt_hi"] + j1713.data["dt_lo"]
    amps = (1e-15, 1e-14)
    P._RESPONSES.clear()
    for kw in ({}, {"spectrum": "broken:1e-8,-0.5"}, {"pulsar_term": False}, {"white": False}):
        got = P.predict_from_pulsar(j1713, amps, M=M, **kw)
        spec = as_spectrum(kw.get("spectrum", "powerlaw"))
        want = P.predict(jnp.asarray(M), j1713.sigma_s, t, amps, spectrum=spec, band=(1e-9, 1e-7),
                         pulsar_term=kw.get("pulsar_term", True), white=kw.get("white", True))
        for k in ("ratio", "gwb_std", "chi2_reduced", "covariance"):
            np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=1e-12, atol=0)
    assert len(P._RESPONSES) == 1                       # one response served all four
    P.predict_from_pulsar(j1713, amps, M=M, band=(1e-10, 1e-7))
    assert len(P._RESPONSES) == 2                       # a new band is a new response


@pytest.mark.parametrize("band", [(1e-9, 1e-7), (1e-12, 1e-9)])
def test_host_and_traced_responses_agree(j1713, band):
    """Concrete inputs are predicted on the host with the QR identity for the post-fit norms
    (with explicit recomputation of the columns the fit absorbs to within 1e-8); traced inputs
    in JAX with the explicit form.  Same response: G and the covariance to 1e-9 relative (two QR
    factorisations of a matrix of condition ~1e6; measured ≤ 3e-11).  Post-fit norms: in the
    normal band every column to 1e-9 relative (identity error ε/absorbed fraction, ≤ 1e-8 of a
    column's norm left; measured 6e-11); in the ultralow band the fit absorbs all but ~1e-15 of
    the lowest columns, where both forms are limited by cancellation (the explicit one to
    ~ε/√1e-15 relative, and worse through G), so those are compared against the largest norm,
    1e-10 (measured 1e-12)."""
    from jaxtiming.predict.wls import _response, _response_jit

    M = np.asarray(j1713.design_matrix())
    t = np.asarray(j1713.data["dt_hi"] + j1713.data["dt_lo"])
    sig = np.asarray(j1713.sigma_s)
    host = _response(M, sig, t, band, 200)
    assert isinstance(host["G"], np.ndarray)
    ref = {k: np.asarray(v) for k, v in _response_jit(M, sig, t, band[0], band[1], 200).items()}
    scale = np.abs(ref["G"]).max(axis=1, keepdims=True)
    assert np.max(np.abs(host["G"] - ref["G"]) / scale) < 1e-9
    assert np.max(np.abs(host["cov"] - ref["cov"]) / np.sqrt(np.outer(np.diag(ref["cov"]), np.diag(ref["cov"])))) < 1e-9
    diff = np.abs(host["post2"] - ref["post2"])
    assert np.all(host["post2"] >= 0)
    assert np.max(diff) < 1e-10 * ref["post2"].max()
    if band[0] >= 1e-9:
        assert np.max(diff / ref["post2"]) < 1e-9
