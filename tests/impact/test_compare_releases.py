"""tools/compare_feather_releases.py: the kinds, medians, largest ratios and understated lists of a
hand-made summary (expectations worked out by hand), the provenance it writes, and the docs page's
generated section against its JSON."""

import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _tool():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import compare_feather_releases
    finally:
        sys.path.pop(0)
    return compare_feather_releases


def _row(ratio, understated=None, formal=1.0, published=1.0):
    return {"ratio_gls": ratio, "understated": ratio if understated is None else understated,
            "formal_error": formal, "published_error": published}


#: two pulsars; A par/tim-like (XDOT, FD1), B Feather-like (RAJ, an unlabelled column, DM)
SUMMARY = {"pulsars": {
    "A": {"F0": _row(4.0), "F1": _row(2.0, 2.1, formal=1.05), "ELONG": _row(1.0),
          "PMELONG": _row(1.2, 1.6, formal=1.3), "PX": _row(1.1), "XDOT": _row(1.05), "FD1": _row(1.0)},
    "B": {"F0": _row(2.0), "F1": _row(1.4), "RAJ": _row(3.0), "A1": _row(1.01), "PB": _row(1.03),
          "col_7": _row(9.0), "DM": _row(1.0)}}}


def test_kinds_medians_and_largest():
    t = _tool()
    a = t.aggregate(SUMMARY)
    assert a["pulsars"] == 2 and a["parameters"] == 11
    assert a["unlabelled"] == 1 and a["other"] == {"DM": 1, "FD1": 1}
    k = a["kinds"]
    assert list(k) == ["F0", "F1", "astrometry", "PX", "orbital"]
    expect = {"F0": (2, 2, 3.0, 4.0, "A:F0", 2), "F1": (2, 2, 1.7, 2.0, "A:F1", 1),
              "astrometry": (3, 2, 1.2, 3.0, "B:RAJ", 2), "PX": (1, 1, 1.1, 1.1, "A:PX", 0),
              "orbital": (3, 2, 1.03, 1.05, "A:XDOT", 0)}
    for kind, (n, npsr, med, mx, worst, under) in expect.items():
        v = k[kind]
        assert (v["n"], v["pulsars"], v["worst"], v["understated"]) == (n, npsr, worst, under), kind
        assert v["median"] == pytest.approx(med) and v["max"] == pytest.approx(mx), kind


def test_understated_lists_split_by_formal_error():
    t = _tool()
    a = t.aggregate(SUMMARY)
    u = a["understated"]
    assert [(x["pulsar"], x["parameter"]) for x in u["F1"]["background"]] == [("A", "F1")]
    assert u["F1"]["apart"] == []
    assert [(x["pulsar"], x["parameter"]) for x in u["astrometry"]["background"]] == [("B", "RAJ")]
    apart = u["astrometry"]["apart"]
    assert [(x["pulsar"], x["parameter"]) for x in apart] == [("A", "PMELONG")]
    assert apart[0]["formal_over_published"] == pytest.approx(1.3)
    assert u["PX"] == {"background": [], "apart": []}
    assert a["understated_pulsars"] == {"F1": ["A"], "astrometry": ["B"], "PX": []}


def test_f0_over_f1():
    q = _tool().f0_over_f1(SUMMARY)
    assert q == pytest.approx({"A": 2.0, "B": 2.0 / 1.4})


def test_parameter_kind():
    t = _tool()
    assert [t.parameter_kind(n) for n in ("F0", "PMDEC", "PX", "KIN", "EPS1DOT", "H3", "col_12", "DM1", "F2")] == \
        ["F0", "astrometry", "PX", "orbital", "orbital", "orbital", "unlabelled", None, None]


def test_common_spin_and_provenance(tmp_path):
    t = _tool()
    other = {"pulsars": {"A": {"F0": _row(8.0), "F1": _row(3.0)}, "C": {"F0": _row(1.0)}},
             "noise": {"A": {"components": ["white", "red"]}}}
    base = {**SUMMARY, "noise": {"A": {"components": ["white", "ecorr", "red"]}}}
    rows = t.common_spin(base, other, {"A": 9.0}, {"A": 16.0})
    assert [(r["pulsar"], r["parameter"], r["ratio_base"], r["ratio"]) for r in rows] == \
        [("A", "F0", 4.0, 8.0), ("A", "F1", 2.0, 3.0)]
    assert rows[0]["noise_base"] == "white+ecorr+red" and rows[0]["noise"] == "white+red"
    assert rows[0]["span_base_yr"] == 9.0 and rows[0]["span_yr"] == 16.0
    out = tmp_path / "runs" / "ng15"
    out.mkdir(parents=True)
    (out / "time.txt").write_text(
        '\tCommand being timed: "jaxtiming impact --feather /somewhere/shared/data/NANOGrav_15yv1_feather '
        '--spectrum ng15 -o /elsewhere/runs/ng15"\n\tElapsed (wall clock) time (h:mm:ss or m:ss): 2:03.50\n'
        "\tMaximum resident set size (kbytes): 2048\n")
    rec = t.timing_record(out)
    assert rec["command"] == ("jaxtiming impact --feather ../shared/data/NANOGrav_15yv1_feather --spectrum ng15 "
                              "-o runs/ng15")
    assert rec["wall_s"] == pytest.approx(123.5) and rec["max_rss_mb"] == pytest.approx(2.0)
    cfg = {"array": "/x/shared/data/NANOGrav_9yv1", "ephem": "DE421", "clock_dir": "/x/shared/data/clock",
           "noise_dir": None, "spectrum": "ng15", "feather": None}
    assert t.command_of(cfg, tmp_path / "runs" / "9yr") == ("jaxtiming impact --array ../shared/data/NANOGrav_9yv1 "
                                                            "--ephem DE421 --clock-dir ../shared/data/clock "
                                                            "--spectrum ng15 -o runs/9yr")


def test_docs_section_matches_its_json():
    """docs/feather_releases.md's generated section is the rendering of docs/feather_releases.json,
    and names no machine path and no date."""
    t = _tool()
    js, md = ROOT / "docs" / "feather_releases.json", ROOT / "docs" / "feather_releases.md"
    if not js.is_file():
        pytest.skip("docs/feather_releases.json not made yet (tools/compare_feather_releases.py)")
    result = json.loads(js.read_text())
    text = md.read_text()
    section = text[text.index(t.BEGIN):text.index(t.END) + len(t.END)]
    assert section == t.render_section(result)
    assert "/work/" not in text and result["generated"] not in text
