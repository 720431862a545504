"""`jaxtiming paper`: the quick run on the built-in pulsars and on the real data, its products,
and the pieces of the upper-limit machinery against closed forms."""

import json
import math

import numpy as np
import pytest

from conftest import DATA
from jaxtiming.fit import wls_fit


def test_limit_from_fraction_interpolates_and_flags():
    from jaxtiming.paper.compute import limit_from_fraction

    amps = [1e-14, 2e-14, 4e-14]
    val, ok = limit_from_fraction(amps, [0.5, 0.9, 1.0])
    # log-linear between 2e-14 (0.9) and 4e-14 (1.0): half way in log for 0.95
    assert ok and math.isclose(val, math.sqrt(2e-14 * 4e-14), rel_tol=1e-12)
    assert limit_from_fraction(amps, [0.1, 0.2, 0.94]) == (None, False)


def test_fraction_above_matches_gaussian_probability():
    """The Monte-Carlo fraction with Δ > 2 equals the exact Gaussian probability
    (predict.delta_exceedance_probability) within its binomial error (4σ)."""
    import jax.numpy as jnp

    from jaxtiming.paper.compute import fraction_above, vlbi_sigma
    from jaxtiming.paper.config import VLBI_PARALLAX
    from jaxtiming.predict import delta_exceedance_probability

    rng = np.random.default_rng(1)
    n = 200_000
    px_true, s, sig = 6.65, 0.2, 0.07
    off = s * rng.standard_normal((1, n))
    frac = fraction_above("J0437-4715", px_true, off, np.full((1, n), sig))[0]
    v = VLBI_PARALLAX["J0437-4715"][0]
    p = float(delta_exceedance_probability(v - px_true, jnp.asarray(s), vlbi_sigma("J0437-4715", px_true), sig))
    assert abs(frac - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_limit_implied_by_the_published_table_by_sampling():
    """The closed-form limit implied by the paper's own PX row against direct sampling: at that
    amplitude, 95% of 200 000 Gaussian draws of the fitted PX give Δ > 2 (binomial σ 0.05%,
    allow 4σ), and at 0.9 of it fewer than 95% do."""
    from jaxtiming.paper.compute import fraction_above, grid, limit_implied_by_published_table
    from jaxtiming.simulate.ellis2012 import published_table

    rng = np.random.default_rng(3)
    for name in ("J0437-4715", "J1713+0747"):
        lim, reached = limit_implied_by_published_table(name, grid((1e-15, 1e-11, 4001)))
        assert reached
        row = published_table(name)["PX"]
        pt, sf, sg = float(row["value"]), row["tempo2_error"] * row["digit"], row["gwb_error"] * row["digit"]
        tol = 4 * np.sqrt(0.95 * 0.05 / 2e5)
        for a, cmp in ((lim, lambda f: abs(f - 0.95) < tol), (0.9 * lim, lambda f: f < 0.95)):
            s = np.sqrt(sf**2 + (a / 1e-14) ** 2 * (sg**2 - sf**2))
            off = rng.normal(0.0, s, (1, 200_000))
            f = fraction_above(name, pt, off, np.full_like(off, sf))[0]
            assert cmp(f), (name, a, f)


def test_twenty_cm_subset():
    """The frequency-coverage switch's pulsar: only 20-cm TOAs, the left-out groups' JUMPs gone,
    every other fitted parameter (XDOT included) kept; None where every TOA is at 20 cm."""
    from jaxtiming.paper.compute import twenty_cm, with_extra_fit
    from jaxtiming.simulate.builtin import builtin_pulsar

    p = with_extra_fit(builtin_pulsar("J1713+0747"), ("XDOT",))
    sub = twenty_cm(p)
    f = np.asarray(sub.tim.freq_mhz)
    assert np.all((f > 1000) & (f < 2000)) and len(sub.toas) < len(p.toas)
    groups = {fl["f"] for fl in sub.tim.flags}
    assert not any(g.startswith(("10CM", "50CM")) for g in groups)
    dropped = [n for n in p.fit_names if n not in sub.fit_names]
    assert dropped and all(n.startswith("JUMP") for n in dropped)
    assert "XDOT" in sub.fit_names and len(sub.fit_names) == len(p.fit_names) - len(dropped)
    assert twenty_cm(builtin_pulsar("J0437-4715")) is None


def test_common_random_option_reaches_the_sweeps():
    """``paper --common-random`` (PaperConfig.common_random) runs each sweep with common random
    numbers: one accumulation of the sources for all amplitudes (``timing.source_passes``), the
    offsets linear in the amplitude without white noise; by default one per amplitude."""
    from jaxtiming.paper import compute as C
    from jaxtiming.paper.config import PaperConfig
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J1713+0747")
    kw = dict(amplitudes=(1e-14, 3e-14, 1e-13), realisations=100)
    crn = C.run_sweep(psr, PaperConfig.quick(common_random=True), white=False, **kw)
    assert crn["timing"]["source_passes"] == 1
    np.testing.assert_allclose(crn["offset"][2], 10.0 * crn["offset"][0], rtol=1e-12)
    assert C.run_sweep(psr, PaperConfig.quick(), **kw)["timing"]["source_passes"] == 3


def test_jump_regrouping():
    """The JUMP-structure switches: one indicator column per -f group reproduces the model's own
    JUMP columns (the prediction of every timing parameter to 1e-3: the model's JUMP column is
    the derivative of the full timing model, 1 − O(v/c) with the Earth's and the binary's
    Doppler factors, |col| − 1 up to 3.5e-5 here, which the F0/F1 columns amplify; an indicator
    column is what Tempo2 and PINT use); merging every group into
    one equals the fit without JUMPs (the model's design matrix with them left out); the
    instrument map refuses an unknown group by name."""
    import jax.numpy as jnp

    from jaxtiming.errors import JaxtimingError
    from jaxtiming.gwb.spectra import as_spectrum
    from jaxtiming.paper import compute as C
    from jaxtiming.paper.config import JUMP_STRUCTURES
    from jaxtiming.predict import predict
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J1713+0747")
    A, band = [1e-14], (1e-9, 1e-7)
    base = C.predicted(psr, A, band=band)
    ref = {n: float(v) for n, v in zip(psr.fit_names, np.asarray(base["ratio"][0])) if not n.startswith("JUMP")}
    same = C.regrouped_ratios(psr, C.group_masks(psr, lambda g: g), A, band)
    assert same.keys() == ref.keys()
    assert max(abs(same[k] / ref[k] - 1) for k in ref) < 1e-3
    # one label for every TOA: the largest (only) mask is held fixed -> no JUMP columns
    M, names = C.regrouped_jumps(psr, C.group_masks(psr, lambda g: "all"))
    assert not any(n.startswith("JUMP") for n in names)
    nj = psr.with_fit([n for n in psr.fit_names if not n.startswith("JUMP")])
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    direct = predict(jnp.asarray(nj.design_matrix()), psr.sigma_s, t, A, spectrum=as_spectrum("powerlaw"), band=band)
    merged = C.regrouped_ratios(psr, C.group_masks(psr, lambda g: "all"), A, band)
    assert max(abs(merged[k] / float(v) - 1) for k, v in zip(nj.fit_names, np.asarray(direct["ratio"][0]))) < 1e-9
    # merging changes the fit: fewer JUMPs, other ratios
    inst = C.group_masks(psr, JUMP_STRUCTURES["one per instrument"])
    assert 1 < len(inst) < len(C.group_masks(psr, lambda g: g))
    with pytest.raises(JaxtimingError, match="MULTI_XYZ"):
        JUMP_STRUCTURES["one per instrument"]("MULTI_XYZ")


def test_jump_structure_inference_scores():
    """The inference's score is the rms of ln(ours/published) over the binary and DM rows
    (computed here by hand from the published Table 2), the astrometric rows do not enter it,
    and the structure with the lowest score is adopted."""
    from jaxtiming.paper import compute as C
    from jaxtiming.simulate.ellis2012 import published_table

    tab = published_table("J1713+0747")
    rows = ("DM", "PB", "PBDOT", "T0", "A1", "OM", "KOM", "KIN", "M2", "ECC")   # no OMDOT in Table 2
    pub = {p: float(tab[p]["ratio"]) for p in rows + C.ASTROMETRIC}
    good = {p: 1.1 * v for p, v in pub.items()}
    bad = {**{p: 2.0 * v for p, v in pub.items()}, "PMRA": pub["PMRA"]}
    out = C.infer_jump_structure("J1713+0747", {"a": bad, "b": good})
    assert out["adopted"] == "b"
    assert out["scores"]["b"] == pytest.approx(math.log(1.1), rel=1e-12)
    assert out["scores"]["a"] == pytest.approx(math.log(2.0), rel=1e-12)
    assert set(out["rows"]) == set(rows)
    # the astrometric rows do not move the score
    moved = {**good, **{p: 100 * pub[p] for p in C.ASTROMETRIC}}
    assert C.infer_jump_structure("J1713+0747", {"b": moved})["scores"]["b"] == out["scores"]["b"]


def test_inferred_jump_structures_of_the_built_in_pulsars():
    """The structure inferred for each built-in pulsar (exact prediction at A = 1e-14) and the
    test the inference leaves out: that structure's astrometric rows within a factor 2 of the
    published ratios (exact prediction: no Monte-Carlo error)."""
    from jaxtiming.paper import compute as C
    from jaxtiming.simulate.builtin import builtin_pulsar
    from jaxtiming.simulate.ellis2012 import published_table

    for name, want in (("J0437-4715", "one per -f group"), ("J1713+0747", "none")):
        psr = builtin_pulsar(name)
        ratios = C.jump_structure_ratios(psr, 1e-14, (1e-9, 1e-7))
        assert set(ratios) == {"one per -f group", "none", "one per instrument", "one per instrument and band",
                               "one per receiver and instrument"}
        inf = C.infer_jump_structure(name, ratios)
        assert inf["adopted"] == want, inf["scores"]
        fitted = C.with_jump_structure(psr, want)
        pr = dict(zip(fitted.fit_names, np.asarray(C.predicted(fitted, [1e-14], band=(1e-9, 1e-7))["ratio"][0])))
        tab = published_table(name)
        for p in C.ASTROMETRIC:
            assert 0.5 <= pr[p] / tab[p]["ratio"] <= 2.0, (name, p, pr[p])
            # the regrouped prediction the inference used is the fitted pulsar's (1e-3: the
            # model's JUMP columns are 1 − O(v/c), see test_jump_regrouping)
            assert ratios[want][p] == pytest.approx(pr[p], rel=1e-3)
    # a merged structure fitted through Pulsar.with_jumps predicts what the regrouping did
    merged = C.with_jump_structure(psr, "one per instrument")
    assert sum(n.startswith("JUMP") for n in merged.fit_names) == len(C.structure_masks(psr, "one per instrument")) - 1
    pm = dict(zip(merged.fit_names, np.asarray(C.predicted(merged, [1e-14], band=(1e-9, 1e-7))["ratio"][0])))
    for p, v in ratios["one per instrument"].items():
        assert v == pytest.approx(pm[p], rel=1e-3), p


def test_jumps_option_is_checked():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.paper.config import PaperConfig

    PaperConfig(jumps="none").validate()
    with pytest.raises(JaxtimingError, match="one per instrument"):
        PaperConfig.quick(jumps="per backend").validate()


@pytest.mark.skipif(not DATA.is_dir(), reason="needs ../shared/data")
def test_own_par_jumps_of_the_real_sets():
    """The data sets' own par-file JUMPs on the real TOAs: J0437-4715's IPTA DR2 par jumps each of
    the 13 legacy -f groups (the default structure); J1713+0747's DR1E par jumps the legacy
    groups and, by -B, the later 20- and 50-cm TOAs (the 10-cm TOAs are the reference)."""
    from jaxtiming.paper import compute as C

    psr, _ = C.load_real("J0437-4715", DATA)
    own = C.own_jump_masks("J0437-4715", DATA, psr)
    groups = C.group_masks(psr, lambda g: g)
    assert sorted(int(m.sum()) for m in own.values()) == sorted(int(m.sum()) for m in groups.values())
    psr, _ = C.load_real("J1713+0747", DATA)
    own = C.own_jump_masks("J1713+0747", DATA, psr)
    cover = np.logical_or.reduce(list(own.values()))
    f = np.array([fl["f"] for fl in psr.tim.flags])
    assert set(f[~cover]) == {"10CM_PDFB1", "10CM_PDFB2", "10CM_WBCORR"}
    assert len(own) == 9
    assert C.own_jump_masks("J1713+0747", DATA / "no-such-dir", psr) is None
    # the EFAC switch (4 reweighted linearised fits): in an independent, iterated fit with those
    # factors every group's post-fit mean (r/σ)² is 1 within 10% (the fit absorbs part of each
    # group's residual: a group's χ²/N is 1 − O(npar/N) at convergence)
    fac = C.efac_factors(psr)
    q = C.with_error_factors(psr, fac)
    assert fac["H-OH_fptm"] > 2
    r = wls_fit(q, iterations=2).postfit_residuals_s
    s = np.asarray(q.sigma_s)
    for g in set(f):
        m = f == g
        if m.sum() >= 3:
            assert abs(np.mean((r[m] / s[m]) ** 2) - 1) < 0.1, g


def test_vlbi_error_side():
    from jaxtiming.paper.compute import vlbi_sigma

    assert vlbi_sigma("J1713+0747", 0.94) == 0.05     # timing value below the VLBI one: lower error
    assert vlbi_sigma("J1713+0747", 0.99) == 0.06


def test_moments_of_gaussian_and_skewed_samples():
    from jaxtiming.paper.compute import moments

    rng = np.random.default_rng(2)
    x = rng.standard_normal((40_000, 2))
    x[:, 1] = rng.exponential(size=40_000)          # skewness 2, excess kurtosis 6
    sk, ku, se_s, se_k = moments(x)
    assert abs(sk[0]) < 4 * se_s and abs(ku[0]) < 4 * se_k
    assert abs(sk[1] - 2.0) < 0.2 and abs(ku[1] - 6.0) < 1.5


def test_broken_shape_spectrum_string():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.gwb.spectra import as_spectrum, broken_powerlaw

    s = as_spectrum("broken:1e-08,-2")
    f = np.array([5e-9, 2e-8, 5e-8])
    assert np.allclose(np.asarray(s.hc(f, 1e-14)), np.asarray(broken_powerlaw(f, 1e-14, 1e-8, -2.0)), rtol=1e-14)
    with pytest.raises(JaxtimingError, match="broken"):
        as_spectrum("broken:1e-8,-2,1,2,3")


@pytest.fixture(scope="module")
def quick_builtin(tmp_path_factory):
    from jaxtiming.cli import main

    # one process: the two pulsars' parts beside each other (the default with two cores) would
    # compile their shared programs twice; test_quick_rerun_reuses_stored_sweeps runs that way
    out = tmp_path_factory.mktemp("paper")
    args = ["paper", "--quick", "--workers", "1", "-o", str(out)]
    if DATA.is_dir():
        args += ["--switch-data", str(DATA)]
    assert main(args) == 0
    return out


def test_quick_report_products(quick_builtin):
    from jaxtiming.simulate.ellis2012 import published_error

    out = quick_builtin
    s = json.loads((out / "summary.json").read_text())
    for psr in ("J0437-4715", "J1713+0747"):
        t = s["tables"][psr]
        for p in ("RAJ", "DECJ", "PMRA", "PMDEC", "PX", "DM", "F0", "F1", "PB", "PBDOT", "T0", "A1", "XDOT",
                  "OM", "KOM", "KIN", "M2", "ECC"):
            row = t[p]
            assert row["formal_error"] > 0 and row["gwb_error"] > 0
            if p in ("RAJ", "DECJ", "PMRA", "PMDEC", "PX"):
                # against the paper's own Tempo2 errors (Table 1/2): the built-in schedule has the
                # paper's TOA count, span and rms, and an astrometric error is set by those and
                # the sky geometry, so ours is within a factor 2 of the published one
                assert 0.5 <= row["formal_error"] / published_error(psr, p) <= 2, (psr, p)
            # white noise is on: the spread can only exceed the formal error (MC error at 200 draws: 5%·4)
            assert row["ratio"] > 0.8
            assert row["published_ratio"] > 0
            ex = row["explained"]
            assert ex is not None and ex["data_set"] == "built-in", (psr, p)    # no row without a verdict
            if row["within_factor_2"]:
                assert ex["verdict"] == "within a factor 2"
            elif ex["verdict"] == "switch found":
                assert not ex["switch"].startswith("sampling:")               # on the row's own TOAs
                assert 0.5 <= ex["value_with_switch"] / row["published_ratio"] <= 2
                assert row["switches_tried"][ex["switch"]] == ex["value_with_switch"]
            else:
                assert ex["verdict"] == "no single switch found" and row["switches_tried"]
                assert all(not 0.5 <= v / row["published_ratio"] <= 2 for k, v in row["switches_tried"].items()
                           if not k.startswith("sampling:"))
        for key in ("powerlaw", "broken:svc08"):
            e = s["upper_limits"][key][psr]
            assert set(e) >= {"scaled", "unscaled", "published", "reached_scaled", "reached_unscaled"}
            for conv in ("scaled", "unscaled"):
                assert (e[conv] is None) == (not e[f"reached_{conv}"])
    assert s["upper_limits"]["powerlaw"]["J0437-4715"]["published"] == 0.91e-13
    for psr in ("J0437-4715", "J1713+0747"):
        assert s["upper_limits"]["powerlaw"][psr]["implied_by_published_table"] > 0
    sw = s["tables"]["J1713+0747"]["_switches"]
    # the fitted JUMP structure is the best-scoring one; the others are switches, to XDOT's fit too
    for psr in ("J0437-4715", "J1713+0747"):
        js = s["jump_structure"][psr]
        assert js["chosen_by"] == "inferred" and js["adopted"] == min(js["scores"], key=js["scores"].get)
        others = [k for k in js["scores"] if k != js["adopted"]]
        assert len(others) == 4
        for k in others:
            assert "PMRA" in s["tables"][psr]["_switches"][f"JUMPs: {k}"]
    # the built-in J1713+0747 has 10/50-cm groups: the coverage switch applies, to XDOT's fit too
    for key in ("frequency coverage: 20-cm TOAs only (the paper's Sect. 2)", "JUMPs: one per -f group"):
        assert "PMRA" in sw[key] and "XDOT" in sw[key]
    if DATA.is_dir():
        assert "XDOT" in sw["sampling: the real TOAs, JUMPs: one per -f group"]
    for psr in ("J0437-4715", "J1713+0747"):
        g = s["upper_limits"]["powerlaw"][psr]["predicted_gradient"]
        # more TOAs on the same schedule can only tighten the limit; a more negative alpha at
        # fixed A (h_c at 1/yr) puts more power below 1/yr, so the limit falls as alpha falls
        assert g["limit"] > 0 and g["dlnA_dln_n"] < 0 and g["dlnA_dalpha"] > 0
    for k in range(1, 8):
        assert any(f.startswith(f"fig{k}_") and f.endswith(".png") for f in s["figures"])
        assert any(f.startswith(f"fig{k}_") and f.endswith(".pdf") for f in s["figures"])
    for f in s["figures"]:
        assert (out / f).stat().st_size > 1000
    assert s["timing_s"]["total"] > 0
    assert s["config"]["sources"] > 0 and s["config"]["generator"] == "planewave"
    for stem in ("table1_J0437-4715", "table2_J1713+0747"):
        for ext in ("md", "tex", "csv"):
            assert (out / f"{stem}.{ext}").stat().st_size > 200
    assert "implied by the paper's Table 1/2 rows" in (out / "table3_limits.md").read_text()
    readme = (out / "README.md").read_text()
    for psr in ("J0437-4715", "J1713+0747"):       # every unexplained row lists its switches in the README
        for p, row in s["tables"][psr].items():
            if not p.startswith("_") and row["explained"]["verdict"] == "no single switch found":
                line = next(ln for ln in readme.splitlines()
                            if ln.startswith(f"  * {p} (ours {row['ratio']:.3g}, paper {row['published_ratio']:g})"))
                assert "no single switch found; switches tried:" in line
                assert all(k in line for k in row["switches_tried"])
    assert "Table 3" in readme and "sampling argument" in readme and "√2" in readme


@pytest.mark.slow
def test_quick_rerun_reuses_stored_sweeps(quick_builtin, capsys):
    """A rerun reuses every stored sweep, here with two workers (the second pulsar's part in a
    process of its own, as `paper --quick` runs on two or more cores), and gives the same table."""
    from jaxtiming.cli import main

    before = json.loads((quick_builtin / "summary.json").read_text())
    assert main(["paper", "--quick", "--workers", "2", "-o", str(quick_builtin)] +
                (["--switch-data", str(DATA)] if DATA.is_dir() else [])) == 0
    log = capsys.readouterr().out
    # every sweep line ("  PSR label: 1.2 s" on a first run) now says "reused"
    sweep_lines = [ln for ln in log.splitlines() if ln.startswith("  J")]
    assert sweep_lines and all(ln.endswith(": reused") for ln in sweep_lines), sweep_lines
    after = json.loads((quick_builtin / "summary.json").read_text())
    assert after["tables"]["J0437-4715"]["PX"]["ratio"] == before["tables"]["J0437-4715"]["PX"]["ratio"]


@pytest.mark.skipif(not DATA.is_dir(), reason="shared data not available")
@pytest.mark.slow
def test_quick_on_real_data(tmp_path):
    """`--data` runs the same analysis on the paper's real TOAs (the JUMP structures inferred
    there too); the astrometric rows come out within a factor 2 of the published ratios (the
    nearest edge is J1713+0747's RAJ at 0.66 in the exact prediction; a Monte-Carlo error of 5%
    at 200 realisations cannot move a ratio that far)."""
    from jaxtiming.cli import main

    assert main(["paper", "--quick", "--data", str(DATA), "-o", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["mode"] == "data"
    assert s["jump_structure"]["J1713+0747"]["adopted"] == "none"
    for psr in ("J0437-4715", "J1713+0747"):
        for p in ("RAJ", "DECJ", "PMRA", "PMDEC", "PX"):
            row = s["tables"][psr][p]
            assert 0.5 <= row["ratio"] / row["published_ratio"] <= 2.0, (psr, p, row["ratio"])


def test_paper_data_dir_without_files_is_one_line_error(tmp_path, capsys):
    from jaxtiming.cli import main

    assert main(["paper", "--quick", "--data", str(tmp_path), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no TOAs for J0437-4715" in err and "\n" not in err


def test_quick_compiles_at_llvm_o0_only_before_the_backend_starts(tmp_path, monkeypatch):
    """`paper --quick` asks XLA for -O0 (compile-bound) when it starts the backend itself (a new
    process); in a process whose backend already runs (this one) XLA_FLAGS is left alone."""
    import os
    import subprocess
    import sys

    import jax.numpy as jnp

    import jaxtiming.paper as P
    from jaxtiming.cli import QUICK_XLA_FLAG, main

    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    for opts, want in ((["--quick"], QUICK_XLA_FLAG), ([], "")):      # the full run keeps -O2
        code = ("import os, jaxtiming.paper as P, jaxtiming.cli as c\n"
                "P.run_paper = lambda *a, **k: print('FLAGS=' + os.environ.get('XLA_FLAGS', ''))\n"
                f"c.main(['paper', *{opts!r}, '-o', {str(tmp_path / 'a')!r}])\n")
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.strip() == f"FLAGS={want}"
    jnp.ones(1).block_until_ready()                    # this process's backend is running
    monkeypatch.setattr(P, "run_paper", lambda *a, **k: None)
    before = os.environ.get("XLA_FLAGS")
    assert main(["paper", "--quick", "-o", str(tmp_path / "c")]) == 0
    assert os.environ.get("XLA_FLAGS") == before


def test_stored_sweep_key_tells_jump_structures_apart():
    """Two JUMP structures with the same parameter names (JUMPn) but other TOAs get other store
    keys, so a rerun into the same directory never reuses the other structure's sweeps."""
    from jaxtiming.paper.run import _psr_key
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J1713+0747")
    n = len(psr.toas)
    first, second = np.arange(n) < n // 3, np.arange(n) >= 2 * n // 3
    a, b = psr.with_jumps({"x": first}), psr.with_jumps({"x": second})
    assert a.fit_names == b.fit_names
    assert _psr_key(a) != _psr_key(b) and _psr_key(a) == _psr_key(psr.with_jumps({"y": first}))


def test_implied_limit_is_the_closed_form_root():
    """Table 3's "implied by the paper's Table 1/2 rows": the report's grid-and-interpolate limit
    equals the closed-form root of docs/paper.md — P(Δ > 2) = ½ erfc((c − μ)/(√2 s)) +
    ½ erfc((c + μ)/(√2 s)) = 0.95 solved for s by scipy's brentq, then A = A_t √((s² − σ_f²)/(σ_g² −
    σ_f²)) — from the published PX rows alone, to 1e-5 relative (the grid's 4001 points in ln A
    interpolate the crossing to ~1e-6).  J0437-4715 ≈ 4.0e-14, J1713+0747 ≈ 2.25e-13."""
    import math

    from scipy.optimize import brentq
    from scipy.special import erfc

    from jaxtiming.paper import compute as C
    from jaxtiming.paper.config import VLBI_PARALLAX
    from jaxtiming.simulate.ellis2012 import published_table

    expected = {"J0437-4715": (3.9e-14, 4.1e-14), "J1713+0747": (2.2e-13, 2.3e-13)}
    for name, (lo, hi) in expected.items():
        row = published_table(name)["PX"]
        pt, sf, sg = float(row["value"]), row["tempo2_error"] * row["digit"], row["gwb_error"] * row["digit"]
        v, up, down = VLBI_PARALLAX[name]
        mu, c = v - pt, 2 * ((up if pt > v else down) + sf)

        def p95(s):
            return 0.5 * erfc((c - mu) / (math.sqrt(2) * s)) + 0.5 * erfc((c + mu) / (math.sqrt(2) * s)) - 0.95

        ss = np.geomspace(sf, 1e3 * sf, 4000)
        i = int(np.argmax([p95(s) >= 0 for s in ss]))          # the first crossing above s(0) = σ_f
        s95 = brentq(p95, ss[i - 1], ss[i], xtol=1e-15)
        closed = 1e-14 * math.sqrt((s95**2 - sf**2) / (sg**2 - sf**2))
        ours, reached = C.limit_implied_by_published_table(name, C.grid((1e-15, 1e-11, 4001)))
        assert reached and abs(ours / closed - 1) < 1e-5, (name, ours, closed)
        assert lo < closed < hi, (name, closed)


def test_figure1_binary_panel_is_physically_bounded():
    """Figure 1, bottom right: the GW-induced offsets of the whole binary block applied together.
    The bound: the fitted model's change is the W-orthogonal projection of the injected residual
    (GWB + white) onto the design matrix's columns, a contraction in the weighted norm, and the
    binary block's share is (nearly) the projection onto its own columns — so its weighted rms
    cannot exceed the injected residual's.  The earlier panel (PBDOT, OM, OMDOT and T0 alone, each
    degenerate with the others at e ≈ 2e-5) breaks that bound by orders of magnitude."""
    import jaxtiming as jt
    from jaxtiming.paper import compute as C
    from jaxtiming.paper.figures import fig1_panels

    psr = jt.builtin_pulsar("J0437-4715")
    M = C.design(psr)
    p = fig1_panels(psr, M, seed=1, sources=1000, band=(1e-9, 1e-7))
    w = np.asarray(psr.sigma_s) ** -2.0

    def wrms(x):
        return float(np.sqrt(np.sum(w * (x - np.sum(w * x) / np.sum(w)) ** 2) / np.sum(w)))

    bound = wrms(p["gwb"] + p["white"])
    assert wrms(p["binary"] - p["white"]) <= bound
    names = list(psr.fit_names)
    fac = jt.wls_factor(M, psr.sigma_s)
    dp = np.asarray(jt.wls_apply(fac, p["white"] + p["gwb"])[0])
    idx = [names.index(k) for k in ("PBDOT", "OM", "OMDOT", "T0")]
    old = -M[:, idx] @ dp[idx]
    assert wrms(old) > 10 * bound
