"""Cost of one Monte-Carlo realisation (GWB + white-noise injection, WLS refit): PINT vs jaxtiming.

PINT side (offline; needs the ``ref`` extra ``pint-pulsar`` and ``skyfield-data`` for DE421):
the built-in pulsar's TOAs and par (rewritten as BINARY DDK, KIN/KOM in the DT92 convention,
one JUMP per ``-f`` group but the largest, EPHEM DE421, CLOCK TT(TAI)) are loaded once with
``get_model_and_toas`` (timed as set-up); one realisation = deepcopy of the TOAs,
``adjust_TOAs`` by a GW-background residual (plane waves, drawn beforehand) + white noise at
the TOA errors, ``WLSFitter(toas, deepcopy(true model)).fit_toas(maxiter=1)``.
jaxtiming side, same run: ``sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=1000))``;
per realisation = (total_s - setup_s - first_task_s) / (1000 - chunk), the
first chunk (which holds the jit compile) dropped.

    python benchmarks/bench_pint.py [--repeats 3] [--pulsar J0437-4715] [--realisations 1000]

Prints a table and writes benchmarks/results/pint_comparison.json.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import platform
import sys
import tempfile
import time
import warnings

# ---------------------------------------------------------------- offline astropy / PINT
import astropy
import astropy.units as u
import numpy as np
from astropy.time import TimeDelta
from astropy.utils import iers

iers.conf.auto_download = False
iers.conf.auto_max_age = None
astropy.utils.data.conf.allow_internet = False

import pint  # noqa: E402
import pint.logging  # noqa: E402
import skyfield_data  # noqa: E402  (ships de421.bsp)

pint.logging.setup(level=os.environ.get("PINT_LOGLEVEL", "ERROR"))
import pint.solar_system_ephemerides as sse  # noqa: E402
from pint.fitter import WLSFitter  # noqa: E402
from pint.models import get_model_and_toas  # noqa: E402
from pint.observatory.topo_obs import TopoObs  # noqa: E402
from pint.residuals import Residuals  # noqa: E402

DE421_BSP = os.path.join(os.path.dirname(skyfield_data.__file__), "data", "de421.bsp")
sse.load_kernel("de421", path=DE421_BSP)          # cached: PINT never downloads it
TopoObs("parkes", aliases=["pks"], tempo_code="7", itoa_code="PK",
        itrf_xyz=[-4554231.5, 2816759.1, -3454036.3], apply_gps2utc=False, overwrite=True,
        fullname="Parkes (offline: no clock file, no GPS->UTC)")

import jax  # noqa: E402

import jaxtiming  # noqa: E402,F401  (float64)
from jaxtiming.constants import KPC_M  # noqa: E402
from jaxtiming.gwb.planewave import simulate_planewave  # noqa: E402
from jaxtiming.io.tim import write_tim  # noqa: E402
from jaxtiming.simulate.builtin import builtin_par_path, builtin_pulsar  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
PULSARS = ("J0437-4715", "J1713+0747")


def pint_par_text(psr) -> str:
    """The built-in par rewritten for PINT (DDK, DT92 KIN/KOM, flag JUMPs, DE421, TT(TAI))."""
    out = []
    for line in builtin_par_path(psr.name).read_text().splitlines():
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        key = tok[0].upper()
        if key == "BINARY":
            tok = ["BINARY", "DDK"]
        elif key in ("KIN", "KOM"):
            tok[1] = repr((180.0 if key == "KIN" else 90.0) - float(tok[1]))
        elif key in ("EPHEM", "CLK", "CLOCK"):
            continue
        out.append("  ".join(tok))
    out += ["EPHEM  DE421", "CLOCK  TT(TAI)"]
    out += [f"JUMP  {' '.join(j.selector)}  0  1" for j in psr.par.jumps]   # one per -f group but the largest
    return "\n".join(out) + "\n"


def gwb_residuals(psr, n, seed=1):
    """n GWB residual arrays [s]: 1000 plane-wave sources, A = 1e-14, band 1e-9–1e-7 Hz (reduced draw)."""
    t_s = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    dist = KPC_M / float(psr.params["PX"])
    keys = jax.random.split(jax.random.key(seed), n)
    return [np.asarray(simulate_planewave(k, t_s, np.array([1.0, 0.0, 0.0]), dist, "powerlaw", 1e-14,
                                          band=(1e-9, 1e-7), n_sources=1000, reduced=True)) for k in keys]


def bench_pint(psr, repeats, rng):
    tmp = tempfile.mkdtemp(prefix="bench_pint_")
    par, tim = os.path.join(tmp, f"{psr.name}.par"), os.path.join(tmp, f"{psr.name}.tim")
    pathlib.Path(par).write_text(pint_par_text(psr))
    write_tim(psr.tim, tim)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model, toas = get_model_and_toas(par, tim, usepickle=False)
    setup = time.perf_counter() - t0
    pre = Residuals(toas, model)
    sig = toas.get_errors().to_value(u.s)
    gw = gwb_residuals(psr, repeats)
    parts = {k: [] for k in ("deepcopy_toas", "adjust_TOAs", "fitter_init", "fit_toas", "total")}
    for i in range(repeats):
        d = gw[i] + rng.standard_normal(len(sig)) * sig
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            T0 = time.perf_counter()
            t = copy.deepcopy(toas)
            T1 = time.perf_counter()
            t.adjust_TOAs(TimeDelta(d * u.s))
            T2 = time.perf_counter()
            f = WLSFitter(t, copy.deepcopy(model))
            T3 = time.perf_counter()
            f.fit_toas(maxiter=1)
            T4 = time.perf_counter()
        for k, v in zip(parts, (T1 - T0, T2 - T1, T3 - T2, T4 - T3, T4 - T0)):
            parts[k].append(v)
        print(f"  PINT {psr.name} realisation {i + 1}/{repeats}: {T4 - T0:.3f} s "
              f"(postfit wrms {f.resids.rms_weighted().to_value(u.us):.3f} us)", flush=True)
    return dict(setup_get_model_and_toas_s=setup, realisation_s=parts,
                realisation_median_s=float(np.median(parts["total"])),
                ntoa=int(toas.ntoas), nfit=len(model.free_params) + 1, free_params=list(model.free_params),
                prefit_wrms_true_model_us=float(pre.rms_weighted().to_value(u.us)),
                gwb_rms_ns=[float(np.std(g) * 1e9) for g in gw])


def bench_jax(psr, realisations, chunk):
    """sweep() jits afresh per call; its first task's time holds the compile (``first_task_s``,
    ``compile_s`` in older versions: both include that task's run), so the steady-state cost is
    (total - setup - first) / (realisations - chunk)."""
    from jaxtiming.montecarlo import SweepConfig, sweep
    t0 = time.perf_counter()
    out = sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=realisations), chunk=chunk)
    wall = time.perf_counter() - t0
    tm = {k: v for k, v in out["timing"].items() if isinstance(v, (int, float))}
    first = tm.get("first_task_s", tm.get("compile_s"))
    run = tm["total_s"] - tm["setup_s"] - first
    return dict(timing=tm, wall_s=wall, realisations=realisations, chunk=chunk, first_task_incl_compile_s=first,
                run_s=run, per_realisation_s=run / (realisations - chunk),
                per_realisation_incl_compile_s=(tm["total_s"] - tm["setup_s"]) / realisations,
                nfit=len(out["parameters"]), backend=jax.default_backend(), devices=[str(d) for d in jax.devices()])


def _cpu_model():
    try:
        return next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="PINT realisations per pulsar (median)")
    ap.add_argument("--pulsar", action="append", choices=PULSARS, help="repeatable; default both")
    ap.add_argument("--realisations", type=int, default=1000, help="jaxtiming sweep realisations")
    ap.add_argument("--chunk", type=int, default=200, help="sweep chunk (multiple of 50, < realisations)")
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--out", default=str(HERE / "results" / "pint_comparison.json"))
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    load0 = os.getloadavg()
    rows = {}
    for name in args.pulsar or PULSARS:
        t0 = time.perf_counter()
        psr = builtin_pulsar(name)
        load_s = time.perf_counter() - t0
        print(f"{name}: {len(psr.tim)} TOAs, {len(psr.fit_names)} fit columns (jaxtiming load {load_s:.1f} s)", flush=True)
        p = bench_pint(psr, args.repeats, rng)
        j = bench_jax(psr, args.realisations, args.chunk)
        print(f"  jaxtiming sweep: setup {j['timing']['setup_s']:.2f} s, first task (compile) "
              f"{j['first_task_incl_compile_s']:.2f} s, total {j['timing']['total_s']:.2f} s, {j['per_realisation_s'] * 1e3:.3f} ms/realisation", flush=True)
        rows[name] = dict(ntoa=p["ntoa"], nfit_pint=p["nfit"], nfit_jaxtiming=j["nfit"], jaxtiming_load_s=load_s,
                          pint=p, jaxtiming=j, ratio_pint_over_jaxtiming=p["realisation_median_s"] / j["per_realisation_s"])
    print(f"\n{'pulsar':12s} {'N_toa':>6s} {'nfit':>5s} {'PINT s/real':>12s} {'jaxt s/real':>12s} {'PINT/jaxt':>10s}")
    for name, r in rows.items():
        print(f"{name:12s} {r['ntoa']:6d} {r['nfit_pint']:5d} {r['pint']['realisation_median_s']:12.4f} "
              f"{r['jaxtiming']['per_realisation_s']:12.3e} {r['ratio_pint_over_jaxtiming']:10.0f}")
    from importlib.metadata import version
    res = dict(
        machine=dict(platform=platform.platform(), processor=platform.processor() or platform.machine(),
                     cpu_model=_cpu_model(), cpu_count=os.cpu_count(), jax_devices=[str(d) for d in jax.devices()],
                     loadavg_start=load0, loadavg_end=os.getloadavg()),
        versions=dict(python=platform.python_version(), numpy=np.__version__, jax=jax.__version__,
                      astropy=astropy.__version__, pint=pint.__version__, skyfield_data=version("skyfield-data"),
                      jaxtiming=jaxtiming.__version__),
        args=vars(args),
        sizes={n: dict(ntoa=r["ntoa"], nfit_pint=r["nfit_pint"], nfit_jaxtiming=r["nfit_jaxtiming"]) for n, r in rows.items()},
        ratio_pint_over_jaxtiming={n: r["ratio_pint_over_jaxtiming"] for n, r in rows.items()}, pulsars=rows,
        notes=["PINT realisation = deepcopy(toas) + adjust_TOAs(GWB + white) + WLSFitter(toas, deepcopy(true model)) "
               "+ fit_toas(maxiter=1); median over repeats. PINT set-up (get_model_and_toas) timed separately.",
               "GWB injected in PINT: jaxtiming.gwb.planewave.simulate_planewave, 1000 sources, A=1e-14, power law, "
               "band 1e-9..1e-7 Hz, reduced draw, pulsar term on; drawn before timing (not in the PINT time).",
               "PINT model: built-in par with BINARY DDK, KIN=180-KIN_IAU, KOM=90-KOM_IAU, one fitted JUMP per -f group "
               "but the largest, EPHEM DE421 (skyfield-data de421.bsp), CLOCK TT(TAI), parkes without clock files. "
               "The TOAs were made by jaxtiming with the par's own EPHEM (DE405) and T2 model, so PINT's pre-fit "
               "residuals are not zero (see prefit_wrms_true_model_us); this does not change the cost.",
               "jaxtiming per realisation = (total_s - setup_s - first_task_s)/(realisations - chunk) of "
               "sweep(psr, SweepConfig(amplitudes=(1e-14,), realisations=R), chunk=C): the sweep API now reports "
               "first_task_s (compile + first chunk) instead of compile_s, and with the default single chunk that "
               "would leave nothing to time, so the run is split into chunks and the first one dropped. "
               "per_realisation_incl_compile_s = (total_s - setup_s)/R is recorded too. Its fit is the "
               "linearised WLS (fixed design matrix) in a jitted batch, PINT re-evaluates model and design matrix.",
               "Both timed in the same process, one after the other, on the CPU(s) listed (jax backend in 'jaxtiming')."])
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    sys.exit(main())
