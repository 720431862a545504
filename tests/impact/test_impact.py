"""``jaxtiming impact``: the cross-pulsar prediction against its closed form and the plane-wave
array sweep, the frame transformation, the quick report on the NANOGrav 9-year release, bad input."""

import json
import math
import pathlib

import numpy as np
import pytest

from jaxtiming.cli import main


def _members(pulsars):
    from jaxtiming.noise import noise_from_par, noise_model_for
    from jaxtiming.release import ArrayMember

    return [ArrayMember(psr=p, noise=noise_model_for(p, noise_from_par(p.par)), published=p.par,
                        par_path=pathlib.Path(f"{p.name}.par"), tim_path=pathlib.Path(f"{p.name}.tim"),
                        noise_path=None, noise_source="par", seconds=0.0) for p in pulsars]


@pytest.fixture(scope="module")
def ideal_array():
    """Six pulsars on one uniform schedule (10 yr, 28-d cadence, no jitter, 0.5 µs), F0 and F1
    fitted (with the phase offset), white noise only, a background well above it."""
    from jaxtiming.simulate.synthetic import synthetic_array

    psrs = [p.with_fit(("F0", "F1")) for p in synthetic_array(6, span_yr=10.0, cadence_days=28.0, error_us=0.5,
                                                              jitter=0.0)]
    return psrs, _members(psrs)


def test_idealised_correlation_is_hellings_downs(ideal_array):
    """Two pulsars with the same schedule and only F0/F1 fitted have the same map P, so
    Cov(δp_a, δp_b) = Γ_ab P C_gw Pᵀ and Var = P (C_gw + N) Pᵀ: the correlation of their induced
    F1 offsets is Γ_HD(ζ_ab) · g/(g + w) (docs/algorithms.md, "Correlated offsets across
    pulsars").  The prediction (cross_covariance, with the pulsar-term normalisation) must give
    that to round-off, and the plane-wave array sweep (its correlations come from 1000 sources
    per realisation, not from the formula) must agree within its standard error."""
    from jaxtiming.gwb.orf import hd
    from jaxtiming.impact import cross_covariance, predict_array
    from jaxtiming.impact.montecarlo import correlation_error
    from jaxtiming.montecarlo import SweepConfig, sweep_array

    psrs, members = ideal_array
    t0 = np.asarray(psrs[0].toas.tdb_mjd)
    assert all(np.array_equal(np.asarray(p.toas.tdb_mjd), t0) for p in psrs)    # equal schedules
    A, band = 5e-15, (1e-9, 1e-7)
    imps, origin = predict_array(members, spectrum="ng15", amplitude=A, band=band, n_bins=50)
    j = imps[0].names.index("F1")
    g = imps[0].gwb_cov("wls")[j, j]
    w = imps[0].noise_cov["wls"][j, j]
    R = 2000
    res = sweep_array(psrs, SweepConfig(amplitudes=(A,), realisations=R, spectrum="ng15", band=band, seed=3),
                      ref_mjd=origin)
    x = res["offset"][:, 0, :, list(res["parameters"][0]).index("F1")]          # (P, R)
    zs = []
    for a in range(len(psrs)):
        for b in range(a + 1, len(psrs)):
            cz = float(imps[a].direction @ imps[b].direction)
            gam = float(hd(cz))
            c = cross_covariance(imps[a], imps[b], "wls", gam)[j, j]
            # same map up to the F0 scale of each pulsar: normalise by each pulsar's own variance
            ga, gb = imps[a].gwb_cov("wls")[j, j], imps[b].gwb_cov("wls")[j, j]
            wa, wb = imps[a].noise_cov["wls"][j, j], imps[b].noise_cov["wls"][j, j]
            rho = c / math.sqrt((ga + wa) * (gb + wb))
            closed = gam * g / (g + w)
            # the columns are evaluated at each pulsar's barycentric times (Roemer delays ≤ 500 s in
            # 10 yr: ~2e-6 relative), so the two maps are equal only to that order
            assert rho == pytest.approx(closed, rel=2e-5, abs=1e-9)
            mc = float(np.mean(x[a] * x[b]) / math.sqrt(np.mean(x[a] ** 2) * np.mean(x[b] ** 2)))
            zs.append((mc - closed) / float(correlation_error(closed, R)))
    zs = np.array(zs)
    # 15 pairs; |z| < 4 for each (Gaussian two-sided p = 6e-5 per pair), and the mean of z² is
    # χ²_15/15 (its 0.1 % upper point is 2.5)
    assert np.all(np.abs(zs) < 4.0), zs
    assert np.mean(zs**2) < 2.5, zs
    assert g / (g + w) > 0.5                     # the background dominates: the test has power


def test_cross_covariance_of_a_pulsar_with_itself_is_the_earth_term(ideal_array):
    """With b = a (Δ = 0) and Γ = 1/2 the formula gives the earth term alone: half of the
    background covariance (the pulsar term, of equal power, is the other half)."""
    from jaxtiming.impact import cross_covariance, predict_array

    _, members = ideal_array
    imps, _ = predict_array(members[:1], spectrum="ng15", amplitude=2.4e-15, band=(1e-9, 1e-7), n_bins=25)
    a = imps[0]
    np.testing.assert_allclose(cross_covariance(a, a, "gls", 0.5), 0.5 * a.gwb_cov("gls"), rtol=1e-12,
                               atol=1e-12 * np.abs(a.gwb_cov("gls")).max())


def test_ecliptic_jacobian_is_the_position_angle_rotation(shared_data):
    """The central-difference Jacobian of ecliptic_to_equatorial, inverted, against the closed
    form: on the sky the two frames differ by the position angle ψ of ecliptic north, so
    (Δλ cos β, Δβ) = R(ψ) (Δα cos δ, Δδ) and the same for the proper motions (tolerance: the
    central difference's h² error and round-off, ~1e-8 relative)."""
    from jaxtiming.impact import ecliptic_jacobian
    from jaxtiming.io.par import read_par
    from jaxtiming.pulsar import ecliptic_to_equatorial

    par = read_par(shared_data / "NANOGrav_9yv1" / "J1909-3744_NANOGrav_9yv1.gls.par")
    names, T = ecliptic_jacobian(par)
    assert names == ("ELONG", "ELAT", "PMELONG", "PMELAT")
    eq = ecliptic_to_equatorial(par).params
    dec, beta = math.radians(eq["DECJ"]), math.radians(par.params["ELAT"])
    # ψ from the proper-motion rows (a pure rotation): PMELONG = cos ψ PMRA − sin ψ PMDEC
    c, s = T[2, 2], -T[2, 3]
    assert math.hypot(c, s) == pytest.approx(1.0, abs=1e-8)
    rot = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(T[2:, 2:], rot, atol=1e-8)
    # positions: ΔELONG [deg] cos β = (c ΔRAJ·15 cos δ − s ΔDECJ), ΔRAJ in hours
    pos = np.array([[c * 15.0 * math.cos(dec) / math.cos(beta), -s / math.cos(beta)],
                    [s * 15.0 * math.cos(dec), c]])
    np.testing.assert_allclose(T[:2, :2], pos, rtol=1e-7)
    np.testing.assert_allclose(T[:2, 2:], 0.0, atol=1e-12)      # a proper motion does not move the position


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    from conftest import SHARED as data

    rel = data / "data" / "NANOGrav_9yv1"
    if not rel.is_dir():
        pytest.skip(f"shared data not found at {rel}")
    # --common-random: the Monte Carlo's three amplitudes share one accumulation, so that
    # test_quick_report_monte_carlo_agrees checks that path against the exact prediction (the
    # independent-amplitude path is checked so in tests/impact/test_feather_impact.py)
    out = tmp_path_factory.mktemp("impact") / "quick"
    rc = main(["impact", "--array", str(rel), "--quick", "--ephem", "DE421", "--clock-dir",
               str(data / "data" / "clock"), "--realisations", "250", "--common-random", "-o", str(out)])
    assert rc in (0, None)
    return out, json.loads((out / "summary.json").read_text())


def test_quick_report_files_and_keys(quick_report):
    out, s = quick_report
    for f in ("README.md", "parameters.csv", "groups.csv", "mc_comparisons.csv", "correlation_pairs.csv"):
        assert (out / f).stat().st_size > 0, f
    for stem in ("ratio_heatmap", "ratio_vs_amplitude", "correlation_vs_separation"):
        for ext in ("png", "pdf"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000
    assert len(s["pulsars"]) == 3
    keys = {"published_error", "formal_error", "gwb_std", "ratio_wls", "ratio_gls", "ratio_gls_gwb",
            "mc_ratio_wls", "mc_ratio_gls_gwb"}
    for psr, pars in s["pulsars"].items():
        assert "F0" in pars and "PX" in pars, psr
        for name, row in pars.items():
            assert keys <= set(row), (psr, name)
    for k in ("correlations", "figures", "timing_s", "config", "monte_carlo"):
        assert k in s
    assert s["config"]["common_random"] is True
    assert "the same draws at every amplitude, --common-random" in (out / "README.md").read_text()


def test_quick_report_gls_with_the_background_is_exact(quick_report):
    """GLS whose covariance holds the true background: P C Pᵀ = (MᵀC⁻¹M)⁻¹, every ratio 1 (to the
    solve's round-off, κ ε with κ ≲ 1e8 here)."""
    _, s = quick_report
    r = [row["ratio_gls_gwb"] for pars in s["pulsars"].values() for row in pars.values()]
    np.testing.assert_allclose(r, 1.0, atol=1e-6)


def test_quick_report_monte_carlo_agrees(quick_report):
    """Every (pulsar, parameter, fit, amplitude) of the check: |z| < 4.5 (with ~250 comparisons,
    the chance that an exact prediction shows |z| > 4.5 somewhere is < 0.2 %)."""
    _, s = quick_report
    mc = s["monte_carlo"]
    assert mc["comparisons"] >= 100
    assert mc["max_abs_z"] < 4.5, mc["worst"]
    assert s["correlations"]["pairs"] >= 10
    assert s["correlations"]["max_abs_z"] < 4.5


@pytest.mark.parametrize("args, msg", [
    (["--realisations", "70"], "multiple of 50"),
    (["--amplitude-range", "1e-15"], "LO:HI"),
    (["--amplitude-range", "3e-15:1e-15"], "range low"),
    (["--spectrum", "powerlaw"], "no amplitude"),
    (["--pulsars", "J0000+0000"], "no pulsar J0000+0000"),
])
def test_impact_bad_input(args, msg, tmp_path, capsys, shared_data):
    rc = main(["impact", "--array", str(shared_data / "NANOGrav_9yv1"), "--ephem", "DE421", "-o",
               str(tmp_path / "o"), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and msg in err[0], err


def test_impact_output_checked_before_any_compute(tmp_path, capsys, shared_data, monkeypatch):
    """An output path under a regular file, and an output directory another live run holds, are
    one-line errors before anything is loaded (the loader is replaced by one that fails)."""
    import jaxtiming.release as load
    from jaxtiming.io.output import output_lock

    monkeypatch.setattr(load, "load_array", lambda *a, **k: pytest.fail("computed before the output check"))
    f = tmp_path / "file"
    f.write_text("x")
    base = ["impact", "--array", str(shared_data / "NANOGrav_9yv1"), "--ephem", "DE421", "--quick"]
    assert main([*base, "-o", str(f / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file" in err[0], err
    held = tmp_path / "held"
    held.mkdir()
    with output_lock(held):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        q = ctx.Queue()
        p = ctx.Process(target=_run_main, args=([*base, "-o", str(held)], q))
        p.start()
        p.join(120)
        rc, err = q.get(timeout=5)
    assert rc == 2 and "lock" in err.lower(), err


def _run_main(argv, q):
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        rc = main(argv)
    q.put((rc, buf.getvalue()))


def test_host_factors_equal_jitted(shared_data):
    """The host factors the report uses (numpy/LAPACK, no program compiled per pulsar) equal the
    jitted ones (XLA): WLS, GLS (white + ECORR + red noise) and GLS with the background, P and
    the formal covariance to 1e-9 of their scale (round-off of two eigen-decompositions of a
    matrix with condition ~1e8, by two LAPACK builds), and P C_n Pᵀ to 1e-12."""
    from jaxtiming.predict import GWBTruth, exact_covariance, fit_factor
    from jaxtiming.release import load_array

    m = load_array(shared_data / "NANOGrav_9yv1", pulsars=["J1923+2515"], ephem="DE421")[0]
    assert set(m.noise.components()) >= {"white", "ecorr", "red"}
    M = np.asarray(m.psr.design_matrix())
    t = np.asarray(m.psr.toas.tdb_mjd, dtype=np.float64) * 86400.0
    gw = GWBTruth.from_times(t - t.mean(), spectrum="ng15", amplitude=2.4e-15, n_bins=10)
    for fitter, g in (("wls", None), ("gls", None), ("gls", gw)):
        a = fit_factor(M, m.noise, fitter=fitter, gwb=g)
        b = fit_factor(M, m.noise, fitter=fitter, gwb=g, host=True)
        Pa, Pb = np.asarray(a.P), b.P
        assert isinstance(Pb, np.ndarray) and Pb.shape == Pa.shape
        scale = np.abs(Pa).max(axis=1, keepdims=True)              # each parameter's own units
        assert np.all(np.abs(Pb - Pa) <= 1e-9 * scale), float(np.max(np.abs(Pb - Pa) / scale))
        ca = np.asarray(a.cov)
        d = np.sqrt(np.outer(np.diag(ca), np.diag(ca)))
        np.testing.assert_allclose(b.cov / d, ca / d, rtol=0, atol=1e-9)
        na, nb = exact_covariance(Pa, m.noise, None), exact_covariance(Pa, m.noise, None, host=True)
        dn = np.sqrt(np.outer(np.diag(na), np.diag(na)))
        np.testing.assert_allclose(nb / dn, na / dn, rtol=0, atol=1e-12)


def test_interpolated_basis_and_low_rank_fit(shared_data):
    """The report's background basis: Chebyshev-interpolated sinusoids equal the direct cos/sin
    at every TOA to 1e-12 (the interpolation error at the node count chosen is ~1e-14, measured);
    its low-rank factor gives F diag(v) Fᵀ to 1e-12 of its largest entry with far fewer columns;
    and the GLS fit holding it equals the one holding all 2J sinusoids (P to 1e-9 of each row's
    scale, the same round-off bound as above)."""
    from jaxtiming.predict import GWBTruth, fit_factor, gwb_basis, gwb_basis_interpolated
    from jaxtiming.release import load_array

    m = load_array(shared_data / "NANOGrav_9yv1", pulsars=["J1923+2515"], ephem="DE421")[0]
    t = np.asarray(m.psr.toas.tdb_mjd, dtype=np.float64) * 86400.0
    t = t - t.mean()
    F, v = gwb_basis(t, spectrum="ng15", amplitude=2.4e-15, n_bins=40)
    b = gwb_basis_interpolated(t, spectrum="ng15", amplitude=2.4e-15, n_bins=40)
    np.testing.assert_array_equal(b.v, v)
    assert np.max(np.abs(b.columns() - F)) < 1e-12
    B, lam = b.low_rank()
    assert B.shape[1] < F.shape[1] // 4, B.shape
    C = (F * v) @ F.T
    assert np.max(np.abs((B * lam) @ B.T - C)) < 1e-12 * np.max(np.abs(C))
    M = np.asarray(m.psr.design_matrix())
    full = fit_factor(M, m.noise, fitter="gls", gwb=GWBTruth(F=F, v=v, amplitude=2.4e-15, spectrum=None,
                                                             band=(1e-9, 1e-7), n_bins=40), host=True)
    low = fit_factor(M, m.noise, fitter="gls", gwb=GWBTruth(F=B, v=lam, amplitude=2.4e-15, spectrum=None,
                                                            band=(1e-9, 1e-7), n_bins=40), host=True)
    scale = np.abs(full.P).max(axis=1, keepdims=True)
    assert np.all(np.abs(low.P - full.P) <= 1e-9 * scale), float(np.max(np.abs(low.P - full.P) / scale))
    np.testing.assert_allclose(b.project(full.P), full.P @ F, rtol=0, atol=1e-12 * np.abs(full.P @ F).max())


def test_background_only_wls_ratio_is_the_white_truth(shared_data):
    """``ratio_wls_white``: the WLS fit's spread under white noise + the background only, checked
    against a dense computation (numpy, the pulsar's own design matrix and white σ), and never
    above ``ratio_wls``, whose truth adds the red noise and ECORR (a PSD term on the diagonal)."""
    import warnings

    from jaxtiming.impact.predict import predict_pulsar
    from jaxtiming.release import load_array

    d = shared_data / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = load_array(d, noise_dir=d, ephem="DE421", clock_dir=shared_data / "clock", pulsars=("B1855+09",))[0]
        imp = predict_pulsar(m, spectrum="ng15", amplitude=2.4e-15, band=(1e-9, 1e-7), n_bins=25,
                             origin_mjd=float(m.psr.toas.tdb_mjd.mean()))
    rw, r = imp.ratio_white(), imp.ratio("wls")
    assert np.all(rw <= r * (1 + 1e-9)) and np.any(rw < 0.99 * r)     # B1855+09 has red noise and ECORR
    # dense reference: P = (MᵀWM)⁻¹MᵀW, white part P diag(σ²) Pᵀ, in the report's frame (rows of A)
    M = np.asarray(m.psr.design_matrix(), dtype=np.float64)
    sig = np.asarray(m.noise.sigma_s())
    W = 1.0 / sig**2
    nrm = np.sqrt(np.sum(M**2 * W[:, None], axis=0))           # column scaling: a well-conditioned solve
    Mn = M / nrm
    P = np.linalg.solve(Mn.T @ (Mn * W[:, None]), (Mn * W[:, None]).T) / nrm[:, None]
    from jaxtiming.impact.predict import _frame_transform

    _, A = _frame_transform(m, list(m.psr.fit_names))
    Pa = A @ P
    dense = np.diag(Pa @ (Pa * sig**2).T)
    assert np.allclose(np.diag(imp.white_cov["wls"]), dense, rtol=1e-6)
