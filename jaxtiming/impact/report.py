"""Tables, figures and the summary of ``jaxtiming impact``: what the background does to every
published parameter of the array, predicted exactly and checked by Monte Carlo.

Definitions (per pulsar and parameter, in the par file's units and frame):

* ``formal_error`` — the GLS formal error with the release's noise model (what the published
  uncertainty should be; ``published_error`` is the par file's), ``formal_error_wls`` the WLS one;
* ``gwb_std`` — the spread of the offset the background alone induces in the published (GLS) fit;
* ``ratio_wls``, ``ratio_gls``, ``ratio_gls_gwb`` — true spread (noise + background) over the
  fit's formal error for the three fits of :mod:`jaxtiming.impact.predict`;
* ``ratio_wls_white`` — the WLS ratio with the white noise and the background only (the release's
  red noise and ECORR, which the WLS fit ignores, left out of the truth): what the background
  alone does to a WLS fit, beside ``ratio_wls``, which also counts that unmodelled noise;
* ``understated`` — the true spread of the published fit over the published uncertainty,
  sqrt(σ_gls² ratio_gls²)/σ_pub: by how much the par file's uncertainty is too small;
  ``formal_over_published`` = σ_gls/σ_pub and ``understated_by_background`` — the headline's rule
  (:mod:`jaxtiming.impact.understated`: understated > 1.5 with σ_gls within 20 % of σ_pub);
* ``p_exceed_1sigma``/``p_exceed_2sigma`` — the probability that the background alone moves the
  value by more than 1 (2) published σ: erfc(k σ_pub / (√2 gwb_std)) (the background is Gaussian
  in the prediction);
* ``mc_ratio_*`` — the Monte-Carlo spread over the formal error, at the central amplitude.

Host-side numpy and matplotlib (Agg).
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib

import numpy as np
from scipy.special import erfc

from jaxtiming.gwb.orf import hd
from jaxtiming.impact.montecarlo import correlation_error, spread_and_error
from jaxtiming.impact.predict import FITS, cross_covariance, hd_matrix, is_summarised
from jaxtiming.impact.understated import (
    FORMAL_TOLERANCE,
    UNDERSTATED,
    formal_differs,
    formal_over_published,
    understated_by_background,
    understated_lines,
)
from jaxtiming.io.output import atomic_write_text, save_figure
from jaxtiming.noise import ECORR_DT_S, ECORR_NMIN

__all__ = ["CORRELATED", "parameter_rows", "group_rows", "mc_comparisons", "correlation_table",
           "write_csv", "make_figures", "write_readme", "UNDERSTATED", "noise_basis_line"]

#: the astrometric and spin-down parameters whose induced offsets are correlated across pulsars
CORRELATED = ("F0", "F1", "ELONG", "ELAT", "PMELONG", "PMELAT", "PX", "RAJ", "DECJ", "PMRA", "PMDEC")
ASTROMETRIC = ("ELONG", "ELAT", "PMELONG", "PMELAT", "PX", "RAJ", "DECJ", "PMRA", "PMDEC")


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


def parameter_rows(impacts, mc=None, amplitude=None):
    """One dict per (pulsar, listed parameter) with the fields of the module notes."""
    mc_ratio = _mc_ratios(impacts, mc) if mc is not None else {}
    rows = []
    for p in impacts:
        r = {f: p.ratio(f, amplitude) for f in FITS}
        rw = p.ratio_white(amplitude)
        g = p.gwb_std("gls", amplitude)
        true_gls = p.total_std("gls", amplitude)
        for j, n in enumerate(p.names):
            if is_summarised(n):
                continue
            pub = p.published_error[j]
            row = {"pulsar": p.name, "parameter": n, "unit": p.units[j],
                   "published_value": _f(p.published_value[j]), "published_error": _f(pub),
                   "formal_error": _f(p.formal_error["gls"][j]), "formal_error_wls": _f(p.formal_error["wls"][j]),
                   "gwb_std": _f(g[j]), "gwb_std_wls": _f(p.gwb_std("wls", amplitude)[j]),
                   **{f"ratio_{f}": _f(r[f][j]) for f in FITS},
                   "ratio_wls_white": _f(rw[j]) if rw is not None else None,
                   "understated": _f(true_gls[j] / pub) if pub > 0 else None,
                   "p_exceed_1sigma": _f(erfc(pub / (math.sqrt(2) * g[j]))) if pub > 0 and g[j] > 0 else None,
                   "p_exceed_2sigma": _f(erfc(2 * pub / (math.sqrt(2) * g[j]))) if pub > 0 and g[j] > 0 else None}
            row["formal_over_published"] = formal_over_published(row)
            row["understated_by_background"] = understated_by_background(row)
            for f in FITS:
                row[f"mc_ratio_{f}"] = _f(mc_ratio[(p.name, f, j)]) if (p.name, f, j) in mc_ratio else None
            rows.append(row)
    return rows


def group_rows(impacts, amplitude=None):
    """DMX ranges and JUMPs per pulsar: count, largest and median ratio of each fit."""
    out = []
    for p in impacts:
        for g, pred in (("DMX", lambda n: n.startswith("DMX_")), ("JUMP", lambda n: n.startswith("JUMP"))):
            js = [j for j, n in enumerate(p.names) if pred(n)]
            if not js:
                continue
            row = {"pulsar": p.name, "group": g, "n": len(js)}
            for f in FITS:
                r = p.ratio(f, amplitude)[js]
                row[f"ratio_{f}_max"], row[f"ratio_{f}_median"] = _f(r.max()), _f(np.median(r))
            out.append(row)
    return out


def _central(mc, amplitude):
    amps = np.asarray(mc["amplitudes"])
    return int(np.argmin(np.abs(np.log(amps / amplitude))))


def _mc_ratios(impacts, mc):
    ia = _central(mc, impacts[0].amplitude)
    out = {}
    for p in impacts:
        s, _ = spread_and_error(mc["offsets"][p.name][ia])
        for (f, j), v in zip(mc["rows"][p.name], s):
            out[(p.name, f, j)] = v / p.formal_error[f][j]
    return out


def mc_comparisons(impacts, mc):
    """Every (pulsar, parameter, fit, amplitude) of the check: predicted and Monte-Carlo ratio,
    the latter's standard error and z.  Returns (rows, summary)."""
    rows = []
    for p in impacts:
        for ia, A in enumerate(mc["amplitudes"]):
            s, se = spread_and_error(mc["offsets"][p.name][ia])
            for (f, j), sj, ej in zip(mc["rows"][p.name], s, se):
                pred = p.total_std(f, A)[j]
                fe = p.formal_error[f][j]
                rows.append({"pulsar": p.name, "parameter": p.names[j], "fit": f, "amplitude": float(A),
                             "ratio": float(pred / fe), "mc_ratio": float(sj / fe), "mc_error": float(ej / fe),
                             "z": float((sj - pred) / ej) if ej > 0 else 0.0})
    z = np.array([r["z"] for r in rows])
    worst = rows[int(np.argmax(np.abs(z)))] if rows else None
    return rows, {"comparisons": len(rows), "max_abs_z": float(np.max(np.abs(z))) if rows else None,
                  "worst": worst, "fraction_abs_z_gt_2": float(np.mean(np.abs(z) > 2)) if rows else None,
                  "fraction_abs_z_gt_3": float(np.mean(np.abs(z) > 3)) if rows else None,
                  "gaussian_fraction_gt_2": 0.0455, "gaussian_fraction_gt_3": 0.0027,
                  "realisations": int(mc["realisations"]), "amplitudes": [float(a) for a in mc["amplitudes"]]}


def _correlated_index(impacts):
    idx = []
    for i, p in enumerate(impacts):
        for j, n in enumerate(p.names):
            if n in CORRELATED:
                idx.append((i, j))
    return idx


def correlation_table(impacts, mc=None, fit: str = "gls", amplitude=None):
    """Cross-pulsar correlations of the offsets (noise + background) of the astrometric and
    spin-down parameters under ``fit``: the predicted matrix, the Monte-Carlo one (central
    amplitude) and the pairs of the same parameter in two pulsars with their angular separation,
    HD coefficient, both values, the standard error and z."""
    idx = _correlated_index(impacts)
    H = hd_matrix([p.direction for p in impacts])
    n = len(idx)
    C = np.zeros((n, n))
    rows = {}                                   # pulsar → (positions in idx, parameter indices)
    for a, (i, j) in enumerate(idx):
        rows.setdefault(i, ([], []))
        rows[i][0].append(a)
        rows[i][1].append(j)
    for ia, (pos_a, js_a) in rows.items():
        pa = impacts[ia].restricted(js_a)       # the correlated rows only: k ~ 7, not ~100
        for ib, (pos_b, js_b) in rows.items():
            if ib < ia:
                continue
            if ia == ib:
                c = pa.noise_cov[fit] + pa.gwb_cov(fit, amplitude)
            else:
                c = cross_covariance(pa, impacts[ib].restricted(js_b), fit, H[ia, ib], amplitude)
            C[np.ix_(pos_a, pos_b)] = c
            C[np.ix_(pos_b, pos_a)] = c.T
    d = np.sqrt(np.diag(C))
    rho = C / np.outer(d, d)
    mc_rho, R = None, None
    if mc is not None:
        ic = _central(mc, impacts[0].amplitude)
        cols = []
        for i, j in idx:
            p = impacts[i]
            k = mc["rows"][p.name].index((fit, j))
            cols.append(mc["offsets"][p.name][ic][:, k])
        X = np.stack(cols, axis=1)
        R = X.shape[0]
        m2 = X.T @ X / R                      # the offsets have mean zero exactly
        md = np.sqrt(np.diag(m2))
        mc_rho = m2 / np.outer(md, md)
    pairs = []
    for a in range(n):
        for b in range(a + 1, n):
            ia, ja = idx[a]
            ib, jb = idx[b]
            na, nb = impacts[ia].names[ja], impacts[ib].names[jb]
            if ia == ib or na != nb:
                continue
            cz = float(np.clip(impacts[ia].direction @ impacts[ib].direction, -1, 1))
            row = {"pulsar_a": impacts[ia].name, "pulsar_b": impacts[ib].name, "parameter": na,
                   "separation_deg": math.degrees(math.acos(cz)), "hd": float(H[ia, ib]),
                   "predicted": float(rho[a, b])}
            if mc_rho is not None:
                se = float(correlation_error(rho[a, b], R))
                row.update({"mc": float(mc_rho[a, b]), "mc_error": se, "z": float((mc_rho[a, b] - rho[a, b]) / se)})
            pairs.append(row)
    labels = [f"{impacts[i].name}:{impacts[i].names[j]}" for i, j in idx]
    summary = {"fit": fit, "labels": labels, "pairs": len(pairs)}
    if mc_rho is not None and pairs:
        z = np.array([p["z"] for p in pairs])
        summary.update({"max_abs_z": float(np.max(np.abs(z))), "fraction_abs_z_gt_2": float(np.mean(np.abs(z) > 2)),
                        "fraction_abs_z_gt_3": float(np.mean(np.abs(z) > 3)), "realisations": R})
    return {"predicted": rho, "mc": mc_rho, "pairs": pairs, "summary": summary}


def write_csv(path, rows) -> None:
    """``rows`` (list of dicts with the same keys) as a CSV file (written whole or not at all)."""
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def make_figures(out, impacts, rows, corr, *, amplitude, interval, amplitude_grid, comparisons=()):
    """The figures (PNG and PDF): three, and a fourth of the Monte-Carlo check where
    ``comparisons`` (:func:`mc_comparisons`' rows) are given; returns their file names."""
    # lazy: matplotlib costs 0.4 s to import and only the figures need it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib, once the Agg backend is chosen
    from matplotlib.colors import LogNorm  # lazy: as matplotlib

    files = []
    # 1. heat map pulsar × parameter of the error ratios, WLS and the published GLS fit
    order = ["F0", "F1", "ELONG", "ELAT", "PMELONG", "PMELAT", "PX", "RAJ", "DECJ", "PMRA", "PMDEC", "PB",
             "PBDOT", "A1", "XDOT", "ECC", "EPS1", "EPS2", "T0", "TASC", "OM", "M2", "SINI", "H3", "STIG"]
    present = [n for n in order if any(r["parameter"] == n for r in rows)]
    psrs = [p.name for p in impacts]
    fig, axes = plt.subplots(1, 2, figsize=(2 + 0.42 * len(present) * 2, 1.5 + 0.28 * len(psrs)), sharey=True,
                             layout="constrained")
    for ax, f, title in zip(axes, ("wls", "gls"), ("WLS (white noise only)", "GLS with the release noise model")):
        Z = np.full((len(psrs), len(present)), np.nan)
        for r in rows:
            if r["parameter"] in present and r[f"ratio_{f}"] is not None:
                Z[psrs.index(r["pulsar"]), present.index(r["parameter"])] = r[f"ratio_{f}"]
        im = ax.imshow(np.ma.masked_invalid(Z), aspect="auto", cmap="magma_r",
                       norm=LogNorm(vmin=1.0, vmax=max(2.0, float(np.nanmax(Z)) if np.isfinite(Z).any() else 2.0)))
        ax.set_xticks(range(len(present)), present, rotation=90)
        ax.set_yticks(range(len(psrs)), psrs)
        ax.set_title(title, fontsize=10)
        ax.set_facecolor("0.85")
    fig.colorbar(im, ax=axes, label="error ratio (true spread / formal error)")
    fig.suptitle(f"GW background A = {amplitude:.2g}: error ratio per pulsar and parameter (grey: not fitted)",
                 fontsize=10)
    files += save_figure(fig, out, "ratio_heatmap")
    plt.close(fig)

    # 2. ratio against amplitude for the astrometric parameters (published GLS fit)
    names = [n for n in ASTROMETRIC if any(n in p.names for p in impacts)]
    fig, axes = plt.subplots(1, len(names), figsize=(3.0 * len(names), 3.2), sharey=True, squeeze=False)
    for ax, n in zip(axes[0], names):
        curves = []
        for p in impacts:
            if n not in p.names:
                continue
            j = p.names.index(n)
            c = np.array([p.ratio("gls", A)[j] for A in amplitude_grid])
            curves.append(c)
            ax.plot(amplitude_grid, c, color="0.6", lw=0.7)
        if curves:
            ax.plot(amplitude_grid, np.median(curves, axis=0), color="k", lw=2, label="median")
            ax.plot(amplitude_grid, np.max(curves, axis=0), color="C3", lw=1.2, ls="--", label="largest")
        ax.axvspan(*interval, color="C0", alpha=0.2, label="NANOGrav 15-yr 90%")
        ax.axvline(amplitude, color="C0", lw=1)
        ax.set_xscale("log")
        ax.set_title(n, fontsize=10)
        ax.set_xlabel("amplitude A")
    axes[0][0].set_ylabel("error ratio, GLS fit")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Astrometric parameters: error ratio of the published (GLS) fit against the background amplitude",
                 fontsize=10)
    files += save_figure(fig, out, "ratio_vs_amplitude")
    plt.close(fig)

    # 3. cross-pulsar correlation against angular separation

    pars = [n for n in ("F0", "F1", "PX", "PMELONG") if any(q["parameter"] == n for q in corr["pairs"])]
    fig, axes = plt.subplots(1, max(1, len(pars)), figsize=(3.6 * max(1, len(pars)), 3.4), sharey=True, squeeze=False)
    zeta = np.linspace(0.5, 180, 200)
    for ax, n in zip(axes[0], pars):
        q = [x for x in corr["pairs"] if x["parameter"] == n]
        sep = np.array([x["separation_deg"] for x in q])
        ax.plot(zeta, np.asarray(hd(np.cos(np.radians(zeta)))), color="k", lw=1, label="Hellings–Downs Γ(ζ)")
        ax.plot(sep, [x["predicted"] for x in q], "o", ms=3, color="C0", label="predicted")
        if q and "mc" in q[0]:
            ax.errorbar(sep, [x["mc"] for x in q], yerr=[x["mc_error"] for x in q], fmt="x", ms=3, color="C3",
                        lw=0.6, label="Monte Carlo")
        ax.axhline(0, color="0.7", lw=0.5)
        ax.set_title(f"{n} (GLS fit)", fontsize=10)
        ax.set_xlabel("angular separation ζ [deg]")
    axes[0][0].set_ylabel("correlation of the offsets")
    axes[0][0].legend(fontsize=7)
    fig.suptitle("Correlation of the parameter offsets between pulsar pairs", fontsize=10)
    files += save_figure(fig, out, "correlation_vs_separation")
    plt.close(fig)

    # 4. the Monte-Carlo check: measured against predicted ratio per fit, and the z distribution
    if comparisons:
        fits = [f for f in FITS if any(c["fit"] == f for c in comparisons)]
        amps = sorted({c["amplitude"] for c in comparisons})
        fig, axes = plt.subplots(1, len(fits) + 1, figsize=(3.4 * (len(fits) + 1), 3.4), squeeze=False,
                                 layout="constrained")
        for ax, f in zip(axes[0], fits):
            for k, A in enumerate(amps):
                c = [x for x in comparisons if x["fit"] == f and x["amplitude"] == A]
                ax.errorbar([x["ratio"] for x in c], [x["mc_ratio"] for x in c], yerr=[x["mc_error"] for x in c],
                            fmt="o", ms=2.5, lw=0.6, color=f"C{k}", label=f"A = {A:.2g}")
            lo = min(min(x["ratio"], x["mc_ratio"]) for x in comparisons if x["fit"] == f)
            hi = max(max(x["ratio"], x["mc_ratio"]) for x in comparisons if x["fit"] == f)
            ax.plot([lo, hi], [lo, hi], color="k", lw=0.8)
            if hi > 3 * lo:             # a narrow range (the GLS + GWB fit's, near 1) reads better linear
                ax.set_xscale("log")
                ax.set_yscale("log")
            ax.set_title(f"{f.upper().replace('_', ' + ')} fit", fontsize=10)
            ax.set_xlabel("predicted error ratio")
        axes[0][0].set_ylabel("Monte-Carlo error ratio")
        axes[0][0].legend(fontsize=7)
        ax = axes[0][-1]
        z = np.array([x["z"] for x in comparisons])
        edges = np.linspace(-4.5, 4.5, 37)
        ax.hist(np.clip(z, edges[0], edges[-1]), bins=edges, density=True, color="0.7", label=f"{len(z)} comparisons")
        g = np.linspace(edges[0], edges[-1], 200)
        ax.plot(g, np.exp(-0.5 * g * g) / np.sqrt(2 * np.pi), color="k", lw=1, label="N(0, 1)")
        ax.set_xlabel("z = (Monte Carlo − predicted) / its error")
        ax.set_title("z of every comparison", fontsize=10)
        ax.legend(fontsize=7)
        fig.suptitle("Monte-Carlo check: measured spread against the exact prediction (bars: ±1 standard error)",
                     fontsize=10)
        files += save_figure(fig, out, "mc_vs_prediction")
        plt.close(fig)
    return files


def _source(config) -> str:
    """The release a report is of: its directory, or its Feather directory or files."""
    src = config.get("array") or config.get("feather")
    return ", ".join(map(str, src)) if isinstance(src, (list, tuple)) else str(src)


def write_readme(out, *, config, impacts, rows, groups, mc_summary, corr_summary, timing, figures,
                 members=None, sections=(), ephemeris=None) -> None:
    """``OUT/README.md``: what was done, the headline findings, the understated parameters;
    ``sections`` further Markdown lines (the VLBI comparison), before the list of files;
    ``ephemeris`` {pulsar: :attr:`~jaxtiming.pulsar.Pulsar.ephemeris_label`} (a substitution of
    the par files' EPHEM is stated)."""
    n_par = len(rows)
    n_bg = sum(1 for r in rows if understated_by_background(r))
    n_diff = sum(1 for r in rows if formal_differs(r))
    rw = [r["ratio_wls"] for r in rows if r["ratio_wls"] is not None]
    rg = [r["ratio_gls"] for r in rows if r["ratio_gls"] is not None]
    dev = max((abs(r["ratio_gls_gwb"] - 1.0) for r in rows if r["ratio_gls_gwb"] is not None), default=0.0)
    lines = [
        "# The GW background and this array's timing parameters",
        "",
        f"Made by `jaxtiming impact` for `{_source(config)}`: {len(impacts)} pulsars, "
        f"{sum(p.ntoa for p in impacts)} TOAs, {n_par} listed parameters (DMX and JUMPs summarised in "
        "`groups.csv`). Background: "
        f"{config['spectrum']} spectrum, A = {config['amplitude']:.3g} (range {config['amplitude_range'][0]:.2g}–"
        f"{config['amplitude_range'][1]:.2g}), band {config['band'][0]:.3g}–{config['band'][1]:.3g} Hz, "
        f"pulsar term {'on' if config['pulsar_term'] else 'off'}; noise: each pulsar's release noise model.",
        "",
        *([f"Ephemeris: {_ephemeris_line(ephemeris)}.", ""] if ephemeris else []),
        "Three fits of every pulsar: **WLS** with the white noise, **GLS** with the release's noise model "
        "(how the published values were made) and **GLS + GWB**, whose covariance also holds the background. "
        "The error ratio is the true spread of a parameter (noise + background) over the fit's formal error; "
        "*understated* is the true spread of the GLS fit over the par file's published uncertainty.",
        "",
        noise_basis_line(config),
        "",
        "## Headline",
        "",
        f"* WLS error ratios: median {np.median(rw):.2f}, largest {np.max(rw):.1f}; GLS with the release noise: "
        f"median {np.median(rg):.2f}, largest {np.max(rg):.1f}; GLS + GWB: 1 by construction (exact in exact "
        f"arithmetic; the largest |ratio − 1| here, {dev:.1g}, is round-off, largest for nearly degenerate "
        "parameter pairs).",
        f"* {n_bg} of {n_par} published uncertainties are understated by the background by more than "
        f"×{UNDERSTATED:g} (understated > {UNDERSTATED:g} with our GLS formal error within "
        f"{100 * FORMAL_TOLERANCE:.0f} % of the published one; table below); {n_diff} "
        f"{'row whose' if n_diff == 1 else 'rows whose'} GLS formal error differs from the published one by more "
        f"than {100 * FORMAL_TOLERANCE:.0f} % {'is' if n_diff == 1 else 'are'} listed apart with the factor, "
        "not counted.",
    ]
    rww = [r["ratio_wls_white"] for r in rows if r.get("ratio_wls_white") is not None]
    if rww:
        lines.insert(len(lines) - 1, f"* The WLS ratio counts the release's red noise and ECORR, which a WLS fit "
                     f"ignores, as well as the background; with the white noise and the background only "
                     f"(`ratio_wls_white`) it is median {np.median(rww):.2f}, largest {np.max(rww):.1f}.")
    if mc_summary:
        lines.append(f"* Monte-Carlo check ({mc_summary['realisations']} realisations of one shared plane-wave "
                     f"background per amplitude, {len(mc_summary['amplitudes'])} amplitudes"
                     + ("; the same draws at every amplitude, --common-random" if config.get("common_random")
                        else "") + "): "
                     f"{mc_summary['comparisons']} comparisons, largest |z| = {mc_summary['max_abs_z']:.2f}; "
                     f"|z| > 2 in {100 * mc_summary['fraction_abs_z_gt_2']:.1f} % (Gaussian: 4.6 %), "
                     f"|z| > 3 in {100 * mc_summary['fraction_abs_z_gt_3']:.2f} % (0.27 %).")
    if corr_summary and corr_summary.get("pairs"):
        lines.append(f"* Cross-pulsar correlations of the astrometric and spin-down offsets: "
                     f"{corr_summary['pairs']} pulsar pairs × parameter"
                     + (f", predicted = Monte Carlo with largest |z| = {corr_summary['max_abs_z']:.2f} "
                        f"(|z| > 3 in {100 * corr_summary['fraction_abs_z_gt_3']:.2f} %)"
                        if "max_abs_z" in corr_summary else "") + ".")
    lines += understated_lines(rows)
    lines += list(sections)
    lines += ["", "## Files", "",
              "* `summary.json` — everything below, per pulsar and parameter (par-file units), the Monte-Carlo "
              "comparisons, correlations, timing and configuration;",
              "* `parameters.csv`, `groups.csv` (DMX, JUMP), `mc_comparisons.csv`, `correlation_pairs.csv`;",
              *[f"* `{f}`" for f in figures if f.endswith(".png")],
              "", "## Timing", "",
              ", ".join(f"{k} {v:.1f} s" for k, v in timing.items()), ""]
    atomic_write_text(pathlib.Path(out) / "README.md", "\n".join(lines))


def noise_basis_line(config) -> str:
    """The README's statement of the ECORR epochs and the red-noise basis used (``config``: the
    :class:`~jaxtiming.impact.run.ImpactConfig` as a dict)."""
    dt, n = config.get("ecorr_dt_s", ECORR_DT_S), config.get("red_modes")
    modes = (f"N = {n} for every pulsar (`--red-modes`)" if n is not None else
             "N the noise input's own count (a Feather dictionary's `PSR_red_components`, a par file's `TNRedC`), "
             "else 30")
    changed = f" (`--ecorr-dt`; enterprise: {ECORR_DT_S:g} s)" if dt != ECORR_DT_S else ""
    return ("Noise model: ECORR epochs are formed per backend as enterprise and PINT form them — a backend's TOAs "
            f"in time order, a TOA joins the current epoch when it is less than {dt:g} s after the epoch's first "
            f"TOA{changed}, and an epoch of fewer than {ECORR_NMIN} TOAs gets no "
            "ECORR; red noise is a power law on the Fourier basis k/T, k = 1…N, T the pulsar's TOA span, with "
            f"{modes}; DM and chromatic noise keep their own counts (else 30).")


def _ephemeris_line(ephemeris: dict) -> str:
    """One sentence of the ephemerides used: ``"DE440 (replaces ...) for all 3 pulsars"``."""
    by = {}
    for name, label in ephemeris.items():
        by.setdefault(label or "not recorded", []).append(name)
    if len(by) == 1:
        (label, names), = by.items()
        return f"{label} for all {len(names)} pulsars"
    return "; ".join(f"{label} for {', '.join(names)}" for label, names in by.items())


def write_summary(out, payload) -> None:
    atomic_write_text(pathlib.Path(out) / "summary.json", json.dumps(payload, indent=1, default=_json_default))


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, pathlib.Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x)}")
