"""``jaxtiming inject --format feather``: a simulated release written as Feather files (discovery's
layout, :mod:`jaxtiming.release.feather_out`), from a Feather release (``--feather``: two small
shared files) and from a par/tim release (``--array``: two synthetic pulsars).

Round trip: every file read back by :func:`jaxtiming.io.feather.read_feather` has ``residuals`` =
the input's residuals + the injection, the injection being what :func:`inject_array_residuals`
gives for the same members and seed (``--no-noise``), or the same plus a draw whose χ² against
the file's own noise covariance is that of N standard normals; for the par/tim input the
injection equals the TOA shift the par/tim writer applies (``--format partim``, same seed).

Layout: every written file is also read by :func:`schema_read`, a reader written in this file
from the schema of the shared folders' README (pyarrow.feather, numpy and json; no jaxtiming),
and both readers give the same arrays, flags and metadata, and the noise dictionary that drew
the simulation.
"""

import json
import math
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
#: the written freqs against f (1 − v·n̂/c) computed here: the same products in another order (a few ulp)
FREQ_RTOL = 1e-14
#: the Doppler factor's bound: the Earth's orbital (30.3 km/s at perihelion) and rotational
#: (0.47 km/s) speeds over c
EARTH_V_C = 1.03e-4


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
    """Two synthetic pulsars as a par/tim release (tim files with -f backends, white noise in the noise files)."""
    from .synthetic_release import write_release

    return write_release(tmp_path_factory.mktemp("release"), "efac-A_1400 1.2\nefac-B_820 0.9\nequad-A_1400 -6.5\n")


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
        # freqs: the barycentric radio frequency f (1 − v·n̂/c), enterprise's psr.freqs (the layout's)
        toas = m.psr.toas
        np.testing.assert_allclose(fp.freqs_mhz, toas.freq_mhz * (1 - np.sum(toas.ssb_obs_vel_c * fp.pos_t, axis=1)),
                                   rtol=FREQ_RTOL, atol=0)
        assert np.max(np.abs(fp.freqs_mhz / toas.freq_mhz - 1)) < EARTH_V_C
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


#: NANOGrav 9-year pulsars with DMX: J1923+2515 (isolated; 24 DMX windows, each ending within
#: 1 s of its first and last TOA; a JUMP on -fe 430) and J1949+3106 (ELL1 binary; 16 windows; a
#: JUMP on -fe S-wide, which one backend also selects)
NG9_DMX = ("J1923+2515", "J1949+3106")
#: an isolated pulsar's written DMX column is K ν⁻² on its window at the written (barycentric)
#: ν: q is round-off and the rates of delays applied after dispersion (measured ≤ 1e-10 over
#: seven isolated 9-year pulsars, 1e-15 for J1923+2515)
DMX_Q_ISOLATED = 1e-9


def _orbital_rate_bound(par) -> float:
    """ρ/(1 − ρ), ρ = 2πx/P_b (1 + e)/√(1 − e²) ≥ max |dΔ_b/dt|, the orbit's largest v/c: the bound on
    q of a written DMX column, K ν⁻² (1 − dΔ_b/dt) (feather_columns' notes), from the par file."""
    v = par.params
    e = math.hypot(v.get("EPS1", 0.0), v.get("EPS2", 0.0)) if "EPS1" in v else v.get("ECC", 0.0)
    rho = 2 * math.pi * v["A1"] / (v["PB"] * 86400.0) * (1 + e) / math.sqrt(1 - e * e)
    return rho / (1 - rho)


@pytest.mark.parametrize("name", NG9_DMX)
def test_partim_pulsar_as_feather_labels_are_its_fit_names(shared_data, tmp_path, name):
    """A real release pulsar with DMX written as Feather (pulsar_feather, write_feather, read back):
    every column's label is the par file's name of that column (psr.fit_names, Mmat's order) with
    its match quality under its kind's threshold.  JUMPs: the file names none, the labeller names
    a jump by a flag value selecting its TOAs (``JUMP:<flag>=<value>``): that value must select
    exactly the par file's JUMP's TOAs.  ``Offset`` is the name of both."""
    import warnings

    from jaxtiming.io.feather import read_feather, write_feather
    from jaxtiming.release import load_array
    from jaxtiming.release.feather_columns import THRESHOLDS, label_columns
    from jaxtiming.release.feather_out import pulsar_feather

    d = shared_data / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (m,) = load_array(d, pulsars=[name], ephem="DE421", clock_dir=shared_data / "clock")
    psr = m.psr
    write_feather(tmp_path / f"{name}.feather", pulsar_feather(psr, psr.residuals(), noisedict={}, backend_flag="f"))
    fp = read_feather(tmp_path / f"{name}.feather")
    labels = label_columns(fp)
    names = list(psr.fit_names)
    assert len(labels) == len(names) == fp.Mmat.shape[1]
    jumps = {j.name: j for j in psr.par.jumps}
    assert jumps and all(j in names for j in jumps)
    for lab, want in zip(labels, names):
        assert lab.matched and lab.quality < THRESHOLDS[lab.kind], (want, lab)
        if want in jumps:
            assert lab.kind == "jump", (want, lab)
            flag, value = lab.label[len("JUMP:"):].split("=", 1)
            col = fp.backend_flags if flag == "backend_flags" else fp.flags[flag]
            np.testing.assert_array_equal(col == value, jumps[want].selects(psr.tim), err_msg=f"{want}: {lab.label}")
        else:
            assert lab.label == want, (lab.index, want, lab)
    dmx = [lab for lab in labels if lab.kind == "dmx"]
    assert len(dmx) == len(fp.dmx) == sum(n.startswith("DMX_") for n in names) > 10
    bound = DMX_Q_ISOLATED if psr.par.binary is None else _orbital_rate_bound(psr.par) + DMX_Q_ISOLATED
    assert max(lab.quality for lab in dmx) <= bound, (max(lab.quality for lab in dmx), bound)
    # the nearest other candidate of a DMX column is far: another window, or ν⁻² everywhere
    assert min(lab.next_quality for lab in dmx) > 0.1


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


# --- the layout read back by a reader written here from the schema alone -----------------------
#
# discovery's Feather layout (the shared folders' README.md): one row per TOA; float columns
# ``toas``, ``stoas``, ``toaerrs``, ``residuals``, ``freqs``; string columns ``backend_flags`` and
# ``flags_<name>``; numbered families ``Mmat_<i>``, ``sunssb_<i>``, ``pos_t_<i>`` (column i of a
# per-TOA vector) and ``planetssb_<i>_<j>`` (element [i, j] of a per-TOA matrix); the schema
# metadata ``json`` holds ``name``, ``pos``, ``phi``, ``theta``, ``pdist``, ``dm``, ``dmx`` and
# ``noisedict``.  The reader below uses pyarrow.feather, numpy and json only (no jaxtiming), and
# orders each family by its parsed indices, not by the file's column order.

SCHEMA_SCALARS = ("toas", "stoas", "toaerrs", "residuals", "freqs")
SCHEMA_VECTORS = ("Mmat", "sunssb", "pos_t")
SCHEMA_META = ("name", "pos", "phi", "theta", "pdist", "dm", "dmx", "noisedict")


def _schema_index(column, family):
    """The i of ``<family>_<i>`` (None for another column: ``pos_t_0`` is not of ``pos``)."""
    rest = column[len(family) + 1:]
    return int(rest) if column.startswith(family + "_") and rest.isdigit() else None


def schema_read(path) -> dict:
    """One pulsar's Feather file as a dict of numpy arrays and metadata, from the schema above."""
    import pyarrow.feather

    table = pyarrow.feather.read_table(str(path))
    names = table.column_names
    out = {c: np.asarray(table.column(c).to_numpy(), dtype=np.float64) for c in SCHEMA_SCALARS}
    n = len(out["toas"])
    out["backend_flags"] = [str(x) for x in table.column("backend_flags").to_pylist()]
    out["flags"] = {c[len("flags_"):]: [str(x) for x in table.column(c).to_pylist()]
                    for c in names if c.startswith("flags_")}
    for fam in SCHEMA_VECTORS:
        idx = sorted((i, c) for c in names if (i := _schema_index(c, fam)) is not None)
        assert [i for i, _ in idx] == list(range(len(idx))) and idx, (fam, idx)
        # discovery takes a family's columns in file order: that order must be the numbering
        assert [c for _, c in idx] == [c for c in names if _schema_index(c, fam) is not None], fam
        out[fam] = np.column_stack([np.asarray(table.column(c).to_numpy(), dtype=np.float64) for _, c in idx])
    cells = {}
    for c in names:
        parts = c.split("_")
        if len(parts) == 3 and parts[0] == "planetssb" and parts[1].isdigit() and parts[2].isdigit():
            cells[int(parts[1]), int(parts[2])] = np.asarray(table.column(c).to_numpy(), dtype=np.float64)
    ni, nj = max(i for i, _ in cells) + 1, max(j for _, j in cells) + 1
    assert sorted(cells) == [(i, j) for i in range(ni) for j in range(nj)]
    out["planetssb"] = np.stack([np.stack([cells[i, j] for j in range(nj)], axis=1) for i in range(ni)], axis=1)
    assert out["planetssb"].shape == (n, ni, nj)
    meta = json.loads(table.schema.metadata[b"json"].decode("utf-8"))
    out.update({k: meta.get(k) for k in SCHEMA_META})
    out["pos"] = np.asarray(meta["pos"], dtype=np.float64)
    return out


#: jaxtiming's FeatherPulsar field of each schema array
AS_JAXTIMING = {"toas": "toas_s", "stoas": "stoas_s", "toaerrs": "toaerrs_s", "residuals": "residuals_s",
                "freqs": "freqs_mhz", "Mmat": "Mmat", "sunssb": "sunssb", "pos_t": "pos_t",
                "planetssb": "planetssb", "pos": "pos"}


def _readers_agree(path):
    """read_feather and schema_read give the same file: arrays bit for bit (NaN where NaN), the
    same strings and the same metadata; returns the schema reader's dict."""
    from jaxtiming.io.feather import read_feather

    ours, ref = read_feather(path), schema_read(path)
    for k, f in AS_JAXTIMING.items():
        a = getattr(ours, f)
        assert a.dtype == np.float64 and a.shape == ref[k].shape, (k, a.shape, ref[k].shape)
        np.testing.assert_array_equal(a, ref[k], err_msg=k)
    assert ours.backend_flags.tolist() == ref["backend_flags"]
    assert {k: v.tolist() for k, v in ours.flags.items()} == ref["flags"]
    for k in ("name", "phi", "theta", "pdist", "dm", "dmx", "noisedict"):
        assert getattr(ours, k) == ref[k], k
    return ref


def test_schema_reader_reads_the_shared_files_as_jaxtiming_does():
    """The reader written here against the shared (discovery-made) files: it is the same reader."""
    if not all(f.exists() for f in FILES):
        pytest.skip("shared Feather files not present")
    for f in FILES:
        ref = _readers_agree(f)
        assert ref["Mmat"].shape[0] == len(ref["toas"]) > 0 and ref["noisedict"]


@needs_files
def test_feather_round_trip_by_the_schema_reader(tmp_path):
    """inject --feather → Feather → both readers: the same arrays, and the noise dictionary that
    drew the injected noise (the input file's own, nulls included) in every file and in noise.json."""
    out = tmp_path / "fe"
    assert main(["inject", "--feather", *map(str, FILES), "--format", "feather", "-o", str(out), "--seed", str(SEED),
                 "--sources", str(SOURCES), "--amplitude", str(AMP)]) == 0
    noise_json = json.loads((out / "noise.json").read_text())
    for f in FILES:
        src = schema_read(f)
        got = _readers_agree(out / "real_0000" / f"{src['name']}.feather")
        assert got["noisedict"] == src["noisedict"]
        assert {k: v for k, v in noise_json.items() if k.startswith(src["name"])} == {
            k: v for k, v in src["noisedict"].items() if v is not None and k.startswith(src["name"])}
        # everything but the residuals is the input's, bit for bit; the residuals carry the injection
        for k in AS_JAXTIMING:
            if k != "residuals":
                np.testing.assert_array_equal(got[k], src[k], err_msg=k)
        assert got["flags"] == src["flags"] and got["backend_flags"] == src["backend_flags"]
        assert np.std(got["residuals"] - src["residuals"]) > 1e-9


#: log10 of the T2EQUAD read back: 10^-6.5 s through the reader's µs and back, then log10: each
#: step rounds by ≤ ½ ulp (relative), log10 turns a relative δ into an absolute δ/ln 10; with
#: log10's own rounding of 6.5 (ulp 8.9e-16) the sum stays below 2 ulp; 4 ulp = 3.6e-15 is the bound
LOG10_ATOL = 4 * np.spacing(6.5)


def test_partim_round_trip_by_the_schema_reader(release, tmp_path):
    """inject --array → Feather → both readers: the same arrays, and per file the noise dictionary
    of the release's noise files (written by hand: efac-A_1400 1.2, efac-B_820 0.9, equad-A_1400
    −6.5 in log10 s, the T2EQUAD convention), which is noise.json's."""
    out = tmp_path / "fe"
    assert main(["inject", "--array", str(release), "--format", "feather", "-o", str(out), "--seed", str(SEED),
                 "--sources", str(SOURCES), "--amplitude", str(AMP)]) == 0
    noise_json = json.loads((out / "noise.json").read_text())
    files = sorted((out / "real_0000").glob("*.feather"))
    assert len(files) == 2
    for f in files:
        got = _readers_agree(f)
        psr = got["name"]
        nd = got["noisedict"]
        assert set(nd) == {f"{psr}_A_1400_efac", f"{psr}_B_820_efac", f"{psr}_A_1400_log10_t2equad"}
        assert (nd[f"{psr}_A_1400_efac"], nd[f"{psr}_B_820_efac"]) == (1.2, 0.9)
        assert abs(nd[f"{psr}_A_1400_log10_t2equad"] - (-6.5)) <= LOG10_ATOL
        assert nd == {k: v for k, v in noise_json.items() if k.startswith(psr + "_")}
        assert set(got["backend_flags"]) == {"A_1400", "B_820"} and got["flags"]["f"] == got["backend_flags"]
        assert got["Mmat"].shape[0] == len(got["toas"]) and abs(np.linalg.norm(got["pos"]) - 1) < 1e-12
