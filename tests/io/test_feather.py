"""Feather pulsar files (jaxtiming issue 28): the 30 NANOGrav 15-year and 19 EPTA DR2 files read,
random valid tables round-trip write → read, random corruptions refused with a one-line
ParseError naming the file and the column or key, and a round trip checked against an
independent reader written here from the README's schema (plain pyarrow, no jaxtiming code)."""

from __future__ import annotations

import json
import os
import pathlib
import re
import warnings

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
import pyarrow.feather as pf  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from conftest import DATA  # noqa: E402
from jaxtiming.errors import ParseError  # noqa: E402
from jaxtiming.io.feather import FeatherPulsar, read_feather, write_feather  # noqa: E402
from jaxtiming.noise.feather import feather_noise_model, noise_from_feather  # noqa: E402

NANOGRAV = DATA / "NANOGrav_15yv1_feather"
EPTA = DATA / "EPTA_DR2_feather"
EXAMPLES = int(os.environ.get("JAXTIMING_FEATHER_EXAMPLES", "40"))
_hyp = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def _files(d):
    if not d.is_dir():
        pytest.skip(f"shared data not found at {d}")
    return sorted(d.glob("*.feather"))


# --- the independent reader: the README's schema in plain pyarrow --------------------------------

def plain_read(path) -> dict:
    t = pf.read_table(str(path))
    cols = t.column_names
    out = {c: t[c].to_numpy() for c in ("toas", "stoas", "toaerrs", "residuals", "freqs")}
    out["backend_flags"] = [str(x) for x in t["backend_flags"].to_pylist()]
    for fam in ("Mmat", "sunssb", "pos_t"):
        idx = sorted(int(c[len(fam) + 1:]) for c in cols if re.fullmatch(fam + r"_\d+", c))
        out[fam] = np.column_stack([t[f"{fam}_{i}"].to_numpy() for i in idx])
    ij = [tuple(map(int, c.split("_")[1:])) for c in cols if re.fullmatch(r"planetssb_\d+_\d+", c)]
    ni, nj = max(i for i, _ in ij) + 1, max(j for _, j in ij) + 1
    out["planetssb"] = np.stack([np.column_stack([t[f"planetssb_{i}_{j}"].to_numpy() for j in range(nj)])
                                 for i in range(ni)], axis=1)
    out["flags"] = {c[6:]: [str(x) for x in t[c].to_pylist()] for c in cols if c.startswith("flags_")}
    out["meta"] = json.loads(t.schema.metadata[b"json"])
    return out


def assert_same_as_plain(fp: FeatherPulsar, ref: dict):
    for c, f in (("toas", "toas_s"), ("stoas", "stoas_s"), ("toaerrs", "toaerrs_s"), ("residuals", "residuals_s"),
                 ("freqs", "freqs_mhz"), ("Mmat", "Mmat"), ("sunssb", "sunssb"), ("pos_t", "pos_t")):
        np.testing.assert_array_equal(getattr(fp, f), ref[c], err_msg=c)
    np.testing.assert_array_equal(fp.planetssb, ref["planetssb"])          # NaN == NaN here
    assert fp.backend_flags.tolist() == ref["backend_flags"]
    assert {k: v.tolist() for k, v in fp.flags.items()} == ref["flags"]
    m = ref["meta"]
    assert fp.name == m["name"] and fp.pos.tolist() == m["pos"]
    assert fp.noisedict == m.get("noisedict") and fp.dmx == m.get("dmx") and fp.pdist == m.get("pdist")
    for k in ("phi", "theta", "dm"):
        assert getattr(fp, k) == m.get(k)


# --- the shared files ------------------------------------------------------------------------------

@pytest.mark.parametrize("release,n_expected", [("NANOGrav_15yv1_feather", 30), ("EPTA_DR2_feather", 19)])
def test_all_shared_files_read_and_map(release, n_expected, capsys):
    files = _files(DATA / release)
    assert len(files) == n_expected
    rows = []
    for f in files:
        fp = read_feather(f)
        assert fp.name in f.name and fp.Mmat.shape == (fp.ntoa, fp.Mmat.shape[1]) and fp.Mmat.shape[1] >= 10
        assert fp.sunssb.shape == (fp.ntoa, 6) and fp.pos_t.shape == (fp.ntoa, 3) and fp.planetssb.shape[1:] == (9, 6)
        assert abs(np.linalg.norm(fp.pos) - 1) < 1e-9 and np.all(fp.toaerrs_s > 0)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            spec = noise_from_feather(fp)
        unmod = [x for x in w if "not modelled" in str(x.message)]          # one of each kind at most:
        rising = [x for x in w if "rises with frequency" in str(x.message)]  # unmodelled keys, gamma < 0
        assert len(unmod) <= 1 and len(rising) <= 1 and len(w) == len(unmod) + len(rising)
        w = unmod
        nm = feather_noise_model(fp, spec)
        assert np.all(np.isfinite(nm.sigma_s())) and np.all(nm.sigma_s() >= fp.toaerrs_s * 0.1)
        kinds = [t.kind for t in spec.white]
        rows.append((fp.name, fp.ntoa, fp.Mmat.shape[1], len(fp.noisedict), kinds.count("T2EFAC"),
                     kinds.count("T2EQUAD"), kinds.count("ECORR"), len(nm.ecorr_s),
                     " ".join(f"{b}:{(c - a) // 2}" for b, a, c in nm.blocks) or "-",
                     int(re.search(r": (\d+) noise key", str(w[0].message)).group(1)) if w else 0))
        # every key is used or warned: white keys are three per backend term, GP keys two per block
        n_gp_keys = sum(1 for k in fp.noisedict if re.search(r"_(log10_A|gamma)$", k))
        n_comp = sum(1 for k in fp.noisedict if k.endswith("_components") or k == fp.name)
        assert len(spec.white) + n_gp_keys + n_comp + rows[-1][-1] == len(fp.noisedict)
    with capsys.disabled():
        print(f"\n{release}: {len(rows)} pulsars, {sum(r[1] for r in rows)} TOAs, {sum(r[2] for r in rows)} Mmat "
              f"columns, {sum(r[3] for r in rows)} noise keys, {sum(r[4] for r in rows)} efac, "
              f"{sum(r[5] for r in rows)} t2equad, {sum(r[6] for r in rows)} ecorr ({sum(r[7] for r in rows)} "
              f"epochs), {sum(r[8] != '-' for r in rows)} with GPs, {sum(r[9] for r in rows)} key(s) warned")
        for r in rows:
            print("  {:<11} {:>6} TOAs {:>4} cols {:>3} keys efac {:>2} equad {:>2} ecorr {:>2} ({:>4} epochs)"
                  " GP {:<18} warned {}".format(*r))
    if release.startswith("EPTA"):
        assert [r[0] for r in rows if r[9]] == ["J1713+0747"]               # the exponential dip


def test_real_file_round_trip_and_plain_reader(tmp_path):
    src = EPTA / "J1713+0747.feather"
    if not src.is_file():
        pytest.skip("shared data not found")
    fp = read_feather(src)
    assert_same_as_plain(fp, plain_read(src))
    out = tmp_path / "J1713.feather"
    write_feather(out, fp)
    assert_same_as_plain(read_feather(out), plain_read(src))
    assert not list(tmp_path.glob("*.tmp*"))


# --- random valid tables ---------------------------------------------------------------------------

_fin = st.floats(allow_nan=False, allow_infinity=False, width=64)
_pos_f = st.floats(min_value=1e-12, max_value=1e3, allow_nan=False)
_txt = st.text(st.characters(blacklist_categories=("Cs",)), max_size=6)
_flagname = st.from_regex(r"[a-z][a-z0-9_]{0,5}", fullmatch=True)


@st.composite
def pulsars(draw):
    n = draw(st.integers(1, 6))
    k = draw(st.integers(1, 3))
    arr = lambda shape, el=_fin: np.array(draw(st.lists(el, min_size=int(np.prod(shape)),  # noqa: E731
                                                        max_size=int(np.prod(shape)))), dtype=np.float64).reshape(shape)
    be = draw(st.lists(st.sampled_from(["A", "B.1", "c_d"]), min_size=n, max_size=n))
    name = draw(st.from_regex(r"[JB][0-9]{4}[+-][0-9]{2,4}", fullmatch=True))
    nd = {f"{name}_{b}_efac": draw(st.floats(0.1, 10)) for b in sorted(set(be))}
    nd.update({f"{name}_{b}_log10_t2equad": draw(st.floats(-9, -5)) for b in sorted(set(be))})
    if draw(st.booleans()):
        nd[f"{name}_red_noise_log10_A"] = draw(st.floats(-16, -12))
        nd[f"{name}_red_noise_gamma"] = draw(st.floats(0, 7))
        nd[f"{name}_red_components"] = draw(st.one_of(st.none(), st.integers(1, 50)))
    planets = arr((n, 9, 6))
    planets[:, draw(st.integers(0, 8))] = np.nan
    fl = draw(st.dictionaries(_flagname, st.lists(_txt, min_size=n, max_size=n), max_size=3))
    return FeatherPulsar(
        name=name, toas_s=arr((n,)), stoas_s=arr((n,)), toaerrs_s=arr((n,), _pos_f), residuals_s=arr((n,)),
        freqs_mhz=arr((n,), _pos_f), backend_flags=np.array(be, dtype=str),
        flags={f: np.array(v, dtype=str) for f, v in fl.items()}, Mmat=arr((n, k)), sunssb=arr((n, 6)),
        pos_t=arr((n, 3)), planetssb=planets, pos=arr((3,)), phi=draw(_fin), theta=draw(_fin),
        pdist=[draw(_fin), draw(_fin)], dm=draw(_fin),
        dmx=draw(st.one_of(st.none(), st.just({"DMX_0001": {"DMX": 1.0}}))), noisedict=nd)


def _same(a: FeatherPulsar, b: FeatherPulsar):
    for f in ("toas_s", "stoas_s", "toaerrs_s", "residuals_s", "freqs_mhz", "Mmat", "sunssb", "pos_t", "pos"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_array_equal(a.planetssb, b.planetssb)
    assert a.backend_flags.tolist() == b.backend_flags.tolist()
    assert {k: v.tolist() for k, v in a.flags.items()} == {k: v.tolist() for k, v in b.flags.items()}
    assert (a.name, a.phi, a.theta, a.pdist, a.dm, a.dmx, a.noisedict) == (b.name, b.phi, b.theta, b.pdist, b.dm,
                                                                           b.dmx, b.noisedict)


@_hyp
@given(pulsars())
def test_random_tables_round_trip(tmp_path, p):
    path = tmp_path / "p.feather"
    write_feather(path, p)
    q = read_feather(path)
    _same(p, q)
    assert_same_as_plain(q, plain_read(path))
    noise_from_feather(q)                                                  # a valid dictionary maps


def _corrupt(path, how, data):
    """Rewrite ``path`` damaged; return the text the ParseError must name (column or key)."""
    t = pf.read_table(str(path))
    keep = t.schema.metadata
    meta = json.loads(keep[b"json"])
    if how == "truncate":
        raw = path.read_bytes()
        path.write_bytes(raw[: data.draw(st.integers(0, len(raw) - 1))])
        return "Feather"
    if how == "drop_mmat":
        t = t.drop_columns([c for c in t.column_names if c.startswith("Mmat_")]).replace_schema_metadata(keep)
        word = "Mmat_*"
    elif how in ("nan_err", "neg_err"):
        err = t["toaerrs"].to_numpy().copy()
        err[data.draw(st.integers(0, len(err) - 1))] = np.nan if how == "nan_err" else -data.draw(_pos_f)
        t = t.set_column(t.column_names.index("toaerrs"), "toaerrs", pa.array(err)).replace_schema_metadata(keep)
        word = "'toaerrs'"
    elif how == "bad_json":
        text = data.draw(st.sampled_from(["{", "[1, 2]", '{"name": "J0000+00", "pos": [1, 2]}', "NaN", "",
                                          '{"pos": [0, 0, 1]}', "\x00"]))
        t = t.replace_schema_metadata({"json": text})
        word = "json"
    elif how == "no_meta":
        t = t.replace_schema_metadata({})
        word = "'json'"
    elif how == "gap":
        mm = [c for c in t.column_names if c.startswith("Mmat_")]
        t = t.rename_columns([f"Mmat_{len(mm)}" if c == mm[0] else c for c in t.column_names])
        t = t.replace_schema_metadata(keep)
        word = "Mmat_*"
    elif how == "foreign_backend":
        key = f"{meta['name']}_ZZ-not-a-backend_efac"
        meta.setdefault("noisedict", {})[key] = 1.0
        t = t.replace_schema_metadata({"json": json.dumps(meta)})
        pf.write_feather(t, str(path))
        return key
    pf.write_feather(t, str(path))
    return word


@_hyp
@given(pulsars(), st.sampled_from(["truncate", "drop_mmat", "nan_err", "neg_err", "bad_json", "no_meta", "gap",
                                   "foreign_backend"]), st.data())
def test_random_corruptions_are_one_line_parse_errors(tmp_path, p, how, data):
    path = tmp_path / "p.feather"
    write_feather(path, p)
    word = _corrupt(path, how, data)
    with pytest.raises(ParseError) as e:
        noise_from_feather(read_feather(path))
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path) + ": "), msg
    assert word in msg, (word, msg)


def test_missing_file_and_directory(tmp_path):
    for p in (tmp_path / "nope.feather", tmp_path):
        with pytest.raises(ParseError, match=re.escape(str(p))):
            read_feather(p)


# --- a simulated pulsar: write → both readers --------------------------------------------------------

def simulated_pulsar(n=400, seed=1) -> FeatherPulsar:
    """A pulsar simulated in numpy with the real files' shapes: 3 backends observed in 1-s
    sub-bands, a 3-parameter design matrix (offset, F0, F1), white noise at the stated σ."""
    rng = np.random.default_rng(seed)
    be = np.array(["430_PUPPI", "L-wide_PUPPI", "Rcvr_800_GUPPI"])[rng.integers(0, 3, n)]
    t = np.sort(4.6e9 + rng.uniform(0, 4e8, n // 4)).repeat(4)[:n] + np.tile(np.arange(4) * 0.3, n // 4 + 1)[:n]
    err = rng.uniform(1e-7, 2e-6, n)
    dt = t - t.mean()
    M = np.column_stack([np.ones(n), -dt / 300.0, -0.5 * dt**2 / 300.0])
    name = "J0000+0000"
    nd = {f"{name}_{b}_{k}": v for b in set(be.tolist()) for k, v in (("efac", 1.1), ("log10_t2equad", -6.5),
                                                                        ("log10_ecorr", -6.2))}
    nd.update({f"{name}_red_noise_log10_A": -14.0, f"{name}_red_noise_gamma": 4.33})
    return FeatherPulsar(name=name, toas_s=t, stoas_s=t - 400.0, toaerrs_s=err,
                         residuals_s=err * rng.standard_normal(n), freqs_mhz=rng.uniform(400, 2000, n),
                         backend_flags=be,
                         flags={"f": be, "fe": np.array([b.split("_")[0] for b in be]), "pta": np.full(n, "NANOGrav")},
                         Mmat=M, sunssb=rng.standard_normal((n, 6)), pos_t=rng.standard_normal((n, 3)),
                         planetssb=rng.standard_normal((n, 9, 6)), pos=np.array([0.6, 0.0, 0.8]), phi=0.0, theta=0.64,
                         pdist=[1.0, 0.2], dm=10.0, dmx=None, noisedict=nd)


def test_simulated_pulsar_round_trip_two_readers(tmp_path):
    p = simulated_pulsar()
    path = tmp_path / "sim.feather"
    write_feather(path, p)
    ref = plain_read(path)
    q = read_feather(path)
    _same(p, q)
    assert_same_as_plain(q, ref)
    assert ref["meta"]["noisedict"] == p.noisedict
    assert set(ref["meta"]) == {"name", "pos", "phi", "theta", "pdist", "dm", "noisedict"}
    # the layout discovery's reader takes in file order: Mmat_0 … in order, flags_* after
    cols = pf.read_table(str(path)).column_names
    assert [c for c in cols if c.startswith("Mmat")] == [f"Mmat_{i}" for i in range(3)]
    assert cols[:6] == ["toas", "stoas", "toaerrs", "residuals", "freqs", "backend_flags"]


def test_write_is_atomic_on_error(tmp_path):
    p = simulated_pulsar(n=8)
    path = tmp_path / "a.feather"
    write_feather(path, p)
    before = path.read_bytes()
    bad = FeatherPulsar(**{**p.__dict__, "noisedict": {"x": float("nan")}})
    with pytest.raises(ValueError):
        write_feather(path, bad)
    assert path.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["a.feather"]


def test_pathlib_and_str_paths(tmp_path):
    p = simulated_pulsar(n=8)
    write_feather(str(tmp_path / "s.feather"), p)
    assert read_feather(pathlib.Path(tmp_path / "s.feather")).path == str(tmp_path / "s.feather")
