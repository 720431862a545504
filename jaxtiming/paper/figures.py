"""Figures 1–7 of the paper (and two of ours), each as PNG and PDF."""

from __future__ import annotations

import math

import jax
import numpy as np

import jaxtiming as jt
from jaxtiming.gwb.planewave import draw_sources
from jaxtiming.gwb.spectra import as_spectrum, load_models
from jaxtiming.io.output import save_figure
from jaxtiming.montecarlo import inject_residuals
from jaxtiming.paper.compute import design, spectra_for_limits
from jaxtiming.paper.config import PULSARS

__all__ = ["make_all"]

_STYLES = {"PX": "-", "PMRA": "--", "PMDEC": "-.", "RAJ": ":", "DECJ": (0, (3, 1, 1, 1, 1, 1))}
_LABELS = {"PX": r"$\pi$", "PMRA": r"$\mu_\alpha$", "PMDEC": r"$\mu_\delta$", "RAJ": r"$\alpha$",
           "DECJ": r"$\delta$", "PBDOT": r"$\dot P_b$", "XDOT": r"$\dot x$"}


def _plt():
    # lazy: matplotlib costs 0.4 s to import and only the figures need it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib, once the Agg backend is chosen

    return plt


#: how figures are written: the full run at 130 dpi with tight bounding boxes; --quick (the
#: tests) at 60 dpi without (a tight box draws every figure twice)
_SAVE = {"dpi": 130, "bbox_inches": "tight"}


def _save(fig, out, stem, names):
    names += save_figure(fig, out, stem, **_SAVE)      # whole files or none (a full disk leaves no half figure)
    _plt().close(fig)


def _ratio(res, j):
    return res["offset"][:, :, j].std(axis=1, ddof=1) / res["formal_error"][:, 0, j]


def make_all(out, results, cfg, *, log=print):
    names: list = []
    psrs = results["pulsars"]
    _SAVE.update(dpi=60, bbox_inches=None) if cfg.quick_mode else _SAVE.update(dpi=130, bbox_inches="tight")
    _fig1(out, psrs["J0437-4715"], cfg, names)
    _fig2(out, psrs["J0437-4715"], names)
    _fig3(out, psrs, names)
    _fig4(out, psrs, names)
    _fig5(out, cfg, names)
    _fig6(out, cfg, names)
    _fig7(out, psrs, names)
    _fig8(out, psrs, names)
    _fig9(out, psrs, names)
    log(f"  {len(names) // 2} figures")
    return names


#: the binary block of Figure 1's last panel: at e ≈ 2e-5 the orbit's phase is set by the
#: combination of T0, OM, PB, OMDOT, PBDOT (each alone shifts it by up to ~1e4 µs, and they cancel),
#: so the GW-induced offsets are applied together, as the fit found them
BINARY_BLOCK = ("PB", "PBDOT", "T0", "A1", "XDOT", "OM", "OMDOT", "ECC", "EDOT", "M2", "SINI", "KIN", "KOM",
                "GAMMA", "EPS1", "EPS2", "TASC", "H3", "H4", "STIG")


def fig1_panels(psr, M, *, seed, sources, band, amplitude=5e-13):
    """Figure 1's four residual series [s] of one pulsar: the post-fit residuals of white noise
    alone; of white noise plus one GWB realisation at ``amplitude``; white noise plus the change
    the GW-induced astrometric offsets (PX, PMRA, PMDEC) make; and white noise plus the change the
    GW-induced offsets of the whole binary block (:data:`BINARY_BLOCK`) make together.  Also the
    injected GWB residuals (``"gwb"``), for scale."""
    sigma = np.asarray(psr.sigma_s)
    fac = jt.wls_factor(M, sigma)
    rng = np.random.default_rng(seed)
    white = sigma * rng.standard_normal(sigma.size)
    gw, _ = inject_residuals(psr, amplitude, sources=sources, seed=seed, band=band)
    dp, post_gw, _ = (np.asarray(x) for x in jt.wls_apply(fac, white + gw[0]))
    _, post_white, _ = (np.asarray(x) for x in jt.wls_apply(fac, white))
    names_p = list(psr.fit_names)
    w = sigma**-2.0

    def induced(params):
        idx = [names_p.index(p) for p in params if p in names_p]
        d = -M[:, idx] @ dp[idx]                     # M = -dr/dp: residual change is -M dp
        return white + d - np.sum(w * d) / np.sum(w)  # the mean goes into the offset

    return {"no_gwb": post_white, "gwb_postfit": post_gw, "astrometric": induced(("PX", "PMRA", "PMDEC")),
            "binary": induced(BINARY_BLOCK), "gwb": gw[0], "white": white}


def _fig1(out, r, cfg, names):
    """Residuals of J0437-4715 (:func:`fig1_panels`)."""
    psr = r["psr"]
    plt = _plt()
    sigma = np.asarray(psr.sigma_s)
    pan = fig1_panels(psr, design(psr), seed=cfg.seed + 1, sources=cfg.sources, band=cfg.band)
    mjd = float(psr.params["PEPOCH"]) + np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"]) / 86400.0
    panels = [("no GWB (post-fit)", pan["no_gwb"]), (r"post-fit, $A = 5\times10^{-13}$", pan["gwb_postfit"]),
              (r"no GWB, GW-induced $\pi$, $\mu_\alpha$, $\mu_\delta$", pan["astrometric"]),
              (r"no GWB, GW-induced binary parameters together ($\dot P_b$, $\omega$, $\dot\omega$, $T_0$, ...)",
               pan["binary"])]
    fig, axs = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, (title, res) in zip(axs.ravel(), panels):
        ax.errorbar(mjd, res * 1e6, yerr=sigma * 1e6, fmt=".", ms=2, lw=0.3, alpha=0.6)
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(r"residual [$\mu$s]")
    for ax in axs[1]:
        ax.set_xlabel("MJD")
    fig.suptitle("PSR J0437-4715 (Figure 1; bottom right: the offsets of the whole binary block the fit found, "
                 "applied together — at e ≈ 2e-5 ω, T0 and PB are degenerate alone)", fontsize=8)
    _save(fig, out, "fig1_residuals", names)


def _nearest(amps, a):
    return int(np.argmin(np.abs(np.log(amps) - math.log(a))))


def _fig2(out, r, names):
    plt = _plt()
    g = r["grid"]
    j = list(g["parameters"]).index("PX")
    fig, ax = plt.subplots(figsize=(6, 4))
    for a, c in ((1e-14, "C0"), (5e-14, "C1")):
        i = _nearest(g["amplitudes"], a)
        x = g["offset"][i, :, j] + float(r["psr"].params["PX"])
        h, edges, _ = ax.hist(x, bins=40, histtype="step", color=c, label=f"A = {g['amplitudes'][i]:.2e}")
        mu, sd = x.mean(), x.std(ddof=1)
        xx = np.linspace(edges[0], edges[-1], 300)
        ax.plot(xx, h.max() * np.exp(-0.5 * ((xx - mu) / sd) ** 2), "--", color=c, lw=1)
    ax.set_xlabel("fitted parallax [mas]")
    ax.set_ylabel("realisations")
    ax.legend(fontsize=8)
    ax.set_title("PSR J0437-4715 (Figure 2)", fontsize=10)
    _save(fig, out, "fig2_px_histograms", names)


def _against_amplitude(out, names, stem, ylabel, title, draw, *, level=None, ylim=None, fontsize=10):
    """One panel per pulsar against the GWB amplitude: ``draw(ax, name)`` plots the curves,
    ``title`` is formatted with the pulsar's name, ``level`` draws a horizontal line."""
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for ax, name in zip(axs, PULSARS):
        draw(ax, name)
        if level is not None:
            ax.axhline(level, color="0.6", lw=0.8)
        ax.set_xscale("log")
        if ylim is not None:
            ax.set_ylim(*ylim)
        ax.set_xlabel("GWB amplitude A")
        ax.set_ylabel(ylabel)
        ax.set_title(title.format(name=name), fontsize=fontsize)
        ax.legend(fontsize=8)
    _save(fig, out, stem, names)


def _fig3(out, psrs, names):
    def draw(ax, name):
        g = psrs[name]["grid"]
        for p, ls in _STYLES.items():
            ax.plot(g["amplitudes"], _ratio(g, list(g["parameters"]).index(p)), ls=ls, color="k", label=_LABELS[p])

    _against_amplitude(out, names, "fig3_error_ratio", "error ratio", "PSR {name} (Figure 3)", draw)


def _fig4(out, psrs, names):
    def draw(ax, name):
        g = psrs[name]["grid"]
        for p, ls in _STYLES.items():
            j = list(g["parameters"]).index(p)
            det = np.mean(np.abs(g["offset"][:, :, j]) > 2.0 * g["formal_error"][:, :, j], axis=1)
            ax.plot(g["amplitudes"], det, ls=ls, color="k", label=_LABELS[p])

    _against_amplitude(out, names, "fig4_detection", r"fraction outside the formal 2$\sigma$",
                       "PSR {name} (Figure 4)", draw, level=0.95, ylim=(0, 1.02))


def _fig5(out, cfg, names):
    plt = _plt()
    f = np.geomspace(1e-9, 1e-7, 300)
    A = 1e-14
    fig, ax = plt.subplots(figsize=(6, 4))
    for key, s in spectra_for_limits().items():
        sp = as_spectrum(s)
        ax.loglog(f, np.asarray(sp.hc(f, A)), lw=2.5 if key == "powerlaw" else 1,
                  ls="--" if key == "powerlaw" else "-", label=key)
    ax.set_xlabel("GW frequency [Hz]")
    ax.set_ylabel(r"$h_c(f)$")
    ax.set_title(r"Figure 5: power law and broken spectra, $A = 10^{-14}$" "\n"
                 "(VHM, KBD, BVRhf, VHMhopk parameters not available)", fontsize=9)
    ax.legend(fontsize=7)
    _save(fig, out, "fig5_spectra", names)


def _fig6(out, cfg, names):

    plt = _plt()
    A = 1e-14
    model = next(iter(load_models()))
    spec = as_spectrum(f"broken:{model}")
    src = draw_sources(jax.random.PRNGKey(cfg.seed), cfg.sources, cfg.band, spec, A)
    f = np.asarray(src.f)
    h2 = np.asarray(src.a_plus) ** 2 + np.asarray(src.a_cross) ** 2
    ff = np.geomspace(*cfg.band, 300)
    norm = 2.0 * math.log(cfg.band[1] / cfg.band[0]) / cfg.sources   # E[A+² + Ax²] = this · h_c²
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(f, h2, ".", ms=3, label=f"sources of one realisation ({model})")
    ax.loglog(ff, norm * np.asarray(as_spectrum("powerlaw").hc(ff, A)) ** 2, ":", color="k",
              label="naive power law (expected per source)")
    ax.loglog(ff, norm * np.asarray(spec.hc(ff, A)) ** 2, "-", color="C1", lw=1, label=f"{model} (expected)")
    ax.set_xlabel("GW frequency [Hz]")
    ax.set_ylabel(r"$h^2 = A_+^2 + A_\times^2$")
    ax.set_title(r"Figure 6: individual sources, $A = 10^{-14}$", fontsize=10)
    ax.legend(fontsize=7)
    _save(fig, out, "fig6_sources", names)


def _fig7(out, psrs, names):
    def draw(ax, name):
        for band, ls in (("normal", "-"), ("ultralow", "--")):
            g = psrs[name]["bands"][band]
            for p, c in (("PBDOT", "C0"), ("XDOT", "C3")):
                j = list(g["parameters"]).index(p)
                ax.plot(g["amplitudes"], _ratio(g, j), ls=ls, color=c, label=f"{_LABELS[p]} {band}")

    _against_amplitude(out, names, "fig7_bands", "error ratio", "PSR {name} (Figure 7)", draw)


def _fig8(out, psrs, names):
    def draw(ax, name):
        g, pr = psrs[name]["grid"], psrs[name]["predicted"]
        for k, p in enumerate(_STYLES):
            j = list(g["parameters"]).index(p)
            ax.plot(g["amplitudes"], _ratio(g, j), ".", ms=3, color=f"C{k}")
            ax.plot(g["amplitudes"], pr["ratio"][:, j], "-", color=f"C{k}", lw=1, label=_LABELS[p])

    _against_amplitude(out, names, "fig8_predicted_vs_mc", "error ratio",
                       "PSR {name}: Monte Carlo (dots), exact prediction (lines)", draw, fontsize=9)


def _fig9(out, psrs, names):
    def draw(ax, name):
        lim = psrs[name]["limits"]["powerlaw"]
        for conv, ls in (("scaled", "-"), ("unscaled", "--")):
            ax.plot(lim["amplitudes"], lim[conv]["fraction"], ls=ls, color="k", label=f"σ_T2 {conv}")

    _against_amplitude(out, names, "fig9_limits", r"fraction with $\Delta > 2$",
                       "PSR {name}: VLBI parallax offset statistic (Table 3)", draw, level=0.95, fontsize=9)
