"""The paper's question across releases: `jaxtiming impact` reports of the NANOGrav 9-year and
12.5-year (narrowband and wideband) releases, compared pulsar by pulsar and parameter by parameter.

Reads the ``parameters.csv`` and ``summary.json`` of three report folders (made by
``jaxtiming impact --array DIR``), keeps the pulsars and parameters the 9-year report shares with
each 12.5-year one, and writes

* ``docs/releases.md`` — the table (GLS error ratio in each release, the ratio of ratios, the
  TOA span of each data set) and the headline numbers, with the commands behind them;
* ``docs/release_comparison.png`` — the 12.5-year GLS error ratios against the 9-year ones
  (narrowband and wideband), one marker per pulsar and parameter, and the ratio's change
  against the change of span.

Run::

    jaxtiming impact --array ../shared/data/NANOGrav_9yv1 --ephem DE421 -o runs/9yr
    jaxtiming impact --array ../shared/data/NANOGrav_12yv4/narrowband --ephem DE440 -o runs/ng12nb
    jaxtiming impact --array ../shared/data/NANOGrav_12yv4/wideband --ephem DE440 -o runs/ng12wb
    python tools/compare_impact_releases.py runs/9yr runs/ng12nb runs/ng12wb
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import sys

import numpy as np

#: the parameters compared (those the error-ratio question is about; DMX and JUMPs are per-epoch
#: and per-system nuisance columns, summarised separately in each report)
PARAMETERS = ("F0", "F1", "ELONG", "ELAT", "RAJ", "DECJ", "PMELONG", "PMELAT", "PMRA", "PMDEC", "PX",
              "PB", "A1", "XDOT", "PBDOT", "TASC", "T0", "EPS1", "EPS2", "ECC", "OM", "M2", "SINI", "H3", "STIG")
KIND = {"F0": "spin", "F1": "spin", "PX": "parallax"}
for _k in ("ELONG", "ELAT", "RAJ", "DECJ", "PMELONG", "PMELAT", "PMRA", "PMDEC"):
    KIND[_k] = "astrometry"


def _rows(folder):
    out = {}
    with open(pathlib.Path(folder) / "parameters.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            out[(r["pulsar"], r["parameter"])] = r
    return out


def _spans(folder) -> dict:
    """TOA span [yr] per pulsar of the report's release (its tim files, paired as impact pairs them)."""
    from jaxtiming.io.array_spec import pair_release
    from jaxtiming.io.tim import read_tim

    s = json.loads((pathlib.Path(folder) / "summary.json").read_text())
    out = {}
    for stem, _, tim_path in pair_release(s["config"]["array"]).pairs:
        tim = read_tim(tim_path)
        mjd = tim.mjd_int + tim.mjd_frac
        out[stem.split("_")[0]] = float((mjd.max() - mjd.min()) / 365.25)
    return out


def compare(old, new):
    """Rows (pulsar, parameter, kind, ratio old, ratio new) of the parameters both reports list."""
    rows = []
    for (psr, par), r in new.items():
        if par not in PARAMETERS or (psr, par) not in old:
            continue
        rows.append((psr, par, KIND.get(par, "binary"), float(old[(psr, par)]["ratio_gls"]), float(r["ratio_gls"]),
                     float(old[(psr, par)]["understated"]), float(r["understated"])))
    return sorted(rows)


def figure(cmp, spans, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"spin": "C3", "astrometry": "C0", "parallax": "C2", "binary": "C7"}
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.6))
    for label, marker in (("narrowband", "o"), ("wideband", "^")):
        rows = cmp[label]
        for kind, c in colours.items():
            sel = [r for r in rows if r[2] == kind]
            if sel:
                ax[0].scatter([r[3] for r in sel], [r[4] for r in sel], s=22, marker=marker, c=c, alpha=0.75,
                              label=f"{kind}, 12.5-yr {label}")
        sp = [r for r in rows if r[2] == "spin" and r[0] in spans["9yr"] and r[0] in spans[label]]
        ax[1].scatter([spans[label][r[0]] / spans["9yr"][r[0]] for r in sp], [r[4] / r[3] for r in sp], s=26,
                      marker=marker, c=["C3" if r[1] == "F0" else "C1" for r in sp], alpha=0.8,
                      label=f"12.5-yr {label}: F0 (red), F1 (orange)")
    lo = min(min(r[3], r[4]) for v in cmp.values() for r in v)
    hi = max(max(r[3], r[4]) for v in cmp.values() for r in v)
    ax[0].plot([lo, hi], [lo, hi], "k--", lw=0.8)
    ax[0].set(xscale="log", yscale="log", xlabel="GLS error ratio, NANOGrav 9-year",
              ylabel="GLS error ratio, NANOGrav 12.5-year",
              title="ng15 background (A = 2.4e-15): ratio per pulsar and parameter")
    ax[0].legend(fontsize=7, loc="upper left")
    ax[1].axhline(1, color="k", lw=0.8, ls="--")
    ax[1].set(yscale="log", xlabel="TOA span 12.5-yr / 9-yr", ylabel="spin-parameter ratio 12.5-yr / 9-yr",
              title="spin parameters: the longer span raises the ratio")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("nine", help="impact report of the 9-year release")
    ap.add_argument("narrowband", help="impact report of the 12.5-year narrowband release")
    ap.add_argument("wideband", help="impact report of the 12.5-year wideband release")
    ap.add_argument("--docs", default=str(pathlib.Path(__file__).resolve().parents[1] / "docs"))
    a = ap.parse_args(argv)
    nine = _rows(a.nine)
    cmp = {"narrowband": compare(nine, _rows(a.narrowband)), "wideband": compare(nine, _rows(a.wideband))}
    spans = {"9yr": _spans(a.nine), "narrowband": _spans(a.narrowband), "wideband": _spans(a.wideband)}
    docs = pathlib.Path(a.docs)
    figure(cmp, spans, docs / "release_comparison.png")
    cfg = {k: json.loads((pathlib.Path(f) / "summary.json").read_text())["config"]
           for k, f in (("9yr", a.nine), ("narrowband", a.narrowband), ("wideband", a.wideband))}
    lines = ["# The paper's question across NANOGrav releases", "",
             "*Generated by `tools/compare_impact_releases.py` from three `jaxtiming impact` reports; "
             "regenerate with the commands in its docstring.*", "",
             f"Background: {cfg['9yr']['spectrum']} (A = {cfg['9yr']['amplitude']:g}, band "
             f"{cfg['9yr']['band'][0]:g}–{cfg['9yr']['band'][1]:g} Hz), pulsar term "
             f"{'on' if cfg['9yr']['pulsar_term'] else 'off'}; ephemeris DE421 for the 9-year release "
             "(its par files' own), DE440 for the 12.5-year one (its par files name DE436, which no package "
             "ships). Error ratio = the background's spread of a parameter under the GLS fit with the release's "
             "noise, over that fit's formal error (1: the published uncertainty already covers it).", ""]
    for label, rows in cmp.items():
        if not rows:
            continue
        r9 = np.array([r[3] for r in rows])
        r12 = np.array([r[4] for r in rows])
        q = r12 / r9
        spin = [r for r in rows if r[2] == "spin"]
        psrs = sorted({r[0] for r in rows})
        lines += [f"## 9-year vs 12.5-year {label}", "",
                  f"{len(psrs)} pulsars in both, {len(rows)} parameters. Ratio of ratios (12.5-yr / 9-yr): median "
                  f"{np.median(q):.3g}, range {q.min():.3g}–{q.max():.3g}; "
                  f"{int(np.sum(r12 > 1.5))} parameters above 1.5 in 12.5-yr against {int(np.sum(r9 > 1.5))} in 9-yr.",
                  ""]
        if spin:
            qs = np.array([r[4] / r[3] for r in spin])
            lines += [f"Spin parameters (F0, F1): ratio of ratios median {np.median(qs):.3g} "
                      f"(range {qs.min():.3g}–{qs.max():.3g}).", ""]
        lines += ["| pulsar | parameter | span 9-yr [yr] | span 12.5-yr [yr] | ratio 9-yr | ratio 12.5-yr | 12.5 / 9 |",
                  "|---|---|---|---|---|---|---|"]
        for psr, par, _, a9, a12, _, _ in rows:
            s9, s12 = spans["9yr"].get(psr, math.nan), spans[label].get(psr, math.nan)
            lines.append(f"| {psr} | {par} | {s9:.1f} | {s12:.1f} | {a9:.3g} | {a12:.3g} | {a12 / a9:.3g} |")
        lines.append("")
    lines += ["![GLS error ratios, 12.5-year against 9-year](release_comparison.png)", ""]
    (docs / "releases.md").write_text("\n".join(lines))
    json.dump({k: [dict(zip(("pulsar", "parameter", "kind", "ratio_9yr", "ratio_12yr", "understated_9yr",
                             "understated_12yr"), r)) for r in v] for k, v in cmp.items()},
              open(docs / "releases.json", "w"), indent=1)
    print(f"wrote {docs / 'releases.md'}, {docs / 'release_comparison.png'}, {docs / 'releases.json'}")


if __name__ == "__main__":
    sys.exit(main())
