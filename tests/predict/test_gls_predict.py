"""The background under WLS/GLS (jaxtiming.predict): spectra in enterprise's terms, the exact
prediction P C_true Pᵀ against dense algebra, the GLS theorem and a Monte-Carlo check.

Tolerances
----------
``TOL_PSD`` = 1e-12 relative: the power-law forms are the same expression rearranged; double
rounding of a few powers.  ``TOL_DENSE`` = 1e-8 relative: low-rank/Woodbury algebra against a
dense solve of a 120-TOA problem (double precision × its condition number, ~1e6, as
tests/fit/test_gls.py).  Theorem tolerance :func:`_theorem_tol`: with C_fit = C_true, P C Pᵀ = (MᵀC⁻¹M)⁻¹
algebraically; the two sides are different products, so they agree to the first-order error
of a solve, κ ε (κ the condition number of the fit's correlation matrix, ε the double-precision
epsilon), floored at ``TOL_THEOREM`` = 1e-6.  B1855+09: κ = 3.1e12 (T0 and OM, degenerate at
e ≈ 2e-5), so κ ε = 7e-4; the measured deviation is 2.8e-6 (OM) with 50 bins, 1.1e-5 with 200.
``Z_MAX`` = 4.5: a Monte-Carlo ratio sqrt(Σδp²/R)/σ from R zero-mean Gaussian draws has relative
standard error 1/√(2R) (R s²/s² ~ χ²_R); z = (MC − exact)/(exact/√(2R)) is ≈ N(0, 1) per
parameter, and over the ≤ 300 parameters × fits tested here P(any |z| > 4.5) < 300 × 6.8e-6 = 2e-3
(and the seeds are fixed).
"""

import json
import math
import warnings

import jax
import numpy as np
import pytest
import scipy.constants

TOL_PSD = 1e-12
TOL_DENSE = 1e-8
TOL_THEOREM = 1e-6
Z_MAX = 4.5
DAY = 86400.0


# ------------------------------------------------------------------------------------------
# spectra
# ------------------------------------------------------------------------------------------

def test_gamma_alpha_conversion_and_enterprise_normalisation():
    from jaxtiming.gwb.spectra import Spectrum, alpha_from_gamma, gamma_from_alpha, powerlaw_gamma

    assert gamma_from_alpha(-2.0 / 3.0) == pytest.approx(13.0 / 3.0, rel=TOL_PSD)
    assert alpha_from_gamma(13.0 / 3.0) == pytest.approx(-2.0 / 3.0, rel=TOL_PSD)
    f = np.geomspace(1e-10, 1e-6, 41)
    fyr = 1.0 / scipy.constants.Julian_year          # enterprise's fyr (1 / 365.25 d)
    for log10_A, gamma in ((-14.62, 13.0 / 3.0), (-13.0, 3.1), (-15.5, 5.5)):
        A = 10.0**log10_A
        # enterprise's powerlaw_prior, typed from its definition (not our code)
        ent = A**2 / 12.0 / np.pi**2 * fyr ** (gamma - 3.0) * f ** (-gamma)
        red = np.asarray(powerlaw_gamma(gamma).psd(f, A))
        hc = np.asarray(Spectrum("powerlaw", alpha=alpha_from_gamma(gamma)).psd(f, A))
        np.testing.assert_allclose(red, ent, rtol=TOL_PSD)
        np.testing.assert_allclose(hc, ent, rtol=TOL_PSD)


def test_ng15_preset_and_noise_prior_agree():
    from jaxtiming.gwb.spectra import load_presets, spectrum_from_string
    from jaxtiming.noise import powerlaw_prior as noise_prior

    ng = spectrum_from_string("ng15")
    assert ng == load_presets()["ng15"]
    assert ng.amplitude == 2.4e-15 and ng.gamma == pytest.approx(13.0 / 3.0, rel=TOL_PSD)
    assert "Agazie et al. 2023, ApJL 951, L8" in ng.provenance
    # the red-noise prior of jaxtiming.noise (per coefficient, × Δf) is the same power law
    T = 9 * scipy.constants.Julian_year
    f = np.arange(1, 31) / T
    phi = np.asarray(noise_prior(f, 1.0 / T, math.log10(ng.amplitude), ng.gamma))[::2]
    np.testing.assert_allclose(phi, np.asarray(ng.psd(f, ng.amplitude)) / T, rtol=TOL_PSD)


# ------------------------------------------------------------------------------------------
# exact algebra on a small problem
# ------------------------------------------------------------------------------------------

def _theorem_tol(fac):
    """max(TOL_THEOREM, κ ε) for the factored fit ``fac`` (see the module notes)."""
    cov = np.asarray(fac.cov)
    d = np.sqrt(np.diag(cov))
    w = np.linalg.eigvalsh(cov / np.outer(d, d))
    return max(TOL_THEOREM, float(w.max() / w.min()) * np.finfo(float).eps)


def _toy(n=120, seed=5):
    """Two backends, 40 epochs of 3 TOAs over 2000 d, EFAC/EQUAD/ECORR and 8 red modes; a
    5-column design matrix (offset, spin-down-like, annual, DM-like)."""
    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm, build_noise_model

    rng = np.random.default_rng(seed)
    t = np.repeat(np.sort(rng.uniform(0, 2000, n // 3)), 3) * DAY + np.tile([0.0, 0.3, 0.6], n // 3)
    flags = tuple({"f": "A" if i % 2 else "B"} for i in range(n))
    freq = np.tile([800.0, 1400.0, 2000.0], n // 3)
    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "f", "A", 1.3, "t"), WhiteTerm("T2EQUAD", "f", "B", 0.5, "t"),
                            WhiteTerm("ECORR", "f", "A", 0.8, "t"), WhiteTerm("ECORR", "f", "B", 0.4, "t")),
                     red=PowerLaw(-13.8, 4.0, 8))
    nm = build_noise_model(spec, t_s=t, sigma_s=np.full(n, 1e-6), flags=flags, freq_mhz=freq)
    tt = (t - t.mean()) / (t.max() - t.min())
    M = np.stack([np.ones(n), tt, tt**2, np.sin(2 * np.pi * t / (365.25 * DAY)), (1400 / freq) ** 2], axis=1)
    names = ("Offset", "F0", "F1", "ANN", "DM")
    return nm, M * np.array([1.0, 1e-3, 1e-4, 1e-6, 1e-5]), names, t


def _toy_gwb(t, n_bins=20):
    from jaxtiming.gwb.spectra import load_presets
    from jaxtiming.predict import GWBTruth

    ng = load_presets()["ng15"]
    # ×30 the NG15 amplitude, so that the background matters against 1 µs TOAs over 5.5 yr
    return GWBTruth.from_times(t, spectrum=ng, amplitude=30 * ng.amplitude, n_bins=n_bins)


@pytest.mark.parametrize("fitter,gls_gwb", [("wls", False), ("gls", False), ("gls", True)])
def test_exact_prediction_equals_dense(fitter, gls_gwb):
    from jaxtiming.predict import predict_fit

    nm, M, names, t = _toy()
    gwb = _toy_gwb(t)
    C_true = nm.covariance() + (gwb.F * gwb.v) @ gwb.F.T
    pr = predict_fit(M, nm, gwb, names=names, fitter=fitter, gls_gwb=gls_gwb)
    # the fit map, dense
    C_fit = np.diag(nm.sigma_s() ** 2) if fitter == "wls" else (C_true if gls_gwb else nm.covariance())
    CiM = np.linalg.solve(C_fit, M)
    cov_fit = np.linalg.inv(M.T @ CiM)
    P = cov_fit @ CiM.T
    np.testing.assert_allclose(np.asarray(pr.factor.P), P, rtol=TOL_DENSE, atol=TOL_DENSE * np.abs(P).max())
    cov = P @ C_true @ P.T
    np.testing.assert_allclose(pr.covariance, cov, rtol=TOL_DENSE, atol=0)
    np.testing.assert_allclose(pr.formal_error, np.sqrt(np.diag(cov_fit)), rtol=TOL_DENSE)
    if gls_gwb:
        np.testing.assert_allclose(pr.ratio, 1.0, atol=_theorem_tol(pr.factor))
    else:       # a fit that ignores part of the truth under-reports (the check can fail)
        assert pr.ratio.max() > 1.5


def test_exact_prediction_with_a_misspecified_fit_noise_equals_dense():
    """fit_noise: the GLS assumes white + ECORR only (no red), the truth has the red noise and the
    background: P C_true Pᵀ against the dense products."""
    import dataclasses

    from jaxtiming.predict import predict_fit

    nm, M, names, t = _toy()
    gwb = _toy_gwb(t)
    fit_nm = dataclasses.replace(nm, F=nm.F[:, :0], phi_s2=nm.phi_s2[:0], blocks=())
    pr = predict_fit(M, nm, gwb, names=names, fitter="gls", fit_noise=fit_nm)
    C_fit = fit_nm.covariance()
    C_true = nm.covariance() + (gwb.F * gwb.v) @ gwb.F.T
    CiM = np.linalg.solve(C_fit, M)
    cov_fit = np.linalg.inv(M.T @ CiM)
    P = cov_fit @ CiM.T
    np.testing.assert_allclose(pr.covariance, P @ C_true @ P.T, rtol=TOL_DENSE, atol=0)
    np.testing.assert_allclose(pr.formal_error, np.sqrt(np.diag(cov_fit)), rtol=TOL_DENSE)


@pytest.mark.parametrize("generator,n_bins", [("direct", 20), ("fourier", 200)])
def test_monte_carlo_agrees_with_exact_toy(generator, n_bins):
    """Draws of the prediction's own basis ("direct"), and of the library's Fourier generator
    (simulate_fourier, 'fixed': its one-point-per-bin quadrature is within 0.05 % of the
    integral at 200 bins (jaxtiming/gwb/fourier.py), 20× below the MC error 1.1 %)."""
    from jaxtiming.montecarlo import gaussian_monte_carlo, mc_ratio_error
    from jaxtiming.predict import predict_fit

    nm, M, names, t = _toy()
    gwb = _toy_gwb(t, n_bins=n_bins)
    R = 4000
    preds = {c: predict_fit(M, nm, gwb, names=names, fitter=f, gls_gwb=g)
             for c, (f, g) in {"wls": ("wls", False), "gls": ("gls", False), "gls_gwb": ("gls", True)}.items()}
    mc, _ = gaussian_monte_carlo(jax.random.PRNGKey(1), nm, gwb, {c: p.factor for c, p in preds.items()},
                                 realisations=R, generator=generator)
    zs = []
    for c, p in preds.items():
        z = (mc[c]["std"] / p.formal_error - p.ratio) / mc_ratio_error(p.ratio, R)
        zs.append(np.abs(z).max())
        assert np.abs(z).max() < Z_MAX, (c, z)
        # the sample means are zero within their error s/√R
        assert np.all(np.abs(mc[c]["mean"]) < Z_MAX * mc[c]["std"] / math.sqrt(R))
    print(f"\ntoy ({generator}): max |z| per fit {np.round(zs, 2)}; ratios WLS {np.round(preds['wls'].ratio, 2)}")
    # the Monte Carlo resolves the difference between fits (the check is not vacuous)
    assert preds["wls"].ratio.max() > 1 + 10 * Z_MAX / math.sqrt(2 * R)


# ------------------------------------------------------------------------------------------
# B1855+09 with its release noise model: the theorem and the Monte Carlo
# ------------------------------------------------------------------------------------------

def test_b1855_gls_with_background_has_ratio_one(shared_data):
    """GLS whose covariance is the truth (release noise + ng15 background): exact ratios are 1,
    and R = 400 realisations agree with them; the GLS without the background term does not
    reach 1 for F0 (the background's low-frequency power is what it leaves out)."""
    from jaxtiming.gwb.spectra import load_presets
    from jaxtiming.montecarlo import gaussian_monte_carlo, mc_ratio_error
    from jaxtiming.noise import noise_from_nanograv, noise_model_for
    from jaxtiming.predict import GWBTruth, predict_fit
    from jaxtiming.pulsar import load_pulsar

    d = shared_data / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(d / "B1855+09_NANOGrav_9yv1.gls.par", d / "B1855+09_NANOGrav_9yv1.tim",
                          clock_dir=shared_data / "clock", ephem="DE421", noise=False)
        nm = noise_model_for(psr, noise_from_nanograv(d / "B1855+09_noise.txt"))
    assert "red" in nm.components() and "ecorr" in nm.components()
    ng = load_presets()["ng15"]
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    gwb = GWBTruth.from_times(t, spectrum=ng, amplitude=ng.amplitude, n_bins=50)
    M = np.asarray(psr.design_matrix())
    names = psr.fit_names
    c = predict_fit(M, nm, gwb, names=names, fitter="gls", gls_gwb=True)
    b = predict_fit(M, nm, gwb, names=names, fitter="gls", gls_gwb=False)
    np.testing.assert_allclose(c.ratio, 1.0, atol=_theorem_tol(c.factor))
    print(f"\nB1855+09 GLS with the background: max |ratio - 1| = {np.abs(c.ratio - 1).max():.1e} "
          f"(bound {_theorem_tol(c.factor):.1e})")
    assert b.ratio[names.index("F0")] > 2.0
    R = 400
    mc, _ = gaussian_monte_carlo(jax.random.PRNGKey(3), nm, gwb, {"c": c.factor, "b": b.factor}, realisations=R)
    for p, k in ((c, "c"), (b, "b")):
        z = (mc[k]["std"] / p.formal_error - p.ratio) / mc_ratio_error(p.ratio, R)
        print(f"B1855+09 fit {k}: max |z| = {np.abs(z).max():.2f} ({names[int(np.argmax(np.abs(z)))]}), R = {R}")
        assert np.abs(z).max() < Z_MAX, (k, names[int(np.argmax(np.abs(z)))], np.abs(z).max())


# ------------------------------------------------------------------------------------------
# CLI
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("args,msg", [
    (["--gls-gwb"], "--gls-gwb needs --fitter gls"),
    (["--log10-A", "-14.6", "--amplitudes", "1e-15"], "--log10-A and --amplitudes"),
    (["--gamma", "4.33", "--spectrum", "ng15"], "--gamma 4.33 and --spectrum ng15"),
    (["--fitter", "gls", "--no-white"], "--no-white applies"),
    (["--spectrum", "ng16"], "cannot parse spectrum 'ng16'"),
])
def test_cli_predict_rejects_conflicting_options(args, msg, capsys):
    from jaxtiming.cli import main

    assert main(["predict", "--pulsar", "J0437-4715", *args]) == 2     # before loading the pulsar
    assert msg in capsys.readouterr().err


def test_cli_predict_gls_json(tmp_path, capsys):
    """predict --fitter gls --gls-gwb on a small par/tim: every ratio is 1 (the theorem); --fitter
    wls gives the white-noise prediction's ratios (same numbers as the WLS predict path)."""
    from jaxtiming.cli import main

    par, tim = _small_par_tim(tmp_path)
    base = ["predict", "--par", str(par), "--tim", str(tim), "--spectrum", "ng15", "--json"]
    assert main(base + ["--log10-A", "-13", "--fitter", "gls", "--gls-gwb"]) in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert out["amplitudes"] == [pytest.approx(1e-13)] and out["fitter"] == "gls" and out["gls_gwb"]
    for k, v in out["parameters"].items():
        assert v["ratio"][0] == pytest.approx(1.0, abs=TOL_THEOREM), k
    main(base + ["--log10-A", "-13", "--noise", "par"])
    gen = json.loads(capsys.readouterr().out)
    main(base + ["--log10-A", "-13"])
    wls = json.loads(capsys.readouterr().out)
    for k in wls["parameters"]:
        # white-only truth: the general path (P C Pᵀ) and the WLS predict (quadrature moments) agree
        assert gen["parameters"][k]["ratio"][0] == pytest.approx(wls["parameters"][k]["ratio"][0], rel=1e-6), k
        assert gen["parameters"][k]["ratio"][0] > 1.0


def _small_par_tim(tmp_path):
    """An isolated pulsar (spin + astrometry + DM), 150 TOAs over 6 yr at two frequencies,
    moved onto its model (noise-free)."""
    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import write_tim
    from jaxtiming.simulate.fake import fake_toas, make_timfile

    par = tmp_path / "fake.par"
    par.write_text("PSR J0000+0000\nRAJ 05:00:00.0 1\nDECJ 10:00:00.0 1\nF0 200.0 1\nF1 -1e-15 1\n"
                   "PEPOCH 55000\nPOSEPOCH 55000\nDM 20.0 1\nEPHEM DE421\nUNITS TDB\n")
    n = 150
    mjd = np.linspace(54000.0, 56190.0, n)
    tim0 = make_timfile(np.floor(mjd).astype(int), mjd % 1, freq_mhz=np.where(np.arange(n) % 2, 800.0, 1400.0),
                        error_us=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tim, _ = fake_toas(read_par(str(par)), tim0, noise=False)
    write_tim(tim, tmp_path / "fake.tim")
    return par, tmp_path / "fake.tim"
