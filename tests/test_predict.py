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
    from jaxtiming.builtin import builtin_pulsar

    return builtin_pulsar("J1713+0747")


@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_prediction_matches_gaussian_monte_carlo(name):
    """Predicted σ of every fitted parameter (GWB + white) against the standard deviation over
    R = 4000 Gaussian-generator realisations at three amplitudes: the sample σ of a Gaussian has
    relative error 1/sqrt(2R) = 1.1%; with ~25 parameters × 3 amplitudes compared, allow 4σ.
    The expected reduced χ² is compared with the mean over the realisations (4σ of its MC error)."""
    from jaxtiming.builtin import builtin_pulsar
    from jaxtiming.predict import predict_from_pulsar
    from jaxtiming.sweep import SweepConfig, sweep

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
    gradient is checked through Σ_i σ_i ∂r/∂σ_i = d r(s σ)/ds at s = 1 (chain rule).  Bound:
    1e-6 relative."""
    from jaxtiming.predict import predict
    from jaxtiming.spectra import as_spectrum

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
