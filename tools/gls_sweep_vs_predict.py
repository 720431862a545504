"""The GLS sweep's Monte Carlo against the exact prediction (``predict --fitter gls``).

For each pulsar — B1855+09 of NANOGrav 9-yr with its ``B1855+09_noise.txt`` (EFAC/EQUAD, ECORR,
30 red-noise modes) and the built-in J0437-4715 with the IPTA DR2 red and DM noise
(``benchmarks/data/J0437-4715_iptadr2_noise.json``) — run ``sweep(fitter="gls")`` at A = 2.4e-15,
γ = 13/3 (the ``ng15`` preset), band 1e-9–1e-7 Hz, pulsar term on: every realisation injects a
plane-wave background and a draw of the whole noise model at every TOA and fits by GLS with the
noise model's covariance.  Compare the spread of every fitted parameter, sqrt(Σ δp²/R) (the offsets
have mean zero exactly), with the exact sqrt(diag P C_true Pᵀ) of
:func:`jaxtiming.predict.predict_fit` (C_true = noise model + background), as
z = (MC − exact)/se with the kurtosis-aware standard error se = s sqrt((κ − 1)/(4R)), κ = mean δp⁴/s⁴
(the plane-wave background has heavier tails than a Gaussian; κ = 3 gives s/sqrt(2R)).

    python tools/gls_sweep_vs_predict.py [--realisations 4000] [--seed 17] [--json FILE]

Needs the shared data (``$JAXTIMING_SHARED``, default ../shared next to the repository).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
J0437_NOISE = ROOT / "benchmarks" / "data" / "J0437-4715_iptadr2_noise.json"
#: NANOGrav 15-year: A = 2.4e-15, γ = 13/3 (Agazie et al. 2023, ApJL 951, L8; the ``ng15`` preset)
AMPLITUDE = 2.4e-15


def shared_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("JAXTIMING_SHARED", ROOT.parent / "shared"))


def load_targets(names=("B1855+09", "J0437-4715")):
    """{name: (Pulsar, NoiseModel, noise source)}."""
    import warnings

    from jaxtiming.noise import noise_from_json, noise_from_nanograv, noise_model_for

    out = {}
    for name in names:
        if name == "B1855+09":
            from jaxtiming.pulsar import load_pulsar

            d = shared_dir() / "data" / "NANOGrav_9yv1"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                psr = load_pulsar(d / "B1855+09_NANOGrav_9yv1.gls.par", d / "B1855+09_NANOGrav_9yv1.tim",
                                  clock_dir=shared_dir() / "data" / "clock", ephem="DE421", noise=False)
            src = d / "B1855+09_noise.txt"
            nm = noise_model_for(psr, noise_from_nanograv(src), strict=True)
        else:
            from jaxtiming.simulate.builtin import builtin_pulsar

            psr = builtin_pulsar(name)
            src = J0437_NOISE
            nm = noise_model_for(psr, noise_from_json(src, psr.name), strict=True)
        out[name] = (psr, nm, str(src))
    return out


def compare(psr, nm, noise_src, *, realisations, seed, noise_draw="toas", chunk=None):
    """Sweep and prediction of one pulsar; a dict of the figures."""
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.predict import GWBTruth, predict_fit

    M = np.asarray(psr.design_matrix())
    cfg = SweepConfig(amplitudes=(AMPLITUDE,), realisations=realisations, spectrum="ng15", seed=seed,
                      fitter="gls", noise=noise_src, noise_draw=noise_draw)
    t0 = time.perf_counter()
    mc = sweep(psr, cfg, noise=nm, M=M, chunk=chunk)
    sweep_s = time.perf_counter() - t0
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    gwb = GWBTruth.from_times(t, spectrum="ng15", amplitude=AMPLITUDE, band=tuple(cfg.resolved().band),
                              pulsar_term=True)
    pr = predict_fit(M, nm, gwb, names=psr.fit_names, fitter="gls")
    dp = mc["offset"][0]
    s = np.sqrt(np.mean(dp**2, axis=0))
    kurt = np.mean(dp**4, axis=0) / s**4
    se = s * np.sqrt((kurt - 1.0) / (4.0 * realisations))
    z = (s - pr.std) / se
    fe_dev = float(np.max(np.abs(mc["formal_error"][0, 0] / pr.formal_error - 1.0)))
    i = int(np.argmax(np.abs(z)))
    names = list(psr.fit_names)
    show = [k for k in ("F0", "F1", "RAJ", "DECJ", "PMRA", "PMDEC", "PX", "PB", "A1", "DM") if k in names]
    return {"pulsar": psr.name, "ntoa": len(psr.toas), "nfit": len(names), "noise": noise_src,
            "noise_components": list(nm.components()), "realisations": realisations, "seed": seed,
            "noise_draw": noise_draw, "comparisons": int(z.size), "max_abs_z": float(np.abs(z).max()),
            "max_abs_z_parameter": names[i], "formal_error_max_rel_dev": fe_dev,
            "ratio_exact": {k: float(pr.ratio[names.index(k)]) for k in show},
            "ratio_mc": {k: float(s[names.index(k)] / pr.formal_error[names.index(k)]) for k in show},
            "kurtosis_max": float(kurt.max()), "sweep_s": sweep_s, "predict_s": pr.seconds,
            "z": z.tolist(), "parameters": names}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realisations", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--noise-draw", default="toas", choices=["toas", "parameter"])
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "gls_sweep_predict.json"))
    a = ap.parse_args()
    import jax

    import jaxtiming  # noqa: F401

    rows = {}
    for name, (psr, nm, src) in load_targets().items():
        r = compare(psr, nm, os.path.relpath(src, ROOT.parent), realisations=a.realisations, seed=a.seed,
                    noise_draw=a.noise_draw)
        rows[name] = r
        print(f"{name}: {r['comparisons']} parameters, max |z| = {r['max_abs_z']:.2f} ({r['max_abs_z_parameter']}), "
              f"R = {r['realisations']}, formal errors equal to {r['formal_error_max_rel_dev']:.1e}; sweep "
              f"{r['sweep_s']:.1f} s", flush=True)
        for k in r["ratio_exact"]:
            print(f"  {k:6s} exact {r['ratio_exact'][k]:8.4f}  MC {r['ratio_mc'][k]:8.4f}")
    result = {"benchmark": "gls_sweep_predict", "amplitude": AMPLITUDE, "spectrum": "ng15 (gamma = 13/3)",
              "band_hz": [1e-9, 1e-7], "pulsar_term": True,
              "comparisons": sum(r["comparisons"] for r in rows.values()),
              "max_abs_z": max(r["max_abs_z"] for r in rows.values()), "pulsars": rows,
              "uptime": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(),
              "machine": {"cpu_count": os.cpu_count()}, "versions": {"jax": jax.__version__},
              "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    print(f"all: {result['comparisons']} comparisons, max |z| = {result['max_abs_z']:.2f}")
    pathlib.Path(a.json).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
