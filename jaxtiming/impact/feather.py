"""``impact --feather``: the pieces of the report that differ for a Feather release.

The members are :class:`~jaxtiming.release.feather_members.FeatherMember` (the files' design
matrices, noise dictionaries and column labels).  The files carry no parameter values and no
uncertainties, so the report's published uncertainty is the GLS formal error of the file's own
model, and *understated* equals the GLS ratio.  The Monte-Carlo check and the cross-pulsar
correlations are made as for a par/tim release (:mod:`jaxtiming.impact.montecarlo` takes a
Feather member's own times, direction and ``pdist``).
"""

from __future__ import annotations

import numpy as np

from jaxtiming.release.feather_binary import SHAPIRO_NAMES
from jaxtiming.release.feather_columns import KINDS, THRESHOLDS, kind_of
from jaxtiming.release.feather_members import load_feather
from jaxtiming.release.feather_orbit import ORBITAL_NAMES

__all__ = ["load_feather_members", "member_ntoa", "add_columns", "feather_summary",
           "feather_readme_lines", "kind_ratios", "RATIO_KINDS", "PAR_ORBITAL_NAMES"]

#: orbital parameters of par files that no Feather label uses (XDOT is A1DOT's par-file name; the
#: DDK and DD-family extras), so that a par/tim report's rows fall into the same kinds
PAR_ORBITAL_NAMES = ("XDOT", "XPBDOT", "KIN", "KOM", "SHAPMAX", "DR", "DTH", "A0", "B0")
#: the parameter kinds of the per-kind ratio table (orbital: the labels of feather_binary, and
#: :data:`PAR_ORBITAL_NAMES` for par/tim reports)
RATIO_KINDS = {"F0": ("F0",), "F1": ("F1",), "astrometry": ("RAJ", "DECJ", "ELONG", "ELAT", "PMRA", "PMDEC",
                                                           "PMELONG", "PMELAT"), "PX": ("PX",),
               "orbital": ORBITAL_NAMES + SHAPIRO_NAMES + PAR_ORBITAL_NAMES}


def load_feather_members(cfg, log):
    """The members of ``cfg.feather`` with ``cfg``'s ECORR epoch width and red-noise mode count."""
    return load_feather(cfg.feather, pulsars=cfg.pulsars, ecorr_dt_s=cfg.ecorr_dt_s, red_modes=cfg.red_modes,
                        progress=lambda i, n, name: log(f"  loaded {name} ({i}/{n})"))


def member_ntoa(m) -> int:
    return m.ntoa if getattr(m, "feather", False) else len(m.psr.toas)


def add_columns(rows, members) -> None:
    """Each row's ``column``: the parameter's column index in its file."""
    cols = {m.name: m.columns for m in members}
    for r in rows:
        r["column"] = cols[r["pulsar"]].get(r["parameter"])


def kind_ratios(rows, fit: str = "gls") -> dict:
    """{kind: {n, median, max, worst}} of ``ratio_<fit>`` over the rows (:data:`RATIO_KINDS`)."""
    out = {}
    for k, names in RATIO_KINDS.items():
        rs = [(r[f"ratio_{fit}"], r) for r in rows if r["parameter"] in names and r[f"ratio_{fit}"] is not None]
        if rs:
            v = np.array([x for x, _ in rs])
            w = rs[int(np.argmax(v))][1]
            out[k] = {"n": len(rs), "median": float(np.median(v)), "max": float(v.max()),
                      "worst": f"{w['pulsar']}:{w['parameter']}"}
    return out


def feather_summary(members, rows) -> dict:
    """summary.json's ``feather``: per pulsar the label, kind and match quality of every column,
    counts per kind, the thresholds, and what the files do not carry."""
    counts = {k: 0 for k in KINDS}
    per = {}
    for m in members:
        for lab in m.labels:
            counts[lab.kind] += 1
        per[m.name] = {"file": m.fp.path, "columns": [
            {"column": lab.index, "label": lab.label, "kind": lab.kind, "quality": lab.quality,
             "candidate": lab.candidate, "next_quality": lab.next_quality} for lab in m.labels]}
    return {"counts": counts, "thresholds": dict(THRESHOLDS), "ratio_gls_by_kind": kind_ratios(rows), "pulsars": per,
            "published": "none in the files: published_error is the GLS formal error of the file's own model"}


def feather_readme_lines(members, rows) -> list:
    counts = {k: 0 for k in KINDS}
    for m in members:
        for lab in m.labels:
            counts[kind_of(lab.label)] += 1
    lines = ["", "## Feather files", "",
             f"{len(members)} Feather files. The design matrix of each pulsar is the file's own `Mmat` and its noise "
             "model the file's noise dictionary. The files carry **no parameter values and no uncertainties**: "
             "the *published* uncertainty here is the GLS formal error of the file's own model (design matrix and "
             "noise dictionary), so *understated* equals the GLS ratio, and no published value is given.",
             "",
             "The columns carry no names either: each is labelled by matching it against what the timing model "
             "gives for the pulsar from the file's contents (`jaxtiming.release.feather_columns`; quality q = sine "
             "of the angle between the column and the candidate's span; thresholds "
             + ", ".join(f"{k} {v:g}" for k, v in THRESHOLDS.items())
             + "). A column no candidate matches is `col_<i>` (its index in the file). Orbital parameters are "
             "named from the orbit read off the A1 column (its period and phase, Kepler's e and ω where the orbit is "
             "eccentric; `jaxtiming.release.feather_orbit`): the files carry no binary model. Labels per kind: "
             + ", ".join(f"{k} {v}" for k, v in counts.items() if v) + ".",
             "", "Each listed parameter's `column` (in `parameters.csv` and `summary.json`) is its index in the file; "
             "`summary.json` → `feather` gives every column's label and match quality."]
    lines += ["", "GLS error ratio per parameter kind: "
              + "; ".join(f"{k} median {v['median']:.3g}, largest {v['max']:.3g} ({v['worst']}, {v['n']} parameters)"
                          for k, v in kind_ratios(rows).items() if v["n"]) + "."]
    return lines
