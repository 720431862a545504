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


def release_spans(folder) -> dict:
    """TOA span [yr] per pulsar of a report's release: its tim files (paired as impact pairs them),
    or, for an ``impact --feather`` report, the barycentric TOAs of each pulsar's Feather file."""
    s = json.loads((pathlib.Path(folder) / "summary.json").read_text())
    out = {}
    if s["config"].get("feather") is not None:
        from jaxtiming.io.feather import read_feather  # lazy: only Feather reports need it

        for name, p in s["feather"]["pulsars"].items():
            t = read_feather(p["file"]).toas_s
            out[name] = float((t.max() - t.min()) / (365.25 * 86400.0))
        return out
    from jaxtiming.io.array_spec import pair_release  # lazy: only par/tim reports need it
    from jaxtiming.io.tim import read_tim  # lazy: as pair_release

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
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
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
    ax[0].legend(fontsize=6.5, loc="lower right")
    ax[1].axhline(1, color="k", lw=0.8, ls="--")
    ax[1].set(yscale="log", xlabel="TOA span 12.5-yr / 9-yr", ylabel="spin-parameter ratio 12.5-yr / 9-yr",
              title="F0, F1: change of the ratio against the change of span")
    ax[1].legend(fontsize=7)
    nbwb = cmp.get("narrowband_vs_wideband", [])
    for kind, c in colours.items():
        sel = [r for r in nbwb if r[2] == kind]
        if sel:
            ax[2].scatter([r[3] for r in sel], [r[4] for r in sel], s=22, c=c, alpha=0.75, label=kind)
    if nbwb:
        lo2 = min(min(r[3], r[4]) for r in nbwb)
        hi2 = max(max(r[3], r[4]) for r in nbwb)
        ax[2].plot([lo2, hi2], [lo2, hi2], "k--", lw=0.8)
    ax[2].set(xscale="log", yscale="log", xlabel="GLS error ratio, 12.5-year narrowband",
              ylabel="GLS error ratio, 12.5-year wideband", title="the same pulsars: narrowband vs wideband fit")
    ax[2].legend(fontsize=7, loc="lower right")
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
    nine, nb, wb = _rows(a.nine), _rows(a.narrowband), _rows(a.wideband)
    cmp = {"narrowband": compare(nine, nb), "wideband": compare(nine, wb), "narrowband_vs_wideband": compare(nb, wb)}
    spans = {"9yr": release_spans(a.nine), "narrowband": release_spans(a.narrowband),
             "wideband": release_spans(a.wideband)}
    docs = pathlib.Path(a.docs)
    figure(cmp, spans, docs / "release_comparison.png")
    summ = {k: json.loads((pathlib.Path(f) / "summary.json").read_text())
            for k, f in (("9yr", a.nine), ("narrowband", a.narrowband), ("wideband", a.wideband))}
    cfg = {k: v["config"] for k, v in summ.items()}

    def comps(release, psr):
        n = (summ[release].get("noise") or {}).get(psr) or {}
        return "+".join(n.get("components", [])) or "?"
    lines = ["# The paper's question across NANOGrav releases", "",
             "*Generated by `tools/compare_impact_releases.py` from three `jaxtiming impact` reports; "
             "regenerate with the commands in its docstring.*", "",
             "The same question for the GW analyses' Feather files (NANOGrav 15-year, EPTA DR2), per parameter kind: "
             "[feather_releases.md](feather_releases.md).", "",
             f"Background: {cfg['9yr']['spectrum']} (A = {cfg['9yr']['amplitude']:g}, band "
             f"{cfg['9yr']['band'][0]:g}–{cfg['9yr']['band'][1]:g} Hz), pulsar term "
             f"{'on' if cfg['9yr']['pulsar_term'] else 'off'}; ephemeris DE421 for the 9-year release "
             "(its par files' own), DE440 for the 12.5-year one (its par files name DE436, which no package "
             "ships). Error ratio = the background's spread of a parameter under the GLS fit with the release's "
             "noise, over that fit's formal error (1: the published uncertainty already covers it).", "",
             "How to read it. The ratio measures the background's power that the fit's covariance does not "
             "hold. A longer span puts more of the background's red spectrum inside the band where F0 and F1 "
             "absorb it, so spin-parameter ratios rise with the span where the noise model stays the same. "
             "Where a release models more red noise than the other (the noise components are named below), "
             "the GLS formal errors already include part of the low-frequency power and the ratio falls. "
             "Astrometric, parallax and binary parameters stay near 1 in both releases: their signatures are "
             "at one year, the orbital period or its harmonics, where the ng15 background is weak. "
             "Narrowband and wideband fits of the same 12.5-year pulsar give ratios within tens of per cent; "
             "they differ in the number of TOAs, in ECORR (narrowband only) and in how DM is constrained "
             "(DMX from TOAs across frequency against DMX from the DM measurements).", ""]
    titles = {"narrowband": "9-year vs 12.5-year narrowband", "wideband": "9-year vs 12.5-year wideband",
              "narrowband_vs_wideband": "12.5-year narrowband vs 12.5-year wideband (the same pulsars)"}
    cols = {"narrowband": ("9-yr", "12.5-yr NB"), "wideband": ("9-yr", "12.5-yr WB"),
            "narrowband_vs_wideband": ("12.5-yr NB", "12.5-yr WB")}
    spans["narrowband_vs_wideband"] = spans["wideband"]
    for label, rows in cmp.items():
        if not rows:
            continue
        c0, c1 = cols[label]
        first = spans["9yr"] if label != "narrowband_vs_wideband" else spans["narrowband"]
        r9 = np.array([r[3] for r in rows])
        r12 = np.array([r[4] for r in rows])
        q = r12 / r9
        spin = [r for r in rows if r[2] == "spin"]
        psrs = sorted({r[0] for r in rows})
        lines += [f"## {titles[label]}", "",
                  f"{len(psrs)} pulsars in both, {len(rows)} parameters. Ratio of ratios ({c1} / {c0}): median "
                  f"{np.median(q):.3g}, range {q.min():.3g}–{q.max():.3g}; "
                  f"{int(np.sum(r12 > 1.5))} parameters above 1.5 in {c1} against {int(np.sum(r9 > 1.5))} in {c0}.",
                  ""]
        if spin:
            qs = np.array([r[4] / r[3] for r in spin])
            lines += [f"Spin parameters (F0, F1): ratio of ratios median {np.median(qs):.3g} "
                      f"(range {qs.min():.3g}–{qs.max():.3g}).", ""]
            order = sorted(spin, key=lambda r: r[4] / r[3])
            rel0 = "9yr" if label != "narrowband_vs_wideband" else "narrowband"
            rel1 = "wideband" if label != "narrowband" else "narrowband"
            show = lambda r: (f"{r[0]} {r[1]} {r[3]:.3g} → {r[4]:.3g} (noise {comps(rel0, r[0])} → "  # noqa: E731
                              f"{comps(rel1, r[0])})")
            lines += ["Largest decreases: " + "; ".join(show(r) for r in order[:3]) + ".",
                      "Largest increases: " + "; ".join(show(r) for r in order[-3:][::-1]) + ".", ""]
        lines += [f"| pulsar | parameter | span {c0} [yr] | span {c1} [yr] | ratio {c0} | ratio {c1} | {c1} / {c0} |",
                  "|---|---|---|---|---|---|---|"]
        for psr, par, _, a9, a12, _, _ in rows:
            s9, s12 = first.get(psr, math.nan), spans[label].get(psr, math.nan)
            lines.append(f"| {psr} | {par} | {s9:.1f} | {s12:.1f} | {a9:.3g} | {a12:.3g} | {a12 / a9:.3g} |")
        lines.append("")
    lines += ["![GLS error ratios: 12.5-year against 9-year, ratio change against span change, wideband against "
              "narrowband](release_comparison.png)", ""]
    (docs / "releases.md").write_text("\n".join(lines))
    json.dump({k: [dict(zip(("pulsar", "parameter", "kind", "ratio_9yr", "ratio_12yr", "understated_9yr",
                             "understated_12yr"), r)) for r in v] for k, v in cmp.items()},
              open(docs / "releases.json", "w"), indent=1)
    print(f"wrote {docs / 'releases.md'}, {docs / 'release_comparison.png'}, {docs / 'releases.json'}")


if __name__ == "__main__":
    sys.exit(main())
