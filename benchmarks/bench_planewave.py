"""Throughput of the plane-wave GWB synthesis (source x TOA evaluations per second).

For each band and method: a batch of realisations (``jax.vmap`` over drawn source sets) of
``planewave_residuals`` at N_toa TOAs, jitted; compile time (lower + compile) and the median of
>= 5 runs are timed separately.  G evals/s = N_toa x N_src x realisations / run time / 1e9.
The max |method - direct| [ns] of the first realisation is recorded as well.

    python benchmarks/bench_planewave.py [--n-toa 2847 --n-src 1000 --batch 8 --repeats 7]

Prints a table and writes benchmarks/results/planewave.json (machine, versions, sizes, load).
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
from jaxtiming.constants import DAY_S, KPC_M, YEAR_S
from jaxtiming.gwb import fourier, planewave

HERE = pathlib.Path(__file__).resolve().parent


def _time(fn, *args, repeats):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    out = jax.block_until_ready(compiled(*args))
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t0)
    return out, compile_s, runs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-toa", type=int, default=2847)
    ap.add_argument("--n-src", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=8, help="realisations per call (vmap)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--span-yr", type=float, default=10.0)
    ap.add_argument("--methods", default=",".join(planewave.METHODS))
    ap.add_argument("--out", default=str(HERE / "results" / "planewave.json"))
    args = ap.parse_args(argv)
    span = args.span_yr * YEAR_S
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, span, args.n_toa))             # irregular, like real TOAs
    psr = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    bands = {"normal (1e-9, 1e-7)": (1e-9, 1e-7), "tempo2 (0.01/T, 1/day)": (0.01 / span, 1.0 / DAY_S)}
    methods = args.methods.split(",")
    load0 = os.getloadavg()
    rows = []
    print(f"{'band':24s} {'method':10s} {'N_toa':>6s} {'N_src':>6s} {'real':>5s} {'compile s':>10s} "
          f"{'run s':>9s} {'G eval/s':>9s} {'err ns':>9s}")
    for bname, band in bands.items():
        keys = jax.random.split(jax.random.key(1), args.batch)
        srcs = jax.vmap(lambda k: planewave.draw_sources(k, args.n_src, band, "powerlaw", 1e-15))(keys)
        ref = None
        for m in methods:
            fn = jax.vmap(lambda s, m=m: planewave.planewave_residuals(s, t, psr, KPC_M, method=m, fmax=band[1]))
            out, comp, runs = _time(fn, srcs, repeats=args.repeats)
            ref = np.asarray(out[0]) if ref is None else ref
            run = float(np.median(runs))
            rate = args.n_toa * args.n_src * args.batch / run / 1e9
            err = float(np.abs(np.asarray(out[0]) - ref).max() * 1e9)
            rows.append(dict(band=bname, band_hz=band, method=m, n_toa=args.n_toa, n_src=args.n_src,
                             realisations=args.batch, compile_s=comp, run_s=run, runs_s=runs,
                             g_evals_per_s=rate, max_err_vs_first_ns=err))
            print(f"{bname:24s} {m:10s} {args.n_toa:6d} {args.n_src:6d} {args.batch:5d} {comp:10.2f} "
                  f"{run:9.4f} {rate:9.3f} {err:9.1e}")
        fn = jax.vmap(lambda k: fourier.simulate_fourier(k, t, psr, "powerlaw", 1e-15, band=band, n_freqs=200))
        _, comp, runs = _time(fn, keys, repeats=args.repeats)
        run = float(np.median(runs))
        rows.append(dict(band=bname, band_hz=band, method="fourier(200 bins)", n_toa=args.n_toa,
                         n_freqs=200, realisations=args.batch, compile_s=comp, run_s=run, runs_s=runs))
        print(f"{bname:24s} {'fourier200':10s} {args.n_toa:6d} {'-':>6s} {args.batch:5d} {comp:10.2f} "
              f"{run:9.4f} {'-':>9s} {'-':>9s}")
    info = dict(
        machine=dict(platform=platform.platform(), processor=platform.processor() or platform.machine(),
                     cpu_count=os.cpu_count(), devices=[str(d) for d in jax.devices()],
                     loadavg_start=load0, loadavg_end=os.getloadavg()),
        versions=dict(python=sys.version.split()[0], jax=jax.__version__, numpy=np.__version__,
                      jaxtiming=jaxtiming.__version__),
        sizes=dict(n_toa=args.n_toa, n_src=args.n_src, realisations=args.batch, repeats=args.repeats,
                   span_yr=args.span_yr, toas="sorted uniform random over the span, seed 0"),
        results=rows,
    )
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(info, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
