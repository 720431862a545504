"""Identity check: the outputs users keep, this tree against a baseline commit.

Usage::

    python tools/identity_vs_baseline.py [--baseline 2a03067] [--checks grid paper-quick impact-quick]

Each check runs the CLI of both versions (this working tree, and ``--baseline`` checked out with
``git worktree add --detach`` into a temporary directory) in a fresh process with its own empty
``JAXTIMING_CACHE``, then compares what they wrote:

* ``grid``: ``jaxtiming sweep --pulsar J0437-4715 --amplitudes 1e-15:1e-13:200`` (and J1713+0747):
  every data variable of the two NetCDF files;
* ``grid-crn``: the same two grids with ``--common-random`` (this tree accumulates a realisation
  range's sources once for all amplitudes, the baseline once per amplitude);
* ``paper-quick``: ``jaxtiming paper --quick``'s ``summary.json``;
* ``impact-quick``: ``jaxtiming impact --array NANOGrav_9yv1 --noise NANOGrav_9yv1 --ephem DE421
  --quick``'s ``summary.json``.

Numbers are compared leaf by leaf (JSON) or element by element (NetCDF): the largest relative
difference |a − b| / max(|a|, |b|) over the pairs where either is non-zero, and where it is; for
NetCDF also |a − b| over the variable's rms (per parameter for the (amplitude, realisation,
parameter) arrays), since an offset near zero makes the elementwise ratio large for a
difference of round-off size.
Timings (keys ending in ``_s``, ``seconds``, ``timing``), dates and paths are not results and
are left out; keys present in one version only are listed, not compared (the summaries gained
keys since the baseline).  Strings and booleans must be equal.

Writes ``benchmarks/results/identity.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "identity.json"
#: keys that hold no result: run times, dates, the machine, paths
SKIP_KEYS = ("timing", "timing_s", "seconds", "date", "generated", "machine", "versions", "path", "file",
             "command", "output", "out", "source", "cache")


def _skip(key: str) -> bool:
    k = str(key)
    return k in SKIP_KEYS or k.endswith("_s") or k.endswith("_path") or k.endswith("_dir")


def compare_json(a, b, where="", out=None):
    """Walk two JSON values: {"max_rel": (value, where), "compared": n, "only_in_a": [...],
    "only_in_b": [...], "unequal": [...]} (strings/booleans/lengths that differ)."""
    out = out if out is not None else {"max_rel": (0.0, None), "compared": 0, "only_in_a": [], "only_in_b": [],
                                       "unequal": []}
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if _skip(k):
                continue
            if k not in b:
                out["only_in_a"].append(f"{where}/{k}")
            elif k not in a:
                out["only_in_b"].append(f"{where}/{k}")
            else:
                compare_json(a[k], b[k], f"{where}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out["unequal"].append(f"{where}: lengths {len(a)} and {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            compare_json(x, y, f"{where}[{i}]", out)
    elif isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str) \
            or a is None or b is None:
        if a != b:
            out["unequal"].append(f"{where}: {a!r} and {b!r}")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        out["compared"] += 1
        fa, fb = float(a), float(b)
        if math.isnan(fa) or math.isnan(fb):
            if not (math.isnan(fa) and math.isnan(fb)):
                out["unequal"].append(f"{where}: {a!r} and {b!r}")
        elif fa != fb:
            rel = abs(fa - fb) / max(abs(fa), abs(fb))
            if rel > out["max_rel"][0]:
                out["max_rel"] = (rel, where)
    else:
        out["unequal"].append(f"{where}: types {type(a).__name__} and {type(b).__name__}")
    return out


def compare_netcdf(pa, pb):
    import numpy as np
    import xarray as xr

    res = {"max_rel": (0.0, None), "max_scaled": (0.0, None), "compared": 0, "only_in_a": [], "only_in_b": [],
           "unequal": []}
    with xr.open_dataset(pa) as a, xr.open_dataset(pb) as b:
        for v in sorted(set(a.data_vars) | set(b.data_vars)):
            if v not in b.data_vars:
                res["only_in_a"].append(v)
                continue
            if v not in a.data_vars:
                res["only_in_b"].append(v)
                continue
            x, y = np.asarray(a[v].values), np.asarray(b[v].values)
            if x.shape != y.shape:
                res["unequal"].append(f"{v}: shapes {x.shape} and {y.shape}")
                continue
            if x.dtype.kind not in "fc":
                if not np.array_equal(x, y):
                    res["unequal"].append(f"{v}: values differ")
                continue
            res["compared"] += x.size
            den = np.maximum(np.abs(x), np.abs(y))
            ok = den > 0
            if ok.any():
                rel = np.abs(x - y)[ok] / den[ok]
                i = int(np.argmax(rel))
                if rel[i] > res["max_rel"][0]:
                    res["max_rel"] = (float(rel[i]), f"{v}{np.unravel_index(np.flatnonzero(ok)[i], x.shape)}")
            # against the spread of the variable (per parameter where the last axis is one): an
            # element near zero makes the elementwise ratio large for a difference of round-off size
            axes = tuple(range(x.ndim - 1)) if x.ndim >= 3 else None
            rms = np.sqrt(np.mean(np.square(x), axis=axes, keepdims=axes is not None))
            scaled = np.abs(x - y) / np.where(rms > 0, rms, 1.0)
            j = int(np.argmax(scaled))
            if scaled.flat[j] > res["max_scaled"][0]:
                res["max_scaled"] = (float(scaled.flat[j]), f"{v}{np.unravel_index(j, x.shape)}")
    return res


def _run(tree, args, cache, data):
    env = {**os.environ, "PYTHONPATH": str(tree), "JAXTIMING_CACHE": str(cache),
           "JAXTIMING_CLOCK_DIR": str(data / "clock")}
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "jaxtiming.cli", *args], capture_output=True, text=True, env=env,
                       cwd=tree)
    if p.returncode:
        raise SystemExit(f"{' '.join(args)} in {tree} failed:\n{p.stderr[-3000:]}")
    return time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default="2a03067")
    ap.add_argument("--checks", nargs="+", default=["grid", "paper-quick", "impact-quick"])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("-o", "--output", default=str(OUT))
    a = ap.parse_args(argv)
    data = pathlib.Path(a.data)
    work = pathlib.Path(tempfile.mkdtemp(prefix="identity-"))
    base = work / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(base), a.baseline],
                   check=True)
    ng9 = str(data / "NANOGrav_9yv1")
    results = {}
    try:
        trees = {"baseline": base, "this": ROOT}
        for check in a.checks:
            outs = {}
            for v, tree in trees.items():
                d = work / "out" / v / check
                d.mkdir(parents=True)
                if check in ("grid", "grid-crn"):
                    outs[v] = []
                    for p in ("J0437-4715", "J1713+0747"):
                        nc = d / f"{p}.nc"
                        _run(tree, ["sweep", "--pulsar", p, "--amplitudes", "1e-15:1e-13:200", "-o", str(nc),
                                    *(["--common-random"] if check == "grid-crn" else [])], d / "cache", data)
                        outs[v].append(nc)
                elif check == "paper-quick":
                    _run(tree, ["paper", "--quick", "-o", str(d / "out")], d / "cache", data)
                    outs[v] = d / "out" / "summary.json"
                elif check == "impact-quick":
                    _run(tree, ["impact", "--array", ng9, "--noise", ng9, "--ephem", "DE421", "--quick",
                                "-o", str(d / "out")], d / "cache", data)
                    outs[v] = d / "out" / "summary.json"
                else:
                    raise SystemExit(f"unknown check {check!r}: grid, grid-crn, paper-quick, impact-quick")
                print(f"  {check} {v}: done", flush=True)
            if check.startswith("grid"):
                results[check] = {pathlib.Path(x).stem: compare_netcdf(x, y)
                                  for x, y in zip(outs["baseline"], outs["this"])}
            else:
                results[check] = compare_json(json.loads(outs["baseline"].read_text()),
                                              json.loads(outs["this"].read_text()))
        for check, r in results.items():
            for name, x in (r.items() if check.startswith("grid") else [(check, r)]):
                scaled = (f"; relative to the variable's rms (per parameter) {x['max_scaled'][0]:.3g} at "
                          f"{x['max_scaled'][1]}" if "max_scaled" in x else "")
                print(f"{name}: {x['compared']} numbers, largest relative difference {x['max_rel'][0]:.3g} at "
                      f"{x['max_rel'][1]}{scaled}; unequal {len(x['unequal'])}; only in the baseline {len(x['only_in_a'])}, "
                      f"only in this tree {len(x['only_in_b'])}")
        meta = {"tool": "tools/identity_vs_baseline.py", "baseline": a.baseline,
                "this": subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                                       capture_output=True, text=True).stdout.strip(),
                "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "results": results}
        pathlib.Path(a.output).write_text(json.dumps(meta, indent=1, default=str) + "\n")
        print(f"wrote {a.output}")
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
