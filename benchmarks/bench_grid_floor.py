"""Benchmark: the floor of the paper's grid under its present algorithm, against what a task costs.

One task of ``jaxtiming sweep`` is one amplitude × 1000 realisations × 1000 plane-wave sources
(the fast path, :mod:`jaxtiming.montecarlo._kernel`).  Per realisation it needs

* random numbers: 3 uniforms and 1 normal per source, the white noise's npar normals, a normal and
  a χ² draw (``_sweep.draw_inputs``, numpy's PCG64 on the host);
* the sources' sinusoids (``source_sinusoids``: an exp, a power law, two sines per source);
* the Chebyshev coefficients c_n = Σ_k amp_k e^{iψ_k} T_n(u_k), n < n_cheb: per source and n, the
  recurrence T_{n+1} = 2u T_n − T_{n−1} (2 flops) and two multiply–adds into Re c and Im c
  (4 flops), so 6 K n_cheb flops;
* the projections Q x (npar × 2 n_cheb) and Y x (rank × 2 n_cheb) and the white-noise finish.

This script measures, for both built-in pulsars, each piece of one task on this machine (host
inputs, the whole jitted task, the Chebyshev accumulation alone at the task's shapes, and the same
accumulation in single precision with its largest error relative to the largest coefficient) and the
machine's throughput for the same kinds of work (numpy's uniform and normal draws per second, and
XLA's rate for a long chain of fused multiply–adds on an array that stays in cache, an
elementwise peak).  The floor of a task is (random numbers / draw rate) + (Chebyshev flops /
elementwise peak): what the algorithm costs if both ran at the machine's rate; the ratio of the
measured task to the floor says how much a better implementation of the same algorithm could
gain.  Medians of ``--repeat`` timings after one warm-up call (compile excluded; compile times
are reported apart).

    python benchmarks/bench_grid_floor.py [--repeat 5]

Writes benchmarks/results/grid_floor.json.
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

HERE = pathlib.Path(__file__).resolve().parent

#: flops per source and Chebyshev order in the accumulation (module notes)
CHEB_FLOPS = 6


def _median_time(fn, repeat):
    fn()                                            # warm-up (and compile)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def rng_rates(repeat, n=4_000_000):
    rng = np.random.Generator(np.random.PCG64(1))
    buf = np.empty(n)
    u = _median_time(lambda: rng.random(out=buf), repeat)
    g = _median_time(lambda: rng.standard_normal(out=buf), repeat)
    return {"uniform_per_s": n / u, "normal_per_s": n / g}


def elementwise_peak(repeat, shape=(64, 1024), steps=256):
    """Flop/s of a chain of fused multiply–adds (2 flops each) on an in-cache array."""
    @jax.jit
    def chain(x, a, b):
        def body(_, y):
            return y * a + b
        return jax.lax.fori_loop(0, steps, body, x)

    x = jnp.asarray(np.random.default_rng(0).uniform(size=shape))
    a, b = jnp.float64(0.999999), jnp.float64(1e-9)
    t = _median_time(lambda: chain(x, a, b).block_until_ready(), repeat)
    return 2.0 * steps * x.size / t


def task_pieces(name, repeat):
    from jaxtiming.montecarlo import SweepConfig
    from jaxtiming.montecarlo._kernel import _chebyshev_coefficients, build_kernel, source_sinusoids
    from jaxtiming.montecarlo._sweep import INNER_BATCH, _pulsar_distance_m, _TaskRunner, auto_chunk
    from jaxtiming.simulate.builtin import builtin_pulsar

    psr = builtin_pulsar(name)
    cfg = SweepConfig(amplitudes=(1e-14,), realisations=1000).resolved()
    t_s = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    M = np.asarray(psr.design_matrix(), dtype=np.float64)
    kern = build_kernel(M, psr.toas.error_us * 1e-6, t_s, tuple(cfg.band), dist_m=_pulsar_distance_m(psr, cfg))
    chunk = auto_chunk(cfg, len(psr.toas), M.shape[1])
    runner = _TaskRunner(kern, cfg, chunk)
    task = (0, 0, min(chunk, cfg.realisations))
    R = task[2] - task[1]
    t0 = time.perf_counter()
    runner.collect(runner.dispatch(task))
    first_s = time.perf_counter() - t0              # compile + one task
    inputs_s = _median_time(lambda: runner.inputs(task), repeat)
    arrs = [jax.device_put(a) for a in runner.inputs(task)]
    amp = jnp.asarray(1e-14)

    def device_only():
        out = runner.run(runner.kern, runner.spectrum, *arrs, amp)
        jax.block_until_ready(out)

    device_s = _median_time(device_only, repeat)
    k = runner.kern
    n_cheb, K = int(k.n_cheb), cfg.sources
    u, g = arrs[0], arrs[1]
    band = tuple(float(b) for b in np.asarray(k.band))
    poly_sine, dist_m = bool(k.poly_sine), float(k.dist_m)

    def cheb_in(dtype):
        @jax.jit
        def cheb(u, g):
            # in the task's inner batches, as the task program runs it; the accumulation in ``dtype``
            def one(a):
                amp_, w, psi = source_sinusoids(a[0], a[1], 1e-14, band=band, spectrum=runner.spectrum,
                                                dist_m=dist_m, pulsar_term=True, n_sources=K, poly_sine=poly_sine)
                lo, hi = (jnp.asarray(b, dtype) for b in band)
                return _chebyshev_coefficients(amp_.astype(dtype), w.astype(dtype), psi.astype(dtype), lo, hi, n_cheb)
            nb = u.shape[0] // INNER_BATCH
            return jax.lax.map(one, (u.reshape(nb, INNER_BATCH, *u.shape[1:]), g.reshape(nb, INNER_BATCH, -1)))
        return cheb

    cheb, cheb32 = cheb_in(jnp.float64), cheb_in(jnp.float32)
    t0 = time.perf_counter()
    c64 = cheb(u, g).block_until_ready()
    cheb_compile_s = time.perf_counter() - t0
    cheb_s = _median_time(lambda: cheb(u, g).block_until_ready(), repeat)
    # the option weighed in docs/algorithms.md: the accumulation in single precision
    cheb32_s = _median_time(lambda: cheb32(u, g).block_until_ready(), repeat)
    c32 = np.asarray(cheb32(u, g), dtype=np.float64)
    f32_error = float(np.max(np.abs(c32 - np.asarray(c64))) / np.max(np.abs(np.asarray(c64))))
    npar = runner.npar
    return {"ntoa": len(psr.toas), "npar": npar, "n_cheb": n_cheb, "rank": int(np.asarray(k.Y).shape[0]),
            "sources": K, "realisations_per_task": R, "chunk": chunk,
            "random_numbers_per_realisation": 4 * K + npar + 2,
            "cheb_flops_per_realisation": CHEB_FLOPS * K * n_cheb,
            "first_task_s": first_s, "host_inputs_s": inputs_s, "device_task_s": device_s,
            "sinusoids_and_chebyshev_s": cheb_s, "sinusoids_and_chebyshev_compile_s": cheb_compile_s,
            "sinusoids_and_chebyshev_float32_s": cheb32_s, "float32_max_error_of_largest": f32_error}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    rates = rng_rates(a.repeat)
    peak = elementwise_peak(a.repeat)
    rows = {}
    print(f"numpy PCG64: {rates['uniform_per_s'] / 1e6:.0f} M uniforms/s, {rates['normal_per_s'] / 1e6:.0f} M "
          f"normals/s; XLA fused multiply-add chain: {peak / 1e9:.1f} GFlop/s (one core)")
    print(f"{'pulsar':<12} {'host inputs':>11} {'device':>8} {'chebyshev':>9} {'floor':>7} {'task/floor':>10} "
          f"{'float32':>8} {'its error':>9}  [s per task]")
    for name in ("J0437-4715", "J1713+0747"):
        r = task_pieces(name, a.repeat)
        R = r["realisations_per_task"]
        rng_floor = R * (3 * r["sources"] / rates["uniform_per_s"]
                         + (r["sources"] + r["npar"] + 2) / rates["normal_per_s"])
        flop_floor = R * r["cheb_flops_per_realisation"] / peak
        r["floor_s"] = {"random_numbers": rng_floor, "chebyshev": flop_floor, "total": rng_floor + flop_floor}
        task = r["host_inputs_s"] + r["device_task_s"]
        r["task_s"] = task
        r["task_over_floor"] = task / r["floor_s"]["total"]
        r["chebyshev_gflops"] = R * r["cheb_flops_per_realisation"] / r["sinusoids_and_chebyshev_s"] / 1e9
        rows[name] = r
        print(f"{name:<12} {r['host_inputs_s']:>11.3f} {r['device_task_s']:>8.3f} {r['sinusoids_and_chebyshev_s']:>9.3f} "
              f"{r['floor_s']['total']:>7.3f} {r['task_over_floor']:>10.1f} "
              f"{r['sinusoids_and_chebyshev_float32_s']:>8.3f} {r['float32_max_error_of_largest']:>9.1e}")
    out = {"benchmark": "grid_floor", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                                                  "python": platform.python_version()},
           "versions": {"jax": jax.__version__, "numpy": np.__version__}, "repeat": a.repeat,
           "throughput": {**rates, "elementwise_flops_per_s": peak}, "pulsars": rows}
    path = HERE / "results" / "grid_floor.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
