"""``jaxtiming sweep``: the Monte-Carlo grid — GW backgrounds injected into one pulsar (or, with
several ``--par/--tim`` pairs, ``--array`` or ``--dask``, into an array under one shared
background) and refitted, amplitudes × realisations, checkpointed and written to a NetCDF-4 file
(:func:`jaxtiming.montecarlo.run_sweep`)."""

from __future__ import annotations

from jaxtiming.cli.common import (
    ARRAY_DIR_HELP,
    T_START,
    Progress,
    add_clock,
    add_nmodes,
    add_noise,
    add_par_suffix,
    add_spectrum,
    add_target,
    band,
    count,
    positive,
    seed,
)
from jaxtiming.errors import JaxtimingError
from jaxtiming.io.array_spec import read_array_spec
from jaxtiming.montecarlo import DEFAULT_AMPLITUDES, SweepConfig, amplitude_grid, parse_dask, run_sweep, sweep_output
from jaxtiming.simulate import load_target, load_targets

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("sweep", help="the Monte-Carlo grid: inject GW backgrounds and refit (NetCDF results)")
    add_target(p, fit=False, multi=True)
    add_spectrum(p, DEFAULT_AMPLITUDES)
    p.add_argument("--array", help=f"array mode, one shared background: {ARRAY_DIR_HELP}; or a TOML file of "
                                   "[[pulsar]] tables (par, tim)")
    add_par_suffix(p)
    p.add_argument("--dask", help="run the tasks on Dask: local:N (N worker processes here) or a scheduler address")
    p.add_argument("--realisations", type=count, default=1000)
    p.add_argument("--sources", type=count, default=1000)
    p.add_argument("--generator", default="planewave", choices=["planewave", "fourier"])
    p.add_argument("--n-freqs", type=count, default=200, help="Fourier bins of the Gaussian generator")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--no-white", action="store_true", help="no white noise")
    p.add_argument("--common-random", action="store_true",
                   help="the same random numbers at every amplitude: on the fast linearised WLS path the "
                        "sources are accumulated once, not once per amplitude (default: independent, as the paper)")
    p.add_argument("--fit", default="linear", choices=["linear", "iterated"])
    p.add_argument("--phase-wrap", action="store_true")
    p.add_argument("--path", default="fast", choices=["fast", "direct"],
                   help="exact fast path (default) or explicit residuals at every TOA")
    p.add_argument("--distance-kpc", type=positive, help="pulsar distance for the pulsar term (default 1/PX)")
    p.add_argument("--fitter", default="wls", choices=["wls", "gls"],
                   help="wls: weights 1/sigma^2, white noise (default); gls: the noise model's covariance, its "
                        "noise injected")
    add_noise(p, "noise model of --fitter gls (injected and fitted)")
    add_nmodes(p)
    p.add_argument("--noise-draw", choices=["toas", "parameter"], default=None,
                   help="gls: draw the noise model at every TOA (toas, default) or where it is exact in "
                        "distribution, in parameter space (parameter: as fast as the WLS sweep)")
    p.add_argument("--chunk", type=count, help="realisations per task (multiple of 50; default all of one amplitude)")
    p.add_argument("--workers", type=count, help="processes (default: the CPU cores)")
    p.add_argument("-o", "--output", required=True, help="results file (NetCDF-4)")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def _config(a) -> SweepConfig:
    if a.fitter != "gls" and (a.noise is not None or a.noise_draw is not None):
        raise JaxtimingError("--noise and --noise-draw need --fitter gls (the WLS sweep weights by the TOA "
                             "uncertainties and draws white noise)")
    gls = ({"fitter": "gls", "noise": str(a.noise or "par"), "noise_draw": a.noise_draw or "toas"}
           if a.fitter == "gls" else {})
    return SweepConfig(amplitudes=amplitude_grid(a.amplitudes), realisations=a.realisations,
                       sources=a.sources, spectrum=a.spectrum, band=band(a.band), generator=a.generator,
                       white=not a.no_white, pulsar_term=not a.no_pulsar_term,
                       common_random=a.common_random, fit=a.fit, path=a.path, seed=a.seed,
                       distance_kpc=a.distance_kpc, n_freqs=a.n_freqs, phase_wrap=a.phase_wrap, **gls).resolved()


def _array_pairs(a):
    """(par, tim) pairs of the command line: --array FILE, or --par/--tim given in order."""
    pars, tims = list(a.par or []), list(a.tim or [])
    if a.array:
        if pars or tims or a.pulsar:
            raise JaxtimingError("give either --array FILE or --par/--tim pairs (or --pulsar), not both")
        return read_array_spec(a.array, par_suffix=a.par_suffix)
    if a.pulsar:
        raise JaxtimingError("array mode (several pulsars or --dask) takes --par/--tim pairs or --array FILE, "
                             "not --pulsar")
    if len(pars) != len(tims) or not pars:
        raise JaxtimingError(f"--par and --tim must come in pairs: got {len(pars)} --par and {len(tims)} --tim")
    return list(zip(pars, tims))


def run(a):
    if a.par_suffix is not None and not a.array:
        raise JaxtimingError("--par-suffix applies to --array DIR only")
    cfg = _config(a)
    array = bool(a.array or a.dask or len(a.par or []) > 1 or len(a.tim or []) > 1)
    with sweep_output(a.output):
        if array:
            if cfg.fitter == "gls":
                raise JaxtimingError("--fitter gls sweeps one pulsar (the array mode fits by WLS)")
            if a.dask:
                parse_dask(a.dask)                  # a malformed --dask fails before the set-up
            target, inputs = load_targets(_array_pairs(a), clock_dir=a.clock_dir, ephem=a.ephem)
        else:
            target, inputs = load_target(a.pulsar, (a.par or [None])[0], (a.tim or [None])[0],
                                         clock_dir=a.clock_dir, ephem=a.ephem)
        out = run_sweep(target, cfg, a.output, inputs=inputs, chunk=a.chunk, workers=a.workers, dask=a.dask,
                        progress=None if array else Progress(target.name), nmodes=a.nmodes, t_start=T_START)
    _report(a, cfg, target, out)


def _report(a, cfg, target, out):
    tm, resumed, discarded = out["timing"], out["resumed"], out["discarded"]
    extra = (f"{f', {resumed} tasks resumed' if resumed else ''}"
             f"{f', {discarded} damaged parts recomputed' if discarded else ''})")
    grid = f"{len(cfg.amplitudes)} amplitudes x {cfg.realisations} realisations x {cfg.sources} sources -> {a.output}"
    if isinstance(target, list):
        print(f"array of {len(target)} pulsars: {grid} ({tm['command_s']:.1f} s, executor {out['executor']}, "
              f"{tm['tasks']} tasks{extra.replace(' tasks resumed', ' resumed')}")
        return
    print(f"{target.name}: {grid} ({tm['command_s']:.1f} s: start-up {tm['startup_s']:.1f}, "
          f"set-up {tm['setup_s']:.1f}, first task {tm['first_task_s']:.1f}, {tm['workers']} worker(s){extra}")
