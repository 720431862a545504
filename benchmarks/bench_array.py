"""Array-mode sweep: a 65-pulsar synthetic array under one shared GW background per realisation,
wall time in one process and on a Dask LocalCluster, and the speed-up.

The issue's grid: 65 pulsars (spin + astrometry + DM: 10 fitted parameters each; spans 5/10/15
yr, cadences 14/28 d, two frequencies an epoch), 50 amplitudes x 1000 realisations of 1000
sources.  The default is the exact fast path (:mod:`jaxtiming.montecarlo._array_fast`; equal to the direct
path to 1e-10 of each parameter's spread, tests/montecarlo/test_array.py), which runs the full grid in
minutes.  ``--path direct`` evaluates every source at every TOA of every pulsar (65 x ~390 TOAs
x 1000 sources x 50 000 realisations ~ 1.3e12 source-TOA evaluations, hours of CPU): with
``--small`` (2 amplitudes x 100 realisations, the issue's per-realisation work) the table
extrapolates the full grid from the measured throughput.

    python benchmarks/bench_array.py [--path fast|direct] [--small] [--workers 2]
                                     [--pulsars 65 --amplitudes 50 --realisations 1000 --sources 1000]

Prints a table and writes benchmarks/results/array.json (or array_direct.json for the direct
path): machine, versions, sizes, compile vs run for each executor, the identical-results check.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import jax
import numpy as np

import jaxtiming  # noqa: F401  (float64)

HERE = pathlib.Path(__file__).resolve().parent


def _versions():
    out = {"jaxtiming": jaxtiming.__version__, "jax": jax.__version__, "numpy": np.__version__,
           "python": platform.python_version()}
    try:
        import dask
        import distributed

        out.update(dask=dask.__version__, distributed=distributed.__version__)
    except ImportError:
        pass
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pulsars", type=int, default=65)
    ap.add_argument("--amplitudes", type=int, default=50)
    ap.add_argument("--realisations", type=int, default=1000)
    ap.add_argument("--sources", type=int, default=1000)
    ap.add_argument("--chunk", type=int, default=None, help="realisations per task (default: all of one amplitude, <= 500)")
    ap.add_argument("--workers", type=int, default=2, help="Dask local:N worker processes")
    ap.add_argument("--small", action="store_true", help="2 amplitudes x 100 realisations in tasks of 50 (the full grid takes hours on one core)")
    ap.add_argument("--skip-single", action="store_true")
    ap.add_argument("--path", choices=("fast", "direct"), default="fast")
    ap.add_argument("--out", default=None, help="JSON output (default results/array.json, array_direct.json)")
    a = ap.parse_args(argv)
    a.out = a.out or str(HERE / "results" / ("array.json" if a.path == "fast" else "array_direct.json"))
    if a.small:
        a.amplitudes, a.realisations, a.chunk = 2, 100, a.chunk or 50

    from jaxtiming.montecarlo._array import build_array_kernel, sweep_array
    from jaxtiming.montecarlo._sweep import SweepConfig, amplitude_grid
    from jaxtiming.simulate.synthetic import synthetic_array

    cfg = SweepConfig(amplitudes=amplitude_grid(f"1e-15:1e-13:{a.amplitudes}"), realisations=a.realisations,
                      sources=a.sources, seed=1, path=a.path)
    load_start = os.getloadavg()
    t0 = time.perf_counter()
    ps = synthetic_array(a.pulsars)
    t_array = time.perf_counter() - t0
    t0 = time.perf_counter()
    kernel = build_array_kernel(ps, cfg)
    t_kernel = time.perf_counter() - t0
    ntoa = np.array(kernel[1]["ntoa"])
    evals = int(ntoa.sum()) * a.sources * a.amplitudes * a.realisations
    full_evals = int(ntoa.sum()) * 1000 * 50 * 1000
    rows, results = [], {}
    runs = ([] if a.skip_single else [("single", None)]) + [(f"dask local:{a.workers}", f"local:{a.workers}")]
    for label, dask in runs:
        t0 = time.perf_counter()
        out = sweep_array(ps, cfg, kernel=kernel, chunk=a.chunk, dask=dask, devices=1)
        wall = time.perf_counter() - t0
        tm = out["timing"]
        results[label] = out
        rows.append({"executor": out["executor"], "wall_s": wall, "compile_s": tm["compile_s"], "run_s": tm["run_s"],
                     "tasks": tm["tasks"], "first_task_s": tm["first_task_s"],
                     # source x TOA evaluations the direct path would make, per second (the fast
                     # path makes none: it is the equivalent throughput)
                     "G_evals_per_s": evals / wall / 1e9,
                     "full_grid_estimate_s": wall * full_evals / evals})
    if len(results) == 2:
        s, d = results.values()
        same = max(float(np.nanmax(np.abs(s[k] - d[k])) / np.nanmax(np.abs(s[k])))
                   for k in ("offset", "formal_error_scaled", "chi2", "wrms_us"))
        speedup = rows[0]["wall_s"] / rows[1]["wall_s"]
    else:
        same, speedup = None, None
    doc = {
        "benchmark": f"array-mode sweep ({a.path} path), one shared background per realisation",
        "machine": {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count(),
                    "devices": [str(x) for x in jax.devices()]},
        "versions": _versions(), "argv": sys.argv[1:],
        "sizes": {"pulsars": a.pulsars, "toas_total": int(ntoa.sum()), "toas_min_max": [int(ntoa.min()), int(ntoa.max())],
                  "fitted_parameters": 10, "amplitudes": a.amplitudes, "realisations": a.realisations,
                  "sources": a.sources, "chunk": a.chunk, "path": a.path, "source_toa_evaluations": evals,
                  "full_grid_source_toa_evaluations": full_evals, "small": a.small},
        "setup_s": {"synthetic_array": t_array, "kernel": t_kernel},
        "runs": rows, "speedup": speedup, "max_relative_difference": same,
        "load_average_start": load_start, "load_average_end": os.getloadavg(),
    }
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(doc, indent=1))
    print(f"{a.pulsars} pulsars ({int(ntoa.sum())} TOAs), {a.amplitudes} amplitudes x {a.realisations} realisations x "
          f"{a.sources} sources; set-up {t_array:.1f} s (array) + {t_kernel:.1f} s (kernel)")
    print(f"{'executor':16s} {'wall s':>8s} {'compile s':>10s} {'run s':>8s} {'tasks':>6s} {'G eval/s':>9s} {'full grid est. s':>17s}")
    for r in rows:
        print(f"{r['executor']:16s} {r['wall_s']:8.1f} {r['compile_s']:10.1f} {r['run_s']:8.1f} {r['tasks']:6d} "
              f"{r['G_evals_per_s']:9.3f} {r['full_grid_estimate_s']:17.0f}")
    if speedup is not None:
        print(f"speed-up dask local:{a.workers} / single: {speedup:.2f}; max relative difference {same:.1e}")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
