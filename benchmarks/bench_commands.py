"""Benchmark: the commands users wait for, this tree against a baseline commit, in one run.

Usage::

    PYTHONPATH=. python benchmarks/bench_commands.py [--baseline 2a03067] [--repeat 3]
                                                     [--commands residuals-ng9 impact-ng9 ...]

Each command is the CLI (``jaxtiming.cli.main``) in a fresh Python process, run for each code
version — this working tree, and ``--baseline`` checked out (``git worktree add --detach``) into
a temporary directory — with ``PYTHONPATH`` pointing at that version's tree:

* *cold*: an empty ``JAXTIMING_CACHE`` (a new temporary directory: no compiled XLA programs, no
  built-in TOAs), what a new machine or CI pays;
* *warm*: the same command again with the cache its cold run filled.

The versions alternate within each repeat (baseline cold, this cold, baseline warm, this warm),
so a slow spell of a shared machine falls on both; medians of ``--repeat`` runs and the ratio
baseline / this tree are reported.  ``uptime``'s load before and after each run is recorded.

Commands (the data from ``../shared/data``, its tempo2 clock files as ``$JAXTIMING_CLOCK_DIR``):

* ``residuals-ng9``: ``jaxtiming residuals --array NANOGrav_9yv1 --noise NANOGrav_9yv1 --ephem
  DE421`` — load, barycentre and fit the 30 pulsars of the 9-year release (its par files name
  DE430, which is not installed; DE421 is, as in ``bench_release.py``);
* ``impact-ng9``: ``jaxtiming impact --array NANOGrav_9yv1 --noise NANOGrav_9yv1 --ephem DE421 -o
  TMP`` — the paper's question for that release at the defaults;
* ``impact-quick``: ``jaxtiming impact ... --quick``;
* ``paper-quick``: ``jaxtiming paper --quick -o TMP``; ``paper``: the full ``jaxtiming paper -o TMP``;
* ``grid-j0437``, ``grid-j1713``: the paper's full grid of one built-in pulsar, ``jaxtiming sweep
  --pulsar NAME --amplitudes 1e-15:1e-13:200 -o TMP.nc`` (1000 realisations × 1000 sources, as
  ``bench_sweep.py``);
* ``grid-j0437-crn``, ``grid-j1713-crn``: the same with ``--common-random``, in both versions
  (the same command and, to rounding, the same results: ``tools/identity_vs_baseline.py``);
* ``paper-crn``, ``paper-quick-crn``, ``impact-ng9-crn``: ``jaxtiming paper [--quick]
  --common-random`` and ``impact-ng9``'s command with ``--common-random`` in this tree against the
  baseline's plain command (which has no such option: its sweeps draw independent realisations
  at every amplitude).

A run whose output directory holds a ``summary.json`` with ``upper_limits`` (``paper``) records
them, so that the two versions' limits can be compared.

Writes ``benchmarks/results/commands.json`` (machine, versions, every run, medians, ratios).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "commands.json"

CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from jaxtiming.cli import main
rc = main(sys.argv[1:])
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"rc": rc, "in_process_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime,
                  "peak_rss_gb": ru.ru_maxrss / 1024**2}))
"""


def commands(data: pathlib.Path, tmp: pathlib.Path) -> dict:
    ng9 = str(data / "NANOGrav_9yv1")
    return {
        "residuals-ng9": ["residuals", "--array", ng9, "--noise", ng9, "--ephem", "DE421"],
        "impact-ng9": ["impact", "--array", ng9, "--noise", ng9, "--ephem", "DE421", "-o", str(tmp / "impact")],
        "impact-quick": ["impact", "--array", ng9, "--noise", ng9, "--ephem", "DE421", "--quick",
                         "-o", str(tmp / "impact-quick")],
        "paper-quick": ["paper", "--quick", "-o", str(tmp / "paper")],
        "paper": ["paper", "-o", str(tmp / "paper-full")],
        **{f"grid-{p[:5].lower()}": ["sweep", "--pulsar", p, "--amplitudes", "1e-15:1e-13:200",
                                     "-o", str(tmp / f"grid-{p}.nc")] for p in ("J0437-4715", "J1713+0747")},
        **{f"grid-{p[:5].lower()}-crn": ["sweep", "--pulsar", p, "--amplitudes", "1e-15:1e-13:200", "--common-random",
                                         "-o", str(tmp / f"grid-crn-{p}.nc")] for p in ("J0437-4715", "J1713+0747")},
        "paper-crn": {"this": ["paper", "--common-random", "-o", str(tmp / "paper-crn")],
                      "baseline": ["paper", "-o", str(tmp / "paper-crn")]},
        "impact-ng9-crn": {"this": ["impact", "--array", ng9, "--noise", ng9, "--ephem", "DE421", "--common-random",
                                    "-o", str(tmp / "impact-crn")],
                           "baseline": ["impact", "--array", ng9, "--noise", ng9, "--ephem", "DE421",
                                        "-o", str(tmp / "impact-crn")]},
        "paper-quick-crn": {"this": ["paper", "--quick", "--common-random", "-o", str(tmp / "paper-quick-crn")],
                            "baseline": ["paper", "--quick", "-o", str(tmp / "paper-quick-crn")]},
    }


def args_of(cmd, version: str) -> list:
    """A command's arguments for ``version`` ("this" or "baseline"): one list for both, or a
    dict of the two."""
    return cmd[version] if isinstance(cmd, dict) else cmd


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _run(tree: pathlib.Path, args, cache: pathlib.Path, label: str, clock: pathlib.Path) -> dict:
    for out in (pathlib.Path(args[args.index("-o") + 1]),) if "-o" in args else ():
        if out.is_dir():
            shutil.rmtree(out)
        elif out.exists():             # a sweep's NetCDF file (and its resume state)
            out.unlink()
        for side in out.parent.glob(out.name + ".*"):
            shutil.rmtree(side) if side.is_dir() else side.unlink()
    env = {**os.environ, "PYTHONPATH": str(tree), "JAXTIMING_CACHE": str(cache), "JAXTIMING_CLOCK_DIR": str(clock)}
    env.pop("JAXTIMING_NO_XLA_CACHE", None)
    up0 = _uptime()
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, env=env, cwd=tree)
    wall = time.perf_counter() - t
    out = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 and p.stdout.strip() else {}
    if p.returncode or out.get("rc"):
        raise SystemExit(f"{label} failed (exit {p.returncode or out.get('rc')}):\n{p.stderr[-3000:]}")
    out.update(label=label, wall_s=wall, uptime_before=up0, uptime_after=_uptime())
    summary = pathlib.Path(args[args.index("-o") + 1]) / "summary.json" if "-o" in args else None
    if summary is not None and summary.is_file():
        limits = json.loads(summary.read_text()).get("upper_limits")
        if limits is not None:
            out["upper_limits"] = limits
    print(f"  {label}: {wall:.1f} s", flush=True)
    return out


def _describe(tree: pathlib.Path) -> str:
    return subprocess.run(["git", "-C", str(tree), "describe", "--always", "--dirty"],
                          capture_output=True, text=True).stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default="2a03067", help="commit to compare against (default 2a03067)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--commands", nargs="+", default=["residuals-ng9"])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--kinds", nargs="+", choices=("cold", "warm"), default=["cold", "warm"],
                    help="cold and/or warm runs (a warm run follows its cold one either way)")
    ap.add_argument("-o", "--output", default=str(OUT))
    a = ap.parse_args(argv)
    data = pathlib.Path(a.data)
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench-commands-"))
    base = work / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(base), a.baseline],
                   check=True)
    try:
        trees = {"baseline": base, "this": ROOT}
        names = {"baseline": _describe(base), "this": _describe(ROOT)}
        cmds = commands(data, work)
        unknown = sorted(set(a.commands) - set(cmds))
        if unknown:
            raise SystemExit(f"unknown command(s) {', '.join(unknown)}: choose from {', '.join(cmds)}")
        kinds = [k for k in ("cold", "warm") if k in a.kinds]
        runs = {c: {v: {k: [] for k in kinds} for v in trees} for c in a.commands}
        for c in a.commands:
            for i in range(a.repeat):
                caches = {v: pathlib.Path(tempfile.mkdtemp(prefix=f"cache-{v}-", dir=work)) for v in trees}
                for kind in kinds:
                    for v, tree in trees.items():
                        runs[c][v][kind].append(_run(tree, args_of(cmds[c], v), caches[v],
                                                     f"{c} {v} {kind} {i + 1}", data / "clock"))
                for d in caches.values():
                    shutil.rmtree(d, ignore_errors=True)
        summary = {}
        for c in a.commands:
            med = {v: {k: statistics.median(r["wall_s"] for r in runs[c][v][k]) for k in kinds} for v in trees}
            summary[c] = {"median_wall_s": med, "args": {v: args_of(cmds[c], v) for v in trees},
                          "ratio_baseline_over_this": {k: med["baseline"][k] / med["this"][k] for k in kinds}}
        import jax
        import numpy

        meta = {"benchmark": "bench_commands", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "command": "PYTHONPATH=. python benchmarks/bench_commands.py " + " ".join(sys.argv[1:] if argv is None else argv),
                "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                            "shared": "yes: other jobs may run alongside; see uptime_before/after of each run"},
                "versions": {"python": platform.python_version(), "jax": jax.__version__, "numpy": numpy.__version__},
                "code": names, "repeat": a.repeat, "summary": summary, "runs": runs}
        pathlib.Path(a.output).write_text(json.dumps(meta, indent=1) + "\n")
        print(f"\n{'command':<16} {'version':<22}" + "".join(f" {k:>8}" for k in kinds))
        for c, s in summary.items():
            for v in trees:
                m = s["median_wall_s"][v]
                print(f"{c:<16} {v + ' ' + names[v]:<22}" + "".join(f" {m[k]:>7.1f}s" for k in kinds))
            r = s["ratio_baseline_over_this"]
            print(f"{'':<16} {'baseline / this':<22}" + "".join(f" {r[k]:>7.2f}×" for k in kinds))
        print(f"wrote {a.output}")
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
