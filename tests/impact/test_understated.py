"""The *understated* headline of the impact report: only rows where the background dominates the
inflation are counted (understated > 1.5 with our GLS formal σ within 20 % of the published σ);
rows whose formal σ differs by more are listed apart with the factor.  Eight rows built here, the
expected classification written by hand (factors chosen exact in binary: 1.1875 = 1 + 3/16,
0.8125 = 1 − 3/16, 1.25, 0.75, 0.25)."""

from __future__ import annotations

import types

import pytest

from jaxtiming.impact.understated import (
    FORMAL_TOLERANCE,
    UNDERSTATED,
    formal_over_published,
    understated_lines,
    understated_summary,
)


def _row(psr, par, pub, formal, understated):
    return {"pulsar": psr, "parameter": par, "unit": "x", "published_value": 0.0, "published_error": pub,
            "formal_error": formal, "formal_error_wls": formal, "gwb_std": 0.1, "gwb_std_wls": 0.1,
            "ratio_wls": 1.0, "ratio_gls": 1.0, "ratio_gls_gwb": 1.0, "ratio_wls_white": 1.0,
            "understated": understated, "p_exceed_1sigma": 0.1, "p_exceed_2sigma": 0.01,
            "formal_over_published": None if pub is None else formal / pub}


ROWS = [
    _row("J1", "F0", 1.0, 1.0, 2.0),        # factor 1: by the background
    _row("J1", "F1", 1.0, 1.1875, 1.6),     # factor 1.1875 (within 0.2): by the background
    _row("J1", "PX", 1.0, 1.25, 3.0),       # factor 1.25: formal differs, not counted however large
    _row("J2", "F0", 2.0, 1.5, 0.9),        # factor 0.75: formal differs (smaller than published)
    _row("J2", "F1", 1.0, 1.0, 1.5),        # understated = 1.5 is not > 1.5: neither
    _row("J2", "PX", None, 1.0, None),      # no published σ: neither
    _row("J3", "F0", 1.0, 0.8125, 1.75),    # factor 0.8125 (within 0.2): by the background
    _row("J3", "F1", 4.0, 1.0, 0.5),        # factor 0.25: formal differs, the largest |log factor|
]
#: by hand: counted rows, largest understated first; rows listed apart, largest |ln factor| first
#: (|ln 0.25| = 1.39 > |ln 0.75| = 0.29 > |ln 1.25| = 0.22)
BY_BACKGROUND = [("J1", "F0"), ("J3", "F0"), ("J1", "F1")]
DIFFERS = [("J3", "F1", 0.25), ("J2", "F0", 0.75), ("J1", "PX", 1.25)]


def test_thresholds_are_the_issues():
    assert (UNDERSTATED, FORMAL_TOLERANCE) == (1.5, 0.2)


def test_classification_by_hand():
    s = understated_summary(ROWS)
    assert [(r["pulsar"], r["parameter"]) for r in s["by_background"]] == BY_BACKGROUND
    assert [(r["pulsar"], r["parameter"], r["formal_over_published"]) for r in s["formal_differs"]] == DIFFERS
    assert (s["n_by_background"], s["n_formal_differs"], s["rows"]) == (3, 3, 8)
    assert s["n_formal_differs_over_threshold"] == 1                          # J1 PX (3.0)
    assert [r["understated"] for r in s["by_background"]] == [2.0, 1.75, 1.6]
    assert formal_over_published(ROWS[5]) is None
    assert formal_over_published({"published_error": 0.0, "formal_error": 1.0}) is None


def _table(lines, heading):
    """(pulsar, parameter, formal/published text) of the table under the heading that starts with ``heading``."""
    i = next(k for k, line in enumerate(lines) if line.startswith(f"## {heading}"))
    out = []
    for line in lines[i + 1:]:
        if line.startswith("## "):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("| J"):
            out.append((cells[0], cells[1], cells[4]))
    return out


def test_readme_tables_by_hand():
    lines = understated_lines(ROWS)
    bg = _table(lines, "Published uncertainties the background understates")
    assert bg == [("J1", "F0", "1.00"), ("J3", "F0", "0.81"), ("J1", "F1", "1.19")]
    diff = _table(lines, "Formal error differs from the published one")
    assert diff == [("J3", "F1", "0.25"), ("J2", "F0", "0.75"), ("J1", "PX", "1.25")]
    empty = understated_lines([ROWS[4]])
    assert empty.count("None.") == 2


def test_readme_headline_counts(tmp_path):
    from jaxtiming.impact.report import write_readme

    config = {"array": "rel", "spectrum": "ng15", "amplitude": 2.4e-15, "amplitude_range": (1.8e-15, 3.1e-15),
              "band": (1e-9, 1e-7), "pulsar_term": True, "ecorr_dt_s": 1.0, "red_modes": None}
    write_readme(tmp_path, config=config, impacts=[types.SimpleNamespace(ntoa=10)] * 3, rows=ROWS, groups=[],
                 mc_summary=None, corr_summary=None, timing={"total_s": 1.0}, figures=[])
    text = (tmp_path / "README.md").read_text()
    assert "* 3 of 8 published uncertainties are understated by the background by more than ×1.5" in text
    assert "3 rows whose GLS formal error differs from the published one by more than 20 % are listed apart" in text


@pytest.mark.parametrize("pub, formal, want", [(1.0, 1.2, False), (1.0, 1.3, True), (1.0, 0.7, True)])
def test_formal_tolerance_edges(pub, formal, want):
    """1.2/1 − 1 = 0.19999999999999996 in float64: inside the 20 % (the rule is ≤)."""
    from jaxtiming.impact.understated import formal_differs

    assert formal_differs({"published_error": pub, "formal_error": formal}) is want
