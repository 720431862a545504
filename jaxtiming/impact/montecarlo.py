"""The Monte-Carlo check of the impact prediction: the array sweep with one shared plane-wave
background per realisation (Tempo2's GWbkgrd, :func:`jaxtiming.montecarlo.sweep_array`; its
Hellings–Downs correlation comes from the sources, not from the prediction's formula) and the
release noise of every pulsar drawn exactly in parameter space.

Every pulsar's three fits (:data:`jaxtiming.impact.predict.FITS`) are stacked as rows of one
linear map (:func:`jaxtiming.montecarlo.build_array_kernel` with ``maps``), so each realisation's
background enters all three fits, and the noise rows are drawn from N(0, P C_n Pᵀ) of the stacked
map (exact in distribution for Gaussian noise).  The spread of a parameter is
s = sqrt(Σ δp²/R) (the offsets have mean zero: a linear map of zero-mean residuals), its standard
error s·sqrt((κ − 1)/(4R)) with κ the sample kurtosis (the plane-wave background is slightly
heavier-tailed than a Gaussian), and z = (s/σ − ratio)/(se/σ).  A correlation ρ estimated from R
realisations has standard error (1 − ρ²)/√R.
"""

from __future__ import annotations

import time

import numpy as np

from jaxtiming.constants import KPC_M
from jaxtiming.impact.predict import FITS, is_summarised
from jaxtiming.montecarlo import (
    DEFAULT_DISTANCE_KPC,
    SweepConfig,
    build_array_kernel,
    pulsar_term_distance_kpc,
    sweep_array,
)
from jaxtiming.noise import stack_dm_rows
from jaxtiming.predict import exact_covariance

__all__ = ["check_rows", "monte_carlo_check", "spread_and_error", "correlation_error"]


def check_rows(impact) -> list[int]:
    """The parameters of a pulsar that the Monte Carlo checks: all but DMX, JUMPs and Offset."""
    return [j for j, n in enumerate(impact.names) if not is_summarised(n)]


def spread_and_error(x):
    """(s, se) per column of ``x`` (R, k): s = sqrt(mean x²) and its kurtosis-aware standard error."""
    x2 = np.square(np.asarray(x, dtype=np.float64))
    m2 = np.mean(x2, axis=0)
    m4 = np.mean(x2 * x2, axis=0)
    s = np.sqrt(m2)
    kurt = m4 / np.where(m2 > 0, m2 * m2, 1.0)
    return s, s * np.sqrt(np.maximum(kurt - 1.0, 0.0) / (4.0 * x.shape[0]))


def correlation_error(rho, realisations):
    """Standard error of a sample correlation ρ from R independent pairs: (1 − ρ²)/√R."""
    return (1.0 - np.asarray(rho) ** 2) / np.sqrt(realisations)


def _sweep_member(m):
    """What the sweep builds its kernel from: a par/tim member's Pulsar, or the Feather member
    itself (its barycentric ``t_mjd``, ``direction`` and ``ntoa``)."""
    return m if getattr(m, "feather", False) else m.psr


def monte_carlo_check(members, impacts, *, spectrum, amplitudes, band, realisations: int, seed: int = 0,
                      sources: int = 1000, pulsar_term: bool = True, origin_mjd: float, progress=None,
                      common_random: bool = False):
    """Run the check.  Returns a dict: ``offsets`` {pulsar: (A, R, 3k)} for the stacked rows,
    ``rows`` {pulsar: [(fit, parameter index)]}, ``amplitudes``, ``realisations``, ``seconds``
    and the sweep's ``timing``."""
    t0 = time.perf_counter()
    maps, rows = [], {}
    pulsars = [_sweep_member(m) for m in members]
    for m, psr, imp in zip(members, pulsars, impacts):
        if imp.maps is None:
            raise ValueError(f"{imp.name}: predict with keep_maps=True for the Monte Carlo")
        js = check_rows(imp)
        P = np.vstack([imp.maps[f][js] for f in FITS])
        rows[imp.name] = [(f, j) for f in FITS for j in js]
        # a wideband pulsar's maps act on [time; DM]: the background enters through the TOA
        # columns, the noise through both (its DM measurements' white noise included)
        wideband = not getattr(m, "feather", False) and m.psr.is_wideband
        nm = stack_dm_rows(m.noise, m.psr.dm_sigma) if wideband else m.noise
        maps.append({"names": tuple(f"{imp.names[j]}:{f}" for f, j in rows[imp.name]), "P": P[:, :imp.ntoa],
                     "noise_cov": exact_covariance(P, nm, None, host=True),
                     "formal_error": np.concatenate([imp.formal_error[f][js] for f in FITS]),
                     "distance_m": KPC_M * (pulsar_term_distance_kpc(psr) or DEFAULT_DISTANCE_KPC)})
    cfg = SweepConfig(amplitudes=tuple(float(a) for a in amplitudes), realisations=int(realisations),
                      sources=int(sources), spectrum=spectrum, band=tuple(band), pulsar_term=pulsar_term,
                      seed=int(seed), common_random=bool(common_random))
    kern = build_array_kernel(pulsars, cfg, ref_mjd=origin_mjd, maps=maps)
    setup_s = time.perf_counter() - t0
    res = sweep_array(pulsars, cfg, kernel=kern, progress=progress)
    offsets = {imp.name: res["offset"][i, :, :, :len(rows[imp.name])] for i, imp in enumerate(impacts)}
    return {"offsets": offsets, "rows": rows, "amplitudes": tuple(cfg.amplitudes), "realisations": cfg.realisations,
            "sources": cfg.sources, "seed": cfg.seed, "setup_s": setup_s, "timing": res["timing"],
            "seconds": time.perf_counter() - t0}
