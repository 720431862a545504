"""Benchmark: the exact Gaussian prediction (`jaxtiming predict`) for both built-in pulsars,
full timing model, 200 amplitudes — the first call (tracing and compiling the operations) and
the median of later calls, timed in one process.

    python benchmarks/bench_predict.py [--repeats N]

Writes benchmarks/results/predict.json (machine, versions, sizes, first call vs repeated, and a
repeat that reuses the cached response of the fit: another spectrum or switch of the same pulsar).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time
import warnings

HERE = pathlib.Path(__file__).resolve().parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--amplitudes", type=int, default=200)
    ap.add_argument("--out", default=str(HERE / "results" / "predict.json"))
    a = ap.parse_args()

    import jax
    import numpy as np

    import jaxtiming as jt
    from jaxtiming.predict import predict_from_pulsar

    warnings.simplefilter("ignore", UserWarning)
    psrs = [jt.builtin_pulsar(n) for n in ("J0437-4715", "J1713+0747")]
    t0 = time.perf_counter()
    Ms = [p.design_matrix() for p in psrs]
    design_s = time.perf_counter() - t0
    amps = np.geomspace(1e-15, 1e-13, a.amplitudes)

    from jaxtiming.predict import wls as P

    def once(cached=False):
        if not cached:
            P._RESPONSES.clear()           # the fit's response is cached per (pulsar, M, band)
        t = time.perf_counter()
        for p, M in zip(psrs, Ms):
            jax.block_until_ready(predict_from_pulsar(p, amps, M=M)["ratio"])
        return time.perf_counter() - t

    first = once()
    runs = [once() for _ in range(a.repeats)]
    cached = [once(cached=True) for _ in range(a.repeats)]
    res = {"benchmark": "predict", "amplitudes": a.amplitudes,
           "sizes": {p.name: {"ntoa": len(p.toas), "nfit": len(p.fit_names)} for p in psrs},
           "design_matrices_s": design_s, "first_call_s": first, "runs_s": runs,
           "median_s": statistics.median(runs), "cached_runs_s": cached,
           "cached_median_s": statistics.median(cached),
           "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(), "python": platform.python_version()},
           "versions": {"jax": jax.__version__, "numpy": np.__version__, "jaxtiming": jt.__version__},
           "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    print(f"{'pulsars':12s} {'amplitudes':>10s} {'first call s':>13s} {'median s':>9s} {'min s':>7s} "
          f"{'cached median s':>16s}")
    print(f"{'both':12s} {a.amplitudes:10d} {first:13.2f} {res['median_s']:9.3f} {min(runs):7.3f} "
          f"{res['cached_median_s']:16.4f}")
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(res, indent=1))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
