"""Benchmark: ``jaxtiming impact`` on a whole release (NANOGrav 9-year), cold and warm, and its
exact prediction against the same prediction made with the full quadrature basis.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_impact.py [--repeat 1] [--no-peer] [--no-full]

Each command runs in its own fresh Python process (the CLI's ``main``), so "cold" includes the
imports and every XLA compilation (an empty persistent cache, a new temporary directory), and
"warm" is the same command again with the cache the cold run filled:

* ``quick``: ``jaxtiming impact --quick`` (the 3 smallest pulsars, what the tests run);
* ``full``: the whole release at the defaults (ng15, 100 bins, 4000 realisations × 3 amplitudes).

Each run's split (load, exact prediction, Monte Carlo, report) is the command's own
``summary.json`` ``timing_s``; peak RSS from ``getrusage``.

The peer (``--no-peer`` skips it), in one process after loading the release once: the report's
prediction (:func:`jaxtiming.impact.predict_array`: host factors, the basis through Chebyshev
nodes and its low-rank factor in the GLS + GWB fit) against the same three fits made the direct
way — all 2J = 1600 sinusoids of :func:`jaxtiming.predict.gwb_basis` at the TOAs, P F_g from
them, and jitted factors (XLA) — with the largest relative difference of any error ratio between
the two per fit, and for the GLS + GWB fit (whose ratios are 1 exactly in exact arithmetic) each
one's largest |ratio − 1|: round-off, largest for nearly degenerate parameter pairs.

Writes ``benchmarks/results/impact.json`` (machine, versions, sizes, every run, medians).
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
OUT = ROOT / "benchmarks" / "results" / "impact.json"

CHILD_CLI = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from jaxtiming.cli import main
rc = main(sys.argv[1:])
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"rc": rc, "wall_in_process_s": time.perf_counter() - t0, "peak_rss_gb": ru.ru_maxrss / 1024**2,
                  "cpu_s": ru.ru_utime + ru.ru_stime}))
"""

CHILD_PEER = r"""
import json, math, sys, time, warnings
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
from jaxtiming.release import load_array
from jaxtiming.impact.predict import FITS, predict_array, _frame_transform
from jaxtiming.predict import GWBTruth, exact_covariance, fit_factor
data, clock = sys.argv[1], sys.argv[2]
kw = dict(spectrum="ng15", amplitude=2.4e-15, band=(1e-9, 1e-7), n_bins=100)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    members = load_array(data, ephem="DE421", clock_dir=clock)
t = time.perf_counter(); impacts, origin = predict_array(members, **kw); t_new = time.perf_counter() - t
split = {}
for p in impacts:
    for k, v in p.seconds.items():
        split[k] = split.get(k, 0.0) + v
t = time.perf_counter(); worst = {f: (0.0, None) for f in FITS}; identity = {"report": 0.0, "direct": 0.0}
for m, p in zip(members, impacts):
    psr = m.psr
    M = np.asarray(psr.design_matrix(shared=True))
    tt = ((np.asarray(psr.toas.tdb_int, dtype=np.float64) - math.floor(origin)) * 86400.0
          + (np.asarray(psr.toas.tdb_frac) - (origin - math.floor(origin))) * 86400.0)
    gw = GWBTruth.from_times(tt, **kw)
    _, A = _frame_transform(m, list(psr.fit_names))
    for fit in FITS:
        fac = fit_factor(M, m.noise, fitter="wls" if fit == "wls" else "gls", gwb=gw if fit == "gls_gwb" else None)
        P = A @ np.asarray(fac.P)
        fe = np.sqrt(np.diag(A @ np.asarray(fac.cov) @ A.T))
        G = P @ gw.F
        ratio = np.sqrt(np.diag(exact_covariance(P, m.noise, None)) + np.sum(G**2 * gw.v, axis=1)) / fe
        rel = np.abs(ratio / p.ratio(fit) - 1.0)
        j = int(np.argmax(rel))
        if rel[j] > worst[fit][0]:
            worst[fit] = (float(rel[j]), f"{p.name} {p.names[j]}")
        if fit == "gls_gwb":       # C_fit = C_true: every ratio is 1 exactly, up to round-off
            identity["direct"] = max(identity["direct"], float(np.max(np.abs(ratio - 1.0))))
            identity["report"] = max(identity["report"], float(np.max(np.abs(p.ratio(fit) - 1.0))))
t_direct = time.perf_counter() - t
print(json.dumps({"report_prediction_s": t_new, "report_split_s": split, "direct_prediction_s": t_direct,
                  "max_relative_ratio_difference": max(w[0] for w in worst.values()),
                  "per_fit": {f: {"max_relative_ratio_difference": w[0], "where": w[1]} for f, w in worst.items()},
                  "gls_gwb_max_abs_ratio_minus_1": identity, "pulsars": len(members),
                  "ntoa": sum(len(m.psr.toas) for m in members)}))
"""


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _child(code, args, env, label):
    up0 = _uptime()
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT), **env})
    wall = time.perf_counter() - t
    if p.returncode:
        raise SystemExit(f"{label} failed:\n{p.stderr[-3000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out.update(label=label, wall_s=wall, uptime_before=up0, uptime_after=_uptime())
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--repeat", type=int, default=1, help="cold/warm pairs per command; medians reported")
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--no-full", action="store_true", help="only --quick")
    ap.add_argument("-o", "--output", default=str(OUT))
    a = ap.parse_args(argv)
    ng = pathlib.Path(a.data) / "NANOGrav_9yv1"
    clock = str(pathlib.Path(a.data) / "clock")
    runs, partial = {}, pathlib.Path(a.output + ".partial")
    commands = {"quick": ["--quick"]} | ({} if a.no_full else {"full": []})
    for name, extra in commands.items():
        for i in range(max(1, a.repeat)):
            with tempfile.TemporaryDirectory(prefix="jaxtiming-xla-") as cache, \
                    tempfile.TemporaryDirectory(prefix="jaxtiming-impact-") as work:
                for kind in ("cold", "warm"):
                    out = pathlib.Path(work) / kind
                    args = ["impact", "--array", str(ng), "--ephem", "DE421", "--clock-dir", clock, *extra,
                            "-o", str(out)]
                    r = _child(CHILD_CLI, args, {"JAX_COMPILATION_CACHE_DIR": cache}, f"{name} {kind} {i + 1}")
                    summary = json.loads((out / "summary.json").read_text())
                    r["timing_s"] = {k: v for k, v in summary["timing_s"].items() if k != "per_pulsar"}
                    split = {}
                    for per in summary["timing_s"]["per_pulsar"].values():       # summed over the pulsars
                        for k, v in per.items():
                            split[k] = split.get(k, 0.0) + v
                    r["per_pulsar_summed_s"] = split
                    r["pulsars"] = len(summary["pulsars"])
                    r["parameters"] = sum(len(v) for v in summary["pulsars"].values())
                    runs.setdefault(f"{name}_{kind}", []).append(r)
                    t = r["timing_s"]
                    print(f"{r['label']:14s} wall {r['wall_s']:6.1f} s (load {t['load_s']:.1f}, predict "
                          f"{t['predict_s']:.1f}, Monte Carlo {t.get('monte_carlo_s', 0.0):.1f}, report "
                          f"{t['report_s']:.1f}); peak RSS {r['peak_rss_gb']:.2f} GB", flush=True)
                    partial.write_text(json.dumps(runs, indent=1) + "\n")
    peer = None
    if not a.no_peer:
        peer = _child(CHILD_PEER, [str(ng), clock], {"JAXTIMING_NO_XLA_CACHE": "1"}, "peer")
        print(f"prediction, 30 pulsars × 3 fits: report's {peer['report_prediction_s']:.1f} s, direct (1600 "
              f"sinusoids, jitted factors) {peer['direct_prediction_s']:.1f} s "
              f"(×{peer['direct_prediction_s'] / peer['report_prediction_s']:.1f}); error ratios agree to: "
              + "; ".join(f"{f} {w['max_relative_ratio_difference']:.1e} ({w['where']})"
                          for f, w in peer["per_fit"].items())
              + f"; |ratio_gls_gwb − 1| ≤ {peer['gls_gwb_max_abs_ratio_minus_1']['report']:.1e} (report), "
                f"{peer['gls_gwb_max_abs_ratio_minus_1']['direct']:.1e} (direct)", flush=True)

    med = lambda key, f: statistics.median(f(r) for r in runs[key])  # noqa: E731
    summary = {k: {"wall_median_s": med(k, lambda r: r["wall_s"]),
                   "predict_median_s": med(k, lambda r: r["timing_s"]["predict_s"]),
                   "load_median_s": med(k, lambda r: r["timing_s"]["load_s"]),
                   "peak_rss_gb_max": max(r["peak_rss_gb"] for r in runs[k])} for k in runs}
    import jax
    import numpy as np

    meta = {"benchmark": "bench_impact", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "command": "PYTHONPATH=. python benchmarks/bench_impact.py " + " ".join(sys.argv[1:] if argv is None
                                                                                  else argv),
            "machine": {"platform": platform.platform(), "processor": platform.processor(),
                        "cpus": os.cpu_count()},
            "versions": {"python": platform.python_version(), "jax": jax.__version__, "numpy": np.__version__},
            "sizes": {"release": "NANOGrav_9yv1", **{f"pulsars_{k}": runs[f"{k}_cold"][0]["pulsars"] for k in commands}},
            "summary": summary, "peer": peer, "runs": runs}
    pathlib.Path(a.output).write_text(json.dumps(meta, indent=1) + "\n")
    partial.unlink(missing_ok=True)
    print(f"wrote {a.output}")


if __name__ == "__main__":
    main()
