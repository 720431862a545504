"""The stages of one grid run (``jaxtiming sweep --pulsar NAME --amplitudes 1e-15:1e-13:200``), cold
and warm, for this tree and a baseline commit: the ``timing`` attribute of each results file
(start-up, set-up, first task, the rest) and the process's wall and CPU time.

    PYTHONPATH=. python tools/grid_stages.py [--baseline 2a03067] [--pulsar J0437-4715] [--common-random]

One cold run (an empty ``JAXTIMING_CACHE``) and one warm run of each version, alternating
(baseline cold, this cold, baseline warm, this warm); a single run varies by a few seconds on a
shared 2-core machine, so the walls to compare are ``benchmarks/bench_commands.py``'s medians and
this split says where inside a run the time goes.  Prints a table (nothing is written).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _run(tree, pulsar, cache, out, extra=()):
    env = dict(os.environ, PYTHONPATH=str(tree), JAXTIMING_CACHE=str(cache))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "jaxtiming.cli", "sweep", "--pulsar", pulsar, "--amplitudes",
                    "1e-15:1e-13:200", *extra, "-o", str(out)], env=env, cwd=tree, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    import xarray as xr

    with xr.open_dataset(out) as ds:
        tm = json.loads(ds.attrs["timing"])
    out.unlink()
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    rest = tm["total_s"] - tm["setup_s"] - tm["first_task_s"]
    return {"wall_s": wall, "cpu_s": cpu, "startup_s": tm.get("startup_s"), "setup_s": tm["setup_s"],
            "first_task_s": tm["first_task_s"], "other_tasks_s": rest, "tasks_in_pool": tm.get("tasks_in_pool"),
            "source_passes": tm.get("source_passes")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default="2a03067")
    ap.add_argument("--pulsar", default="J0437-4715")
    ap.add_argument("--common-random", action="store_true", help="both versions run the grid with --common-random")
    a = ap.parse_args(argv)
    extra = ("--common-random",) if a.common_random else ()
    work = pathlib.Path(tempfile.mkdtemp(prefix="grid-stages-"))
    base = work / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(base), a.baseline],
                   check=True)
    try:
        trees = {a.baseline: base, "this tree": ROOT}
        caches = {v: work / f"cache-{i}" for i, v in enumerate(trees)}
        rows = {}
        for kind in ("cold", "warm"):
            for v, tree in trees.items():
                rows[(v, kind)] = _run(tree, a.pulsar, caches[v], work / "grid.nc", extra)
        keys = ("wall_s", "cpu_s", "startup_s", "setup_s", "first_task_s", "other_tasks_s", "tasks_in_pool",
                "source_passes")
        print(f"{a.pulsar}: " + " | ".join(f"{v} {k}" for v, k in rows))
        for key in keys:
            vals = [r[key] for r in rows.values()]
            print(f"{key:<15}" + "".join(f" {x:>10.1f}" if isinstance(x, float) else f" {str(x):>10}" for x in vals))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
