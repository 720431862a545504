"""Timing against VLBI parallaxes for a release (:mod:`jaxtiming.impact.vlbi`, issue 26).

* the per-pulsar limit equals the paper's (``jaxtiming.paper.compute.upper_limits_predicted``,
  unscaled) for the two built-in pulsars, same rule and inputs;
* the joint log-likelihood and upper limit against brute force written here (a loop over the
  pulsars; a dense uniform grid in A with the trapezoid rule);
* coverage of the joint limit over 2000 draws at a known amplitude;
* the report part on a hand-made release (an unknown pulsar skipped with a named warning), and
  end-to-end ``run_impact`` on three NANOGrav 9-year pulsars with VLBI rows and on two
  NANOGrav 15-year Feather pulsars (the sensitivity keys);
* the astrometric sensitivity of pulsars with a fitted PX but no value (a Feather release): A_eq
  against its closed form on a mixed hand-made release, the expected joint limit against a
  brute-force posterior of the same seeded draws, its Monte-Carlo error against the scatter of
  the median over seeds, and the unit (mas) of a NANOGrav 15-year Feather PX column.
"""

from __future__ import annotations

import json
import math
import os
import pathlib

import numpy as np
import pytest

from jaxtiming.impact.predict import PulsarImpact
from jaxtiming.impact.vlbi import (
    delta_probability,
    expected_limits,
    joint_limit,
    joint_summary,
    log_likelihood,
    pulsar_limit,
    pulsar_rows,
    vlbi_report,
)
from jaxtiming.io.vlbi import VlbiParallax, parse_vlbi

SHARED = pathlib.Path(os.environ.get("JAXTIMING_SHARED", pathlib.Path(__file__).resolve().parents[3] / "shared"))
DATA = SHARED / "data"


# ----------------------------------------------------------------- (i) the paper's two pulsars

@pytest.mark.parametrize("name", ["J0437-4715", "J1713+0747"])
def test_per_pulsar_limit_is_the_papers(name):
    from jaxtiming.paper.compute import design, grid, upper_limits_predicted
    from jaxtiming.paper.config import VLBI_PARALLAX, PaperConfig
    from jaxtiming.predict import predict_from_pulsar
    from jaxtiming.simulate.builtin import builtin_pulsar

    cfg = PaperConfig()
    psr = builtin_pulsar(name)
    px_true = float(psr.params["PX"])
    fine = grid((*cfg.limit_amplitudes[:2], 400))
    ref = upper_limits_predicted(name, psr, "powerlaw", cfg.band, px_true, fine)["unscaled"]
    assert ref["reached"]
    pr = predict_from_pulsar(psr, [1.0], spectrum="powerlaw", band=cfg.band, M=design(psr))
    j = list(psr.fit_names).index("PX")
    sigma_f, s1 = float(pr["formal_error"][j]), float(pr["gwb_std"][0, j])
    mine = pulsar_limit(px_true, sigma_f, s1, *VLBI_PARALLAX[name])
    assert mine == pytest.approx(ref["limit"], rel=0.01)
    assert 1e-14 < mine < 1e-12


def test_delta_probability_is_the_predict_formula():
    import jax.numpy as jnp

    from jaxtiming.predict import delta_exceedance_probability

    A = np.geomspace(1e-16, 1e-12, 9)
    mine = delta_probability(A, 0.94, 0.04, 1.9e13, 0.95, 0.05)
    s = np.sqrt(0.04**2 + (A * 1.9e13) ** 2)
    ref = np.asarray(delta_exceedance_probability(0.95 - 0.94, jnp.asarray(s), 0.05, 0.04))
    np.testing.assert_allclose(mine, ref, rtol=1e-12)


def test_per_pulsar_limit_edges():
    # already beyond 2 summed errors at A = 0: excluded everywhere; no response: never reached
    assert pulsar_limit(1.0, 0.01, 1e12, 2.0, 0.01, 0.01) == 0.0
    assert pulsar_limit(1.0, 0.1, 0.0, 1.0, 0.1, 0.1) is None
    # the VLBI error on the timing side: a larger error on that side gives a larger limit
    a = pulsar_limit(1.0, 0.05, 1e13, 0.9, 0.02, 0.08)
    b = pulsar_limit(1.0, 0.05, 1e13, 0.9, 0.08, 0.02)
    assert a < b


# ----------------------------------------------------------------- (ii) brute force

def _case(seed=1, n=7):
    rng = np.random.default_rng(seed)
    var0 = rng.uniform(0.05, 0.4, n) ** 2
    g = (rng.uniform(1.0, 10.0, n) * 1e12) ** 2
    d = rng.normal(0.0, np.sqrt(var0 + (5e-14) ** 2 * g))
    return d, var0, g


def _brute_loglike(A, d, var0, g):
    out = np.zeros_like(A)
    for di, v0, gi in zip(d, var0, g):
        v = v0 + gi * A * A
        out += -0.5 * math.log(2 * math.pi) - 0.5 * np.log(v) - di * di / (2 * v)
    return out


def test_joint_log_likelihood_and_limit_against_brute_force():
    d, var0, g = _case()
    A = np.concatenate([[0.0], np.geomspace(1e-17, 1e-11, 301)])
    np.testing.assert_allclose(log_likelihood(A, d, var0, g), _brute_loglike(A, d, var0, g), rtol=1e-6, atol=0)
    # the posterior under a uniform prior on [0, 1e-11]: trapezoid on 2e6 intervals (h = 5e-18,
    # against a likelihood that varies on ~1e-14: relative error ~ (h/1e-14)² ~ 1e-7)
    grid = np.linspace(0.0, 1e-11, 2_000_001)
    ll = _brute_loglike(grid, d, var0, g)
    L = np.exp(ll - ll.max())
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (L[1:] + L[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    res = joint_limit(d, var0, g, at=(2.4e-15, 1e-13))
    assert res["upper_limit"] == pytest.approx(np.interp(0.95, cdf, grid), rel=1e-5)
    np.testing.assert_allclose(res["cdf"], np.interp([2.4e-15, 1e-13], grid, cdf), rtol=1e-5)
    assert res["quadrature_error"] < 1e-8 and res["upper_limit_error"] < 1e-6 * res["upper_limit"]
    s = joint_summary([{"pulsar": f"P{i}", "px_timing": di, "px_vlbi": 0.0, "px_timing_err": math.sqrt(v),
                        "px_vlbi_err_used": 0.0, "px_gwb_spread_per_amplitude": math.sqrt(gi)}
                       for i, (di, v, gi) in enumerate(zip(d, var0, g))], amplitude=2.4e-15,
                      interval=(1.8e-15, 3.1e-15))
    assert s["upper_limit_95"] == pytest.approx(res["upper_limit"], rel=1e-12)
    assert s["ng15_percentile"] == pytest.approx(res["cdf"][0], rel=1e-12)
    assert s["likelihood_ratio"] == pytest.approx(math.exp(_brute_loglike(np.array([2.4e-15]), d, var0, g)[0]
                                                           - _brute_loglike(np.array([0.0]), d, var0, g)[0]))
    np.testing.assert_allclose(s["log_likelihood"], _brute_loglike(np.asarray(s["amplitudes"]), d, var0, g),
                               rtol=1e-6)


def test_joint_limit_batch_equals_one_by_one():
    d, var0, g = _case(seed=2, n=5)
    D = np.stack([d, 0.5 * d, 2.0 * d])
    batch = joint_limit(D, var0, g, at=(3e-14,))
    for i in range(3):
        one = joint_limit(D[i], var0, g, at=(3e-14,))
        assert batch["upper_limit"][i] == pytest.approx(one["upper_limit"], rel=1e-12)
        assert batch["cdf"][0, i] == pytest.approx(one["cdf"][0], rel=1e-12)


# ----------------------------------------------------------------- (iii) coverage

@pytest.mark.parametrize("a_true", [1e-13, 1e-12])
def test_joint_limit_coverage(a_true):
    rng = np.random.default_rng(3)
    n, trials = 12, 2000
    var0 = rng.uniform(0.05, 0.4, n) ** 2
    g = (rng.uniform(1.0, 10.0, n) * 1e12) ** 2          # the spread reaches the errors at A ~ 1e-13
    D = rng.normal(0.0, np.sqrt(var0 + a_true**2 * g), (trials, n))
    ul = joint_limit(D, var0, g)["upper_limit"]
    cover = float(np.mean(ul >= a_true))
    assert cover >= 0.93, cover
    assert np.median(ul) < 10 * a_true               # a limit that says something, not the prior's end


# ----------------------------------------------------------------- (iv) the report part

def _impact(name, px, px_err, s1, formal=0.1):
    k = 2
    G = np.zeros((k, 2))
    G[1, 0] = s1                                     # v = 1 at amplitude 1: gwb_var(fit, A) = (A s1)²
    return PulsarImpact(name=name, names=("F0", "PX"), units=("Hz", "mas"),
                        published_value=np.array([100.0, px]), published_error=np.array([1e-12, px_err]),
                        formal_error={f: np.array([1e-12, formal]) for f in ("wls", "gls", "gls_gwb")},
                        noise_cov={f: np.diag([1e-24, formal**2]) for f in ("wls", "gls", "gls_gwb")},
                        G={f: G for f in ("wls", "gls", "gls_gwb")}, v=np.array([1.0, 1.0]), f=np.array([1e-8]),
                        centre_s=0.0, direction=np.array([1.0, 0.0, 0.0]), amplitude=1.0, ntoa=100)


VLBI_TEXT = """psr,px_mas,px_err_plus_mas,px_err_minus_mas,ref_epoch_mjd,source_label
J0001+0001,1.00,0.05,0.04,57000,test
J0002+0002,0.50,0.10,0.10,57000,test
J9999+9999,2.00,0.10,0.10,57000,test
"""


def test_report_part_skips_unknown_pulsar_with_a_named_warning(tmp_path):
    impacts = [_impact("J0001+0001", 1.10, 0.05, 1e12), _impact("J0002+0002", 0.20, 0.08, 3e12),
               _impact("J0003+0003", 0.30, 0.08, 3e12)]
    table = parse_vlbi(VLBI_TEXT, "v.csv")
    with pytest.warns(UserWarning, match=r"J9999\+9999: not in the release \(line 4\)"):
        summary, lines, files = vlbi_report(tmp_path, impacts, table, source="v.csv", amplitude=2.4e-15,
                                            interval=(1.8e-15, 3.1e-15))
    assert set(summary["pulsars"]) == {"J0001+0001", "J0002+0002"}
    assert summary["skipped"] == {"J9999+9999": "not in the release (line 4)"}
    r = summary["pulsars"]["J0001+0001"]
    assert r["px_vlbi_err_used"] == 0.05                 # timing above VLBI: the upper error
    assert r["delta_without"] == pytest.approx(0.1 / math.hypot(0.05, 0.05))
    assert r["px_gwb_spread"] == pytest.approx(2.4e-15 * 1e12)
    assert r["delta_with"] == pytest.approx(0.1 / math.sqrt(0.05**2 + 0.05**2 + (2.4e-3) ** 2))
    assert r["limit_95_gls"] == pytest.approx(pulsar_limit(1.10, 0.1, 1e12, 1.0, 0.05, 0.04))
    assert summary["pulsars"]["J0002+0002"]["px_vlbi_err_used"] == 0.10
    j = summary["joint"]
    assert set(j) >= {"amplitudes", "log_likelihood", "upper_limit_95", "ng15_percentile"}
    assert 0 < j["ng15_percentile"] < 0.95 and j["upper_limit_95"] > 2.4e-15
    assert sum("J9999+9999" in ln for ln in lines) == 1        # listed once
    assert files == ["vlbi_parallax.png", "vlbi_parallax.pdf"]
    assert all((tmp_path / f).stat().st_size > 1000 for f in files)
    csv = (tmp_path / "vlbi_parallaxes.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("pulsar,px_timing,px_timing_err")


def test_rows_skip_a_pulsar_without_px():
    imp = _impact("J0001+0001", 1.1, 0.05, 1e12)
    imp = imp.restricted([0])                            # F0 only
    with pytest.warns(UserWarning, match="PX not fitted"):
        rows, skipped = pulsar_rows([imp], {"J0001+0001": VlbiParallax(1.0, 0.1, 0.1)}, amplitude=2.4e-15,
                                    interval=(1.8e-15, 3.1e-15))
    assert rows == [] and "J0001+0001" in skipped


# ----------------------------------------------------------------- (v) no timing values: the sensitivity

SENS_TEXT = """psr,px_mas,px_err_plus_mas,px_err_minus_mas,ref_epoch_mjd,source_label
J0001+0001,1.00,0.05,0.04,57000,test
J0002+0002,0.50,0.12,0.07,57000,test
J0003+0003,0.80,0.10,0.10,57000,test
J0004+0004,0.30,0.05,0.06,57000,test
J9999+9999,2.00,0.10,0.10,57000,test
"""


def test_sensitivity_rows_of_a_mixed_release(tmp_path):
    # J0001 has a timing value (compared as before); J0002 and J0004 a fitted PX with an
    # uncertainty but no value (as a Feather release); J0003 no PX column; J9999 not in the release
    no_value = [_impact("J0002+0002", np.nan, 0.08, 3e12, formal=0.08), _impact("J0004+0004", np.nan, 0.2, 5e11)]
    impacts = [_impact("J0001+0001", 1.10, 0.05, 1e12), *no_value,
               _impact("J0003+0003", 0.80, 0.05, 1e12).restricted([0])]
    table = parse_vlbi(SENS_TEXT, "v.csv")
    amp, interval = 2.4e-15, (1.8e-15, 3.1e-15)
    with pytest.warns(UserWarning, match=r"2 VLBI row\(s\) skipped") as rec:
        summary, lines, files = vlbi_report(tmp_path, impacts, table, source="v.csv", amplitude=amp,
                                            interval=interval, seed=3, draws=200)
    msg = " ".join(str(w.message) for w in rec)
    assert "J0002+0002" not in msg and "J0004+0004" not in msg           # used, not skipped
    assert set(summary["skipped"]) == {"J0003+0003", "J9999+9999"}
    assert set(summary["pulsars"]) == {"J0001+0001"}                     # the row with a value, as before
    assert summary["joint"] is not None and summary["pulsars"]["J0001+0001"]["px_timing"] == 1.10
    sens = summary["sensitivity"]
    assert list(sens["pulsars"]) == ["J0002+0002", "J0004+0004"]
    # closed forms, written here; σ_V the larger of the two VLBI errors.  Tolerance 1e-12: the
    # same few float operations in another order, so round-off only
    for name, s_t, s1, sv in (("J0002+0002", 0.08, 3e12, 0.12), ("J0004+0004", 0.2, 5e11, 0.06)):
        r = sens["pulsars"][name]
        comb = math.sqrt(s_t**2 + sv**2)
        assert r["px_timing_err"] == s_t and r["px_vlbi_err_used"] == sv
        assert r["amplitude_equal_spread"] == pytest.approx(comb / s1, rel=1e-12)
        assert r["spread_over_error"] == pytest.approx(amp * s1 / comb, rel=1e-12)
        assert (r["px_gwb_spread"], r["px_gwb_spread_lo"], r["px_gwb_spread_hi"]) == pytest.approx(
            (amp * s1, interval[0] * s1, interval[1] * s1), rel=1e-12)
        assert set(r) >= {"px_timing_err", "px_vlbi", "px_vlbi_err_plus", "px_vlbi_err_minus", "px_vlbi_err_used",
                          "px_gwb_spread", "px_gwb_spread_lo", "px_gwb_spread_hi", "spread_over_error",
                          "amplitude_equal_spread"}
        assert "delta_without" not in r and "limit_95_gls" not in r
    j = sens["joint"]
    assert j["pulsars"] == ["J0002+0002", "J0004+0004"] and j["draws"] == 200 and j["seed"] == 3
    for k in ("at_zero", "at_amplitude"):
        assert j[k]["p16"] < j[k]["median"] < j[k]["p84"] and 0 < j[k]["median_mc_error"] < j[k]["median"]
    assert j["at_amplitude"]["amplitude"] == amp
    text = "\n".join(lines)
    assert "Timing against VLBI parallaxes" in text and "astrometric sensitivity" in text
    assert "holds no timing parallax values" in text
    assert files == ["vlbi_parallax.png", "vlbi_parallax.pdf", "vlbi_sensitivity.png", "vlbi_sensitivity.pdf"]
    assert all((tmp_path / f).stat().st_size > 1000 for f in files)
    csv = (tmp_path / "vlbi_sensitivity.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("pulsar,px_timing_err,px_vlbi")
    # only pulsars without a value (a Feather release): no Δ section, the skipped rows in this one
    (tmp_path / "b").mkdir()
    with pytest.warns(UserWarning, match="skipped"):
        s2, lines2, files2 = vlbi_report(tmp_path / "b", no_value, table, source="v.csv", amplitude=amp,
                                         interval=interval, draws=50)
    assert s2["pulsars"] == {} and s2["joint"] is None and set(s2["sensitivity"]["pulsars"]) == {"J0002+0002",
                                                                                                 "J0004+0004"}
    assert not any("Timing against VLBI" in ln for ln in lines2)
    assert sum("J9999+9999" in ln for ln in lines2) == 1
    assert files2 == ["vlbi_sensitivity.png", "vlbi_sensitivity.pdf"]


def _sens_rows():
    # σ_T, σ_V [mas], s₁ [mas per unit A]: A_eq = √(σ_T² + σ_V²)/s₁ from 2.0e-14 to 4.2e-13
    return [{"pulsar": f"P{i}", "px_timing_err": st, "px_vlbi_err_used": sv, "px_gwb_spread_per_amplitude": s1}
            for i, (st, sv, s1) in enumerate(((0.10, 0.06, 1e12), (0.05, 0.035, 3e12), (0.20, 0.07, 5e11),
                                              (0.02, 0.03, 1.5e12)))]


def _brute_limit(d, var0, g, grid):
    """The 95 % quantile of the posterior (uniform prior on the grid's range) by the trapezoid rule."""
    ll = _brute_loglike(grid, d, var0, g)
    L = np.exp(ll - ll.max())
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (L[1:] + L[:-1]) * np.diff(grid))])
    return float(np.interp(0.95, cdf / cdf[-1], grid))


def test_expected_limit_against_brute_force():
    rows = _sens_rows()
    amp, draws, seed = 2e-13, 5, 11
    res, lim = expected_limits(rows, amplitude=amp, draws=draws, seed=seed, return_limits=True)
    var0 = np.array([r["px_timing_err"] ** 2 + r["px_vlbi_err_used"] ** 2 for r in rows])
    g = np.array([r["px_gwb_spread_per_amplitude"] ** 2 for r in rows])
    z = np.random.default_rng(seed).standard_normal((draws, len(rows)))     # the documented draws
    # a uniform grid on the prior's [0, 1e-11], h = 5e-18, against a likelihood that varies on
    # >= 2.0e-14 (the smallest A_eq): the trapezoid's relative error ~ (h/2e-14)² ~ 6e-8, and the
    # GL rule's own bound is below 1e-6 of the limit (asserted); 1e-6 holds both (measured
    # <= 8.4e-10), while a draw other than the documented one moves a limit by tens of %
    grid = np.linspace(0.0, 1e-11, 2_000_001)
    for key, A in (("at_zero", 0.0), ("at_amplitude", amp)):
        brute = np.array([_brute_limit(d, var0, g, grid) for d in z * np.sqrt(var0 + A**2 * g)])
        np.testing.assert_allclose(lim[key], brute, rtol=1e-6)
        assert res[key]["median"] == pytest.approx(np.median(brute), rel=1e-6)
        assert (res[key]["p16"], res[key]["p84"]) == pytest.approx(tuple(np.quantile(brute, [0.16, 0.84])), rel=1e-6)
        assert res[key]["upper_limit_error_max"] < 1e-6 * res[key]["median"]
    assert res["at_amplitude"]["median"] > res["at_zero"]["median"]      # a background widens the differences


def test_expected_limit_median_error_against_the_scatter_over_seeds():
    # the stated Monte-Carlo error of the median (order statistics) against the standard deviation
    # of the median over 24 seeds of 250 draws.  That standard deviation is itself known to ~15 %
    # (1/√(2·23)), and the order-statistic half-width at 250 draws runs ~20 % high (measured
    # ratio 1.21 at A = 0, 1.20 at A = 2e-13); [0.6, 1.8] holds both at ~3σ, while an error off by
    # the factor 2 of a 1/√T for 1/(2√T), or the 16–84 % range instead (~16×), fails
    rows = _sens_rows()
    res = [expected_limits(rows, amplitude=2e-13, draws=250, seed=s) for s in range(24)]
    for key in ("at_zero", "at_amplitude"):
        med = np.array([r[key]["median"] for r in res])
        err = np.array([r[key]["median_mc_error"] for r in res])
        ratio = err.mean() / med.std(ddof=1)
        assert 0.6 < ratio < 1.8, (key, ratio)


def test_feather_px_column_is_in_mas():
    # σ_T of a Feather release is in the PX column's unit: PINT's, s per mas.  The parallax delay
    # is (|r|² − (r·n)²) c / (2 d), r the Earth's position [lt-s], d = 1 kpc / PX[mas]; the column
    # against that shape has the scale 0.5 c / 1 kpc [s per mas per lt-s²].  Tolerance 1e-5: the
    # shape leaves out the observatory's offset from the geocentre (the column's match quality is
    # ~1e-5, measured scale offset 4e-7 here); another unit (μas, arcsec, rad) is off by >= 1e3
    from jaxtiming.io.feather import read_feather
    from jaxtiming.release.feather_columns import label_columns

    path = DATA / "NANOGrav_15yv1_feather" / "v1p1_de440_pint_bipm2019-J1853+1303.feather"
    if not path.is_file():
        pytest.skip(f"shared data not found at {path}")
    fp = read_feather(path)
    j = {lab.label: lab.index for lab in label_columns(fp)}["PX"]
    r = np.asarray(fp.planetssb, dtype=float)[:, 2, :3]               # the Earth (planetssb index 2)
    n = np.asarray(fp.pos_t, dtype=float)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    q = np.sum(r * r, axis=1) - np.sum(r * n, axis=1) ** 2
    col = np.asarray(fp.Mmat, dtype=float)[:, j]
    kpc_m = 3.0856775814913673e19
    assert float(col @ q / (q @ q)) == pytest.approx(0.5 * 299792458.0 / kpc_m, rel=1e-5)


# ----------------------------------------------------------------- (v) end to end

@pytest.mark.slow          # ~65 s on 2 loaded cores (load and predict three pulsars)
def test_run_impact_writes_the_vlbi_keys(tmp_path):
    from jaxtiming.impact.run import ImpactConfig, run_impact

    rel = DATA / "NANOGrav_9yv1"
    if not rel.is_dir():
        pytest.skip(f"shared data not found at {rel}")
    psrs = ("J0030+0451", "J1738+0333", "J2317+1439")
    cfg = ImpactConfig(array=str(rel), ephem="DE421", clock_dir=str(DATA / "clock"), realisations=0, n_bins=30,
                       pulsars=psrs, vlbi=str(DATA / "vlbi" / "vlbi_parallaxes.csv"))
    with pytest.warns(UserWarning, match=r"J1713\+0747: not in the release"):
        run_impact(cfg, tmp_path / "out", log=lambda *a: None)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    v = s["vlbi"]
    assert set(v["pulsars"]) == set(psrs)
    for r in v["pulsars"].values():
        assert set(r) >= {"px_timing", "px_timing_err", "px_vlbi", "px_vlbi_err_plus", "px_vlbi_err_minus",
                          "px_gwb_spread", "delta_without", "delta_with", "limit_95_wls", "limit_95_gls"}
        assert 0 < r["px_gwb_spread"] < r["px_timing_err"]
        assert abs(r["delta_with"]) <= abs(r["delta_without"])
    assert v["pulsars"]["J0030+0451"]["px_timing"] == pytest.approx(3.2862)     # the par file, as published
    assert set(v["joint"]) >= {"amplitudes", "log_likelihood", "upper_limit_95", "ng15_percentile"}
    assert len(v["skipped"]) == 14 and "J0437-4715" in v["skipped"]
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "Timing against VLBI parallaxes" in readme and "vlbi_parallax.png" in readme
    assert (tmp_path / "out" / "vlbi_parallaxes.csv").is_file() and (tmp_path / "out" / "vlbi_parallax.pdf").is_file()


@pytest.mark.slow          # ~55 s on 2 loaded cores (load and predict two 15-year Feather pulsars)
def test_run_impact_feather_writes_the_sensitivity_keys(tmp_path):
    from jaxtiming.impact.run import ImpactConfig, run_impact

    rel = DATA / "NANOGrav_15yv1_feather"
    if not rel.is_dir():
        pytest.skip(f"shared data not found at {rel}")
    psrs = ("J1738+0333", "J1910+1256")
    cfg = ImpactConfig(feather=(str(rel),), realisations=0, n_bins=30, pulsars=psrs,
                       vlbi=str(DATA / "vlbi" / "vlbi_parallaxes.csv"))
    with pytest.warns(UserWarning, match=r"15 VLBI row\(s\) skipped"):
        run_impact(cfg, tmp_path / "out", log=lambda *a: None)
    v = json.loads((tmp_path / "out" / "summary.json").read_text())["vlbi"]
    assert v["pulsars"] == {} and v["joint"] is None                  # no timing values in the files
    assert "J1853+1303" in v["skipped"] and not set(psrs) & set(v["skipped"])
    sens = v["sensitivity"]
    assert list(sens["pulsars"]) == list(psrs)
    for r in sens["pulsars"].values():
        assert r["px_vlbi_err_used"] == max(r["px_vlbi_err_plus"], r["px_vlbi_err_minus"])
        assert r["amplitude_equal_spread"] * r["px_gwb_spread_per_amplitude"] == pytest.approx(
            math.hypot(r["px_timing_err"], r["px_vlbi_err_used"]), rel=1e-12)
        assert 0.05 < r["px_timing_err"] < 1.0                         # mas: the release's PX errors are tenths
    j = sens["joint"]
    assert j["draws"] == 1000 and j["at_zero"]["p16"] < j["at_zero"]["median"] < j["at_zero"]["p84"]
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "holds no timing parallax values" in readme and "vlbi_sensitivity.png" in readme
    assert "Timing against VLBI parallaxes" not in readme
    assert (tmp_path / "out" / "vlbi_sensitivity.csv").is_file()


def test_bad_vlbi_file_is_refused_before_any_compute(tmp_path):
    from jaxtiming.errors import ParseError
    from jaxtiming.impact.run import ImpactConfig, run_impact

    bad = tmp_path / "v.csv"
    bad.write_text("psr,px_mas,px_err_plus_mas,px_err_minus_mas\nJ1,1.0,0.1,-0.1\n")
    cfg = ImpactConfig(array=str(tmp_path / "no-release"), realisations=0, vlbi=str(bad))
    with pytest.raises(ParseError, match=r"v\.csv:2: column px_err_minus_mas"):
        run_impact(cfg, tmp_path / "out", log=lambda *a: None)
