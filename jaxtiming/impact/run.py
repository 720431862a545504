"""``jaxtiming impact``: the whole report for a release directory.

:class:`ImpactConfig` holds the choices (validated when built) and :func:`run_impact` runs
load → exact prediction → Monte-Carlo check → tables, figures, README and summary.json.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.impact.feather import (
    add_columns,
    feather_readme_lines,
    feather_summary,
    load_feather_members,
    member_ntoa,
)
from jaxtiming.impact.montecarlo import monte_carlo_check
from jaxtiming.impact.predict import FITS, predict_array
from jaxtiming.impact.report import (
    correlation_table,
    group_rows,
    make_figures,
    mc_comparisons,
    parameter_rows,
    write_csv,
    write_readme,
    write_summary,
)
from jaxtiming.impact.understated import understated_summary
from jaxtiming.impact.vlbi import read_vlbi, vlbi_report
from jaxtiming.io.output import check_output_dir, on_disk_full, output_lock
from jaxtiming.io.par import read_par
from jaxtiming.noise import ECORR_DT_S
from jaxtiming.release import find_pairs, load_array

__all__ = ["ImpactConfig", "run_impact", "quick_pulsars"]

#: the pulsars of ``--quick``: this many, the smallest tim files of the directory
QUICK_PULSARS = 3
#: quadrature bins and Monte-Carlo realisations: the defaults, and those of ``quick``
N_BINS, QUICK_N_BINS = 100, 25
REALISATIONS, QUICK_REALISATIONS = 4000, 500


@dataclass(frozen=True)
class ImpactConfig:
    """What ``jaxtiming impact`` computes.

    ``spectrum`` any spectrum string (default the NANOGrav 15-year power law ``ng15``, whose
    amplitude and 90 % credible interval are the defaults of ``amplitude`` and
    ``amplitude_range``); ``band`` [Hz] (default Ellis et al. 2012's 1e-9–1e-7 Hz); ``n_bins``
    quadrature bins of the background's covariance (8 nodes each; default :data:`N_BINS`);
    ``realisations`` of the Monte-Carlo check at each of the three amplitudes (0: no Monte Carlo;
    default :data:`REALISATIONS`); ``sources`` plane waves per realisation (Tempo2's GWbkgrd
    default 1000); ``pulsars`` a subset.  ``quick``: the :data:`QUICK_PULSARS` pulsars with the
    smallest tim files (unless ``pulsars``), and by default :data:`QUICK_N_BINS` bins and
    :data:`QUICK_REALISATIONS` realisations.  ``vlbi``: a VLBI parallax table
    (:func:`jaxtiming.io.vlbi.read_vlbi`; the report's timing-against-VLBI section,
    :mod:`jaxtiming.impact.vlbi`; ``seed`` also seeds its draws of the expected joint limit).
    ``feather``: instead of ``array``, a directory of Feather files (or a list of
    files/directories; :mod:`jaxtiming.release.feather_members`): the files' own design matrices
    and noise dictionaries (the Monte Carlo on the files' barycentric times).  ``par_suffix``:
    which of a pulsar's several par files in ``array``
    (:func:`jaxtiming.release.load_array`).  ``ecorr_dt_s``: the ECORR epoch width [s] (default
    enterprise's and PINT's 1 s, :mod:`jaxtiming.noise.ecorr`); ``red_modes``: Fourier modes k/T of
    every pulsar's red noise (default ``None``: the noise file's own count — a Feather
    dictionary's ``PSR_red_components``, a par file's ``TNRedC`` — else 30).  ``common_random``:
    the Monte Carlo draws the same numbers at its three amplitudes (one accumulation of the
    sources serves all three; default: independent draws at each).
    """

    array: str | None = None
    noise_dir: str | None = None
    spectrum: str = "ng15"
    amplitude: float | None = None
    amplitude_range: tuple | None = None
    band: tuple = (1e-9, 1e-7)
    pulsar_term: bool = True
    n_bins: int | None = None
    realisations: int | None = None
    sources: int = 1000
    seed: int = 0
    pulsars: tuple | None = None
    ephem: str | None = None
    clock_dir: str | None = None
    quick: bool = False
    vlbi: str | None = None
    feather: object = None
    par_suffix: str | None = None
    ecorr_dt_s: float = ECORR_DT_S
    red_modes: int | None = None
    common_random: bool = False

    def __post_init__(self):
        if (self.array is None) == (self.feather is None):
            raise JaxtimingError("impact: give one of array (par/tim release) or feather (Feather files)")
        if self.par_suffix is not None and self.array is None:
            raise JaxtimingError("impact: par_suffix (--par-suffix) chooses among the par files of array")
        if self.feather is not None:
            f = self.feather
            object.__setattr__(self, "feather", str(f) if isinstance(f, (str, os.PathLike)) else
                               tuple(str(x) for x in f))
        if self.n_bins is None:
            object.__setattr__(self, "n_bins", QUICK_N_BINS if self.quick else N_BINS)
        if self.realisations is None:
            object.__setattr__(self, "realisations", QUICK_REALISATIONS if self.quick else REALISATIONS)

        try:
            spec = as_spectrum(self.spectrum)
        except ValueError as e:
            raise JaxtimingError(f"impact: {e}") from None
        if self.amplitude is None:
            if spec.amplitude is None:
                raise JaxtimingError(f"impact: spectrum {self.spectrum!r} has no amplitude of its own; give one")
            object.__setattr__(self, "amplitude", float(spec.amplitude))
        if self.amplitude_range is None:
            rng = spec.amplitude_interval
            if rng is None:
                raise JaxtimingError(f"impact: spectrum {self.spectrum!r} quotes no amplitude interval; give "
                                     "amplitude_range (lo, hi)")
            object.__setattr__(self, "amplitude_range", tuple(rng))
        object.__setattr__(self, "band", tuple(float(b) for b in self.band))
        object.__setattr__(self, "amplitude_range", tuple(float(b) for b in self.amplitude_range))
        if self.pulsars is not None:
            object.__setattr__(self, "pulsars", tuple(self.pulsars))
        if self.vlbi is not None:
            object.__setattr__(self, "vlbi", str(self.vlbi))
        lo, hi = self.amplitude_range
        if not (math.isfinite(self.amplitude) and 0 < lo <= self.amplitude <= hi and math.isfinite(hi)):
            raise JaxtimingError(f"impact: need 0 < range low <= amplitude <= range high, got {lo}, "
                                 f"{self.amplitude}, {hi}")
        if not (len(self.band) == 2 and 0 < self.band[0] < self.band[1] and all(map(math.isfinite, self.band))):
            raise JaxtimingError(f"impact: band must satisfy 0 < flo < fhi, got {self.band}")
        for name in ("n_bins", "sources"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise JaxtimingError(f"impact: {name} must be a whole number >= 1, got {v!r}")
        if isinstance(self.realisations, bool) or not isinstance(self.realisations, (int, np.integer)) \
                or self.realisations < 0 or self.realisations % 50:
            raise JaxtimingError(f"impact: realisations must be a multiple of 50 (or 0: no Monte Carlo), "
                                 f"got {self.realisations!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise JaxtimingError(f"impact: seed must be a whole number >= 0, got {self.seed!r}")
        dt = self.ecorr_dt_s
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(dt) and dt > 0):
            raise JaxtimingError(f"impact: ecorr_dt_s (--ecorr-dt) must be finite and > 0 s, got {dt!r}")
        object.__setattr__(self, "ecorr_dt_s", float(dt))
        n = self.red_modes
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1):
            raise JaxtimingError(f"impact: red_modes (--red-modes) must be a whole number >= 1, got {n!r}")
        if n is not None:
            object.__setattr__(self, "red_modes", int(n))

    @property
    def mc_amplitudes(self) -> tuple:
        lo, hi = self.amplitude_range
        return (lo, self.amplitude, hi)


def quick_pulsars(directory, n: int = QUICK_PULSARS, *, par_suffix=None) -> tuple:
    """The ``n`` pulsars of a release with the smallest tim files (the ``--quick`` subset)."""
    files = sorted(find_pairs(directory, par_suffix=par_suffix), key=lambda f: (f.tim.stat().st_size, f.stem))[:n]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # the loader reports each par file's warnings once
        return tuple(read_par(f.par).psr for f in files)


def run_impact(cfg: ImpactConfig, out, *, log=print) -> dict:
    """Run the report into directory ``out``; returns the summary dict (also ``out/summary.json``).

    The directory is checked before any compute and locked for the run
    (:mod:`jaxtiming.io.output`); every file is written whole or not at all, and a full disk is
    one line."""
    out = check_output_dir(out, option="-o")           # before any compute
    out.mkdir(parents=True, exist_ok=True)
    with output_lock(out), on_disk_full(out, "every file of the report is written whole or not at all; "
                                             "rerun when there is space"):
        return _run(cfg, out, log)


def _run(cfg, out, log):
    t_all = time.perf_counter()
    timing = {}
    vlbi_table = read_vlbi(cfg.vlbi) if cfg.vlbi is not None else None      # before any compute
    t0 = time.perf_counter()
    if cfg.feather is not None:
        members = load_feather_members(cfg, log)
    else:
        pulsars = cfg.pulsars if cfg.pulsars is not None else (
            quick_pulsars(cfg.array, par_suffix=cfg.par_suffix) if cfg.quick else None)
        members = load_array(cfg.array, noise_dir=cfg.noise_dir, ephem=cfg.ephem, clock_dir=cfg.clock_dir,
                             pulsars=pulsars, par_suffix=cfg.par_suffix, ecorr_dt_s=cfg.ecorr_dt_s,
                             red_modes=cfg.red_modes, compile_fits=True,
                             progress=lambda i, n, name: log(f"  loaded {name} ({i}/{n})"))
    timing["load_s"] = time.perf_counter() - t0
    log(f"loaded {len(members)} pulsars ({sum(member_ntoa(m) for m in members)} TOAs) in "
        f"{timing['load_s']:.1f} s")
    t0 = time.perf_counter()
    impacts, origin = predict_array(members, spectrum=cfg.spectrum, amplitude=cfg.amplitude, band=cfg.band,
                                    n_bins=cfg.n_bins, pulsar_term=cfg.pulsar_term,
                                    keep_maps=cfg.realisations > 0,
                                    progress=lambda i, n, name: log(f"  predicted {name} ({i}/{n})"))
    timing["predict_s"] = time.perf_counter() - t0
    log(f"exact prediction, {len(FITS)} fits per pulsar: {timing['predict_s']:.1f} s")
    mc = None
    if cfg.realisations:
        t0 = time.perf_counter()
        mc = monte_carlo_check(members, impacts, spectrum=cfg.spectrum, amplitudes=cfg.mc_amplitudes, band=cfg.band,
                               realisations=cfg.realisations, seed=cfg.seed, sources=cfg.sources,
                               pulsar_term=cfg.pulsar_term, origin_mjd=origin, common_random=cfg.common_random)
        timing["monte_carlo_s"] = time.perf_counter() - t0
        log(f"Monte Carlo, {cfg.realisations} realisations × {len(cfg.mc_amplitudes)} amplitudes: "
            f"{timing['monte_carlo_s']:.1f} s")
    t0 = time.perf_counter()
    rows = parameter_rows(impacts, mc)
    if cfg.feather is not None:
        add_columns(rows, members)
    groups = group_rows(impacts)
    comps, mc_summary = mc_comparisons(impacts, mc) if mc is not None else ([], None)
    corr = correlation_table(impacts, mc)
    grid = np.geomspace(1e-16, 1e-14, 41)
    figures = make_figures(out, impacts, rows, corr, amplitude=cfg.amplitude, interval=cfg.amplitude_range,
                           amplitude_grid=grid, comparisons=comps)
    write_csv(out / "parameters.csv", rows)
    write_csv(out / "groups.csv", groups)
    write_csv(out / "mc_comparisons.csv", comps)
    write_csv(out / "correlation_pairs.csv", corr["pairs"])
    vlbi, vlbi_lines = None, []
    if vlbi_table is not None:
        vlbi, vlbi_lines, vlbi_files = vlbi_report(out, impacts, vlbi_table, source=cfg.vlbi,
                                                   amplitude=cfg.amplitude, interval=cfg.amplitude_range,
                                                   seed=cfg.seed)
        figures += vlbi_files
        sens = vlbi["sensitivity"]
        log(f"VLBI parallaxes: {len(vlbi['pulsars'])} pulsar(s) matched, {len(vlbi['skipped'])} row(s) skipped"
            + (f"; joint 95 % upper limit {vlbi['joint']['upper_limit_95']:.3g}" if vlbi["joint"] else "")
            + (f"; {len(sens['pulsars'])} without a timing value, expected joint 95 % limit (median, A = 0) "
               f"{sens['joint']['at_zero']['median']:.3g}" if sens else ""))
    if cfg.feather is not None:
        vlbi_lines = feather_readme_lines(members, rows) + list(vlbi_lines)
    timing["report_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_all
    config = {**asdict(cfg), "pulsars": [m.name for m in members], "origin_mjd": origin,
              "mc_amplitudes": list(cfg.mc_amplitudes)}
    summary = {
        "config": config,
        "pulsars": {p.name: {r["parameter"]: {k: v for k, v in r.items() if k not in ("pulsar", "parameter")}
                             for r in rows if r["pulsar"] == p.name} for p in impacts},
        "groups": {p.name: {g["group"]: {k: v for k, v in g.items() if k not in ("pulsar", "group")}
                            for g in groups if g["pulsar"] == p.name} for p in impacts},
        "understated": understated_summary(rows),
        "monte_carlo": mc_summary,
        "correlations": {**corr["summary"], "predicted": corr["predicted"], "mc": corr["mc"]},
        "noise": {m.name: {"source": m.noise_source, "components": list(m.noise.components())} for m in members},
        "ephemeris": {m.name: m.psr.ephemeris_label for m in members if not getattr(m, "feather", False)},
        "warnings": {m.name: list(m.warnings) for m in members if m.warnings},
        "figures": figures,
        **({"vlbi": vlbi} if vlbi is not None else {}),
        **({"feather": feather_summary(members, rows)} if cfg.feather is not None else {}),
        "timing_s": {**timing, "per_pulsar": {
            p.name: {"load_s": m.seconds, **{f"{k}_s": v for k, v in p.seconds.items()}}
            for m, p in zip(members, impacts)}},
    }
    write_summary(out, summary)
    write_readme(out, config=config, impacts=impacts, rows=rows, groups=groups, mc_summary=mc_summary,
                 corr_summary=corr["summary"], timing=timing, figures=figures, sections=vlbi_lines,
                 ephemeris=summary["ephemeris"])
    log(f"wrote {out}/README.md, summary.json, {len(figures)} figure files, 4 CSV tables "
        f"({timing['total_s']:.1f} s)")
    return summary
