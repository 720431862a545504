"""The report of `jaxtiming paper`: tables (Markdown, LaTeX, CSV), the claims with numbers,
``README.md`` (the reproduction summary) and ``summary.json``."""

from __future__ import annotations

import csv
import io
import json
import math
from statistics import NormalDist

import numpy as np

from jaxtiming.io.output import atomic_write_text
from jaxtiming.paper.compute import (
    ASTROMETRIC,
    TABLE_PARAMS,
    grid,
    limit_implied_by_published_table,
    limit_mc_error,
    moments,
)
from jaxtiming.paper.config import (
    ECLIPTIC_LATITUDE_PAPER,
    JUMP_STRUCTURES,
    PUBLISHED_LIMITS,
    PULSARS,
    VLBI_PARALLAX,
)

__all__ = ["write_all", "explain_rows", "claims"]

FACTOR = 2.0          # the agreement criterion for Tables 1-2


def _within(a, b, factor=FACTOR):
    return a > 0 and b > 0 and 1.0 / factor <= a / b <= factor


#: switches that replace the row's TOAs (they show what another data set gives, not a cause on
#: this one): listed among the switches tried, never used to explain a row
OTHER_DATA_SWITCH = "sampling:"


def explain_rows(rows, switches, data_set: str):
    """Every row gets ``explained``: within a factor 2 of the published ratio; else the switch on
    the row's own data set (``data_set``) whose value comes nearest the published ratio, if one
    lands within a factor 2; else ``"no single switch found"`` with the nearest switch tried.
    ``switches_tried`` lists every switch's value for the row (those on other TOAs included)."""
    for p, row in rows.items():
        row["within_factor_2"] = _within(row["ratio"], row["published_ratio"])
        row["switches_tried"] = {}
        if row["within_factor_2"]:
            row["explained"] = {"verdict": "within a factor 2", "switch": None, "value_with_switch": None,
                                "data_set": data_set}
            continue
        best = nearest = None
        for sw, vals in switches.items():
            if sw.startswith("exact prediction") or p not in vals:
                continue
            v = vals[p]
            row["switches_tried"][sw] = v
            if sw.startswith(OTHER_DATA_SWITCH):
                continue
            d = abs(math.log(v / row["published_ratio"])) if v > 0 else math.inf
            if nearest is None or d < nearest[0]:
                nearest = (d, sw, v)
            if _within(v, row["published_ratio"]) and (best is None or d < best[0]):
                best = (d, sw, v)
        if best is not None:
            row["explained"] = {"verdict": "switch found", "switch": best[1], "value_with_switch": best[2],
                                "data_set": data_set}
        else:
            row["explained"] = {"verdict": "no single switch found", "switch": None, "value_with_switch": None,
                                "data_set": data_set,
                                "nearest_switch": None if nearest is None else nearest[1],
                                "nearest_value": None if nearest is None else nearest[2]}
    return rows


def _nearest(amps, a):
    return int(np.argmin(np.abs(np.log(np.asarray(amps)) - math.log(a))))


def _user_params(names):
    return [i for i, n in enumerate(names) if n != "Offset" and not n.startswith("JUMP")]


def claims(results, cfg):
    """The paper's claims, each with the numbers that test it."""
    def isf(p):                       # the normal's inverse survival function (stdlib)
        return NormalDist().inv_cdf(1.0 - p)

    c = {}
    for name in PULSARS:
        r = results["pulsars"][name]
        g = r["grid"]
        names = list(g["parameters"])
        amps = np.asarray(g["amplitudes"])
        std = g["offset"].std(axis=1, ddof=1)
        ratio = std / g["formal_error"][:, 0]
        R = g["offset"].shape[1]
        idx = _user_params(names)
        i5 = _nearest(amps, 5e-15)
        at5 = {names[j]: float(ratio[i5, j]) for j in idx}
        nospin = {k: v for k, v in at5.items() if k not in ("F0", "F1")}
        top = sorted(nospin.items(), key=lambda kv: -kv[1])[:3]
        # no bias: z of the mean at every (amplitude, parameter), Bonferroni-corrected
        z = g["offset"].mean(axis=1)[:, idx] / (std[:, idx] / math.sqrt(R))
        n_tests = z.size
        z_crit = float(isf(0.025 / n_tests))
        bias = {"normal_grid": {"max_abs_z": float(np.abs(z).max()), "tests": n_tests,
                                "bonferroni_5pc_threshold": z_crit}}
        for band, res in r["bands"].items():
            nb = list(res["parameters"])
            jb = _user_params(nb)
            sb = res["offset"].std(axis=1, ddof=1)[:, jb]
            zb = res["offset"].mean(axis=1)[:, jb] / (sb / math.sqrt(res["offset"].shape[1]))
            bias[f"{band}_band_xdot_fit"] = {"max_abs_z": float(np.abs(zb).max()), "tests": zb.size,
                                             "bonferroni_5pc_threshold": float(isf(0.025 / zb.size))}
        # Gaussianity at A = 1e-14 (the table run)
        tab = r["table_sweep"]
        tn = list(tab["parameters"])
        ti = _user_params(tn)
        sk, ku, se_s, se_k = moments(tab["offset"][0][:, ti])
        gauss = {"skewness": dict(zip([tn[i] for i in ti], map(float, sk))),
                 "excess_kurtosis": dict(zip([tn[i] for i in ti], map(float, ku))),
                 "se_skewness": se_s, "se_kurtosis": se_k,
                 "max_abs_skew_in_se": float(np.abs(sk).max() / se_s),
                 "max_abs_kurt_in_se": float(np.abs(ku).max() / se_k)}
        # linearity of the GWB part of the error ratio over 1e-15-5e-14
        lin = {}
        sel = amps <= 5e-14
        for p in ASTROMETRIC:
            j = names.index(p)
            gw = np.sqrt(np.maximum(ratio[:, j] ** 2 - 1.0, 0.0))
            m = sel & (ratio[:, j] >= 1.5)
            if m.sum() >= 2:
                k = float(np.sum(gw[m] * amps[m]) / np.sum(amps[m] ** 2))
                lin[p] = {"slope_per_1e-14": k * 1e-14, "max_rel_dev": float(np.max(np.abs(gw[m] / (k * amps[m]) - 1))),
                          "points": int(m.sum())}
        # EFAC: mean reduced chi2 against A, MC and exact
        dof = r["ntoa"] - len(names)
        chi2r = g["chi2"].mean(axis=1) / dof
        pred = np.asarray(r["predicted"]["chi2_reduced"])
        above2 = np.flatnonzero(chi2r >= 2.0)
        efac = {"amplitudes": amps.tolist(), "mc_chi2_reduced": chi2r.tolist(), "predicted": pred.tolist(),
                "max_rel_diff_mc_vs_predicted": float(np.max(np.abs(chi2r / pred - 1))),
                "amplitude_chi2r_2": float(amps[above2[0]]) if above2.size else None}
        # spectral leakage: astrometric ratios at A = 5e-13 in the normal band and around 1/yr, 2/yr
        leak = {}
        for lab, res in r["leakage"].items():
            nl = list(res["parameters"])
            leak[lab] = {p: float(res["offset"][0, :, nl.index(p)].std(ddof=1) / res["formal_error"][0, 0, nl.index(p)])
                         for p in ASTROMETRIC}
        # phase wrapping (ultralow band)
        w, wl = r["wrap"], r["wrap_linear"]
        nw = list(w["parameters"])
        wrap = {"amplitudes": list(map(float, w["amplitudes"])),
                "phase_ok_fraction": w["phase_ok"].mean(axis=1).tolist(),
                "exceeds_half_period_fraction": r.get("wrap_exceed", []),
                "ratio_tracked": {p: (w["offset"][:, :, nw.index(p)].std(axis=1, ddof=1)
                                      / w["formal_error"][:, 0, nw.index(p)]).tolist() for p in ("F0", "PX", "PBDOT")},
                "ratio_no_wrap": {p: (wl["offset"][:, :, nw.index(p)].std(axis=1, ddof=1)
                                      / wl["formal_error"][:, 0, nw.index(p)]).tolist() for p in ("F0", "PX", "PBDOT")}}
        c[name] = {"ratio_at_5e-15": {"amplitude": float(amps[i5]), "max_incl_spin": max(at5.items(), key=lambda kv: kv[1]),
                                      "top_excl_spin": top},
                   "bias": bias, "gaussianity": gauss, "linearity": lin, "efac": efac, "leakage": leak,
                   "phase_wrapping": wrap}
    return c


def _limits_summary(results):
    out = {}
    for name in PULSARS:
        lims = results["pulsars"][name]["limits"]
        for key, lim in lims.items():
            d = out.setdefault(key, {})
            pub = PUBLISHED_LIMITS.get(key, {}).get(name)
            d[name] = {"scaled": lim["scaled"]["limit"], "unscaled": lim["unscaled"]["limit"],
                       "reached_scaled": lim["scaled"]["reached"], "reached_unscaled": lim["unscaled"]["reached"],
                       "published": pub,
                       "predicted_scaled": lim["predicted"]["scaled"]["limit"],
                       "predicted_unscaled": lim["predicted"]["unscaled"]["limit"],
                       "mc_rel_error_unscaled": limit_mc_error(lim["predicted"]["unscaled"].get("dP_dlnA"),
                                                               lim.get("realisations", 0))}
    pl = out["powerlaw"]
    for name in PULSARS:
        d = pl[name]
        d["switches_predicted_unscaled"] = results["pulsars"][name].get("limit_switches", {})
        d["predicted_gradient"] = results["pulsars"][name].get("limit_gradient", {})
        implied, _ = limit_implied_by_published_table(name, grid((1e-15, 1e-11, 4001)))
        d["implied_by_published_table"] = implied
        pub = PUBLISHED_LIMITS["powerlaw"][name]
        cands = {k: d[k] for k in ("scaled", "unscaled") if d[k] is not None}
        d["nearest_convention"] = (min(cands, key=lambda k: abs(math.log(cands[k] / pub))) if cands else None)
    for d in out.values():
        for name in PULSARS:
            for conv in ("scaled", "unscaled"):
                a, b = d[name][conv], pl[name][conv]
                d[name][f"relative_to_powerlaw_{conv}"] = (a / b) if (a is not None and b is not None) else None
            a, b = d[name]["predicted_unscaled"], pl[name]["predicted_unscaled"]
            d[name]["predicted_relative_to_powerlaw_unscaled"] = (a / b) if (a and b) else None
    return out


def _fmt(x, digits=3):
    if x is None:
        return "—"
    if isinstance(x, bool):
        return str(x)
    return f"{x:.{digits}g}"


def _table_md(name, rows):
    lines = [f"### {name}", "",
             "Errors in units of the paper's last digit; ratio = spread of the fitted value over the "
             "realisations / unperturbed formal error.", "",
             "| parameter | value | formal (ours / paper) | GWB-induced (ours / paper) | ratio ours | ratio paper | ours/paper | cause shown by a switch |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in TABLE_PARAMS:
        if p not in rows:
            continue
        r = rows[p]
        d = r["digit_par_units"]
        ex = r["explained"]
        exs = "within 2×" if r["within_factor_2"] else (
            f"{ex['switch']}: {ex['value_with_switch']:.3g}" if ex["switch"] else
            "no single switch found" + (f" (nearest: {ex['nearest_switch']}, {ex['nearest_value']:.3g})"
                                        if ex.get("nearest_switch") else ""))
        lines.append(f"| {p}{' (c)' if p == 'XDOT' else ''} | {r['value']} | {r['formal_error'] / d:.3g} / "
                     f"{r['published_formal_error'] / d:.3g} | {r['gwb_error'] / d:.3g} / {r['published_gwb_error'] / d:.3g} | "
                     f"{r['ratio']:.3g} | {r['published_ratio']:g} | {r['ratio'] / r['published_ratio']:.2f} | {exs} |")
    lines.append("")
    lines.append("(c) XDOT from a separate fit that includes it (the tables' footnote c).")
    return "\n".join(lines)


def _table_tex(name, rows):
    out = [r"\begin{tabular}{lllllll}", r"\hline",
           r"Parameter & Value & Formal (ours/paper) & GWB (ours/paper) & Ratio & Paper & Ours/paper \\", r"\hline"]
    for p in TABLE_PARAMS:
        if p in rows:
            r = rows[p]
            d = r["digit_par_units"]
            out.append(f"{p} & {r['value']} & {r['formal_error'] / d:.3g}/{r['published_formal_error'] / d:.3g} & "
                       f"{r['gwb_error'] / d:.3g}/{r['published_gwb_error'] / d:.3g} & {r['ratio']:.3g} & "
                       f"{r['published_ratio']:g} & {r['ratio'] / r['published_ratio']:.2f} \\\\")
    out += [r"\hline", r"\end{tabular}", f"% PSR {name}"]
    return "\n".join(out)


def write_all(out, results, cfg):
    psrs = results["pulsars"]
    summary = {"tables": {}, "upper_limits": {}, "figures": results["figures"],
               "timing_s": results["timing_s"], "mode": results["mode"],
               "config": {"amplitudes": list(cfg.grid_amplitudes), "realisations": cfg.realisations,
                          "sources": cfg.sources, "generator": cfg.generator, "band": list(cfg.band),
                          "seed": cfg.seed, "quick": cfg.quick_mode, "table_amplitude": cfg.table_amplitude,
                          "table_realisations": cfg.table_realisations,
                          "limit_amplitudes": list(cfg.limit_amplitudes), "limit_realisations": cfg.limit_realisations,
                          "jumps": cfg.jumps, "common_random": cfg.common_random},
               "jump_structure": {n: psrs[n]["jumps"] for n in PULSARS},
               "ephemeris": {n: psrs[n].get("ephemeris", "") for n in PULSARS}}
    md_tables = []
    for name in PULSARS:
        rows = explain_rows(psrs[name]["table"], psrs[name]["switches"],
                            "built-in" if summary["mode"] == "builtin" else "real TOAs")
        summary["tables"][name] = {p: {k: rows[p][k] for k in ("value", "formal_error", "gwb_error", "ratio",
                                                               "published_ratio", "explained", "ratio_scaled",
                                                               "within_factor_2", "switches_tried")}
                                   for p in rows}
        md_tables.append(_table_md(name, rows))
        stem = "table1_J0437-4715" if name == "J0437-4715" else "table2_J1713+0747"
        atomic_write_text(out / f"{stem}.md", md_tables[-1] + "\n")
        atomic_write_text(out / f"{stem}.tex", _table_tex(name, rows) + "\n")
        fh = io.StringIO(newline="")
        w = csv.writer(fh)
        w.writerow(["parameter", "value", "formal_error", "gwb_error", "ratio", "published_formal_error",
                    "published_gwb_error", "published_ratio", "explained_switch", "value_with_switch"])
        for p in TABLE_PARAMS:
            if p in rows:
                r = rows[p]
                ex = r["explained"]
                w.writerow([p, r["value"], r["formal_error"], r["gwb_error"], r["ratio"],
                            r["published_formal_error"], r["published_gwb_error"], r["published_ratio"],
                            ex["switch"] or ("" if r["within_factor_2"] else ex["verdict"]),
                            "" if ex["value_with_switch"] is None else ex["value_with_switch"]])
        atomic_write_text(out / f"{stem}.csv", fh.getvalue())
        summary["tables"][name]["_switches"] = psrs[name]["switches"]
    summary["upper_limits"] = _limits_summary(results)
    summary["claims"] = claims(results, cfg)
    summary["sampling"] = results["sampling"]
    if "schedule_spread" in results:
        summary["schedule_spread"] = results["schedule_spread"]
    atomic_write_text(out / "table3_limits.md", _table3_md(summary["upper_limits"]) + "\n")
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=_json_default))
    atomic_write_text(out / "README.md", _readme(summary, md_tables, cfg, results))
    return summary


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(type(x))


def _table3_md(ul):
    lines = ["| spectrum | PSR | σ_T2 scaled | σ_T2 unscaled (± Monte-Carlo error) | predicted (scaled / unscaled) | published | implied by the paper's Table 1/2 rows | broken / power law (MC unscaled; exact) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for key, d in ul.items():
        for name in PULSARS:
            e = d[name]
            sc = _fmt(e["scaled"]) if e["reached_scaled"] else "not reached"
            us = _fmt(e["unscaled"]) if e["reached_unscaled"] else "not reached"
            if e["reached_unscaled"] and e.get("mc_rel_error_unscaled"):
                us += f" (± {e['mc_rel_error_unscaled']:.0%})"
            lines.append(f"| {key} | {name} | {sc} | {us} | {_fmt(e['predicted_scaled'])} / {_fmt(e['predicted_unscaled'])} | "
                         f"{_fmt(e['published'])} | {_fmt(e.get('implied_by_published_table'))} | "
                         f"{_fmt(e['relative_to_powerlaw_unscaled'])}; {_fmt(e.get('predicted_relative_to_powerlaw_unscaled'))} |")
    return "\n".join(lines)


def _jumps_md(js):
    """The JUMP-structure scores (rms ln(ours/published) over the evidence rows), the fitted one bold."""
    labels = [k for k in JUMP_STRUCTURES if any(k in v["scores"] for v in js.values())]
    lines = ["| PSR | " + " | ".join(labels) + " | fitted |", "| --- " * (len(labels) + 2) + "|"]
    for name, v in js.items():
        cells = [("**{:.3f}**" if k == v["adopted"] else "{:.3f}").format(v["scores"][k]) if k in v["scores"] else "—"
                 for k in labels]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {v['adopted'] or 'as loaded'} ({v['chosen_by']}) |")
    return "\n".join(lines)


def _readme(s, md_tables, cfg, results):
    cl = s["claims"]
    samp = s["sampling"]
    ul = s["upper_limits"]
    L = ["# Reproduction of Ellis, McLaughlin & Verbiest (2012)", "",
         f"Made by `jaxtiming paper`{' --quick (reduced grid: numbers are indicative only)' if cfg.quick_mode else ''}, "
         f"on {'real data' if s['mode'] == 'data' else 'the built-in pulsars'} "
         f"({', '.join(f'{n}: ' + results['pulsars'][n]['source'] for n in PULSARS)}); "
         f"{cfg.generator} generator, {cfg.sources} sources a realisation, band {cfg.band[0]:g}–{cfg.band[1]:g} Hz, "
         f"pulsar term on, fresh white noise at the TOA uncertainties, linearised fit, seed {cfg.seed}, "
         + ("the same random numbers at every amplitude of a sweep (--common-random). " if cfg.common_random
            else "independent realisations at every amplitude. ") +
         f"Total time {s['timing_s']['total']:.0f} s.", "",
         "Provenance: Tables 1–3 and Figures 2–4 and 7 come from the full Monte Carlo "
         f"({cfg.realisations} realisations × {cfg.grid_amplitudes[2]} amplitudes for the grid, "
         f"{cfg.table_realisations} at exactly A = 1e-14 for the tables, {cfg.limit_realisations} × "
         f"{cfg.limit_amplitudes[2]} amplitudes over 1e-14–1e-12 per spectrum for Table 3). The switch values "
         "that explain a row, the predicted upper limits, Figure 8's lines and the sampling test come from the exact "
         "Gaussian prediction (`jaxtiming predict`), which agrees with the Monte Carlo (Figure 8).", "",
         "## The fit's JUMP structure", "",
         "Neither the paper nor its sources (Verbiest et al. 2008, 2009) list the JUMPs (backend offsets) they "
         "fitted, and the JUMPs change the error ratios (a JUMP per backend era absorbs that era's slow GWB signal). "
         "Unless `--jumps` names one, each pulsar's structure is inferred from the published table: of the structures "
         "below, the one whose predicted ratios (exact prediction, A = 1e-14) lie nearest the paper's over the binary "
         "and DM rows (" + ", ".join(s["jump_structure"][PULSARS[0]]["rows"]) + " where the table has them), by the "
         "rms of ln(ours/published). The astrometric rows are not used: they test the choice. The other structures are "
         "switches (`JUMPs: …`).", "", _jumps_md(s["jump_structure"]), "", "## Tables 1 and 2 (A = 1e-14)", ""]
    L += md_tables
    L += ["", "A row outside a factor 2 of the paper's ratio is explained when one switch (one assumption changed, "
          "on the row's own data set; value from the exact prediction unless marked Monte Carlo) brings it within a "
          "factor 2; otherwise it says \"no single switch found\" with the nearest. Switches that replace the TOAs "
          "(`sampling: …`) show what another data set gives and are listed, never used as a cause. Every switch tried "
          "is in `summary.json` (`tables.<PSR>.<PARAM>.switches_tried`, and `_switches` for all rows).", ""]
    for name in PULSARS:
        bad = [p for p, r in s["tables"][name].items() if not p.startswith("_") and not r["within_factor_2"]]
        unexpl = [p for p in bad if s["tables"][name][p]["explained"]["switch"] is None]
        L.append(f"* {name}: {len([p for p in s['tables'][name] if not p.startswith('_')]) - len(bad)} rows within a "
                 f"factor 2; outside: {', '.join(bad) or 'none'}; not explained by any single switch: {', '.join(unexpl) or 'none'}.")
        for p in unexpl:
            r = s["tables"][name][p]
            tried = "; ".join(f"{k} {v:.3g}" for k, v in r["switches_tried"].items())
            L.append(f"  * {p} (ours {r['ratio']:.3g}, paper {r['published_ratio']:g}), no single switch found; "
                     f"switches tried: {tried or 'none'}.")
    if "schedule_spread" in s:
        L += ["", "### How much the built-in rows depend on the draw of the synthetic schedule", "",
              f"Exact predicted ratios at A = 1e-14 on {next(iter(s['schedule_spread']['J0437-4715'].values()))['draws']} other "
              "draws of each built-in schedule (same groups, eras and counts): median [min–max], published, and the fraction "
              "of draws within a factor 2 of it. A single synthetic schedule is one draw of this spread.", "",
              "| PSR | " + " | ".join(ASTROMETRIC + ("DM", "PB", "T0", "A1", "OM")) + " |",
              "| --- " * (len(ASTROMETRIC) + 6) + "|"]
        for name in PULSARS:
            sp = s["schedule_spread"][name]
            L.append(f"| {name} | " + " | ".join(
                f"{sp[p]['median']:.3g} [{sp[p]['min']:.3g}–{sp[p]['max']:.3g}] / {sp[p]['published']:g} ({sp[p]['fraction_within_2']:.0%})"
                if p in sp else "—" for p in ASTROMETRIC + ("DM", "PB", "T0", "A1", "OM")) + " |")
    L += ["", "## Table 3: upper limits from the VLBI parallaxes", "",
          "Δ = |π_VLBI − π_T2|/(σ_VLBI + σ_T2), the limit is the first amplitude where 95% of the realisations give "
          f"Δ > 2 (VLBI: J0437-4715 {VLBI_PARALLAX['J0437-4715'][0]} ± {VLBI_PARALLAX['J0437-4715'][1]} mas, "
          f"J1713+0747 {VLBI_PARALLAX['J1713+0747'][0]} +{VLBI_PARALLAX['J1713+0747'][1]}/−{VLBI_PARALLAX['J1713+0747'][2]} mas; "
          "the error on the side of the timing value). σ_T2 is the realisation's χ²-scaled error (Tempo2's report) or "
          "the unscaled one. The robustness grid rows (`broken:F0,GAMMA`) are shapes, not published models; VHM, KBD, "
          "BVRhf and VHMhopk cannot be recomputed (their parameters are not available). The column \"implied by the "
          "paper's Table 1/2 rows\" is the power-law limit the paper's own PX row gives under its Δ rule (PX ~ "
          "N(π_T2, s(A)²), s² = σ_T2² + (kA)², k from the row's spread at 1e-14; derived in docs/paper.md): the "
          "comparison for our limits, since the published Table 3 is not what its Tables 1–2 imply.", ""]
    L.append(_table3_md(ul))
    L.append("")
    for name in PULSARS:
        e = ul["powerlaw"][name]
        sw = e.get("switches_predicted_unscaled", {})
        L.append(f"* {name}: the convention nearest the published {e['published']:.2g} is `{e['nearest_convention']}` "
                 f"(Monte Carlo {_fmt(e[e['nearest_convention']]) if e['nearest_convention'] else '—'}, "
                 f"{(e[e['nearest_convention']] / e['published']) if e['nearest_convention'] else float('nan'):.2f} of the published); "
                 "with the χ²-scaled error the 95% is never reached below 1e-12: the scaled error grows with the "
                 "background as fast as the spread does. Predicted (unscaled) limits with one switch: "
                 + "; ".join(f"{k} {_fmt(v)}" for k, v in sw.items()) + ". "
                 f"The paper's own Table {1 if name == 'J0437-4715' else 2} PX row (value, Tempo2 error and spread at "
                 "1e-14, the spread's GWB part linear in A, σ_T2 unscaled) implies, by the same Δ rule, "
                 f"{_fmt(e.get('implied_by_published_table'))} ({(e.get('implied_by_published_table') or float('nan')) / e['published']:.2f} "
                 "of its Table 3 value).")
    L += ["", "Derivatives of the exact power-law limit (σ_T2 unscaled; implicit function theorem on the Gaussian "
          "P(Δ > 2) = 0.95): how the limit moves with the spectral index, the band edges and the number of TOAs "
          "(n times the TOAs on the same schedule, σ → σ/√n).", ""]
    for name in PULSARS:
        g = ul["powerlaw"][name].get("predicted_gradient", {})
        if g.get("limit"):
            L.append(f"* {name}: A* = {g['limit']:.3g}; d ln A*/dα = {g['dlnA_dalpha']:.3g}, d ln A*/d ln f_lo = "
                     f"{g['dlnA_dln_flo']:.3g}, d ln A*/d ln f_hi = {g['dlnA_dln_fhi']:.3g}, d ln A*/d ln n = {g['dlnA_dln_n']:.3g}.")
    L += ["", "## The paper's other claims", ""]
    for name in PULSARS:
        c = cl[name]
        r5 = c["ratio_at_5e-15"]
        L.append(f"### {name}")
        L.append(f"* Underestimated errors at A = {r5['amplitude']:.2e}: largest ratio {r5['max_incl_spin'][0]} "
                 f"{r5['max_incl_spin'][1]:.3g}; without F0, F1: " + ", ".join(f"{k} {v:.3g}" for k, v in r5["top_excl_spin"])
                 + " (the paper: 'up to a factor ~10').")
        lk = c["leakage"]
        L.append("* Spectral leakage at A = 5e-13: astrometric ratios in the normal band / 0.9–1.1 yr⁻¹ / 1.9–2.1 yr⁻¹: "
                 + "; ".join(f"{p} {lk['normal'][p]:.3g} / {lk['1/yr'][p]:.3g} / {lk['2/yr'][p]:.3g}" for p in ASTROMETRIC) + ".")
        b = c["bias"]
        L.append("* No bias: largest |mean offset| / its Monte-Carlo error " + "; ".join(
            f"{k}: {v['max_abs_z']:.2f} over {v['tests']} tests (Bonferroni 5% threshold {v['bonferroni_5pc_threshold']:.2f})"
            for k, v in b.items()) + ".")
        gs = c["gaussianity"]
        L.append(f"* Gaussian distributions at A = 1e-14 ({cfg.generator} generator): largest |skewness| "
                 f"{gs['max_abs_skew_in_se']:.2f} standard errors, largest |excess kurtosis| {gs['max_abs_kurt_in_se']:.2f} "
                 f"standard errors (SE {gs['se_skewness']:.3f}, {gs['se_kurtosis']:.3f}).")
        if c["linearity"]:
            L.append("* Linearity in A over 1e-15–5e-14 of the GWB part sqrt(ratio² − 1): " + "; ".join(
                f"{p} max deviation from a line through 0 {v['max_rel_dev']:.1%} ({v['points']} points)"
                for p, v in c["linearity"].items()) + ".")
        ef = c["efac"]
        L.append(f"* EFAC: mean post-fit reduced χ² reaches 2 at A = {_fmt(ef['amplitude_chi2r_2'])} "
                 f"(Monte Carlo vs exact prediction within {ef['max_rel_diff_mc_vs_predicted']:.1%} over the grid).")
        w = c["phase_wrapping"]
        L.append("* Phase wrapping (ultralow band 1e-12–1e-9 Hz, residuals modulo the period, then phase tracking): "
                 + "; ".join(f"A = {a:.0e}: phase connection kept in {ok:.0%}" + (
                     f", GWB beyond half a period somewhere in {ex:.0%} (a fit without tracking is wrong there)"
                     if i < len(w["exceeds_half_period_fraction"]) and (ex := w["exceeds_half_period_fraction"][i]) is not None else "")
                     for i, (a, ok) in enumerate(zip(w["amplitudes"], w["phase_ok_fraction"]))) + "; "
                 + "F0 ratio tracked / perfectly connected: " + ", ".join(
                     f"{x:.3g}/{y:.3g}" for x, y in zip(w["ratio_tracked"]["F0"], w["ratio_no_wrap"]["F0"])) + ".")
        L.append("")
    a, b = samp["J0437-4715"], samp["J1713+0747"]
    L += ["### The sampling argument (Sect. 4.2)",
          f"* Ecliptic latitudes from astropy: J0437-4715 {a['ecliptic_latitude_deg']:.2f}°, J1713+0747 "
          f"{b['ecliptic_latitude_deg']:.2f}° (the paper: {ECLIPTIC_LATITUDE_PAPER['J0437-4715']}°, {ECLIPTIC_LATITUDE_PAPER['J1713+0747']}°); the cos β/D scaling predicts a J0437/J1713 "
          f"parallax corruption ratio of {samp['expected_cosbeta_over_D']:.2f}.",
          f"* Fitting spin and astrometry only (RAJ, DECJ, PMRA, PMDEC, PX, F0, F1): on identical uniform bi-monthly "
          f"15-yr schedules (equal errors) the PX error ratios are {a['uniform']['px_ratio']:.3g} and "
          f"{b['uniform']['px_ratio']:.3g} (J0437/J1713 {samp['ratio_of_px_ratios']['uniform']:.2f}; the formal error "
          f"scales with the same geometric factor as the GWB-induced one), while the absolute GWB-induced PX errors are "
          f"{a['uniform']['px_gwb_std_mas']:.3g} and {b['uniform']['px_gwb_std_mas']:.3g} mas (ratio "
          f"{samp['ratio_of_px_gwb_std']['uniform']:.2f}). On this study's TOAs, same fit: PX ratios "
          f"{a['study']['px_ratio']:.3g} and {b['study']['px_ratio']:.3g} (ratio {samp['ratio_of_px_ratios']['study']:.2f}); "
          "the paper's Tables give 14/3 = 4.7 with the full models, and it found 3 on uniform schedules.",
          f"* Correlations (same fit): mean |corr(PX, other parameters)| uniform {a['uniform']['px_mean_abs_corr']:.3f} / "
          f"{b['uniform']['px_mean_abs_corr']:.3f}, this study's TOAs {a['study']['px_mean_abs_corr']:.3f} / "
          f"{b['study']['px_mean_abs_corr']:.3f} (J0437-4715 / J1713+0747): "
          + ("lower for the uniform schedules, as the paper found." if a['uniform']['px_mean_abs_corr'] < a['study']['px_mean_abs_corr']
             and b['uniform']['px_mean_abs_corr'] < b['study']['px_mean_abs_corr'] else "not lower in both, unlike the paper's finding."),
          "* The √2 caveat (Sect. 2.4): the real data may already hold a GWB; adding a simulated one on top raises the "
          "total by up to √2 in amplitude, so limits from real data can be underestimated by up to that factor — on the "
          "built-in pulsars the observed residuals hold no background, so the caveat does not apply there.", "",
          "## Figures", ""]
    L += [f"* `{f}`" for f in s["figures"] if f.endswith(".png")]
    L += ["", "Figure 8 (ours): Monte-Carlo error ratios (dots) against the exact Gaussian prediction (lines). "
          "Figure 9 (ours): the fraction of realisations with Δ > 2 behind Table 3.", "",
          "## Timing", "", "| part | s |", "| --- | --- |"]
    L += [f"| {k} | {v:.1f} |" for k, v in s["timing_s"].items()]
    return "\n".join(L) + "\n"
