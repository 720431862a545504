"""The background under WLS and GLS: exact error ratios and a Monte-Carlo check (the science table).

For NANOGrav 9-yr B1855+09 with its release noise model (``B1855+09_noise.txt``: EFAC/EQUAD,
ECORR, 30 red-noise modes) and the built-in J0437-4715 (white noise: its TOA σ, no noise model),
at the ``ng15`` background (A = 2.4e-15, γ = 13/3), for three fits — (a) WLS with the white σ,
(b) GLS with the pulsar's noise model, (c) GLS whose covariance includes the background — it
prints and writes (JSON) the exact error ratio sqrt((P C_true Pᵀ)_jj)/σ_j of every fitted
parameter and its Monte-Carlo estimate from R realisations, with z = (MC − exact)/(exact/√(2R)).

    PYTHONPATH=. python benchmarks/bench_gls_predict.py [--realisations 4000] [-o out.json]
        [--data /work/shared/data]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import re
import time
import warnings

import jax
import numpy as np

CASES = {"a_wls": ("wls", False), "b_gls_noise": ("gls", False), "c_gls_noise_gwb": ("gls", True),
         "d_gls_noise_kT_gwb": ("gls", False)}
#: case d: the GLS fit assumes the background as a common process on the k/T basis (30 modes,
#: enterprise's and PINT's form) at the true A, γ; the truth keeps the full band
KT_MODES = 30


def load_b1855(data):
    from jaxtiming.noise import noise_from_nanograv, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    d = pathlib.Path(data) / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(d / "B1855+09_NANOGrav_9yv1.gls.par", d / "B1855+09_NANOGrav_9yv1.tim",
                          clock_dir=pathlib.Path(data) / "clock", ephem="DE421", noise=False)
        nm = noise_model_for(psr, noise_from_nanograv(d / "B1855+09_noise.txt"))
    return psr, nm


def load_j0437():
    from jaxtiming.noise import NoiseSpec, build_noise_model
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J0437-4715")
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    nm = build_noise_model(NoiseSpec(source="white: the built-in TOA sigma"), t_s=t,
                           sigma_s=np.asarray(psr.sigma_s), flags=psr.tim.flags,
                           freq_mhz=np.asarray(psr.tim.freq_mhz, dtype=float), psr=psr.name)
    return psr, nm


def _with_kT_gw(nm, amplitude, gamma):
    """The noise model's F, Φ and blocks with a ``gw`` block of KT_MODES modes k/T appended."""
    from jaxtiming.noise import powerlaw_prior, red_noise_basis

    F, f = red_noise_basis(nm.t_s, KT_MODES, nm.tspan_s)
    phi = powerlaw_prior(f, 1.0 / nm.tspan_s, math.log10(amplitude), gamma)
    k = nm.F.shape[1]
    return {"F": np.hstack([nm.F, np.asarray(F)]), "phi_s2": np.concatenate([nm.phi_s2, np.asarray(phi)]),
            "blocks": nm.blocks + (("gw", k, k + 2 * KT_MODES),)}


def group(name):
    """Summarised families: DMX_* and JUMP*."""
    return "DMX" if re.match(r"DMX_\d+", name) else ("JUMP" if name.startswith("JUMP") else None)


def run_case(psr, nm, *, amplitude, gamma, realisations, seed, n_bins=200):
    from jaxtiming.gwb.spectra import powerlaw_gamma
    from jaxtiming.montecarlo import gaussian_monte_carlo, mc_ratio_error
    from jaxtiming.predict import GWBTruth, exact_covariance, predict_fit

    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    t0 = time.perf_counter()
    M = np.asarray(psr.design_matrix())
    t_design = time.perf_counter() - t0
    names = list(psr.fit_names)
    t0 = time.perf_counter()
    gwb = GWBTruth.from_times(t, spectrum=powerlaw_gamma(gamma), amplitude=amplitude, n_bins=n_bins)
    t_basis = time.perf_counter() - t0
    nm_kt = dataclasses.replace(nm, **_with_kT_gw(nm, amplitude, gamma))
    fit_noise = {"d_gls_noise_kT_gwb": nm_kt}
    preds = {c: predict_fit(M, nm, gwb, names=names, fitter=f, gls_gwb=g, fit_noise=fit_noise.get(c))
             for c, (f, g) in CASES.items()}
    warm = {c: predict_fit(M, nm, gwb, names=names, fitter=f, gls_gwb=g, fit_noise=fit_noise.get(c)).seconds
            for c, (f, g) in CASES.items()}
    mc, t_mc = gaussian_monte_carlo(jax.random.PRNGKey(seed), nm, gwb, {c: p.factor for c, p in preds.items()},
                           realisations=realisations)
    # the same check with the library's Fourier generator for the background (not the basis of the prediction)
    mc_f, t_mcf = gaussian_monte_carlo(jax.random.PRNGKey(seed + 1), nm, gwb, {c: p.factor for c, p in preds.items()},
                              realisations=realisations, generator="fourier")
    out = {"pulsar": psr.name, "ntoa": len(t), "npar": len(names), "gwb_columns": len(gwb.v),
           "amplitude": amplitude, "gamma": gamma, "band_hz": list(gwb.band), "realisations": realisations,
           "noise_components": list(nm.components()),
           "seconds": {"design_matrix": t_design, "gwb_basis": t_basis, "monte_carlo_all_fits": t_mc, "monte_carlo_fourier_generator": t_mcf,
                       **{f"exact_{c}": p.seconds for c, p in preds.items()},
                       **{f"exact_{c}_warm": v for c, v in warm.items()}},
           "fits": {}}
    for c, p in preds.items():
        r_mc = mc[c]["std"] / p.formal_error
        r_nogw = np.sqrt(np.diag(exact_covariance(p.factor.P, nm, None))) / p.formal_error
        z = (r_mc - p.ratio) / mc_ratio_error(p.ratio, realisations)
        r_f = mc_f[c]["std"] / p.formal_error
        z_f = (r_f - p.ratio) / mc_ratio_error(p.ratio, realisations)
        out["fits"][c] = {"max_abs_z_fourier_generator": float(np.max(np.abs(z_f))),
                          "mc_fourier_generator": {k: float(r_f[i]) for i, k in enumerate(names)},"parameters": {k: {"formal_error": float(p.formal_error[i]), "exact": float(p.ratio[i]),
                                             "exact_without_gwb": float(r_nogw[i]),
                                             "mc": float(r_mc[i]), "z": float(z[i])} for i, k in enumerate(names)},
                          "max_abs_z": float(np.max(np.abs(z)))}
    return out


def summarise(res):
    lines = [f"PSR {res['pulsar']}: N = {res['ntoa']}, {res['npar']} parameters, noise {res['noise_components']}, "
             f"A = {res['amplitude']:g}, gamma = {res['gamma']:.4g}, R = {res['realisations']}"]
    lines.append(f"{'':14s} " + " ".join(f"{c:>29s}" for c in CASES))
    lines.append(f"{'parameter':14s} " + " ".join(f"{'noise only  exact /    MC':>29s}" for c in CASES))
    names = list(res["fits"]["a_wls"]["parameters"])
    rows = [(k, [k]) for k in names if group(k) is None]
    for g in ("DMX", "JUMP"):
        members = [k for k in names if group(k) == g]
        if members:
            rows.append((f"{g} max ({len(members)})" if len(members) > 1 else members[0], members))
    for label, members in rows:
        cells = []
        for c in CASES:
            par = res["fits"][c]["parameters"]
            e0, e, m = ([par[k][q] for k in members] for q in ("exact_without_gwb", "exact", "mc"))
            cells.append(f"{max(e0):10.3f} {max(e):8.3f} /{max(m):6.3f}")
        lines.append(f"{label:14s} " + " ".join(f"{x:>29s}" for x in cells))
        if len(members) > 1:
            cells = []
            for c in CASES:
                par = res["fits"][c]["parameters"]
                e0, e, m = (np.median([par[k][q] for k in members]) for q in ("exact_without_gwb", "exact", "mc"))
                cells.append(f"{e0:10.3f} {e:8.3f} /{m:6.3f}")
            lines.append(f"{label.split()[0] + ' median':14s} " + " ".join(f"{x:>29s}" for x in cells))
    lines.append("max |z| (MC vs exact): " + ", ".join(f"{c} {res['fits'][c]['max_abs_z']:.2f}" for c in CASES))
    lines.append("max |z| (MC with simulate_fourier vs exact): "
                 + ", ".join(f"{c} {res['fits'][c]['max_abs_z_fourier_generator']:.2f}" for c in CASES))
    lines.append("seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in res["seconds"].items()))
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realisations", type=int, default=4000)
    ap.add_argument("--data", default="/work/shared/data")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--pulsars", default="B1855+09,J0437-4715")
    ap.add_argument("-o", "--output", default=None)
    a = ap.parse_args(argv)
    from jaxtiming.gwb.spectra import load_presets

    ng15 = load_presets()["ng15"]
    results = []
    for name in a.pulsars.split(","):
        psr, nm = load_b1855(a.data) if name == "B1855+09" else load_j0437()
        res = run_case(psr, nm, amplitude=ng15.amplitude, gamma=ng15.gamma, realisations=a.realisations,
                       seed=a.seed)
        print(summarise(res), flush=True)
        results.append(res)
    if a.output:
        pathlib.Path(a.output).write_text(json.dumps({"spectrum": ng15.name, "provenance": ng15.provenance,
                                                      "results": results}, indent=1))
        print(f"wrote {a.output}")


if __name__ == "__main__":
    main()
