"""Benchmark: GLS of a 10,000-TOA pulsar with ECORR, 30 red + 30 DM Fourier modes.

Synthetic TOAs (10,000 over 10 yr: 400 epochs of 25 sub-band TOAs, two backends, 800–2000 MHz),
a 60-parameter design matrix (polynomial, annual terms, DMX-like step columns), white noise with
EFAC/EQUAD, ECORR on both backends, red and DM power laws.  Timed separately: the factor
(:func:`jaxtiming.fit.gls_factor`: compile, then the median of repeats) and applying it to a
batch of residual vectors (:func:`jaxtiming.fit.gls_apply`).  PINT 1.1.8's ``GLSFitter.fit_toas``
time on B1937+21 (9,730 TOAs, 118 columns, ECORR, 30 red modes; one step, including its
design matrix and residual update), measured by ``tools/make_pint_gls_reference.py``, is printed
beside our :func:`jaxtiming.fit.gls_fit` of the same pulsar (residuals, autodiff design matrix,
noise model, factor; first and second call).

    python benchmarks/bench_gls.py [--repeats N] [--batch B]

Writes benchmarks/results/bench_gls.json.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

HERE = pathlib.Path(__file__).resolve().parent


def problem(n_toa=10_000, n_par=60, nmodes=30, seed=0):
    import numpy as np

    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm, build_noise_model

    rng = np.random.default_rng(seed)
    n_ep, per = 400, n_toa // 400
    day = 86400.0
    t = (np.repeat(np.sort(rng.uniform(0, 3652.5, n_ep)), per) * day
         + np.tile(np.linspace(0, 0.5, per), n_ep))
    be = np.repeat(np.arange(n_ep) % 2, per)
    flags = tuple({"f": "A" if b else "B"} for b in be)
    freq = np.tile(np.linspace(800.0, 2000.0, per), n_ep)
    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "f", "A", 1.1, "b"), WhiteTerm("T2EFAC", "f", "B", 1.3, "b"),
                            WhiteTerm("T2EQUAD", "f", "A", 0.2, "b"), WhiteTerm("ECORR", "f", "A", 0.5, "b"),
                            WhiteTerm("ECORR", "f", "B", 0.8, "b")),
                     red=PowerLaw(-13.5, 3.5, nmodes), dm=PowerLaw(-13.2, 2.5, nmodes))
    nm = build_noise_model(spec, t_s=t, sigma_s=rng.uniform(0.3e-6, 2e-6, n_toa), flags=flags,
                           freq_mhz=freq, psr="BENCH")
    x = (t - t.mean()) / (t.max() - t.min())
    cols = [x**k for k in range(6)] + [np.sin(2 * np.pi * t / (365.25 * day) + p) for p in (0, 1.5)]
    edges = np.linspace(t.min(), t.max() + 1, n_par - len(cols) + 1)
    cols += [((t >= a) & (t < b)) * (1400.0 / freq) ** 2 for a, b in zip(edges[:-1], edges[1:])]
    M = np.stack(cols, axis=1) * 1e-6
    return nm, M, rng


def real_pulsar(data, clock):
    """gls_fit of B1937+21 (NANOGrav 9-yr noise, 30 red modes) end to end: first and second call."""
    import warnings

    from jaxtiming.fit import gls_fit
    from jaxtiming.noise import noise_from_nanograv, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = load_pulsar(data / "B1937+21_NANOGrav_9yv1.gls.par", data / "B1937+21_NANOGrav_9yv1.tim",
                        clock_dir=clock, ephem="DE421", noise=False)
    out = {"ntoa": len(p.toas), "npar": len(p.fit_names)}
    for k in ("first_s", "second_s"):
        t0 = time.perf_counter()
        gls_fit(p, noise_model_for(p, noise_from_nanograv(data / "B1937+21_noise.txt")))
        out[k] = time.perf_counter() - t0
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--out", default=str(HERE / "results" / "bench_gls.json"))
    ap.add_argument("--shared", default=str(HERE.parents[1] / "shared" / "data"),
                    help="shared data folder (for the B1937+21 end-to-end timing; skipped if absent)")
    a = ap.parse_args()

    import jax
    import jax.numpy as jnp
    import numpy as np

    from jaxtiming.fit import gls_apply, gls_factor

    jax.config.update("jax_enable_x64", True)
    nm, M, rng = problem()
    ep, J = nm.ecorr()
    F, phi = nm.basis()
    args = [jnp.asarray(v) for v in (M, nm.sigma_s(), ep, J, F, phi)]
    t0 = time.perf_counter()
    fac = jax.block_until_ready(gls_factor(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        fac = jax.block_until_ready(gls_factor(*args))
        times.append(time.perf_counter() - t0)
    R = jnp.asarray(rng.normal(size=(a.batch, nm.ntoa)) * 1e-6)
    app = jax.jit(gls_apply)
    jax.block_until_ready(app(fac, R))
    ta = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(app(fac, R))
        ta.append(time.perf_counter() - t0)
    real = None
    data = pathlib.Path(a.shared) / "NANOGrav_9yv1"
    if data.is_dir():
        real = real_pulsar(data, pathlib.Path(a.shared) / "clock")
    pint_s = None
    ref = HERE.parent / "tests" / "data" / "pint_gls" / "B1937+21.npz"
    if ref.exists():
        z = np.load(ref)
        pint_s = {"fit_toas_s": float(z["fit_wall_s"]), "ntoa": int(z["ntoa"]), "npar": int(len(z["names"])) + 1,
                  "pulsar": "B1937+21", "note": "GLSFitter.fit_toas(maxiter=1), red 30 modes + ECORR, no DM GP"}
    res = {"ntoa": nm.ntoa, "npar": M.shape[1], "n_ecorr_epochs": int(len(J)), "fourier_columns": int(F.shape[1]),
           "factor_first_call_s": first, "factor_median_s": statistics.median(times),
           "apply_batch": a.batch, "apply_median_s": statistics.median(ta),
           "apply_per_vector_ms": 1e3 * statistics.median(ta) / a.batch, "pint": pint_s,
           "b1937_gls_fit": real,
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "device": str(jax.devices()[0]),
                       "jax": jax.__version__, "numpy": np.__version__}}
    print(f"GLS, {nm.ntoa} TOAs, {M.shape[1]} parameters, {len(J)} ECORR epochs, {F.shape[1]} Fourier columns")
    print(f"{'step':34s} {'time':>10s}")
    print(f"{'gls_factor, first call (compile)':34s} {first:9.3f} s")
    print(f"{'gls_factor, compiled (median)':34s} {statistics.median(times):9.3f} s")
    print(f"{f'gls_apply, batch of {a.batch}':34s} {statistics.median(ta):9.3f} s")
    if real:
        print(f"{'gls_fit B1937+21, first call':34s} {real['first_s']:9.3f} s  (residuals, autodiff design "
              f"matrix, noise model, factor)")
        print(f"{'gls_fit B1937+21, second call':34s} {real['second_s']:9.3f} s")
    if pint_s:
        print(f"{'PINT GLSFitter.fit_toas (B1937+21)':34s} {pint_s['fit_toas_s']:9.3f} s  ({pint_s['ntoa']} TOAs, "
              f"{pint_s['npar']} parameters; stored)")
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
