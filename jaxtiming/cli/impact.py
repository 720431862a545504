"""``jaxtiming impact``: what the measured GW background does to every parameter of a real
array — each pulsar fitted three ways (WLS, GLS with its release noise, GLS with the background
too), the exact spread of every parameter predicted, checked by Monte Carlo, written as a report
(:func:`jaxtiming.impact.run.run_impact`)."""

from __future__ import annotations

from jaxtiming.cli.common import (
    ARRAY_DIR_HELP,
    add_clock,
    add_par_suffix,
    band,
    count,
    csv_list,
    number,
    positive,
    seed,
)
from jaxtiming.errors import JaxtimingError
from jaxtiming.impact.run import (
    N_BINS,
    QUICK_N_BINS,
    QUICK_PULSARS,
    QUICK_REALISATIONS,
    REALISATIONS,
    ImpactConfig,
    run_impact,
)
from jaxtiming.noise import ECORR_DT_S

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("impact", help="what the measured GW background does to every parameter of a real array")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--array", metavar="DIR", help=f"{ARRAY_DIR_HELP} (e.g. NANOGrav_9yv1)")
    src.add_argument("--feather", nargs="+", metavar="DIR",
                     help="Feather files or directories of them (e.g. NANOGrav_15yv1_feather): the files' design "
                          "matrices and noise dictionaries; no Monte Carlo")
    p.add_argument("--noise", help="directory of PSR_noise.txt files (default: the --array directory)")
    add_par_suffix(p)
    p.add_argument("-o", "--output", default="impact", help="report directory (default ./impact)")
    p.add_argument("--spectrum", default="ng15", help="background spectrum (default ng15: A = 2.4e-15, γ = 13/3)")
    p.add_argument("--amplitude", type=positive, help="amplitude (default the spectrum's own)")
    p.add_argument("--amplitude-range", help="LO:HI amplitudes of the Monte-Carlo check and the shaded band "
                                             "(default the spectrum's quoted interval)")
    p.add_argument("--band", help="FLO:FHI [Hz] of the background (default 1e-9:1e-7, Ellis et al. 2012)")
    p.add_argument("--no-pulsar-term", action="store_true")
    p.add_argument("--n-bins", type=count, help=f"quadrature bins of the background covariance (default {N_BINS})")
    p.add_argument("--realisations", type=number(int, lambda v: v >= 0 and v % 50 == 0, "a multiple of 50 (0: none)"),
                   help=f"Monte-Carlo realisations per amplitude (default {REALISATIONS})")
    p.add_argument("--sources", type=count, default=1000, help="plane waves per realisation (default 1000)")
    p.add_argument("--pulsars", help="comma-separated subset of the pulsars")
    p.add_argument("--quick", action="store_true", help=f"the {QUICK_PULSARS} smallest pulsars, {QUICK_N_BINS} bins, "
                                                        f"{QUICK_REALISATIONS} realisations")
    p.add_argument("--vlbi", metavar="CSV",
                   help="VLBI parallaxes (psr, px_mas, px_err_plus_mas, px_err_minus_mas, ...): the timing-VLBI "
                        "comparison per pulsar and the joint limit on the background's amplitude")
    p.add_argument("--ecorr-dt", type=positive, metavar="SECONDS",
                   help=f"ECORR epoch width: a backend's TOA shares the ECORR offset of the epoch whose first TOA "
                        f"is less than SECONDS earlier; an epoch of one TOA gets none (default {ECORR_DT_S:g} s, "
                        "enterprise's and PINT's)")
    p.add_argument("--red-modes", type=count, metavar="N",
                   help="Fourier modes k/T (k = 1..N, T the pulsar's TOA span) of every pulsar's red noise "
                        "(default the noise file's own count: a Feather dictionary's PSR_red_components, a par "
                        "file's TNRedC; else 30)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--common-random", action="store_true",
                   help="the Monte Carlo draws the same numbers at its three amplitudes: one accumulation of the "
                        "sources serves all three (default: independent draws at each)")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def _amplitude_range(s):
    if s is None:
        return None
    try:
        rng = tuple(float(x) for x in s.split(":"))
    except ValueError:
        raise JaxtimingError(f"--amplitude-range must be LO:HI, got {s!r}") from None
    if len(rng) != 2:
        raise JaxtimingError(f"--amplitude-range must be LO:HI, got {s!r}")
    return rng


def run(a):
    given = {"band": band(a.band)} if a.band is not None else {}
    if a.ecorr_dt is not None:
        given["ecorr_dt_s"] = a.ecorr_dt
    if a.red_modes is not None:
        given["red_modes"] = a.red_modes
    cfg = ImpactConfig(array=a.array, noise_dir=a.noise, spectrum=a.spectrum, amplitude=a.amplitude,
                       amplitude_range=_amplitude_range(a.amplitude_range), pulsar_term=not a.no_pulsar_term,
                       n_bins=a.n_bins, realisations=a.realisations, sources=a.sources, seed=a.seed, ephem=a.ephem,
                       clock_dir=a.clock_dir, quick=a.quick, pulsars=csv_list(a.pulsars), vlbi=a.vlbi,
                       feather=None if a.feather is None else tuple(a.feather), par_suffix=a.par_suffix,
                       common_random=a.common_random, **given)
    run_impact(cfg, a.output, log=lambda m: print(m, flush=True))
