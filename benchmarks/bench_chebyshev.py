"""Benchmark: the fast path's Chebyshev accumulation unrolled and as a ``lax.scan``, by sources.

``montecarlo._kernel._chebyshev_coefficients`` runs the recurrence T_{n+1} = 2u T_n − T_{n−1} and
the sums c_n = Σ_k a_k T_n(u_k) unrolled, or as a ``lax.scan`` of 16 steps per iteration below
``SCAN_BELOW_SOURCES`` sources per realisation.  The two forms compute the same recurrence and
products (equal bit for bit from ~40 sources on; with fewer, XLA sums the unrolled form's short
rows in another order).  This script measures what XLA:CPU makes of each: the compile time of the
task program's accumulation (``lax.map`` over inner batches of 16 realisations, as ``_sweep`` runs
it) and its run time, for source counts K around the threshold and the built-in pulsars' term
counts (88 and 112 at the default band), and the largest difference of the two outputs in units of
ε Σ_k |a_k| (0: identical).  Run times are medians of ``--repeat`` calls after a warm-up; every
compile is cold (``jax.jit(...).lower().compile()`` of a new function, no persistent cache).

    python benchmarks/bench_chebyshev.py [--repeat 15]

Writes benchmarks/results/chebyshev.json.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxtiming  # noqa: F401  (double precision on, as in every jaxtiming run)
import jaxtiming.montecarlo._kernel as kernel
from jaxtiming.montecarlo._sweep import INNER_BATCH

HERE = pathlib.Path(__file__).resolve().parent
BAND = (1e-9, 1e-7)           # the sweep's default band [Hz]
N_BATCHES = 32                # 512 realisations per call


def measure(K, n_cheb, scan, repeat):
    rng = np.random.default_rng(0)
    shape = (N_BATCHES, INNER_BATCH, K)
    amp = jnp.asarray(rng.standard_normal(shape))
    w = jnp.asarray(2 * np.pi * np.exp(rng.uniform(*np.log(BAND), shape)))
    psi = jnp.asarray(rng.uniform(0, 2 * np.pi, shape))
    old = kernel.SCAN_BELOW_SOURCES
    kernel.SCAN_BELOW_SOURCES = K + 1 if scan else 0
    try:
        fn = jax.jit(lambda A, W, P: jax.lax.map(
            lambda x: kernel._chebyshev_coefficients(*x, *BAND, n_cheb), (A, W, P)))
        t0 = time.perf_counter()
        compiled = fn.lower(amp, w, psi).compile()
        compile_s = time.perf_counter() - t0
    finally:
        kernel.SCAN_BELOW_SOURCES = old
    scale = np.finfo(np.float64).eps * np.sum(np.abs(np.asarray(amp)), -1)[..., None]     # ε Σ_k |a_k|
    out = np.asarray(compiled(amp, w, psi)) / scale
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        compiled(amp, w, psi).block_until_ready()
        ts.append(time.perf_counter() - t0)
    return {"compile_s": compile_s, "run_s": statistics.median(ts)}, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    jax.config.update("jax_enable_compilation_cache", False)
    rows = []
    print(f"{'K':>5} {'n_cheb':>6} | {'unrolled compile':>16} {'run':>8} | {'scan compile':>12} {'run':>8} | "
          f"{'default':>8} {'max diff':>8}   [{N_BATCHES * INNER_BATCH} realisations per call]")
    for K in (10, 100, 200, 300, 1000):
        for n_cheb in (88, 112):
            unrolled, x_u = measure(K, n_cheb, False, a.repeat)
            scan, x_s = measure(K, n_cheb, True, a.repeat)
            diff = float(np.max(np.abs(x_u - x_s)))
            default = "scan" if K < kernel.SCAN_BELOW_SOURCES else "unrolled"
            rows.append({"sources": K, "n_cheb": n_cheb, "unrolled": unrolled, "scan": scan, "default": default,
                         "max_difference_eps_sum_abs": diff})
            print(f"{K:>5} {n_cheb:>6} | {unrolled['compile_s']:>14.2f} s {unrolled['run_s'] * 1e3:>5.1f} ms | "
                  f"{scan['compile_s']:>10.2f} s {scan['run_s'] * 1e3:>5.1f} ms | {default:>8} {diff:>8.2f}",
                  flush=True)
    out = {"benchmark": "chebyshev", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                       "python": platform.python_version(), "load_average": list(os.getloadavg())},
           "versions": {"jax": jax.__version__, "numpy": np.__version__}, "repeat": a.repeat,
           "realisations_per_call": N_BATCHES * INNER_BATCH, "scan_below_sources": kernel.SCAN_BELOW_SOURCES,
           "rows": rows}
    path = HERE / "results" / "chebyshev.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
