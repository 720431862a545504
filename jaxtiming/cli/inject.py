"""``jaxtiming inject``: a GW background added to one pulsar's TOAs (tim files, one per
realisation) or its residuals alone (``.npz``); with ``--array DIR`` (par/tim) or ``--feather
DIR|FILES`` a simulated release (one shared background, each pulsar's release noise, an
enterprise noise dictionary), written per pulsar and realisation as par + tim files or, with
``--format feather``, as Feather files (:mod:`jaxtiming.release.inject`)."""

from __future__ import annotations

import numpy as np

from jaxtiming.cli.common import (
    ARRAY_DIR_HELP,
    BUILTIN_HELP,
    add_clock,
    add_par_suffix,
    band,
    count,
    csv_list,
    output_file,
    positive,
    seed,
)
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.io.tim import write_tim
from jaxtiming.montecarlo import config_json, inject_residuals, shifted_tim
from jaxtiming.release import FORMATS, InjectArrayConfig, inject_release
from jaxtiming.simulate import load_target

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("inject", help="add a GW background to the TOAs (.tim) or write its residuals (.npz); "
                                      "--array: a simulated release (par + tim per pulsar, enterprise noise JSON)")
    p.add_argument("--pulsar", help=BUILTIN_HELP)
    p.add_argument("--par")
    p.add_argument("--tim")
    p.add_argument("--array", metavar="DIR",
                   help=f"every par/tim pair of {ARRAY_DIR_HELP}: one shared background per realisation plus "
                        "each pulsar's release noise, written to -o OUTDIR (real_NNNN/PSR.par, PSR.tim, "
                        "noise.json, injection.json)")
    p.add_argument("--feather", nargs="+", metavar="DIR",
                   help="a Feather release (files or directories of them, e.g. NANOGrav_15yv1_feather): as --array, "
                        "each pulsar with its file's noise dictionary; needs --format feather")
    p.add_argument("--format", choices=FORMATS, default="partim",
                   help="with --array/--feather: real_NNNN/PSR.par + PSR.tim (partim, default; --array only) or "
                        "real_NNNN/PSR.feather (discovery's layout: the injection added to the residuals column)")
    p.add_argument("--noise", metavar="DIR", help="with --array: the PSR_noise.txt files (default: DIR itself)")
    p.add_argument("--no-noise", action="store_true", help="with --array/--feather: inject the background only")
    p.add_argument("--pulsars", help="with --array/--feather: comma-separated subset of the pulsars")
    add_par_suffix(p)
    p.add_argument("--amplitude", type=positive, help="A of h_c at f = 1/yr (default: the spectrum's own, "
                                                      "e.g. ng15's 2.4e-15)")
    p.add_argument("--spectrum", default=None,
                   help="powerlaw | red:GAMMA | ng15 | broken:MODEL | ultralow (default powerlaw; ng15 with --array)")
    p.add_argument("--band", help="FLO:FHI [Hz] (default: the spectrum's band, else 1e-9:1e-7)")
    p.add_argument("--sources", type=count, default=1000)
    p.add_argument("--generator", default="planewave", choices=["planewave", "fourier"])
    p.add_argument("--no-pulsar-term", action="store_true")
    p.add_argument("--distance-kpc", type=positive, help="pulsar distance (default 1/PX)")
    p.add_argument("--realisations", type=count, default=1)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("-o", "--output", required=True, help="OUT.tim | OUT.npz; with --array a new or empty directory")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def run(a):
    if a.array is not None or a.feather is not None:
        return _run_array(a)
    if a.par_suffix is not None:
        raise JaxtimingError("--par-suffix applies to --array only")
    if not (a.pulsar or (a.par and a.tim)):
        raise JaxtimingError("inject needs --pulsar NAME or --par and --tim (one pulsar), or --array DIR / "
                             "--feather DIR (a release)")
    for opt, v in (("--noise", a.noise), ("--no-noise", a.no_noise or None), ("--pulsars", a.pulsars),
                   ("--format", None if a.format == "partim" else a.format)):
        if v is not None:
            raise JaxtimingError(f"{opt} applies to --array/--feather only")
    out = output_file(a.output, ".tim", ".npz")
    spectrum = a.spectrum or "powerlaw"
    amplitude = a.amplitude if a.amplitude is not None else as_spectrum(spectrum).amplitude
    if amplitude is None:
        raise JaxtimingError(f"--spectrum {spectrum} quotes no amplitude; give --amplitude")
    psr, _ = load_target(a.pulsar, a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem)
    res, cfg = inject_residuals(psr, amplitude, spectrum=spectrum, band=band(a.band), sources=a.sources,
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


def _run_array(a):
    """``inject --array DIR | --feather DIR [--format feather] -o OUTDIR``: a simulated release."""
    for opt, v in (("--pulsar", a.pulsar), ("--par", a.par), ("--tim", a.tim)):
        if v is not None:
            raise JaxtimingError(f"give either --array DIR / --feather DIR or --par/--tim, not both ({opt})")
    if a.array is not None and a.feather is not None:
        raise JaxtimingError("give either --array DIR (par/tim) or --feather DIR (Feather), not both")
    if a.generator != "planewave":
        raise JaxtimingError("--array uses the plane-wave generator (one shared source set per realisation)")
    cfg = InjectArrayConfig(array=a.array, feather=None if a.feather is None else tuple(a.feather), format=a.format,
                            noise_dir=a.noise, realisations=a.realisations, seed=a.seed,
                            amplitude=a.amplitude, spectrum=a.spectrum or "ng15", band=band(a.band),
                            sources=a.sources, pulsar_term=not a.no_pulsar_term, distance_kpc=a.distance_kpc,
                            noise=not a.no_noise, ephem=a.ephem, clock_dir=a.clock_dir, pulsars=csv_list(a.pulsars),
                            par_suffix=a.par_suffix)
    inject_release(cfg, a.output, log=lambda m: print(m, flush=True))
