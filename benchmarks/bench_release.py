"""Benchmark: a whole release (NANOGrav 9-year) — load, barycentre, one WLS fit per pulsar — against PINT.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_release.py [--warm 2] [--no-pint] [--only PSR ...]

Each measurement runs in its own fresh Python process, so "cold" includes imports, astropy's
IERS-table read and every XLA compilation:

* ``jaxtiming cold``: an empty persistent XLA compilation cache (a new temporary directory);
* ``jaxtiming warm``: a new process again, with the cache the cold run filled (what a second
  ``jaxtiming residuals --array`` costs); ``--warm N`` repeats it, the median is reported;
* ``PINT``: ``get_model_and_toas`` + one ``WLSFitter.fit_toas(maxiter=1)`` per pulsar, offline
  as ``tools/make_pint_release_reference.py`` sets it up, with the same white noise.

Only pulsars whose binary model jaxtiming supports are timed (both codes on the same set); the
JSON says which were left out.  Writes ``benchmarks/results/bench_release.json``: machine,
versions, sizes, per-run totals and per-stage sums (read + barycentre, model build, fit).
The machine may be shared: the load average before and after each run is recorded.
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

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "bench_release.json"

CHILD_JAXTIMING = r"""
import json, sys, time, warnings
t0 = time.perf_counter()
import jax
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
from jaxtiming.release import check_release, find_pairs, load_release_pulsar
t_import = time.perf_counter() - t0
data, names = sys.argv[2], json.loads(sys.argv[3])
files = [f for f in find_pairs(data, noise_dir=data) if f.stem.split("_")[0] in names]
t = time.perf_counter(); pars = check_release(files, ephem="DE421"); t_check = time.perf_counter() - t
rows = []
for f, par in zip(files, pars):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter(); psr = load_release_pulsar(f, par=par, ephem="DE421", clock_dir=sys.argv[4])
        t_load = time.perf_counter() - t
        t = time.perf_counter(); res = psr.fit(iterations=1); t_fit = time.perf_counter() - t
    rows.append({"pulsar": psr.name, "ntoa": len(psr.toas), "nfit": len(res.names), "load_s": t_load,
                 "fit_s": t_fit, "wrms_us": res.wrms_us})
print(json.dumps({"import_s": t_import, "check_s": t_check, "rows": rows,
                  "total_s": time.perf_counter() - t0}))
"""

CHILD_PINT = r"""
import json, os, sys, tempfile, time, warnings
t0 = time.perf_counter()
sys.path.insert(0, sys.argv[1])
from make_pint_release_reference import noise_lines, setup_pint_offline
setup_pint_offline(sys.argv[3])
import pint.logging, pint.models, pint.fitter
pint.logging.setup(level="ERROR")
t_import = time.perf_counter() - t0
data, names = sys.argv[2], json.loads(sys.argv[4])
rows = []
for n in names:
    par = os.path.join(data, f"{n}_NANOGrav_9yv1.gls.par"); tim = os.path.join(data, f"{n}_NANOGrav_9yv1.tim")
    text = open(par).read() + "\n" + "\n".join(noise_lines(os.path.join(data, f"{n}_noise.txt"))) + "\n"
    with tempfile.NamedTemporaryFile("w", suffix=".par", delete=False) as fh:
        fh.write(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter(); model, toas = pint.models.get_model_and_toas(fh.name, tim, ephem="DE421")
        t_load = time.perf_counter() - t
        t = time.perf_counter(); f = pint.fitter.WLSFitter(toas, model)
        try:
            f.fit_toas(maxiter=1); wrms = f.resids.rms_weighted().to_value("us")
        except Exception:           # J1741+1351: PINT's step takes SINI above 1
            wrms = float("nan")
        t_fit = time.perf_counter() - t
    os.unlink(fh.name)
    rows.append({"pulsar": n, "ntoa": len(toas), "load_s": t_load, "fit_s": t_fit,
                 "wrms_us": wrms})
print(json.dumps({"import_s": t_import, "rows": rows, "total_s": time.perf_counter() - t0}))
"""


def _run(code, args, label):
    la0 = os.getloadavg()[0]
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT), "JAXTIMING_NO_XLA_CACHE": "1"})
    wall = time.perf_counter() - t
    if p.returncode:
        raise SystemExit(f"{label} failed:\n{p.stderr[-3000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out.update(wall_s=wall, loadavg_before=la0, loadavg_after=os.getloadavg()[0], label=label)
    s = lambda k: sum(r[k] for r in out["rows"])  # noqa: E731
    print(f"{label:16s} wall {wall:7.1f} s  (import {out['import_s']:.1f}, load {s('load_s'):.1f}, "
          f"fit {s('fit_s'):.1f}; load avg {la0:.1f} -> {out['loadavg_after']:.1f})", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--warm", type=int, default=1, help="warm repetitions (median reported)")
    ap.add_argument("--no-pint", action="store_true")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("-o", "--output", default=str(OUT))
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import warnings

    import jax
    import numpy as np

    from jaxtiming.io.par import read_par
    from jaxtiming.model.timing import SUPPORTED_BINARIES
    from jaxtiming.release import find_pairs

    ng = pathlib.Path(a.data) / "NANOGrav_9yv1"
    clock = str(pathlib.Path(a.data) / "clock")
    names, skipped = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f in find_pairs(ng, noise_dir=ng):
            n = f.stem.split("_")[0]
            if a.only and n not in a.only:
                continue
            b = (read_par(f.par).binary or "").upper()
            (names if not b or b in SUPPORTED_BINARIES else skipped).append(n if not b or b in SUPPORTED_BINARIES
                                                                             else f"{n} ({b})")
    print(f"{len(names)} pulsars timed; left out (binary not supported): {', '.join(skipped) or 'none'}")
    runs = {}
    with tempfile.TemporaryDirectory(prefix="jaxtiming-xla-") as cache:
        args = [cache, str(ng), json.dumps(names), clock]
        runs["jaxtiming_cold"] = _run(CHILD_JAXTIMING, args, "jaxtiming cold")
        runs["jaxtiming_warm"] = [_run(CHILD_JAXTIMING, args, f"jaxtiming warm {i + 1}") for i in range(a.warm)]
    if not a.no_pint:
        runs["pint"] = _run(CHILD_PINT, [str(ROOT / "tools"), str(ng), clock, json.dumps(names)], "PINT")
    ntoa = sum(r["ntoa"] for r in runs["jaxtiming_cold"]["rows"])
    warm = statistics.median(r["wall_s"] for r in runs["jaxtiming_warm"])
    summary = {"pulsars": len(names), "ntoa": ntoa, "left_out": skipped,
               "jaxtiming_cold_s": runs["jaxtiming_cold"]["wall_s"], "jaxtiming_warm_median_s": warm}
    if "pint" in runs:
        summary.update(pint_s=runs["pint"]["wall_s"],
                       speedup_cold=runs["pint"]["wall_s"] / runs["jaxtiming_cold"]["wall_s"],
                       speedup_warm=runs["pint"]["wall_s"] / warm)
    import pint  # noqa: F401  (version only)

    meta = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                        "cpus": os.cpu_count(), "shared": "yes: other engineers' jobs run alongside; "
                                                          "see loadavg_before/after"},
            "versions": {"python": sys.version.split()[0], "jax": jax.__version__, "numpy": np.__version__,
                         "pint": pint.__version__},
            "summary": summary, "runs": runs}
    pathlib.Path(a.output).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.output).write_text(json.dumps(meta, indent=1) + "\n")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
