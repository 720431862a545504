"""A simulated release: a real array's TOAs with one shared GW background and each pulsar's own
noise injected, written as par + tim files (or Feather files) and an enterprise noise dictionary
(``jaxtiming inject --array`` / ``--feather``).

For each realisation r the whole array gets ONE plane-wave background
(:func:`jaxtiming.montecarlo.inject_array_residuals`: Tempo2 GWbkgrd sources shared by every
pulsar, one common time origin, so Hellings–Downs correlated; realisation r is the background of
``sweep --array`` realisation r for the same pulsars, seed and options) plus, unless ``noise`` is
off, a draw of each pulsar's release noise (:func:`jaxtiming.noise.inject_noise`: white with
EFAC/EQUAD, ECORR, red and DM as the noise model has them; pulsar p's draws use
``fold_in(key(seed), crc32(name) & 0x7fffffff)`` and realisation r ``fold_in(·, r)``, so a
pulsar's noise does not depend on which other pulsars are simulated).

Inputs: a par/tim release directory (``array``: :func:`jaxtiming.release.load_array`, each pulsar
with its ``PSR_noise.txt`` or par-file noise), or a Feather release (``feather``: a directory of
``*.feather`` files or a list of files, :func:`jaxtiming.release.feather_members.load_feather`:
the file's noise dictionary, TDB times ``toas``, direction ``pos`` and pulsar-term distance
``pdist``).

Outputs (``format``):

* ``"partim"`` (par/tim input only): the TOAs later by the sum
  (:func:`jaxtiming.montecarlo.shifted_tim`); uncertainties, flags, frequencies and sites are the
  tim file's, raw: the noise model's EFAC/EQUAD live in the dictionary, not in the σ;
* ``"feather"``: one Feather file per pulsar in discovery's layout
  (:mod:`jaxtiming.release.feather_out`): ``residuals`` = the pulsar's own residuals (the Feather
  file's; a par/tim pulsar's under its par file) + the injection, the rest as the input has it
  (a par/tim pulsar's TOAs, design matrix, positions and noise dictionary converted).

A wideband pulsar (par/tim input) gets, with the noise, a white draw of its DM measurements
(``-pp_dm``) at the DMEFAC/DMEQUAD-scaled σ (:func:`_dm_measurement_noise`); the background does
not move them.

Layout of ``OUT``::

    real_0000/PSR.par   the par file as given (a byte copy)       (format "partim")
    real_0000/PSR.tim   the TOAs of realisation 0
    real_0000/PSR.feather                                         (format "feather")
    ...
    noise.json          {psr}_{backend}_efac, _log10_t2equad, _log10_ecorr, {psr}_red_noise_log10_A,
                        _gamma, ... and gw_log10_A, gw_gamma (:mod:`jaxtiming.io.noise_dict`;
                        a Feather input's own noise dictionary, its numeric entries)
    injection.json      configuration, seed, versions, inputs (SHA-256), per-pulsar injected rms

Host-side orchestration; the draws are JAX.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import shutil
import time
import zlib
from dataclasses import asdict, dataclass

import jax
import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import as_spectrum, gw_entries
from jaxtiming.io.feather import write_feather
from jaxtiming.io.noise_dict import noise_dictionary, noise_json_text
from jaxtiming.io.output import atomic_write, atomic_write_text, check_output_dir, on_disk_full, output_lock
from jaxtiming.io.results import file_sha256, versions
from jaxtiming.io.tim import with_dm_measurements, write_tim
from jaxtiming.montecarlo import DEFAULT_DISTANCE_KPC, SweepConfig, inject_array_residuals, shifted_tim
from jaxtiming.noise import DEFAULT_NMODES, inject_noise, noise_from_nanograv, noise_from_par
from jaxtiming.release.feather_members import feather_files, load_feather
from jaxtiming.release.feather_out import injected_feather, pulsar_feather
from jaxtiming.release.load import load_array

__all__ = ["InjectArrayConfig", "inject_release", "noise_key", "FORMATS"]

#: output formats of a simulated release: par + tim files, or Feather files
FORMATS = ("partim", "feather")


@dataclass(frozen=True)
class InjectArrayConfig:
    """Options of ``inject --array`` / ``--feather`` (see :func:`inject_release`): ``array`` a
    par/tim release directory or ``feather`` a Feather release (a directory or a tuple of files),
    exactly one; ``format`` one of :data:`FORMATS`; ``par_suffix``: which of a pulsar's several par
    files (:func:`jaxtiming.release.load_array`)."""

    array: str | None = None
    feather: object = None
    format: str = "partim"
    noise_dir: str | None = None
    realisations: int = 1
    seed: int = 0
    amplitude: float | None = None
    spectrum: str = "ng15"
    band: tuple | None = None
    sources: int = 1000
    pulsar_term: bool = True
    distance_kpc: float | None = None
    noise: bool = True
    ephem: str | None = None
    clock_dir: str | None = None
    pulsars: tuple | None = None
    par_suffix: str | None = None


def noise_key(seed: int, name: str):
    """The JAX key of pulsar ``name``'s noise draws (realisation r: ``fold_in(key, r)``)."""

    return jax.random.fold_in(jax.random.key(int(seed)), zlib.crc32(name.encode()) & 0x7FFFFFFF)


def _dm_measurement_noise(cfg, psr, realisations) -> np.ndarray:
    """(R, N) draws [pc cm⁻³] of a wideband pulsar's DM-measurement noise, N(0, σ_DM²) with σ_DM
    its DMEFAC/DMEQUAD-scaled uncertainties: added to the tim file's ``-pp_dm`` of every realisation
    (the background itself does not change a measured DM).  Key: :func:`noise_key` of the name
    ``"PSR:dm"`` (its own stream, independent of the TOA noise), realisation r ``fold_in(·, r)``."""
    key = noise_key(cfg.seed, f"{psr.name}:dm")
    z = jax.vmap(lambda r: jax.random.normal(jax.random.fold_in(key, r), (len(psr.toas),), dtype=np.float64))(
        np.arange(realisations))
    return np.asarray(z) * np.asarray(psr.dm_sigma)[None, :]


def _spec_of(member, nmodes):
    if member.noise_path is not None:
        return noise_from_nanograv(member.noise_path, nmodes=nmodes)
    return noise_from_par(member.psr.par, nmodes=nmodes)


def _rms_ns(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))) * 1e9)


def inject_release(cfg: InjectArrayConfig, out, *, log=print) -> dict:
    """Write the simulated release into directory ``out`` (new or empty); returns the contents of
    ``injection.json``.

    The directory is checked before any compute and locked for the run
    (:mod:`jaxtiming.io.output`); every file is written whole or not at all.
    """

    out = check_output_dir(out, option="-o")
    _check_inputs(cfg)
    spec = as_spectrum(cfg.spectrum)
    amplitude = cfg.amplitude if cfg.amplitude is not None else spec.amplitude
    if amplitude is None:
        raise JaxtimingError(f"--spectrum {cfg.spectrum} quotes no amplitude; give --amplitude")
    sweep_cfg = SweepConfig(amplitudes=(float(amplitude),), realisations=int(cfg.realisations),
                            sources=int(cfg.sources), spectrum=cfg.spectrum, band=cfg.band,
                            pulsar_term=cfg.pulsar_term, seed=int(cfg.seed), distance_kpc=cfg.distance_kpc,
                            path="direct").resolved()                 # validated before any output
    if out.exists() and any(out.iterdir()):
        raise JaxtimingError(f"-o {out}: directory is not empty; give a new or empty directory "
                             "(realisations of an earlier run would be mixed with this one's)")
    if cfg.pulsar_term is False and cfg.distance_kpc is not None:
        raise JaxtimingError("--distance-kpc has no effect without the pulsar term")
    out.mkdir(parents=True, exist_ok=True)
    with output_lock(out), on_disk_full(out, "every file is written whole or not at all; rerun into an empty "
                                             "directory when there is space"):
        return _run(cfg, sweep_cfg, spec, float(amplitude), out, log)


def _check_inputs(cfg):
    if (cfg.array is None) == (cfg.feather is None):
        raise JaxtimingError("give one release: --array DIR (par/tim) or --feather DIR|FILES (Feather)")
    if cfg.format not in FORMATS:
        raise JaxtimingError(f"--format {cfg.format}: use one of {', '.join(FORMATS)}")
    if cfg.array is not None:
        if not pathlib.Path(cfg.array).is_dir():
            raise JaxtimingError(f"--array {cfg.array}: not a directory")
        return
    if cfg.format != "feather":
        raise JaxtimingError("--feather: a Feather release has no par/tim files to write; give --format feather")
    for opt, v in (("--noise", cfg.noise_dir), ("--ephem", cfg.ephem), ("--clock-dir", cfg.clock_dir),
                   ("--par-suffix", cfg.par_suffix)):
        if v is not None:
            raise JaxtimingError(f"{opt} applies to --array only (a Feather file carries its noise dictionary "
                                 "and barycentred TOAs)")
    feather_files(cfg.feather)                                          # no files: an error before any output


def _load(cfg, log):
    progress = lambda d, n, name: log(f"loaded {name} ({d}/{n})")         # noqa: E731
    if cfg.feather is not None:
        return load_feather(cfg.feather, pulsars=cfg.pulsars, progress=progress)
    return load_array(cfg.array, noise_dir=cfg.noise_dir, ephem=cfg.ephem, clock_dir=cfg.clock_dir,
                      pulsars=cfg.pulsars, nmodes=DEFAULT_NMODES, par_suffix=cfg.par_suffix, progress=progress)


def _is_feather(m) -> bool:
    return getattr(m, "feather", False)


def _noise_entries(m) -> tuple[dict, str]:
    """(noise-dictionary entries, backend flag) of a member: a Feather file's own numeric entries."""
    if _is_feather(m):
        return {k: float(v) for k, v in (m.fp.noisedict or {}).items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)}, "backend_flags"
    return noise_dictionary(m.name, m.noise, _spec_of(m, DEFAULT_NMODES), m.psr.tim.flags)


def _inputs(m) -> dict:
    if _is_feather(m):
        return {"feather": str(m.fp.path), "feather_sha256": file_sha256(m.fp.path)}
    return {"par": str(m.par_path), "par_sha256": file_sha256(m.par_path),
            "tim": str(m.tim_path), "tim_sha256": file_sha256(m.tim_path),
            "noise_file": None if m.noise_path is None else str(m.noise_path)}


def _distance_source(m, cfg, sweep_cfg, info) -> str:
    if not sweep_cfg.pulsar_term:
        return "none (no pulsar term)"
    if cfg.distance_kpc is not None:
        return "--distance-kpc"
    if m.name in info["default_distance"]:
        return f"default {DEFAULT_DISTANCE_KPC:g} kpc (no positive {'pdist' if _is_feather(m) else 'PX'})"
    return "pdist (the Feather file's)" if _is_feather(m) else "1/PX"


def _write(cfg, members, totals, entries, R, out, log, dm_noise):
    """real_NNNN/ of every realisation: par + tim, or Feather files (module notes); a wideband
    pulsar's tim gets its DM measurements plus ``dm_noise`` (None: as read)."""
    base = {m.name: np.asarray(m.psr.residuals(), dtype=np.float64)
            for m in members if cfg.format == "feather" and not _is_feather(m)}
    for r in range(R):
        d = out / f"real_{r:04d}"
        d.mkdir(exist_ok=True)
        for m, tot in zip(members, totals):
            if cfg.format == "feather":
                fp = (injected_feather(m.fp, tot[r]) if _is_feather(m) else
                      pulsar_feather(m.psr, base[m.name] + tot[r], noisedict=entries[m.name][0],
                                     backend_flag=entries[m.name][1]))
                write_feather(d / f"{m.name}.feather", fp)
                continue
            src = m.par_path
            atomic_write(d / f"{m.name}.par", lambda tmp: shutil.copyfile(src, tmp))
            shifted = shifted_tim(m.psr.tim, tot[r])
            if dm_noise.get(m.name) is not None:        # the background leaves the DM measurements alone
                shifted = with_dm_measurements(shifted, np.asarray(m.psr.data["dm_data"]) + dm_noise[m.name][r])
            atomic_write(d / f"{m.name}.tim", lambda tmp: write_tim(shifted, os.fspath(tmp)))
        log(f"wrote {d} ({len(members)} pulsars)")


def _run(cfg, sweep_cfg, spec, amplitude, out, log):
    t0 = time.perf_counter()
    members = _load(cfg, log)
    for m in members:
        for w in m.warnings:
            log(f"warning: {w}")
    t_load = time.perf_counter() - t0
    gw, info = inject_array_residuals([m if _is_feather(m) else m.psr for m in members], sweep_cfg,
                                      default_distance_kpc=DEFAULT_DISTANCE_KPC)
    if info["default_distance"]:
        log(f"warning: {', '.join(info['default_distance'])}: no positive PX; the pulsar term is drawn at "
            f"{DEFAULT_DISTANCE_KPC:g} kpc")
    R = sweep_cfg.realisations
    noise_dict, per_pulsar, dm_noise = {}, {}, {}
    totals = []
    entries = {}
    for i, m in enumerate(members):
        name = m.name
        d, flag = entries[name] = _noise_entries(m)
        noise_dict.update(d)
        if cfg.noise:
            draws = inject_noise(noise_key(cfg.seed, name), m.noise, R)
            nz = np.asarray(jax.device_get(draws["total"]), dtype=np.float64)
            comps = {c: np.asarray(v) for c, v in draws.items() if c != "total"}
        else:
            nz, comps = np.zeros_like(gw[i]), {}
        tot = gw[i] + nz
        if not np.all(np.isfinite(tot)):
            raise JaxtimingError(f"{name}: the injected residuals are not finite")
        totals.append(tot)
        wideband = not _is_feather(m) and m.psr.is_wideband
        dm_noise[name] = _dm_measurement_noise(cfg, m.psr, R) if cfg.noise and wideband else None
        per_pulsar[name] = {
            **_inputs(m), "noise_source": m.noise_source,
            "backend_flag": flag, "ntoa": int(len(tot[0])), "distance_m": info["distance_m"][i],
            "distance_source": _distance_source(m, cfg, sweep_cfg, info),
            "noise_components": list(comps) if cfg.noise else [],
            "gw_rms_ns": [_rms_ns(x) for x in gw[i]],
            "noise_rms_ns": [_rms_ns(x) for x in nz],
            **{f"{c}_rms_ns": [_rms_ns(x) for x in v] for c, v in comps.items()},
            "total_rms_ns": [_rms_ns(x) for x in tot],
            **({"dm_measurement_noise_rms": [float(np.sqrt(np.mean(x**2))) for x in dm_noise[name]]}
               if dm_noise[name] is not None else {}),
        }
    gwd = gw_entries(spec, amplitude)
    noise_dict.update(gwd)
    _write(cfg, members, totals, entries, R, out, log, dm_noise)
    atomic_write_text(out / "noise.json", noise_json_text(noise_dict))
    summary = {
        "command": "inject --feather" if cfg.feather is not None else "inject --array",
        "format": cfg.format,
        "config": {**asdict(cfg), "amplitude": float(amplitude), "band": list(sweep_cfg.band),
                   "spectrum_name": spec.name, "array": None if cfg.array is None else str(cfg.array),
                   "feather": None if cfg.feather is None else
                   [str(f) for f in feather_files(cfg.feather)]},
        "seed": int(cfg.seed),
        "realisations": R,
        "ref_mjd": info["ref_mjd"],
        "time_origin": "TDB MJD ref_mjd, common to the array (the background's phases refer to it)",
        "rng": {"background": "sweep_array convention: PCG64(SeedSequence(seed, spawn_key=(0, 0, block))), "
                              "blocks of 50 realisations",
                "noise": "jax.random.fold_in(jax.random.key(seed), crc32(pulsar name) & 0x7fffffff), "
                         "realisation r: fold_in(., r); components: jaxtiming.noise.COMPONENT_IDS"},
        "noise_injected": bool(cfg.noise),
        "noise_dictionary": {"file": "noise.json", "fourier_modes": DEFAULT_NMODES,
                             "gw_keys": sorted(gwd) or None,
                             "gw_note": ("the background is plane waves over the band; gw_log10_A/gw_gamma "
                                         "give its power law" if gwd else
                                         f"spectrum {spec.name} is not a power law: no gw_ keys written")},
        "versions": versions(),
        "pulsars": per_pulsar,
        "seconds": {"load": t_load, "total": time.perf_counter() - t0},
    }
    atomic_write_text(out / "injection.json", json.dumps(summary, indent=1, default=_jsonable) + "\n")
    log(f"{len(members)} pulsars x {R} realisation(s) -> {out} (noise.json, injection.json; "
        f"{summary['seconds']['total']:.1f} s)")
    return summary


def _jsonable(x):
    if isinstance(x, pathlib.PurePath):
        return str(x)
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
