"""``jaxtiming`` command line: parses arguments and calls the library; nothing else.

Errors reach the user as one line on stderr and exit status 2 (no traceback); set
``JAXTIMING_DEBUG=1`` to see the traceback.
"""

from __future__ import annotations

import time as _time

_T_START = _time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from jaxtiming.errors import JaxtimingError  # noqa: E402

__all__ = ["main"]


def _add_clock(p):
    p.add_argument("--clock-dir", default=None,
                   help="tempo2 clock-file directory (default $JAXTIMING_CLOCK_DIR; "
                        "none: no observatory clock correction)")
    p.add_argument("--ephem", default=None,
                   help="override the par file's EPHEM: an installed JPL ephemeris (DE405, DE421) or the path of "
                        "any JPL SPK kernel (.bsp); a par file naming one that is not installed is an error")


def _add_par_tim_fit(p):
    p.add_argument("--par", required=True)
    p.add_argument("--tim", required=True)
    p.add_argument("--fit", help="comma-separated parameters (default: the par file's fit flags)")


def _add_target_and_spectrum(p, multi=False):
    """Arguments shared by ``predict`` and ``sweep``: the pulsar, amplitudes and spectrum
    (``multi``: --par/--tim may be repeated, in pairs, for array mode)."""
    p.add_argument("--pulsar", help="built-in pulsar: J0437-4715 or J1713+0747")
    p.add_argument("--par", action="append" if multi else "store",
                   help="par file (sweep: repeat --par/--tim pairs, in order, for an array)" if multi else None)
    p.add_argument("--tim", action="append" if multi else "store")
    p.add_argument("--amplitudes", default="1e-15:1e-13:200", help="LO:HI:N log-spaced, or A1,A2,...")
    p.add_argument("--spectrum", default="powerlaw", help="powerlaw | broken:MODEL | ultralow")
    p.add_argument("--band", help="FLO:FHI [Hz] (default: the spectrum's band, else 1e-9:1e-7)")
    p.add_argument("--no-pulsar-term", action="store_true")


def _output_file(path, *suffixes) -> str:
    """``path`` as an output file (:func:`jaxtiming.io.output.check_output_file`): not a directory,
    in an existing writable directory, with one of ``suffixes`` when given; checked before any
    work is done."""
    from jaxtiming.io.output import check_output_file

    return check_output_file(path, suffixes, option="-o")


def _parts_note(store):
    """What a full disk leaves of a checkpointed sweep, for its one-line error."""
    return lambda: (f"{store.n_parts} completed checkpoint part(s) kept in {store.dir}: free some "
                    f"space and run the same command again to resume from them")


def _fit_list(s):
    return None if s is None else tuple(x for x in s.split(",") if x)


def _cmd_fake(a):
    from jaxtiming.io.par import read_par
    from jaxtiming.io.tim import read_tim, write_tim
    from jaxtiming.simulate.fake import fake_toas, make_timfile
    from jaxtiming.simulate.schedule import session_schedule, uniform_schedule

    _output_file(a.output, ".tim")
    par = read_par(a.par)
    rng = np.random.default_rng(a.seed)
    if a.like:
        like = read_tim(a.like)
        tim = like if a.error_us is None else make_timfile(
            like.mjd_int, like.mjd_frac, freq_mhz=like.freq_mhz, error_us=a.error_us,
            site=like.site[0], flags=like.flags, names=like.names)
    else:
        if a.mjd is None or a.ntoa is None or a.error_us is None:
            raise JaxtimingError("--mjd START END, --ntoa N and --error-us S are required without --like")
        if a.schedule == "uniform":
            mi, mf = uniform_schedule(a.mjd[0], a.mjd[1], a.ntoa)
        else:
            mi, mf = session_schedule(a.mjd[0], a.mjd[1], a.ntoa, rng=rng)
        freqs = a.freq_mhz or [1400.0]
        freq = np.resize(np.asarray(freqs, dtype=np.float64), a.ntoa)
        tim = make_timfile(mi, mf, freq_mhz=freq, error_us=a.error_us, site=a.site)
    out, worst = fake_toas(par, tim, noise=not a.no_noise, seed=a.seed, clock_dir=a.clock_dir, ephem=a.ephem)
    write_tim(out, a.output)
    print(f"wrote {len(out.mjd_int)} TOAs to {a.output} (noise-free residuals ≤ {worst:.1e} s"
          f"{'' if a.no_noise else f', white noise added, seed {a.seed}'})")


def _cmd_design(a):
    from jaxtiming.pulsar import load_pulsar

    _output_file(a.output, ".npz")
    psr = load_pulsar(a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=_fit_list(a.fit))
    M = psr.design_matrix()
    from jaxtiming.fit import formal_errors, wls_factor

    fe = np.asarray(formal_errors(wls_factor(M, psr.sigma_s)))
    np.savez(a.output, matrix=M.astype(np.float64), columns=np.array(psr.fit_names),
             units=np.array([f"s/({u})" if u else "s" for u in psr.column_units()]),
             mjd_tdb=psr.toas.tdb_mjd, error_s=psr.toas.error_us * 1e-6, formal_error=fe)
    print(f"wrote design matrix {M.shape[0]} × {M.shape[1]} ({', '.join(psr.fit_names)}) to {a.output}")


def _noise_spec(a, psr):
    """The noise model of ``--noise``: ``par`` (the par file's noise keys), a JSON noise dictionary
    (``.json``), or a NANOGrav ``PSR_noise.txt`` file (anything else)."""
    from jaxtiming.noise import noise_from_json, noise_from_nanograv, noise_from_par

    src = a.noise
    if src is None or src == "par":
        return noise_from_par(psr.par, nmodes=a.nmodes)
    if str(src).endswith(".json"):
        return noise_from_json(src, psr.name, nmodes=a.nmodes)
    return noise_from_nanograv(src, nmodes=a.nmodes)


def _cmd_fit(a):
    from jaxtiming.pulsar import load_pulsar

    if a.fitter != "gls" and a.noise not in (None, "par"):
        raise JaxtimingError("--noise FILE needs --fitter gls (the WLS fit weights by the par file's white noise)")
    psr = load_pulsar(a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=_fit_list(a.fit))
    if a.fitter == "gls":
        return _cmd_fit_gls(a, psr)
    from jaxtiming.fit import wls_fit

    res = wls_fit(psr, iterations=a.iterations)
    if a.json:
        print(json.dumps({**res.to_dict(), "fitter": "wls"}, indent=2))
        return
    print(f"PSR {psr.name}: {len(psr.toas)} TOAs, {len(res.names)} fitted parameters")
    print(f"{'parameter':10s} {'value':>26s} {'formal error':>14s} {'scaled error':>14s}")
    for k, e, s in zip(res.names, res.formal_error, res.formal_error_scaled):
        print(f"{k:10s} {res.values[k]:26.17g} {e:14.4e} {s:14.4e}")
    print(f"pre-fit wrms {res.prefit_wrms_us:.4f} us; post-fit wrms {res.wrms_us:.4f} us; "
          f"reduced chi2 {res.chi2_reduced:.4f} ({res.dof} dof)")


def _cmd_fit_gls(a, psr):
    """GLS fit with the noise model of ``--noise`` (white, ECORR, red, DM): one linearised step
    (``--iterations 1``) or Gauss–Newton up to N steps, stopping when every step is below
    ``GLS_TOL_SIGMA`` of its formal error."""
    from jaxtiming.fit import GLS_TOL_SIGMA, gls_fit
    from jaxtiming.noise import noise_model_for

    nm = noise_model_for(psr, _noise_spec(a, psr))
    res = gls_fit(psr, nm, maxiter=a.iterations)
    chi2r = res.chi2 / res.dof if res.dof > 0 else float("nan")
    scaled = np.asarray(res.formal_error) * np.sqrt(chi2r)
    if a.json:
        print(json.dumps({"fitter": "gls", "noise": str(a.noise or "par"),
                          "parameters": {k: {"value": float(res.values[k]), "formal_error": float(e),
                                             "formal_error_scaled": float(sc)}
                                         for k, e, sc in zip(res.names, res.formal_error, scaled)},
                          "chi2": float(res.chi2), "dof": int(res.dof), "chi2_reduced": float(chi2r),
                          "iterations": int(res.iterations), "converged": bool(res.converged),
                          "tol_sigma": GLS_TOL_SIGMA}, indent=2))
        return
    print(f"PSR {psr.name}: {len(psr.toas)} TOAs, {len(res.names)} fitted parameters, GLS "
          f"(noise: {a.noise or 'par'})")
    print(f"{'parameter':10s} {'value':>26s} {'formal error':>14s}")
    for k, e in zip(res.names, res.formal_error):
        print(f"{k:10s} {res.values[k]:26.17g} {e:14.4e}")
    print(f"chi2 {res.chi2:.4f} ({res.dof} dof; reduced {chi2r:.4f})")
    if a.iterations > 1:
        print(f"{res.iterations} Gauss–Newton step(s); "
              f"{'converged' if res.converged else 'NOT converged'} (every step < {GLS_TOL_SIGMA:g} σ)")


def _band(s):
    if s is None:
        return None
    try:
        lo, hi = (float(x) for x in s.split(":"))
    except ValueError:
        raise JaxtimingError(f"--band must be FLO:FHI in Hz, got {s!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise JaxtimingError(f"--band {s}: need 0 < FLO < FHI (finite, Hz)")
    return (lo, hi)


def _load_target(a):
    """(Pulsar, description of the inputs with checksums) from --pulsar or --par/--tim."""
    from jaxtiming.io.results import file_sha256

    if a.pulsar:
        if a.par or a.tim:
            raise JaxtimingError("give either --pulsar or --par/--tim, not both")
        from jaxtiming.simulate.builtin import builtin_par_path, builtin_pulsar

        psr = builtin_pulsar(a.pulsar, clock_dir=a.clock_dir)
        return psr, {"pulsar": f"builtin:{a.pulsar}", "par_sha256": file_sha256(builtin_par_path(a.pulsar))}
    if not (a.par and a.tim):
        raise JaxtimingError("give --pulsar NAME or both --par and --tim")
    from jaxtiming.pulsar import load_pulsar

    psr = load_pulsar(a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=_fit_list(getattr(a, "fit_params", None)))
    return psr, {"par": str(a.par), "par_sha256": file_sha256(a.par),
                 "tim": str(a.tim), "tim_sha256": file_sha256(a.tim)}


class _Progress:
    """A one-line progress bar on stderr, shown when stderr is a terminal and the run is long."""

    def __init__(self, label):
        import time

        self.label, self.t0, self.tty = label, time.perf_counter(), sys.stderr.isatty()

    def __call__(self, done, total):
        import time

        el = time.perf_counter() - self.t0
        if not self.tty or el < 2.0:
            return
        n = 30
        k = int(n * done / total)
        eta = el / done * (total - done) if done else 0.0
        sys.stderr.write(f"\r{self.label} [{'#' * k}{'.' * (n - k)}] {done}/{total} tasks, "
                         f"{el:.0f} s, ETA {eta:.0f} s ")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _array_pairs(a):
    """(par, tim) pairs of the command line: --array FILE, or --par/--tim given in order."""
    pars, tims = list(a.par or []), list(a.tim or [])
    if a.array:
        if pars or tims or a.pulsar:
            raise JaxtimingError("give either --array FILE or --par/--tim pairs (or --pulsar), not both")
        from jaxtiming.io.array_spec import read_array_spec

        return read_array_spec(a.array)
    if a.pulsar:
        raise JaxtimingError("array mode (several pulsars or --dask) takes --par/--tim pairs or --array FILE, "
                             "not --pulsar")
    if len(pars) != len(tims) or not pars:
        raise JaxtimingError(f"--par and --tim must come in pairs: got {len(pars)} --par and {len(tims)} --tim")
    return list(zip(pars, tims))


def _cmd_sweep_array(a, cfg, t_start: float) -> None:
    """``jaxtiming sweep`` with several pulsars, ``--array`` or ``--dask``."""
    import hashlib
    import time

    from jaxtiming.io.array_spec import write_array_results
    from jaxtiming.io.results import file_sha256
    from jaxtiming.montecarlo import ArrayPartStore, sweep_array
    from jaxtiming.pulsar import load_pulsar

    t0 = time.perf_counter()
    if a.dask:
        from jaxtiming.montecarlo import parse_dask

        parse_dask(a.dask)                  # a malformed --dask fails before the set-up
    pairs = _array_pairs(a)
    fit = None if getattr(a, "fit_params", None) is None else a.fit_params
    pulsars, inputs = [], []
    for par, tim in pairs:
        pulsars.append(load_pulsar(par, tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=fit))
        inputs.append({"par": str(par), "par_sha256": file_sha256(par), "tim": str(tim),
                       "tim_sha256": file_sha256(tim)})
    inputs = {"pulsars": inputs}
    fp = hashlib.sha256((cfg.to_json() + json.dumps(inputs, sort_keys=True) + "array").encode()).hexdigest()
    store = ArrayPartStore(str(a.output) + ".parts", fp)
    out = sweep_array(pulsars, cfg, chunk=a.chunk, store=store, dask=a.dask)
    tm = out["timing"]
    tm["startup_s"] = t0 - t_start
    tm["command_s"] = time.perf_counter() - t_start
    resumed, discarded = store.loaded, len(store.discarded)
    write_array_results(a.output, out, config_json=cfg.to_json(), seed=cfg.seed, inputs=inputs,
                        extra_attrs={"resumed_tasks": resumed, "discarded_parts": discarded},
                        note=_parts_note(store))
    store.remove()
    print(f"array of {len(pulsars)} pulsars: {len(cfg.amplitudes)} amplitudes x {cfg.realisations} realisations x "
          f"{cfg.sources} sources -> {a.output} ({tm['command_s']:.1f} s, executor {out['executor']}, "
          f"{tm['tasks']} tasks{f', {resumed} resumed' if resumed else ''}"
          f"{f', {discarded} damaged parts recomputed' if discarded else ''})")


def _sweep_noise_model(a, psr, inputs):
    """The GLS sweep's noise model from ``--noise`` (``par``, a JSON noise dictionary or a NANOGrav
    ``PSR_noise.txt``), strict: a file for another pulsar, or a term selecting no TOA (a backend
    no TOA carries), is a one-line error.  The file's checksum joins ``inputs``."""
    import re

    from jaxtiming.errors import NoiseError
    from jaxtiming.io.results import file_sha256
    from jaxtiming.noise import noise_model_for

    src = a.noise or "par"
    if src != "par":
        if not os.path.isfile(src):
            raise JaxtimingError(f"--noise {src}: no such file (give 'par' or a noise file)")
        inputs["noise"], inputs["noise_sha256"] = str(src), file_sha256(src)
        names = {psr.name} | {ln.raw_tokens[0] for ln in psr.par.lines
                              if ln.key.upper() in ("PSR", "PSRJ", "PSRB") and ln.raw_tokens}
        m = re.match(r"(.+?)_noise\.txt$", os.path.basename(src))
        if not src.endswith(".json") and m and m.group(1) not in names:
            raise JaxtimingError(f"--noise {src}: a noise file of pulsar {m.group(1)}, not of {psr.name}")
    spec = _noise_spec(a, psr)
    if src != "par" and not (spec.white or spec.red or spec.dm or spec.gw):
        raise JaxtimingError(f"--noise {src}: no noise terms for pulsar {psr.name} (a file of another pulsar?)")
    try:
        return noise_model_for(psr, spec, strict=True)
    except NoiseError as exc:
        raise NoiseError(f"--noise {src}: {exc}") from None


def _cmd_sweep(a):
    import time

    from jaxtiming.io.output import check_output_dir, on_disk_full, output_lock
    from jaxtiming.montecarlo import SweepConfig, amplitude_grid

    t0 = time.perf_counter()
    if a.fitter != "gls" and (a.noise is not None or a.noise_draw is not None):
        raise JaxtimingError("--noise and --noise-draw need --fitter gls (the WLS sweep weights by the TOA "
                             "uncertainties and draws white noise)")
    gls = ({"fitter": "gls", "noise": str(a.noise or "par"), "noise_draw": a.noise_draw or "toas"}
           if a.fitter == "gls" else {})
    cfg = SweepConfig(amplitudes=amplitude_grid(a.amplitudes), realisations=a.realisations,
                      sources=a.sources, spectrum=a.spectrum, band=_band(a.band), generator=a.generator,
                      white=not a.no_white, pulsar_term=not a.no_pulsar_term,
                      common_random=a.common_random, fit=a.fit, path=a.path, seed=a.seed,
                      distance_kpc=a.distance_kpc, n_freqs=a.n_freqs, phase_wrap=a.phase_wrap, **gls)
    cfg = cfg.resolved()
    _output_file(a.output)
    check_output_dir(str(a.output) + ".parts")
    with output_lock(a.output), on_disk_full(a.output):
        if a.array or a.dask or len(a.par or []) > 1 or len(a.tim or []) > 1:
            if gls:
                raise JaxtimingError("--fitter gls sweeps one pulsar (the array mode fits by WLS)")
            return _cmd_sweep_array(a, cfg, _T_START)
        return _cmd_sweep_one(a, cfg, t0)


def _cmd_sweep_one(a, cfg, t0) -> None:
    """``jaxtiming sweep`` of one pulsar (the output checked and locked by :func:`_cmd_sweep`)."""
    import hashlib
    import time

    from jaxtiming.io.results import write_results
    from jaxtiming.montecarlo import PartStore, default_workers, sweep

    gls = cfg.fitter == "gls"
    a.par, a.tim = (a.par or [None])[0], (a.tim or [None])[0]
    psr, inputs = _load_target(a)
    nm = _sweep_noise_model(a, psr, inputs) if gls else None
    fp = hashlib.sha256((cfg.to_json() + json.dumps(inputs, sort_keys=True)).encode()).hexdigest()
    store = PartStore(str(a.output) + ".parts", fp)
    workers = a.workers if a.workers is not None else default_workers()
    out = sweep(psr, cfg, chunk=a.chunk, store=store, progress=_Progress(psr.name), workers=workers, noise=nm)
    executor = "single" if out["timing"]["workers"] == 1 else f"processes:{out['timing']['workers']}"
    out["timing"]["startup_s"] = t0 - _T_START
    out["timing"]["command_s"] = time.perf_counter() - _T_START
    resumed, discarded = store.loaded, len(store.discarded)
    noise_attrs = ({"fitter": "gls", "noise": cfg.noise, "noise_components": ",".join(nm.components()),
                    "noise_draw": cfg.noise_draw} if gls else {"fitter": "wls"})
    write_results(a.output, out, config_json=cfg.to_json(), seed=cfg.seed, inputs=inputs,
                  executor=executor, pulsar=psr.name,
                  extra_attrs={"n_tasks": out["timing"]["tasks"], "resumed_tasks": resumed,
                               "discarded_parts": discarded, **noise_attrs},
                  note=_parts_note(store))
    store.remove()
    tm = out["timing"]
    print(f"{psr.name}: {len(cfg.amplitudes)} amplitudes x {cfg.realisations} realisations x "
          f"{cfg.sources} sources -> {a.output} ({tm['command_s']:.1f} s: start-up {tm['startup_s']:.1f}, "
          f"set-up {tm['setup_s']:.1f}, first task {tm['first_task_s']:.1f}, {tm['workers']} worker(s)"
          f"{f', {resumed} tasks resumed' if resumed else ''}"
          f"{f', {discarded} damaged parts recomputed' if discarded else ''})")


def _cmd_inject(a):
    if a.array is not None:
        return _cmd_inject_array(a)
    if a.par is None or a.tim is None:
        raise JaxtimingError("inject needs --par and --tim (one pulsar) or --array DIR (a release)")
    for opt, v in (("--noise", a.noise), ("--no-noise", a.no_noise or None), ("--pulsars", a.pulsars)):
        if v is not None:
            raise JaxtimingError(f"{opt} applies to --array only")
    from jaxtiming.io.tim import write_tim
    from jaxtiming.montecarlo import config_json, inject_residuals, shifted_tim
    from jaxtiming.pulsar import load_pulsar

    out = _output_file(a.output, ".tim", ".npz")
    spectrum = a.spectrum or "powerlaw"
    amplitude = a.amplitude
    if amplitude is None:
        from jaxtiming.gwb.spectra import as_spectrum

        amplitude = as_spectrum(spectrum).amplitude
        if amplitude is None:
            raise JaxtimingError(f"--spectrum {spectrum} quotes no amplitude; give --amplitude")
    psr = load_pulsar(a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem)
    res, cfg = inject_residuals(psr, amplitude, spectrum=spectrum, band=_band(a.band), sources=a.sources,
                                generator=a.generator, pulsar_term=not a.no_pulsar_term,
                                realisations=a.realisations, seed=a.seed, distance_kpc=a.distance_kpc)
    if out.endswith(".npz"):
        np.savez(out, residuals=res, mjd_tdb=psr.toas.tdb_mjd, error_s=psr.toas.error_us * 1e-6,
                 config=config_json(cfg))
        print(f"wrote {res.shape[0]} realisation(s) of GWB residuals ({res.shape[1]} TOAs, rms "
              f"{np.sqrt(np.mean(res**2)) * 1e9:.1f} ns) to {out}")
        return
    names = [out] if res.shape[0] == 1 else [out[:-4] + f"_{i:04d}.tim" for i in range(res.shape[0])]
    for name, r in zip(names, res):
        write_tim(shifted_tim(psr.tim, r), name)
    print(f"wrote {len(names)} tim file(s) with the background added: {names[0]}{' ...' if len(names) > 1 else ''}")


def _cmd_inject_array(a):
    """``inject --array DIR -o OUTDIR``: a simulated release (par + tim per pulsar and realisation,
    noise.json, injection.json)."""
    from jaxtiming.release import InjectArrayConfig, inject_release

    for opt, v in (("--par", a.par), ("--tim", a.tim)):
        if v is not None:
            raise JaxtimingError(f"give either --array DIR or --par/--tim, not both ({opt})")
    if a.generator != "planewave":
        raise JaxtimingError("--array uses the plane-wave generator (one shared source set per realisation)")
    cfg = InjectArrayConfig(array=a.array, noise_dir=a.noise, realisations=a.realisations, seed=a.seed,
                            amplitude=a.amplitude, spectrum=a.spectrum or "ng15", band=_band(a.band),
                            sources=a.sources, pulsar_term=not a.no_pulsar_term, distance_kpc=a.distance_kpc,
                            noise=not a.no_noise, ephem=a.ephem, clock_dir=a.clock_dir,
                            pulsars=tuple(x for x in a.pulsars.split(",") if x) if a.pulsars else None)
    inject_release(cfg, a.output, log=lambda m: print(m, flush=True))


def _predict_spectrum_and_amplitudes(a):
    """(Spectrum, amplitudes) of ``predict``: --gamma replaces the spectrum by the enterprise power
    law of that PSD index; --log10-A gives one amplitude; else --amplitudes, else the preset's
    own amplitude (``ng15``), else the grid 1e-15:1e-13:200."""
    from jaxtiming.gwb.spectra import as_spectrum, powerlaw_gamma
    from jaxtiming.montecarlo import amplitude_grid

    if a.gamma is not None:
        if a.spectrum != "powerlaw":
            raise JaxtimingError(f"--gamma {a.gamma} and --spectrum {a.spectrum}: give one of them")
        spec = powerlaw_gamma(a.gamma)
    else:
        spec = as_spectrum(a.spectrum)
    if a.log10_A is not None:
        if a.amplitudes is not None:
            raise JaxtimingError("--log10-A and --amplitudes: give one of them")
        if not math.isfinite(a.log10_A):
            raise JaxtimingError(f"--log10-A {a.log10_A}: must be finite")
        amps = (10.0 ** a.log10_A,)
    elif a.amplitudes is not None:
        amps = amplitude_grid(a.amplitudes)
    elif spec.amplitude is not None:
        amps = (spec.amplitude,)
    else:
        amps = amplitude_grid("1e-15:1e-13:200")
    return spec, amps


def _predict_noise_model(a, psr):
    from jaxtiming.noise import NoiseSpec, noise_from_json, noise_from_nanograv, noise_from_par, noise_model_for

    if a.noise is None:
        spec = NoiseSpec(source="white: the TOA uncertainties")
    elif a.noise == "par":
        spec = noise_from_par(psr.par)
    elif not os.path.isfile(a.noise):
        raise JaxtimingError(f"--noise {a.noise}: no such file (give 'par' or a noise file)")
    elif a.noise.endswith(".json"):
        spec = noise_from_json(a.noise, psr.name, gw=False)
    else:
        spec = noise_from_nanograv(a.noise)
    return noise_model_for(psr, spec)


def _cmd_predict(a):
    from jaxtiming.predict import predict_from_pulsar

    a.fit_params = a.fit
    if a.gls_gwb and a.fitter != "gls":
        raise JaxtimingError("--gls-gwb needs --fitter gls")
    general = a.fitter == "gls" or a.noise is not None
    if general and a.no_white:
        raise JaxtimingError("--no-white applies to the white-noise WLS prediction only (no --noise, --fitter wls)")
    spec, amps = _predict_spectrum_and_amplitudes(a)
    psr, _ = _load_target(a)
    names = list(psr.fit_names)
    if general:
        _predict_general(a, psr, spec, amps, names)
        return
    pr = {k: np.asarray(v) for k, v in predict_from_pulsar(
        psr, np.asarray(amps), spectrum=spec, band=_band(a.band), pulsar_term=not a.no_pulsar_term,
        white=not a.no_white).items()}
    if a.json:
        print(json.dumps({"amplitudes": list(amps), "spectrum": spec.name, "parameters": {
            k: {"formal_error": float(pr["formal_error"][i]), "gwb_std": pr["gwb_std"][:, i].tolist(),
                "ratio": pr["ratio"][:, i].tolist()} for i, k in enumerate(names)},
            "chi2_reduced": pr["chi2_reduced"].tolist()}, indent=1))
        return
    print(f"PSR {psr.name}: predicted error ratio ({'with' if not a.no_white else 'without'} white noise)")
    print(f"{'parameter':10s} {'formal error':>13s} " + " ".join(f"{A:>10.3g}" for A in amps[:6]))
    for i, k in enumerate(names):
        print(f"{k:10s} {pr['formal_error'][i]:13.4e} " + " ".join(f"{r:10.3g}" for r in pr["ratio"][:6, i]))
    print("expected reduced chi2: " + " ".join(f"{c:.3g}" for c in pr["chi2_reduced"][:6]))


def _cmd_residuals_array(a):
    from jaxtiming.release import load_release

    if a.par or a.tim or a.output:
        raise JaxtimingError("--array replaces --par/--tim (and has no plot, -o)")
    prog = _Progress("release")
    rows = load_release(a.array, noise_dir=a.noise, ephem=a.ephem, clock_dir=a.clock_dir,
                        progress=lambda i, n, name: prog(i, n))
    if a.json:
        print(json.dumps({"pulsars": [r.to_dict() for r in rows]}, indent=1))
        return
    print(f"{'pulsar':12s} {'binary':6s} {'NTOA':>6s} {'pre wrms us':>12s} {'post wrms us':>12s} "
          f"{'chi2r':>7s} {'nfit':>5s} {'s':>5s}  ephemeris / warnings")
    for r in rows:
        print(f"{r.pulsar:12s} {r.binary:6s} {r.ntoa:6d} {r.prefit_wrms_us:12.4f} {r.postfit_wrms_us:12.4f} "
              f"{r.chi2_reduced:7.3f} {r.nfit:5d} {r.seconds:5.1f}  {r.ephem}; {len(r.warnings)} warning(s)")
    for r in rows:
        for w in r.warnings:
            print(f"warning: {r.pulsar}: {w}")


def _predict_general(a, psr, spec, amps, names):
    """``predict --fitter wls|gls --noise ...``: P C_true Pᵀ with C_true = noise model + background."""
    from jaxtiming.gwb.spectra import BANDS
    from jaxtiming.predict import GWBTruth, predict_fit

    nm = _predict_noise_model(a, psr)
    band = _band(a.band) or spec.band or BANDS["normal"]
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    M = np.asarray(psr.design_matrix())
    preds = [predict_fit(M, nm, GWBTruth.from_times(t, spectrum=spec, amplitude=A, band=band,
                                                    pulsar_term=not a.no_pulsar_term),
                         names=names, fitter=a.fitter, gls_gwb=a.gls_gwb) for A in amps]
    if a.json:
        print(json.dumps({"amplitudes": list(amps), "spectrum": spec.name, "provenance": spec.provenance,
                          "fitter": a.fitter, "gls_gwb": bool(a.gls_gwb), "noise": list(nm.components()),
                          "parameters": {k: {"formal_error": [float(p.formal_error[i]) for p in preds],
                                             "std": [float(p.std[i]) for p in preds],
                                             "ratio": [float(p.ratio[i]) for p in preds]}
                                         for i, k in enumerate(names)}}, indent=1))
        return
    print(f"PSR {psr.name}: {a.fitter.upper()}{' + GWB covariance' if a.gls_gwb else ''} fit, true covariance "
          f"= noise ({', '.join(nm.components())}) + {spec.name} background; error ratio")
    print(f"{'parameter':10s} {'formal error':>13s} " + " ".join(f"{A:>10.3g}" for A in amps[:6]))
    for i, k in enumerate(names):
        print(f"{k:10s} {preds[0].formal_error[i]:13.4e} " + " ".join(f"{p.ratio[i]:10.3g}" for p in preds[:6]))


def _cmd_residuals(a):
    from jaxtiming.pulsar import load_pulsar

    if a.array:
        return _cmd_residuals_array(a)
    if not (a.par and a.tim):
        raise JaxtimingError("give --par and --tim, or --array DIR")
    from jaxtiming.fit import plot_residuals, residuals_report

    psr = load_pulsar(a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, noise=not a.no_noise)
    rep = residuals_report(psr, fit=a.fit, iterations=a.iterations)
    if a.output:
        plot_residuals(psr, rep, a.output)
    if a.json:
        out = {"ntoa": rep["ntoa"], "prefit": {"wrms_us": rep["prefit"]["wrms_us"]}}
        if "postfit" in rep:
            out["postfit"] = {k: rep["postfit"][k] for k in ("wrms_us", "chi2_reduced")}
        print(json.dumps(out, indent=2))
        return
    print(f"PSR {psr.name}: {rep['ntoa']} TOAs; pre-fit wrms {rep['prefit']['wrms_us']:.4f} us")
    if "postfit" in rep:
        pf = rep["postfit"]
        print(f"post-fit wrms {pf['wrms_us']:.4f} us; reduced chi2 {pf['chi2_reduced']:.4f} ({pf['dof']} dof)")
    if a.output:
        print(f"wrote {a.output}")


#: XLA flag of ``paper --quick``, a compile-bound run (~170 small programs, each run a few times):
#: LLVM at -O0 cuts its cold time by about 15% (``benchmarks/bench_paper.py``); results agree with
#: -O2 to rounding (≤ 6e-6 relative in the phase-wrap sweep's ratios, which amplify rounding;
#: the tables to 2e-16).
QUICK_XLA_FLAG = "--xla_backend_optimization_level=0"


def _cmd_paper(a):
    from jaxtiming.paper import run_paper

    switch = a.switch_data or os.environ.get("JAXTIMING_DATA") or None
    run_paper(a.output, quick=a.quick, data=a.data, clock_dir=a.clock_dir, switch_data=switch if not a.data else None,
              seed=a.seed, workers=a.workers, jumps=a.jumps, log=lambda m: print(m, flush=True))


def _cmd_impact(a):
    from jaxtiming.impact.run import ImpactConfig, run_impact

    rng = None
    if a.amplitude_range is not None:
        try:
            rng = tuple(float(x) for x in a.amplitude_range.split(":"))
        except ValueError:
            raise JaxtimingError(f"--amplitude-range must be LO:HI, got {a.amplitude_range!r}") from None
        if len(rng) != 2:
            raise JaxtimingError(f"--amplitude-range must be LO:HI, got {a.amplitude_range!r}")
    quick = {"n_bins": 25, "realisations": 500} if a.quick else {}
    cfg = ImpactConfig(array=a.array, noise_dir=a.noise, spectrum=a.spectrum, amplitude=a.amplitude,
                       amplitude_range=rng, band=_band(a.band) or (1e-9, 1e-7), pulsar_term=not a.no_pulsar_term,
                       n_bins=a.n_bins if a.n_bins is not None else quick.get("n_bins", 100),
                       realisations=a.realisations if a.realisations is not None else quick.get("realisations", 4000),
                       sources=a.sources, seed=a.seed, ephem=a.ephem, clock_dir=a.clock_dir, quick=a.quick,
                       pulsars=tuple(x for x in a.pulsars.split(",") if x) if a.pulsars else None)
    run_impact(cfg, a.output, log=lambda m: print(m, flush=True))


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``jaxtiming CMD: error: ...``, exit status 2), like every
    other user error of the command line."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(kind, ok, need: str):
    """An argparse type: ``kind(text)`` (int or float) that satisfies ``ok``, else a one-line error."""
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole ' if kind is int else ''}number") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"{text!r} must be {need}")
        return v
    return parse


_count = _number(int, lambda v: v >= 1, "at least 1")                  # realisations, sources, workers, ...
_seed = _number(int, lambda v: v >= 0, ">= 0")
_positive = _number(float, lambda v: math.isfinite(v) and v > 0, "finite and > 0")   # amplitudes, distances
_finite = _number(float, math.isfinite, "finite")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="jaxtiming", description="JAX-vectorised, differentiable pulsar-timing simulator")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("fake", help="fake TOAs consistent with a par file")
    p.add_argument("--par", required=True)
    p.add_argument("--mjd", nargs=2, type=_finite, metavar=("START", "END"))
    p.add_argument("--ntoa", type=_count)
    p.add_argument("--error-us", type=_positive, help="TOA uncertainty [µs]")
    p.add_argument("--freq-mhz", type=_positive, nargs="+",
                   help="observing frequencies, cycled over the TOAs (default 1400)")
    p.add_argument("--site", default="pks")
    p.add_argument("--schedule", choices=["uniform", "sessions"], default="uniform",
                   help="evenly spaced (default) or observing sessions with gaps")
    p.add_argument("--like", help="copy the schedule, frequencies, sites and flags of this tim file")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--no-noise", action="store_true", help="noise-free TOAs")
    p.add_argument("-o", "--output", required=True)
    _add_clock(p)
    p.set_defaults(func=_cmd_fake)

    p = sub.add_parser("design", help="design matrix (autodiff) to an .npz file")
    _add_par_tim_fit(p)
    p.add_argument("-o", "--output", required=True)
    _add_clock(p)
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("fit", help="weighted (wls) or generalised (gls) least-squares fit")
    _add_par_tim_fit(p)
    p.add_argument("--iterations", type=_count, default=1,
                   help="Gauss–Newton iterations (1: linearised fit); for gls the most taken, stopping "
                        "once every step is below 1e-3 of its formal error")
    p.add_argument("--fitter", default="wls", choices=["wls", "gls"],
                   help="wls: white noise only; gls: with the noise model's ECORR, red and DM noise")
    p.add_argument("--noise", help="noise model for gls: 'par' (the par file's keys; default), "
                                   "a NANOGrav PSR_noise.txt file, or an enterprise JSON noise dictionary")
    p.add_argument("--nmodes", type=_count, default=30, help="Fourier modes of red/DM noise without TNRedC/TNDMC")
    p.add_argument("--json", action="store_true")
    _add_clock(p)
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("inject", help="add a GW background to the TOAs (.tim) or write its residuals (.npz); "
                                      "--array: a simulated release (par + tim per pulsar, enterprise noise JSON)")
    p.add_argument("--par")
    p.add_argument("--tim")
    p.add_argument("--array", metavar="DIR",
                   help="every par/tim pair of a release directory: one shared background per realisation plus "
                        "each pulsar's release noise, written to -o OUTDIR (real_NNNN/PSR.par, PSR.tim, "
                        "noise.json, injection.json)")
    p.add_argument("--noise", metavar="DIR", help="with --array: the PSR_noise.txt files (default: DIR itself)")
    p.add_argument("--no-noise", action="store_true", help="with --array: inject the background only")
    p.add_argument("--pulsars", help="with --array: comma-separated subset of the pulsars")
    p.add_argument("--amplitude", type=_positive, help="A of h_c at f = 1/yr (default: the spectrum's own, "
                                                       "e.g. ng15's 2.4e-15)")
    p.add_argument("--spectrum", default=None,
                   help="powerlaw | red:GAMMA | ng15 | broken:MODEL | ultralow (default powerlaw; ng15 with --array)")
    p.add_argument("--band", help="FLO:FHI [Hz] (default: the spectrum's band, else 1e-9:1e-7)")
    p.add_argument("--sources", type=_count, default=1000)
    p.add_argument("--generator", default="planewave", choices=["planewave", "fourier"])
    p.add_argument("--no-pulsar-term", action="store_true")
    p.add_argument("--distance-kpc", type=_positive, help="pulsar distance (default 1/PX)")
    p.add_argument("--realisations", type=_count, default=1)
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("-o", "--output", required=True, help="OUT.tim | OUT.npz; with --array a new or empty directory")
    _add_clock(p)
    p.set_defaults(func=_cmd_inject)

    p = sub.add_parser("predict", help="exact Gaussian prediction of the GWB-induced errors (no Monte Carlo)")
    _add_target_and_spectrum(p)
    p.add_argument("--no-white", action="store_true", help="ratio = gwb_std/formal (no white noise)")
    p.add_argument("--fit", help="comma-separated parameters (par/tim input; default: the par file's fit flags)")
    p.add_argument("--log10-A", dest="log10_A", type=float, default=None,
                   help="one amplitude, log10 of h_c at 1/yr (instead of --amplitudes)")
    p.add_argument("--gamma", type=float, default=None,
                   help="PSD index of the power law P = A^2/(12 pi^2) f_yr^(gamma-3) f^-gamma "
                        "(enterprise's powerlaw; gamma = 3 - 2 alpha, 13/3 for alpha = -2/3)")
    p.add_argument("--fitter", choices=("wls", "gls"), default="wls",
                   help="the fit whose errors are predicted (gls: with the noise model's covariance)")
    p.add_argument("--noise", default=None,
                   help="noise model of the truth and of the GLS fit: 'par' (the par file's), a NANOGrav "
                        "PSR_noise.txt or an enterprise JSON (default: white TOA uncertainties)")
    p.add_argument("--gls-gwb", action="store_true", help="the GLS covariance includes the background itself")
    p.add_argument("--json", action="store_true")
    _add_clock(p)
    p.set_defaults(func=_cmd_predict, amplitudes=None)
    p.epilog = ("spectra: powerlaw[:ALPHA], red:GAMMA, ng15 (A = 2.4e-15, gamma = 13/3; Agazie et al. 2023), "
                "broken:MODEL")

    p = sub.add_parser("sweep", help="the Monte-Carlo grid: inject GW backgrounds and refit (NetCDF results)")
    _add_target_and_spectrum(p, multi=True)
    p.add_argument("--array", help="array mode, one shared background: a directory of par/tim pairs "
                                   "(STEM*.par with STEM*.tim), or a TOML file of [[pulsar]] tables (par, tim)")
    p.add_argument("--dask", help="run the tasks on Dask: local:N (N worker processes here) or a scheduler address")
    p.add_argument("--realisations", type=_count, default=1000)
    p.add_argument("--sources", type=_count, default=1000)
    p.add_argument("--generator", default="planewave", choices=["planewave", "fourier"])
    p.add_argument("--n-freqs", type=_count, default=200, help="Fourier bins of the Gaussian generator")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--no-white", action="store_true", help="no white noise")
    p.add_argument("--common-random", action="store_true",
                   help="the same random numbers at every amplitude (default: independent, as the paper)")
    p.add_argument("--fit", default="linear", choices=["linear", "iterated"])
    p.add_argument("--phase-wrap", action="store_true")
    p.add_argument("--path", default="fast", choices=["fast", "direct"],
                   help="exact fast path (default) or explicit residuals at every TOA")
    p.add_argument("--distance-kpc", type=_positive, help="pulsar distance for the pulsar term (default 1/PX)")
    p.add_argument("--fitter", default="wls", choices=["wls", "gls"],
                   help="wls: weights 1/sigma^2, white noise (default); gls: the noise model's covariance, its "
                        "noise injected")
    p.add_argument("--noise", help="noise model of --fitter gls: 'par' (the par file's keys; default), a NANOGrav "
                                   "PSR_noise.txt, or an enterprise JSON noise dictionary")
    p.add_argument("--nmodes", type=_count, default=30, help="Fourier modes of red/DM noise without TNRedC/TNDMC")
    p.add_argument("--noise-draw", choices=["toas", "parameter"], default=None,
                   help="gls: draw the noise model at every TOA (toas, default) or where it is exact in "
                        "distribution, in parameter space (parameter: as fast as the WLS sweep)")
    p.add_argument("--chunk", type=_count, help="realisations per task (multiple of 50; default all of one amplitude)")
    p.add_argument("--workers", type=_count, help="processes (default: the CPU cores)")
    p.add_argument("-o", "--output", required=True, help="results file (NetCDF-4)")
    _add_clock(p)
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("residuals", help="pre- and post-fit residuals, weighted rms, reduced chi2, plot "
                                         "(one pulsar, or a whole release with --array)")
    p.add_argument("--par", help="par file (required without --array)")
    p.add_argument("--tim", help="tim file (required without --array)")
    p.add_argument("--array", metavar="DIR",
                   help="every par/tim pair of DIR (X*.par with X*.tim, X = the name up to its first dot): "
                        "load, one WLS fit each, print the table")
    p.add_argument("--noise", metavar="DIR", help="with --array: NANOGrav PSR_noise.txt files (EFAC/EQUAD applied)")
    p.add_argument("--fit", action="store_true", help="fit the par file's fitted parameters and JUMPs")
    p.add_argument("--iterations", type=_count, default=2, help="Gauss–Newton iterations of the fit")
    p.add_argument("--no-noise", action="store_true",
                   help="ignore the par file's T2EFAC/T2EQUAD/TNEF/TNEQ (tim-file errors only)")
    p.add_argument("-o", "--output", help="residual plot (PNG/PDF): against MJD and orbital phase")
    p.add_argument("--json", action="store_true")
    _add_clock(p)
    p.set_defaults(func=_cmd_residuals)

    p = sub.add_parser("paper", help="reproduce Ellis, McLaughlin & Verbiest (2012): tables, figures, claims, summary")
    p.add_argument("-o", "--output", default="paper", help="report directory (default ./paper)")
    p.add_argument("--quick", action="store_true", help="a reduced grid (for tests; numbers indicative only)")
    p.add_argument("--data", help="run on the real par/tim files under DIR (the shared-data layout) "
                                  "instead of the built-in pulsars")
    p.add_argument("--switch-data", help="real data (same layout) for the 'sampling' switch of a built-in run "
                                         "(default $JAXTIMING_DATA; none: that switch is not tried)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--workers", type=_count, help="processes for the large sweeps (default: the CPU cores)")
    from jaxtiming.paper.config import JUMP_STRUCTURES

    p.add_argument("--jumps", default="infer", choices=("infer", *JUMP_STRUCTURES),
                   help="JUMP structure of the fit (the paper's is unpublished; default: inferred from "
                        "its tables' binary and DM rows)")
    _add_clock(p)
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser("impact", help="what the measured GW background does to every parameter of a real array")
    p.add_argument("--array", required=True, help="release directory of par/tim pairs (e.g. NANOGrav_9yv1)")
    p.add_argument("--noise", help="directory of PSR_noise.txt files (default: the --array directory)")
    p.add_argument("-o", "--output", default="impact", help="report directory (default ./impact)")
    p.add_argument("--spectrum", default="ng15", help="background spectrum (default ng15: A = 2.4e-15, γ = 13/3)")
    p.add_argument("--amplitude", type=_positive, help="amplitude (default the spectrum's own)")
    p.add_argument("--amplitude-range", help="LO:HI amplitudes of the Monte-Carlo check and the shaded band "
                                             "(default the spectrum's quoted interval)")
    p.add_argument("--band", help="FLO:FHI [Hz] of the background (default 1e-9:1e-7, Ellis et al. 2012)")
    p.add_argument("--no-pulsar-term", action="store_true")
    p.add_argument("--n-bins", type=_count, help="quadrature bins of the background covariance (default 100)")
    p.add_argument("--realisations", type=_number(int, lambda v: v >= 0 and v % 50 == 0, "a multiple of 50 (0: none)"),
                   help="Monte-Carlo realisations per amplitude (default 4000)")
    p.add_argument("--sources", type=_count, default=1000, help="plane waves per realisation (default 1000)")
    p.add_argument("--pulsars", help="comma-separated subset of the pulsars")
    p.add_argument("--quick", action="store_true", help="the 3 smallest pulsars, 25 bins, 500 realisations")
    p.add_argument("--seed", type=_seed, default=0)
    _add_clock(p)
    p.set_defaults(func=_cmd_impact)
    return ap


def _enable_compilation_cache() -> None:
    """Keep compiled XLA programs in jaxtiming's cache directory, so that a second run of a
    command skips compilation (``JAXTIMING_NO_XLA_CACHE=1`` turns this off)."""
    if os.environ.get("JAXTIMING_NO_XLA_CACHE"):
        return
    from jaxtiming.caches import cache_dir

    d = cache_dir()
    if d is None:
        return
    import jax

    path = str(d / "xla")
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)     # inherited by worker processes
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))


def _process_environment(args) -> dict:
    """Environment variables this command sets for itself and its worker processes (restored by
    :func:`main` when the command ends): the persistent-cache knobs, and for ``paper --quick``
    :data:`QUICK_XLA_FLAG` (XLA reads ``XLA_FLAGS`` when its backend starts, so it takes effect in
    a fresh process — the command line's — and in the pulsar parts it spawns)."""
    env = {}
    if getattr(args, "command", None) == "paper" and args.quick:
        old = os.environ.get("XLA_FLAGS", "")
        if "xla_backend_optimization_level" not in old:
            env["XLA_FLAGS"] = f"{old} {QUICK_XLA_FLAG}".strip()
    return env


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    """Run one command.  User errors (:class:`~jaxtiming.errors.JaxtimingError`, a file that cannot
    be read or written) print one line and return 2; anything else is a bug and raises with its
    traceback.  Process-wide settings (environment variables for workers, the warning format)
    are scoped to the call and restored afterwards."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:                 # --help (0) or a malformed command line (2, one line)
        return int(e.code or 0)
    env = _process_environment(args)
    saved = {k: os.environ.get(k) for k in (*env, "JAX_COMPILATION_CACHE_DIR",
                                            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS")}
    os.environ.update(env)
    try:
        _enable_compilation_cache()
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            args.func(args)
    except (JaxtimingError, OSError) as e:
        if os.environ.get("JAXTIMING_DEBUG"):
            raise
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"jaxtiming {args.command}: error: {msg}", file=sys.stderr)
        return 2
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return 0


if __name__ == "__main__":
    sys.exit(main())
