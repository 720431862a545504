"""``jaxtiming inject --array``: a simulated release (par + tim per pulsar and realisation, an
enterprise noise dictionary, injection.json), checked on a small synthetic release.

What is checked against something independent of the writer: the dictionary read back by
:func:`jaxtiming.noise.noise_from_json` gives the noise model it was written from; the written
TOAs, read back by the tim reader, keep the input's uncertainties, flags, frequencies and sites
bit for bit, and are shifted by the background the array sweep injects (its own kernel,
:func:`build_array_kernel` with the WLS fit) plus noise whose χ² against the release noise model's
covariance is that of N standard normals.
"""

import dataclasses
import json

import numpy as np
import pytest

from jaxtiming.cli import main

#: round trip of the dictionary: log10 and 10** of float64 and the µs ↔ s scalings lose a few ulp
#: (relative ~1e-15); 1e-12 is the brief's bound and 1000× that
ROUND_TRIP_RTOL = 1e-12
#: the TOA shift read back from a tim file: the MJD fraction is float64 (2⁻⁵³ day ≈ 1e-11 s) and
#: is written exactly (io.tim.write_tim); the shifted fraction is rounded once when it is formed
SHIFT_ATOL_S = 2e-11


def _spec(flag_values, *, ecorr=True):
    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm

    white = []
    for i, v in enumerate(flag_values):
        white += [WhiteTerm("T2EFAC", "f", v, 1.1 + 0.1 * i, f"t:{i}"),
                  WhiteTerm("T2EQUAD", "f", v, 0.3 + 0.2 * i, f"t:{i}"),
                  WhiteTerm("TNEQ", "f", v, -6.5 - 0.3 * i, f"t:{i}")]
        if ecorr:
            white.append(WhiteTerm("ECORR", "f", v, 0.7 + 0.5 * i, f"t:{i}"))
    white.append(WhiteTerm("TNEF", "f", flag_values[0], 1.3, "t:tnef"))          # combined into one efac
    return NoiseSpec(white=tuple(white), red=PowerLaw(-14.2, 3.7, 30, "t:red"), dm=PowerLaw(-13.1, 2.2, 30, "t:dm"),
                     source="test")


def _bind(spec, n=240, seed=1):
    from jaxtiming.noise import build_noise_model

    rng = np.random.default_rng(seed)
    ep = np.sort(rng.uniform(0, 3e8, n // 4))
    t = np.repeat(ep, 4) + np.tile([0.0, 0.2, 30.0, 30.4], len(ep))    # two backends × two TOAs within 1 s
    flags = tuple({"f": ("A_1400" if j % 4 < 2 else "B_820"), "be": "X"} for j in range(n))
    freq = np.where(np.arange(n) % 4 < 2, 1400.0, 820.0)
    sig = rng.uniform(0.2e-6, 2e-6, n)
    return build_noise_model(spec, t_s=t, sigma_s=sig, flags=flags, freq_mhz=freq, psr="JTEST"), flags


def test_noise_dictionary_round_trip():
    """noise_from_json(written dictionary) rebuilds the same σ, ECORR epochs and weights, and
    Fourier prior (red and DM) to 1e-12, with enterprise's key names."""
    from jaxtiming.io.noise_dict import noise_dictionary, noise_json_text
    from jaxtiming.noise import build_noise_model, noise_from_json

    spec = _spec(["A_1400", "B_820"])
    model, flags = _bind(spec)
    d, flag = noise_dictionary("JTEST", model, spec, flags)
    assert flag == "f"
    assert set(d) == {f"JTEST_{b}_{k}" for b in ("A_1400", "B_820")
                      for k in ("efac", "log10_t2equad", "log10_tnequad", "log10_ecorr")} | {
        "JTEST_red_noise_log10_A", "JTEST_red_noise_gamma", "JTEST_dm_gp_log10_A", "JTEST_dm_gp_gamma"}
    # the independent values: efac = T2EFAC·TNEF (1.1·1.3), EQUAD 0.3 µs in log10 s, TNEQ as given
    assert d["JTEST_A_1400_efac"] == pytest.approx(1.1 * 1.3, rel=1e-15)
    assert d["JTEST_A_1400_log10_t2equad"] == pytest.approx(np.log10(0.3e-6), rel=1e-15)
    assert d["JTEST_B_820_log10_tnequad"] == pytest.approx(-6.8, rel=1e-15)
    assert d["JTEST_B_820_log10_ecorr"] == pytest.approx(np.log10(1.2e-6), rel=1e-15)
    back_spec = noise_from_json(json.loads(noise_json_text(d)), "JTEST", gw=False)
    t, sig = model.t_s, model.sigma_raw_s
    back = build_noise_model(back_spec, t_s=t, sigma_s=sig, flags=flags, freq_mhz=np.where(np.arange(len(t)) % 4 < 2,
                             1400.0, 820.0), psr="JTEST")
    np.testing.assert_allclose(back.sigma_s(), model.sigma_s(), rtol=ROUND_TRIP_RTOL, atol=0)
    (e0, j0), (e1, j1) = model.ecorr(), back.ecorr()
    assert len(j0) == len(t) // 2 and np.array_equal(e0, e1)          # every pair of TOAs is one epoch
    np.testing.assert_allclose(j1, j0, rtol=ROUND_TRIP_RTOL, atol=0)
    assert back.blocks == model.blocks
    np.testing.assert_allclose(back.phi_s2, model.phi_s2, rtol=ROUND_TRIP_RTOL, atol=0)
    np.testing.assert_array_equal(back.F, model.F)


def test_noise_dictionary_refuses_what_it_cannot_write():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.gwb.spectra import gw_entries
    from jaxtiming.io.noise_dict import noise_dictionary
    from jaxtiming.noise import WhiteTerm

    spec = _spec(["A_1400", "B_820"], ecorr=False)
    model, flags = _bind(spec)
    mixed = spec.replace(white=spec.white + (WhiteTerm("T2EFAC", "be", "X", 1.2, "t:be"),))
    with pytest.raises(JaxtimingError, match="several tim flags"):
        noise_dictionary("JTEST", model, mixed, flags)
    with pytest.raises(JaxtimingError, match="have no -f flag"):
        noise_dictionary("JTEST", model, spec, tuple({} if i == 3 else f for i, f in enumerate(flags)))
    # one backend whose TOAs have different EFACs (an EFAC keyed on another value of the flag)
    uneven = dataclasses.replace(model, efac=np.where(np.arange(model.ntoa) == 0, 2.0, model.efac))
    with pytest.raises(JaxtimingError, match="EFAC of the TOAs of -f A_1400 differ"):
        noise_dictionary("JTEST", uneven, spec, flags)
    assert gw_entries("ng15", 2.4e-15) == {"gw_log10_A": pytest.approx(np.log10(2.4e-15)),
                                           "gw_gamma": pytest.approx(13.0 / 3.0)}
    assert gw_entries("red:3.5", 1e-15)["gw_gamma"] == 3.5
    assert gw_entries("broken:svc08", 1e-15) == {}


def test_inject_array_residuals_is_the_sweeps_background():
    """The public array injection equals the background of the array sweep's own kernel (WLS
    fit set up, same seed): the shared random streams do not depend on the fit."""
    from jaxtiming.montecarlo import SweepConfig, inject_array_residuals
    from jaxtiming.montecarlo._array import build_array_kernel, injected_residuals
    from jaxtiming.simulate.synthetic import synthetic_array

    ps = synthetic_array(2, span_yr=(2.0, 3.0), cadence_days=60.0)
    # 51 realisations: two random-number blocks of 50
    cfg = SweepConfig(amplitudes=(1e-14,), realisations=51, sources=20, seed=5, path="direct")
    got, info = inject_array_residuals(ps, cfg)
    kern, kinfo = build_array_kernel(ps, cfg.resolved())
    want = injected_residuals(kern, cfg.resolved())                       # (R, P, N_max)
    assert info["ref_mjd"] == kinfo["ref_mjd"] and info["default_distance"] == ()
    for i, p in enumerate(ps):
        assert got[i].shape == (51, len(p.toas))
        np.testing.assert_allclose(got[i], want[:, i, :len(p.toas)], rtol=1e-12, atol=1e-22)
        assert np.all(np.abs(got[i].mean(axis=1)) < 1e-12 * np.abs(got[i]).max())   # mean removed


def test_inject_array_residuals_needs_a_distance():
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.montecarlo import SweepConfig, inject_array_residuals
    from jaxtiming.simulate.synthetic import synthetic_array

    ps = synthetic_array(2, span_yr=4.0, cadence_days=60.0)
    p0 = dataclasses.replace(ps[0], params={**ps[0].params, "PX": 0.0})
    cfg = SweepConfig(amplitudes=(1e-14,), realisations=1, sources=50)
    with pytest.raises(JaxtimingError, match=f"{p0.name}: the pulsar term needs a distance"):
        inject_array_residuals([p0, ps[1]], cfg)
    _, info = inject_array_residuals([p0, ps[1]], cfg, default_distance_kpc=1.0)
    assert info["default_distance"] == (p0.name,) and info["distance_m"][0] == pytest.approx(3.0856775814913673e19)


# --------------------------------------------------------------------------------- the command

NOISE_TXT = """efac-A_1400 1.2
efac-B_820 0.9
equad-A_1400 -6.5
equad-B_820 -6.8
jitter_q-A_1400 -6.3
RN-Amplitude -13.5
RN-spectral-index 3.0
"""


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """Two synthetic pulsars as a NANOGrav-style release (par, tim with -f backends, noise.txt)."""
    from .synthetic_release import write_release

    return write_release(tmp_path_factory.mktemp("release"), NOISE_TXT)


@pytest.fixture(scope="module")
def injected(release, tmp_path_factory):
    out = tmp_path_factory.mktemp("inj") / "out"
    args = ["inject", "--array", str(release), "-o", str(out), "--realisations", "2", "--seed", "7",
            "--sources", "50", "--amplitude", "3e-14"]
    assert main(args) == 0
    return out


def test_inject_array_writes_the_release(release, injected):
    import warnings

    from jaxtiming.io.tim import read_tim
    from jaxtiming.montecarlo import SweepConfig
    from jaxtiming.montecarlo._array import build_array_kernel, injected_residuals
    from jaxtiming.noise import noise_from_json, noise_model_for
    from jaxtiming.release import load_array

    info = json.loads((injected / "injection.json").read_text())
    assert info["seed"] == 7 and info["realisations"] == 2 and "jax" in info["versions"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        members = load_array(release)
    names = [m.name for m in members]
    assert sorted(info["pulsars"]) == sorted(names)
    assert sorted(p.name for p in injected.iterdir()) == ["injection.json", "noise.json", "real_0000", "real_0001"]
    # the background the array sweep injects for these pulsars (its own WLS kernel)
    cfg = SweepConfig(amplitudes=(3e-14,), realisations=2, sources=50, seed=7, spectrum="ng15",
                      path="direct").resolved()
    kern, _ = build_array_kernel([m.psr for m in members], cfg)
    gw = injected_residuals(kern, cfg)
    nd = json.loads((injected / "noise.json").read_text())
    assert nd["gw_log10_A"] == pytest.approx(np.log10(3e-14)) and nd["gw_gamma"] == pytest.approx(13 / 3)
    chi2, n_all = 0.0, 0
    for i, m in enumerate(members):
        src = read_tim(str(m.tim_path))
        # the dictionary describes the release noise model: same σ, ECORR and red prior
        back = noise_model_for(m.psr, noise_from_json(nd, m.name, gw=False))
        np.testing.assert_allclose(back.sigma_s(), m.noise.sigma_s(), rtol=ROUND_TRIP_RTOL, atol=0)
        np.testing.assert_allclose(back.ecorr()[1], m.noise.ecorr()[1], rtol=ROUND_TRIP_RTOL, atol=0)
        np.testing.assert_allclose(back.phi_s2, m.noise.phi_s2, rtol=ROUND_TRIP_RTOL, atol=0)
        C = m.noise.covariance()
        Lc = np.linalg.cholesky(C)
        for r in range(2):
            d = injected / f"real_{r:04d}"
            assert (d / f"{m.name}.par").read_bytes() == m.par_path.read_bytes()
            w = read_tim(str(d / f"{m.name}.tim"))
            for k in ("error_us", "freq_mhz", "site", "names"):
                assert np.array_equal(getattr(w, k), getattr(src, k)), k
            assert w.flags == src.flags
            shift = ((w.mjd_int - src.mjd_int) + (w.mjd_frac - src.mjd_frac)) * 86400.0
            assert np.sqrt(np.mean(shift**2)) * 1e9 == pytest.approx(info["pulsars"][m.name]["total_rms_ns"][r],
                                                                    rel=1e-6)
            noise = shift - gw[r, i, :len(shift)]
            assert np.std(gw[r, i]) > 10 * SHIFT_ATOL_S
            z = np.linalg.solve(Lc, noise)
            chi2, n_all = chi2 + float(z @ z), n_all + len(z)
    # the noise is a draw of the release noise model: χ² of n_all whitened values; 5σ of χ²_n
    assert abs(chi2 - n_all) < 5 * np.sqrt(2 * n_all), (chi2, n_all)


def test_inject_array_no_noise_is_the_background_alone(release, tmp_path):
    from jaxtiming.io.tim import read_tim
    from jaxtiming.montecarlo import SweepConfig, inject_array_residuals
    from jaxtiming.pulsar import load_pulsar

    out = tmp_path / "bg"
    assert main(["inject", "--array", str(release), "-o", str(out), "--seed", "4", "--sources", "50",
                 "--amplitude", "1e-14", "--no-noise", "--spectrum", "powerlaw"]) == 0
    info = json.loads((out / "injection.json").read_text())
    assert info["noise_injected"] is False
    pars = sorted(release.glob("*.par"))
    ps = [load_pulsar(p, p.with_suffix(".tim"), noise=False) for p in pars]
    gw, _ = inject_array_residuals(ps, SweepConfig(amplitudes=(1e-14,), realisations=1, sources=50, seed=4))
    for p, g in zip(ps, gw):
        src, w = read_tim(str(release / f"{p.name}.tim")), read_tim(str(out / "real_0000" / f"{p.name}.tim"))
        shift = ((w.mjd_int - src.mjd_int) + (w.mjd_frac - src.mjd_frac)) * 86400.0
        np.testing.assert_allclose(shift, g[0], rtol=0, atol=SHIFT_ATOL_S)


def test_inject_array_bad_input(release, tmp_path, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    cases = [
        (["--array", str(release), "-o", str(full)], "directory is not empty"),
        (["--array", str(release), "--par", "a.par", "-o", str(tmp_path / "o1")], "not both"),
        (["--array", str(tmp_path / "nope"), "-o", str(tmp_path / "o2")], "not a directory"),
        (["--array", str(release), "--spectrum", "broken:svc08", "-o", str(tmp_path / "o3")], "quotes no amplitude"),
        (["--array", str(release), "--pulsars", "J0000+0000", "-o", str(tmp_path / "o4")], "no pulsar J0000+0000"),
        (["--par", "a.par", "--tim", "a.tim", "--no-noise", "-o", str(tmp_path / "a.tim")],
         "applies to --array/--feather only"),
    ]
    for args, msg in cases:
        assert main(["inject", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, (args, err)
