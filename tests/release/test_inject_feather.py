"""``jaxtiming inject --format feather``: a simulated release written as Feather files (discovery's
layout, :mod:`jaxtiming.release.feather_out`), from a Feather release (``--feather``: two small
shared files) and from a par/tim release (``--array``: two synthetic pulsars).

Round trip: every file read back by :func:`jaxtiming.io.feather.read_feather` has ``residuals`` =
the input's residuals + the injection, the injection being what :func:`inject_array_residuals`
gives for the same members and seed (``--no-noise``), or the same plus a draw whose χ² against
the file's own noise covariance is that of N standard normals; for the par/tim input the
injection equals the TOA shift the par/tim writer applies (``--format partim``, same seed).
"""

import dataclasses
import json
import os
import pathlib

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from jaxtiming.cli import main  # noqa: E402

DATA = pathlib.Path(os.environ.get("JAXTIMING_SHARED", "/work/shared")) / "data"
FILES = [DATA / "NANOGrav_15yv1_feather" / "v1p1_de440_pint_bipm2019-J0605+3757.feather",
         DATA / "EPTA_DR2_feather" / "J1801-1417.feather"]
needs_files = pytest.mark.skipif(not all(f.exists() for f in FILES), reason="shared Feather files not present")
#: residuals are float64 and written/read bit for bit: (r + δ) − r differs from δ by the rounding of
#: the sum and of the difference, each ≤ ½ ulp of |r + δ|; 2 ulp bounds both (≲ 1e-21 s here)
ULPS = 2.0
#: the par/tim writer's TOA shift read back from a tim file: float64 MJD fraction (2⁻⁵³ day ≈ 1e-11 s)
SHIFT_ATOL_S = 2e-11
AMP, SEED, SOURCES = 3e-14, 7, 50


def _same_but_residuals(a, b):
    for f in ("toas_s", "stoas_s", "toaerrs_s", "freqs_mhz", "Mmat", "sunssb", "pos_t", "planetssb", "pos"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.backend_flags.tolist() == b.backend_flags.tolist()
    assert {k: v.tolist() for k, v in a.flags.items()} == {k: v.tolist() for k, v in b.flags.items()}
    for f in ("name", "phi", "theta", "pdist", "dm", "dmx", "noisedict", "extra"):
        assert getattr(a, f) == getattr(b, f), f


def _assert_injection(back, base, want):
    """back − base == want to the float bound (module notes)."""
    got = np.asarray(back) - np.asarray(base)
    tol = ULPS * np.spacing(np.maximum(np.abs(back), np.abs(base)))
    assert np.all(np.abs(got - want) <= tol), float(np.max(np.abs(got - want)))
    assert np.max(tol) < 1e-12


@pytest.fixture(scope="module")
def members():
    from jaxtiming.release.feather_members import load_feather

    return load_feather(FILES)


@needs_files
def test_feather_release_round_trip(members, tmp_path):
    from jaxtiming.io.feather import read_feather
    from jaxtiming.montecarlo import SweepConfig, inject_array_residuals

    out = tmp_path / "bg"
    assert main(["inject", "--feather", *map(str, FILES), "--format", "feather", "-o", str(out), "--realisations",
                 "2", "--seed", str(SEED), "--sources", str(SOURCES), "--amplitude", str(AMP), "--no-noise"]) == 0
    assert sorted(p.name for p in (out / "real_0001").iterdir()) == sorted(f"{m.name}.feather" for m in members)
    info = json.loads((out / "injection.json").read_text())
    assert info["command"] == "inject --feather" and info["format"] == "feather"
    assert info["pulsars"]["J0605+3757"]["distance_source"].startswith("pdist")
    assert len(info["pulsars"]["J1801-1417"]["feather_sha256"]) == 64
    gw, ginfo = inject_array_residuals(members, SweepConfig(amplitudes=(AMP,), realisations=2, sources=SOURCES,
                                                            seed=SEED, spectrum="ng15"))
    assert ginfo["distance_m"][0] > 0
    nd = json.loads((out / "noise.json").read_text())
    for i, m in enumerate(members):
        assert {k: v for k, v in nd.items() if k.startswith(m.name)} == {
            k: v for k, v in m.fp.noisedict.items() if v is not None}
        for r in range(2):
            back = read_feather(out / f"real_{r:04d}" / f"{m.name}.feather")
            _same_but_residuals(back, m.fp)
            assert np.std(gw[i][r]) > 1e-9
            _assert_injection(back.residuals_s, m.fp.residuals_s, gw[i][r])


@needs_files
def test_feather_release_noise_is_the_files_noise_model(members, tmp_path):
    """With noise: back − base − background is a draw of the file's noise model (χ², 5σ)."""
    from jaxtiming.io.feather import read_feather
    from jaxtiming.montecarlo import SweepConfig, inject_array_residuals

    out = tmp_path / "nz"
    assert main(["inject", "--feather", *map(str, FILES), "--format", "feather", "-o", str(out), "--seed", "3",
                 "--sources", str(SOURCES), "--amplitude", str(AMP)]) == 0
    gw, _ = inject_array_residuals(members, SweepConfig(amplitudes=(AMP,), realisations=1, sources=SOURCES, seed=3,
                                                        spectrum="ng15"))
    chi2, n_all = 0.0, 0
    for i, m in enumerate(members):
        back = read_feather(out / "real_0000" / f"{m.name}.feather")
        noise = back.residuals_s - m.fp.residuals_s - gw[i][0]
        z = np.linalg.solve(np.linalg.cholesky(m.noise.covariance()), noise)
        chi2, n_all = chi2 + float(z @ z), n_all + len(z)
    assert abs(chi2 - n_all) < 5 * np.sqrt(2 * n_all), (chi2, n_all)


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """Two synthetic pulsars as a par/tim release (tim files with -f backends, white noise in the par)."""
    from jaxtiming.io.par import write_par
    from jaxtiming.io.tim import write_tim
    from jaxtiming.simulate.synthetic import synthetic_array

    d = tmp_path_factory.mktemp("release")
    for p in synthetic_array(2, span_yr=(3.0, 4.0), cadence_days=40.0):
        flags = tuple({**f, "f": "A_1400" if fr > 1000 else "B_820"} for f, fr in zip(p.tim.flags, p.tim.freq_mhz))
        write_par(p.par, d / f"{p.name}.par")
        write_tim(dataclasses.replace(p.tim, flags=flags), d / f"{p.name}.tim")
        (d / f"{p.name}_noise.txt").write_text("efac-A_1400 1.2\nefac-B_820 0.9\nequad-A_1400 -6.5\n")
    return d


def test_partim_release_as_feather(release, tmp_path):
    """A par/tim release written as Feather: the injection is the par/tim writer's TOA shift, and
    the file holds the pulsar's TOAs, σ, flags, design matrix and noise dictionary."""
    import warnings

    from jaxtiming.io.feather import read_feather
    from jaxtiming.io.tim import read_tim
    from jaxtiming.release import load_array
    from jaxtiming.release.feather_columns import label_columns

    common = ["--realisations", "1", "--seed", "5", "--sources", str(SOURCES), "--amplitude", str(AMP)]
    fe, pt = tmp_path / "fe", tmp_path / "pt"
    assert main(["inject", "--array", str(release), "--format", "feather", "-o", str(fe), *common]) == 0
    assert main(["inject", "--array", str(release), "-o", str(pt), *common]) == 0
    nd = json.loads((fe / "noise.json").read_text())
    assert nd == json.loads((pt / "noise.json").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = load_array(release)
    for m in ms:
        fp = read_feather(fe / "real_0000" / f"{m.name}.feather")
        src, w = read_tim(str(m.tim_path)), read_tim(str(pt / "real_0000" / f"{m.name}.tim"))
        shift = ((w.mjd_int - src.mjd_int) + (w.mjd_frac - src.mjd_frac)) * 86400.0
        base = m.psr.residuals()
        np.testing.assert_allclose(fp.residuals_s - base, shift, rtol=0, atol=SHIFT_ATOL_S)
        # the layout: raw σ, frequencies, the noise dictionary's backends and its own entries
        np.testing.assert_array_equal(fp.toaerrs_s, m.psr.toas.error_us * 1e-6)
        np.testing.assert_array_equal(fp.freqs_mhz, m.psr.toas.freq_mhz)
        assert fp.backend_flags.tolist() == [f["f"] for f in src.flags]
        assert fp.flags["f"].tolist() == [f["f"] for f in src.flags]
        assert fp.noisedict == {k: v for k, v in nd.items() if k.startswith(m.name)}
        assert fp.Mmat.shape == (len(base), len(m.psr.fit_names))
        assert abs(np.linalg.norm(fp.pos) - 1) < 1e-12 and fp.pdist[0] == pytest.approx(1 / m.psr.params["PX"])
        # barycentric toas: within the Roemer delay (≤ 500 s) of the TDB at the site
        tdb = (m.psr.toas.tdb_int + m.psr.toas.tdb_frac) * 86400.0
        assert np.max(np.abs(fp.toas_s - tdb)) < 510.0
        # the columns are named from the written file as from a release's: spin, astrometry, DM
        got = {lab.label for lab in label_columns(fp)}
        assert {"Offset", "F0", "F1", "RAJ", "DECJ", "PMRA", "PMDEC", "PX"} <= got, got


def test_inject_feather_bad_input(release, tmp_path, capsys):
    f = str(FILES[1])
    cases = [
        (["--feather", f, "-o", str(tmp_path / "o1")], "give --format feather"),
        (["--feather", f, "--array", str(release), "--format", "feather", "-o", str(tmp_path / "o2")], "not both"),
        (["--feather", f, "--format", "feather", "--noise", str(release), "-o", str(tmp_path / "o3")],
         "--noise applies to --array only"),
        (["--feather", str(tmp_path / "none.feather"), "--format", "feather", "-o", str(tmp_path / "o4")],
         "no such Feather file"),
        (["--par", "a.par", "--tim", "a.tim", "--format", "feather", "-o", str(tmp_path / "a.tim")],
         "applies to --array/--feather only"),
    ]
    for args, msg in cases:
        assert main(["inject", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, (args, err)
