"""Benchmark: the paper's full grid (200 amplitudes x 1000 realisations x 1000 plane-wave sources,
full timing model, white noise on) for both built-in pulsars, run as the user runs it
(``jaxtiming sweep --pulsar NAME``), plus the direct path's throughput.

Wall time is measured around the whole command (interpreter start-up, imports, set-up,
compilation and run); peak memory is the largest sum of the resident set sizes of the command
and its worker processes, sampled every 0.1 s from /proc.  The command's own split (set-up,
first task = compile + first chunk) is read from the results file.

    python benchmarks/bench_sweep.py [--repeats N] [--quick]

Writes benchmarks/results/sweep.json (sweep_cold.json with --cold: an empty cache at every run).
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


def _tree_rss_bytes(pid: int) -> int:
    """Resident memory of a process and all its descendants (Linux /proc)."""
    total, stack, seen = 0, [pid], set()
    while stack:
        p = stack.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            with open(f"/proc/{p}/status") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1]) * 1024
            with open(f"/proc/{p}/task/{p}/children") as f:
                stack += [int(x) for x in f.read().split()]
        except OSError:
            pass
    return total


def run_command(args, env=None):
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, _tree_rss_bytes(proc.pid))
        time.sleep(0.1)
    wall = time.perf_counter() - t0
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"command failed: {' '.join(args)}\n{err.decode()}")
    return wall, peak, out.decode().strip()


def direct_throughput(n_real=64):
    import jaxtiming  # noqa: F401
    from jaxtiming.montecarlo import SweepConfig, sweep
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar("J0437-4715")
    cfg = SweepConfig(amplitudes=(1e-14,), realisations=n_real, path="direct")
    sweep(psr, cfg)                                   # compile
    out = sweep(psr, cfg)
    run_s = out["timing"]["total_s"] - out["timing"]["setup_s"]
    evals = n_real * cfg.sources * len(psr.toas)
    return {"realisations": n_real, "ntoa": len(psr.toas), "sources": cfg.sources,
            "run_s": run_s, "G_evals_per_s": evals / run_s / 1e9}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="20 amplitudes instead of 200")
    ap.add_argument("--cold", action="store_true",
                    help="every run starts with an empty cache directory (JAXTIMING_CACHE): compiled "
                         "programs and the built-in pulsars' TOAs are made afresh, as on a new machine")
    a = ap.parse_args()
    grid = "1e-15:1e-13:20" if a.quick else "1e-15:1e-13:200"
    import xarray as xr

    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for psr in ("J0437-4715", "J1713+0747"):
            runs = []
            for r in range(a.repeats):
                path = os.path.join(tmp, f"{psr}-{r}.nc")
                env = dict(os.environ, **({"JAXTIMING_CACHE": os.path.join(tmp, f"cache-{psr}-{r}")} if a.cold else {}))
                wall, peak, msg = run_command([sys.executable, "-m", "jaxtiming.cli", "sweep", "--pulsar", psr,
                                               "--amplitudes", grid, "-o", path], env=env)
                with xr.open_dataset(path) as ds:
                    timing = json.loads(ds.attrs["timing"])
                    shape = dict(ds.sizes)
                runs.append({"wall_s": wall, "peak_rss_gb": peak / 1e9, "timing": timing, "message": msg})
                print(f"{psr} run {r}: {wall:.1f} s wall, peak {peak / 1e9:.2f} GB", flush=True)
            rows[psr] = {"sizes": shape, "runs": runs,
                         "median_wall_s": statistics.median(x["wall_s"] for x in runs),
                         "max_peak_rss_gb": max(x["peak_rss_gb"] for x in runs)}
    both = rows["J0437-4715"]["median_wall_s"] + rows["J1713+0747"]["median_wall_s"]
    direct = direct_throughput()
    import jax
    import numpy as np

    result = {
        "benchmark": "sweep", "grid": grid, "realisations": 1000, "sources": 1000,
        "cache": "empty at every run (cold: new machine)" if a.cold else "the user's (~/.cache/jaxtiming; warm)",
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "python": platform.python_version()},
        "versions": {"jax": jax.__version__, "numpy": np.__version__},
        "pulsars": rows, "both_median_wall_s": both, "direct_path": direct,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    print(f"\n{'pulsar':12s} {'wall s (median)':>16s} {'set-up s':>9s} {'first task s':>13s} {'peak GB':>8s}")
    for psr, r in rows.items():
        t = r["runs"][0]["timing"]
        print(f"{psr:12s} {r['median_wall_s']:16.1f} {t['setup_s']:9.1f} {t['first_task_s']:13.1f} "
              f"{r['max_peak_rss_gb']:8.2f}")
    print(f"both together: {both:.1f} s;  direct path: {direct['G_evals_per_s']:.2f} G source-TOA evaluations/s")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / ("sweep_cold.json" if a.cold else "sweep.json")).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
