"""The GLS sweep (``sweep(psr, SweepConfig(fitter="gls", ...), noise=NoiseModel)``): the WLS sweep
unchanged, the whitening map against dense algebra, fast path = direct path, the noise draws are
the noise package's, the Monte Carlo against the exact prediction, the CLI and its errors.

Tolerances
----------
``TOL_PATHS`` = 1e-10 of each parameter's spread (as tests/montecarlo/test_sweep.py): the fast path's offsets
are (P X) x + P n, the direct path's P (X x + n) with X x evaluated source by source at every TOA;
the Chebyshev expansion is exact to 1e-14 of its largest term, so the two differ by float64
rounding of the two orderings summed over ~100 terms and 1000 sources (measured ~1e-12).
``TOL_CHI2`` = 1e-8 relative: χ² = |Y x + U_wᵀ w(post_n)|² + … (SVD-compressed, whitened by
fit.gls_whiten's algebra with precomputed solves) against postᵀ C⁻¹ post of gls_apply (Woodbury
solve); the SVD keeps singular values to 1e-15 of the largest and C⁻¹'s Woodbury solve loses
~κ(Σ) ε ≈ 1e-12, amplified by the cancellation between χ² ≈ 2800 and its parts (measured 5e-11
on J0437-4715, and 1.7e-9 with the model's shared compiled layout: one small-χ² realisation).
``TOL_DENSE`` = 1e-9 relative: |w(r)|² against a dense solve rᵀC⁻¹r of a 120-TOA problem whose
C has condition number ~1e6 (double precision × κ, with margin).
``Z_MAX`` = 4.5: each parameter's z = (MC spread − exact)/se is ≈ N(0, 1) (se kurtosis-aware); over
the ~120 parameters of both pulsars P(any |z| > 4.5) < 120 × 6.8e-6 ≈ 1e-3, and the seeds are fixed.
"""

import json
import pathlib
import sys

import numpy as np
import pytest

import jaxtiming  # noqa: F401

ROOT = pathlib.Path(__file__).resolve().parents[2]
J0437_NOISE = ROOT / "benchmarks" / "data" / "J0437-4715_iptadr2_noise.json"
TOL_PATHS = 1e-10
TOL_CHI2 = 1e-8
TOL_DENSE = 1e-9
Z_MAX = 4.5


@pytest.fixture(scope="module")
def j0437():
    from jaxtiming.noise import noise_from_json, noise_model_for
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J0437-4715")
    return psr, noise_model_for(psr, noise_from_json(J0437_NOISE, psr.name), strict=True)


def _gls(psr, nm, **kw):
    from jaxtiming.montecarlo import SweepConfig, sweep

    opts = {k: kw.pop(k) for k in ("chunk", "workers") if k in kw}
    return sweep(psr, SweepConfig(fitter="gls", noise="test", **kw), noise=nm, **opts)


def test_wls_sweep_is_unchanged_by_the_gls_sweep():
    """The stored run (tests/data/sweep_wls_main, made by main at bded393 before SweepConfig had a
    fitter) against today's WLS sweep, fast and direct.  When the GLS sweep landed every number was
    equal bit for bit.  The shared compiled layout of the timing model (model/layout.py, later) changes
    the built-in J0437-4715's design matrix by ≤ 2e-11 relative (another compilation of the same
    arithmetic, and its TOAs, made by the model, by ≤ 4e-11 s); the fit's condition number (~1e12:
    T0/OM at e ≈ 2e-5) carries that to ≤ 2e-6 of a parameter's spread (measured 1.7e-6).  So: the
    configuration record identical, offsets within 1e-5 of each parameter's spread, the rest within
    1e-9 relative."""
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.simulate.builtin import builtin_pulsar

    ref = np.load(ROOT / "tests" / "data" / "sweep_wls_main" / "j0437_tiny.npz")
    psr = builtin_pulsar("J0437-4715")
    for path in ("fast", "direct"):
        cfg = SweepConfig(amplitudes=(2e-15, 2e-14), realisations=50, sources=64, seed=5, path=path)
        assert cfg.to_json() == str(ref[f"{path}_config"])          # the record is unchanged too
        out = sweep(psr, cfg)
        off, roff = out["offset"], ref[f"{path}_offset"]
        assert np.max(np.abs(off - roff) / roff.std(axis=1, keepdims=True)) < 1e-5, path
        for k in ("formal_error", "formal_error_scaled", "chi2", "wrms_us"):
            np.testing.assert_allclose(out[k], ref[f"{path}_{k}"], rtol=1e-9, atol=0, err_msg=f"{path} {k}")


def _toy(n=120, seed=5):
    """120 TOAs, two backends, 40 epochs of 3 TOAs (ECORR), 8 red modes; a 4-column design matrix."""
    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm, build_noise_model

    rng = np.random.default_rng(seed)
    day = 86400.0
    t = np.repeat(np.sort(rng.uniform(0, 2000, n // 3)), 3) * day + np.tile([0.0, 0.3, 0.6], n // 3)
    flags = tuple({"f": "A" if i % 2 else "B"} for i in range(n))
    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "f", "A", 1.3, "t"), WhiteTerm("T2EQUAD", "f", "B", 0.5, "t"),
                            WhiteTerm("ECORR", "f", "A", 0.8, "t"), WhiteTerm("ECORR", "f", "B", 0.4, "t")),
                     red=PowerLaw(-13.8, 4.0, 8))
    nm = build_noise_model(spec, t_s=t, sigma_s=np.full(n, 1e-6), flags=flags, freq_mhz=np.full(n, 1400.0))
    tt = (t - t.mean()) / (t.max() - t.min())
    M = np.stack([np.ones(n), tt, tt**2, np.sin(2 * np.pi * t / (365.25 * day))], axis=1)
    return nm, M


def test_whitening_map_gives_the_inverse_covariance_quadratic_form():
    """|w(r)|² = rᵀC⁻¹r (dense solve) for white + ECORR + red noise, for fit.gls_whiten and the
    sweep's precomputed Whitener; and w is linear (the compression of the post-fit basis needs it)."""
    import jax.numpy as jnp

    from jaxtiming.fit import gls_factor, gls_whiten
    from jaxtiming.montecarlo._kernel import NoiseArrays, Whitener

    nm, M = _toy()
    assert "ecorr" in nm.components() and "red" in nm.components()
    na = NoiseArrays.from_model(nm)
    fac = gls_factor(jnp.asarray(M), na.sigma, na.epoch, na.J, na.F, na.phi)
    C = nm.covariance()
    r = np.random.default_rng(1).standard_normal((7, nm.ntoa)) * 2e-6
    dense = np.einsum("bi,bi->b", r, np.linalg.solve(C, r.T).T)
    w = np.asarray(gls_whiten(fac, na.F, na.phi, na.J, r))
    np.testing.assert_allclose(np.sum(w * w, -1), dense, rtol=TOL_DENSE)
    wh = np.asarray(Whitener.build(fac, np.asarray(na.F), np.asarray(na.phi), np.asarray(na.J))(jnp.asarray(r)))
    np.testing.assert_allclose(wh, w, rtol=0, atol=TOL_DENSE * np.abs(w).max())
    lin = np.asarray(gls_whiten(fac, na.F, na.phi, na.J, 2.0 * r[0] - 3.0 * r[1]))
    np.testing.assert_allclose(lin, 2.0 * w[0] - 3.0 * w[1], rtol=0, atol=TOL_DENSE * np.abs(w).max())


@pytest.mark.parametrize("noise_draw", ["toas", "parameter"])
def test_gls_fast_path_equals_direct_path(j0437, noise_draw):
    """J0437-4715 with red + DM noise (IPTA DR2), 3 amplitudes × 50 realisations: the same inputs
    through the fast path (P X, whitened SVD basis) and the direct path (explicit residuals at every
    TOA + the same noise draw, fit.gls_apply).  Offsets to TOL_PATHS of each parameter's spread,
    χ² to TOL_CHI2; without noise too."""
    psr, nm = j0437
    kw = dict(amplitudes=(3e-15, 3e-14, 1e-13), realisations=50, sources=100, seed=3, noise_draw=noise_draw)
    for white in (True, False) if noise_draw == "toas" else (True,):     # no noise: the same either way
        fast = _gls(psr, nm, path="fast", white=white, **kw)
        direct = _gls(psr, nm, path="direct", white=white, **kw)
        spread = direct["offset"].std(axis=1, keepdims=True)
        dev = np.max(np.abs(fast["offset"] - direct["offset"]) / spread)
        print(f"\n{noise_draw}, noise {white}: max |fast − direct| / std = {dev:.1e}, χ² "
              f"{np.max(np.abs(fast['chi2'] / direct['chi2'] - 1)):.1e}")
        assert dev < TOL_PATHS
        np.testing.assert_allclose(fast["chi2"], direct["chi2"], rtol=TOL_CHI2)
    # the fit is GLS: the noise model's red noise changes the formal errors from WLS's
    from jaxtiming.fit import formal_errors, wls_factor

    wls_fe = np.asarray(formal_errors(wls_factor(psr.design_matrix(), psr.sigma_s)))
    assert np.max(fast["formal_error"][0, 0] / wls_fe) > 1.5


def test_gls_noise_draws_are_the_noise_packages(j0437):
    """Realisation j of RNG block b at amplitude index ia injects inject_noise(key, model, 50)[j]
    with key = SeedSequence(seed, spawn_key=(ia, b, 2)).generate_state(2): the sweep uses the noise
    package's draws under the documented key (and the GWB of stream 0, as the WLS sweep)."""
    import jax
    import jax.numpy as jnp

    from jaxtiming.montecarlo._kernel import build_gls_kernel, noise_draws
    from jaxtiming.montecarlo._sweep import RNG_BLOCK, noise_keys
    from jaxtiming.noise import inject_noise

    psr, nm = j0437
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    kern = build_gls_kernel(psr.design_matrix(), nm, t, (1e-9, 1e-7), dist_m=1e19)
    seed, ia, b = 7, 1, 2
    keys = noise_keys(seed, ia, b, np.zeros((RNG_BLOCK, 3), dtype=np.uint32))
    ours = np.asarray(jax.jit(noise_draws)(kern, jnp.asarray(keys)))
    key = np.random.SeedSequence(seed, spawn_key=(ia, b, 2)).generate_state(2, dtype=np.uint32)
    ref = np.asarray(inject_noise(jnp.asarray(key), nm, RNG_BLOCK)["total"])
    # the same normals; F (√φ ∘ z) summed in another order under jit/vmap: float64 rounding only
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.mark.slow
def test_gls_sweep_does_not_depend_on_chunks_or_workers(j0437):
    psr, nm = j0437
    kw = dict(amplitudes=(1e-14, 5e-14), realisations=100, sources=100, seed=11)
    ref = _gls(psr, nm, **kw)
    for opts in ({"chunk": 50}, {"chunk": 50, "workers": 2}):
        other = _gls(psr, nm, **kw, **opts)
        for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"):
            assert np.max(np.abs(other[k] - ref[k])) <= 1e-12 * np.max(np.abs(ref[k])), (opts, k)


def _tool():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import gls_sweep_vs_predict
    finally:
        sys.path.pop(0)
    return gls_sweep_vs_predict


@pytest.mark.parametrize("realisations", [500, pytest.param(4000, marks=pytest.mark.slow)])
def test_gls_sweep_matches_the_exact_prediction(shared_data, realisations):
    """predict --fitter gls (gls_impact.predict_fit: sqrt diag P C_true Pᵀ, no realisation) against
    the GLS sweep's spread of every fitted parameter, B1855+09 (NANOGrav 9-yr noise: EFAC/EQUAD,
    ECORR, red) and J0437-4715 (IPTA DR2 red + DM), A = 2.4e-15, γ = 13/3: |z| < Z_MAX for every
    parameter (z's standard error shrinks as 1/sqrt(R), so one bound serves R = 500 and 4000).
    The figures of the 4000-realisation run are in benchmarks/results/gls_sweep_predict.json
    (tools/gls_sweep_vs_predict.py)."""
    tool = _tool()
    zs = []
    for name, (psr, nm, src) in tool.load_targets().items():
        r = tool.compare(psr, nm, src, realisations=realisations, seed=23)
        print(f"\n{name}: {r['comparisons']} parameters, max |z| = {r['max_abs_z']:.2f} ({r['max_abs_z_parameter']})")
        assert r["formal_error_max_rel_dev"] < 1e-10     # the same GLS factor of the same M
        if name == "B1855+09":                           # the background matters: the check can fail
            assert r["ratio_exact"]["F0"] > 1.5
        zs += r["z"]
    assert np.max(np.abs(zs)) < Z_MAX, np.max(np.abs(zs))


def test_gls_sweep_cli_records_the_fitter_and_noise(tmp_path):
    xr = pytest.importorskip("xarray")
    from jaxtiming.cli import main

    out = tmp_path / "g.nc"
    assert main(["sweep", "--pulsar", "J0437-4715", "--fitter", "gls", "--noise", str(J0437_NOISE),
                 "--amplitudes", "1e-14", "--realisations", "50", "--sources", "50", "--workers", "1",
                 "-o", str(out)]) == 0
    with xr.open_dataset(out) as ds:
        assert ds.attrs["fitter"] == "gls" and ds.attrs["noise_components"] == "white,red,dm"
        assert ds.attrs["noise"] == str(J0437_NOISE) and ds.attrs["noise_draw"] == "toas"
        assert json.loads(ds.attrs["config"])["fitter"] == "gls"
        assert "noise_sha256" in json.loads(ds.attrs["inputs"])


def test_gls_sweep_errors_are_one_line(tmp_path, capsys, shared_data, j0437):
    from jaxtiming.cli import main
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.montecarlo import SweepConfig, sweep

    o = str(tmp_path / "x.nc")
    base = ["sweep", "--pulsar", "J0437-4715", "--amplitudes", "1e-14", "--realisations", "50", "-o", o]
    cases = [(["--noise", "par"], "--noise and --noise-draw need --fitter gls"),
             (["--noise-draw", "parameter"], "need --fitter gls"),
             (["--fitter", "gls", "--noise", str(shared_data / "NANOGrav_9yv1" / "B1855+09_noise.txt")],
              "a noise file of pulsar B1855+09, not of J0437-4715"),
             (["--fitter", "gls", "--noise", str(tmp_path / "none.json")], "no such file")]
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"J1713+0747_red_noise_log10_A": -14.0, "J1713+0747_red_noise_gamma": 4.0}))
    cases.append((["--fitter", "gls", "--noise", str(other)], "no noise terms for pulsar J0437-4715"))
    backend = tmp_path / "backend.json"
    backend.write_text(json.dumps({"J0437-4715_NOSUCH_efac": 1.2}))
    cases.append((["--fitter", "gls", "--noise", str(backend)], "select no TOA"))
    for extra, msg in cases:
        assert main(base + extra) == 2, extra
        err = capsys.readouterr().err.strip()
        assert msg in err and "\n" not in err, (extra, err)
    psr, nm = j0437
    with pytest.raises(JaxtimingError, match="needs a noise model"):
        SweepConfig(fitter="gls")
    with pytest.raises(JaxtimingError, match="GLS sweep only"):
        SweepConfig(noise="par")
    with pytest.raises(JaxtimingError, match="linearised fit and the plane-wave generator"):
        SweepConfig(fitter="gls", noise="par", generator="fourier")
    with pytest.raises(JaxtimingError, match="needs fitter = 'gls'"):
        sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=50), noise=nm)
    with pytest.raises(JaxtimingError, match="needs its noise model"):
        sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=50, fitter="gls", noise="par"))
    import dataclasses

    short = dataclasses.replace(nm, sigma_raw_s=nm.sigma_raw_s[:10])
    with pytest.raises(JaxtimingError, match="noise model has 10 TOAs"):
        sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=50, fitter="gls", noise="x"), noise=short)
