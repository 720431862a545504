"""Benchmark: the paper's grid on the built-in J0437-4715, WLS sweep against GLS sweep, in one run.

The grid is the default SweepConfig (200 amplitudes log-spaced over 1e-15–1e-13, 1000
realisations of 1000 plane-wave sources, white noise, pulsar term), run as the user runs it:

    jaxtiming sweep --pulsar J0437-4715                                                # WLS
    jaxtiming sweep --pulsar J0437-4715 --fitter gls --noise NOISE.json                # GLS, noise at every TOA
    jaxtiming sweep --pulsar J0437-4715 --fitter gls --noise NOISE.json --noise-draw parameter

with NOISE.json = benchmarks/data/J0437-4715_iptadr2_noise.json (the IPTA DR2 red and DM noise of
J0437-4715; its built-in par file has white noise only).  The three commands run in turn in each
repeat (so a change of the machine's load hits all three alike) and the ratios GLS/WLS are
taken per repeat and of the medians.  Wall time is around the whole command; the command's own
split (set-up, first task = compilation + first chunk, the rest = run) is read from its results
file.  Compilation is also measured on its own, in this process: a one-amplitude sweep run twice,
compile ≈ first − second.  ``uptime`` is recorded before and after (other jobs share the machine).

    python benchmarks/bench_gls_sweep.py [--repeats N] [--quick]

Writes benchmarks/results/gls_sweep.json.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
NOISE = HERE / "data" / "J0437-4715_iptadr2_noise.json"
VARIANTS = {"wls": [], "gls_toas": ["--fitter", "gls", "--noise", str(NOISE)],
            "gls_parameter": ["--fitter", "gls", "--noise", str(NOISE), "--noise-draw", "parameter"]}


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def compile_split(realisations=1000):
    """(first call, second call) [s] of a one-amplitude sweep of each variant, in this process."""
    import jaxtiming  # noqa: F401
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.noise import noise_from_json, noise_model_for
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J0437-4715")
    nm = noise_model_for(psr, noise_from_json(NOISE, psr.name), strict=True)
    M = psr.design_matrix()
    out = {}
    for name in VARIANTS:
        kw = {} if name == "wls" else dict(fitter="gls", noise=str(NOISE),
                                           noise_draw="toas" if name == "gls_toas" else "parameter")
        times = []
        for _ in range(2):
            cfg = SweepConfig(amplitudes=(1e-14,), realisations=realisations, **kw)
            t0 = time.perf_counter()
            sweep(psr, cfg, M=M, noise=None if name == "wls" else nm)
            times.append(time.perf_counter() - t0)
        out[name] = {"first_s": times[0], "second_s": times[1], "compile_s": times[0] - times[1],
                     "realisations": realisations}
        print(f"{name}: first {times[0]:.1f} s, second {times[1]:.1f} s", flush=True)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="20 amplitudes instead of 200")
    a = ap.parse_args()
    grid = "1e-15:1e-13:20" if a.quick else "1e-15:1e-13:200"
    sys.path.insert(0, str(HERE))
    import xarray as xr
    from bench_sweep import run_command

    up0 = _uptime()
    runs = {k: [] for k in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeats):
            for name, extra in VARIANTS.items():
                path = os.path.join(tmp, f"{name}-{r}.nc")
                up = _uptime()
                wall, peak, msg = run_command([sys.executable, "-m", "jaxtiming.cli", "sweep", "--pulsar",
                                               "J0437-4715", "--amplitudes", grid, *extra, "-o", path])
                with xr.open_dataset(path) as ds:
                    timing = json.loads(ds.attrs["timing"])
                    shape = dict(ds.sizes)
                run_s = timing["total_s"] - timing["setup_s"] - timing["first_task_s"]
                runs[name].append({"wall_s": wall, "peak_rss_gb": peak / 1e9, "timing": timing, "run_s": run_s,
                                   "uptime_before": up, "message": msg})
                print(f"repeat {r} {name}: {wall:.1f} s wall (set-up {timing['setup_s']:.1f}, first task "
                      f"{timing['first_task_s']:.1f}, rest {run_s:.1f}); {up}", flush=True)
            _write(runs, grid, shape, up0, None)          # the repeats so far (a long run may be cut short)
    _write(runs, grid, shape, up0, compile_split())


def _write(runs, grid, shape, up0, comp):
    med = {k: statistics.median(x["wall_s"] for x in v) for k, v in runs.items()}
    med_run = {k: statistics.median(x["run_s"] for x in v) for k, v in runs.items()}
    ratios = {k: {"median_wall": med[k] / med["wls"], "median_run": med_run[k] / med_run["wls"],
                  "per_repeat_wall": [x["wall_s"] / w["wall_s"] for x, w in zip(runs[k], runs["wls"])]}
              for k in VARIANTS if k != "wls"}
    import jax
    import numpy as np

    result = {
        "benchmark": "gls_sweep", "pulsar": "J0437-4715 (built-in, 2847 TOAs, 31 parameters)",
        "grid": grid, "realisations": 1000, "sources": 1000, "sizes": shape,
        "noise": f"{NOISE.relative_to(HERE.parent)}: white (TOA sigma) + red (log10 A -13.9617, gamma 3.78648) + "
                 "DM (log10 A -11.7461, gamma 2.18552), 30 modes each (IPTA DR2 values)",
        "commands": {k: "jaxtiming sweep --pulsar J0437-4715 --amplitudes GRID " + " ".join(
            x if x != str(NOISE) else "NOISE.json" for x in v) for k, v in VARIANTS.items()},
        "cache": "the user's (~/.cache/jaxtiming; warm after the first run)",
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(), "python": platform.python_version()},
        "versions": {"jax": jax.__version__, "numpy": np.__version__},
        "uptime_start": up0, "uptime_end": _uptime(),
        "runs": runs, "median_wall_s": med, "median_run_s": med_run, "ratio_to_wls": ratios,
        "repeats": len(runs["wls"]), "compile_in_process": comp, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    print(f"\n{'variant':14s} {'wall s (median)':>16s} {'run s (median)':>15s} {'x WLS wall':>11s}")
    for k in VARIANTS:
        print(f"{k:14s} {med[k]:16.1f} {med_run[k]:15.1f} {med[k] / med['wls']:11.2f}")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "gls_sweep.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
