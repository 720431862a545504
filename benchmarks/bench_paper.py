"""Benchmark: the whole `jaxtiming paper --quick` command, as the tests and a new user run it.

Wall time is measured around the command (interpreter start-up, imports, loading, compilation,
sweeps, predictions, figures, report).  *Cold*: every run starts with an empty cache directory
(``JAXTIMING_CACHE``: no compiled programs, no built-in TOAs), as on a new machine or in CI.
*Warm*: the cache of the previous run, a new output directory (nothing reused from stored
sweeps).  The command's own split (load, sweeps, predict, figures; in quick mode the two
pulsars' parts are added over the two processes) is read from its ``summary.json``.

    python benchmarks/bench_paper.py [--repeats N] [--switch-data ../shared/data] [--workers N]

Writes benchmarks/results/paper_quick.json.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_sweep import run_command  # noqa: E402  (same timing and memory sampling)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--switch-data", default=str(HERE.parent.parent / "shared" / "data"),
                    help="real data for the sampling switches (as the test suite passes; '' for none)")
    ap.add_argument("--workers", type=int, help="passed to the command (default: its own, the CPU cores)")
    a = ap.parse_args()

    runs = {"cold": [], "warm": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeats):
            cache = os.path.join(tmp, f"cache-{r}")
            env = dict(os.environ, JAXTIMING_CACHE=cache)
            env.pop("JAX_COMPILATION_CACHE_DIR", None)
            for kind in ("cold", "warm"):
                out = os.path.join(tmp, f"out-{r}-{kind}")
                cmd = [sys.executable, "-m", "jaxtiming.cli", "paper", "--quick", "-o", out]
                if a.switch_data and os.path.isdir(a.switch_data):
                    cmd += ["--switch-data", a.switch_data]
                if a.workers:
                    cmd += ["--workers", str(a.workers)]
                wall, peak, _ = run_command(cmd, env=env)
                parts = json.loads(pathlib.Path(out, "summary.json").read_text())["timing_s"]
                runs[kind].append({"wall_s": wall, "peak_rss_gb": peak / 1e9, "parts_s": parts})
                print(f"run {r} {kind}: {wall:.1f} s wall, peak {peak / 1e9:.2f} GB, "
                      + ", ".join(f"{k} {v:.1f}" for k, v in parts.items()), flush=True)
    import jax
    import numpy as np

    med = {k: statistics.median(x["wall_s"] for x in v) for k, v in runs.items()}
    result = {
        "benchmark": "paper --quick", "switch_data": bool(a.switch_data), "workers": a.workers,
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "python": platform.python_version(), "load_average": os.getloadavg()},
        "versions": {"jax": jax.__version__, "numpy": np.__version__},
        "runs": runs, "median_wall_s": med, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    print(f"\n{'cache':6s} {'wall s (median)':>16s} {'min':>6s} {'max':>6s}")
    for k, v in runs.items():
        w = [x["wall_s"] for x in v]
        print(f"{k:6s} {med[k]:16.1f} {min(w):6.1f} {max(w):6.1f}")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "paper_quick.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
