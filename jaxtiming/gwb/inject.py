"""Inject a GW background into a pulsar's TOAs: the library side of ``jaxtiming inject``.

Plane-wave realisations are GWbkgrd's (:mod:`jaxtiming.gwb.planewave`, full source draws with
sky directions, the pulsar's direction from RAJ/DECJ and distance from PX); Gaussian ones use
:mod:`jaxtiming.gwb.fourier`.  Times are TDB seconds from the pulsar's PEPOCH (one pulsar:
its own epoch is the common epoch).
"""

from __future__ import annotations

import json
from dataclasses import replace

import jax
import numpy as np

from jaxtiming.constants import DAY_S, KPC_M
from jaxtiming.errors import JaxtimingError

__all__ = ["inject_residuals", "shifted_tim"]


def inject_residuals(psr, amplitude: float, *, spectrum="powerlaw", band=None, sources: int = 1000,
                     generator: str = "planewave", pulsar_term: bool = True, realisations: int = 1,
                     seed: int = 0, distance_kpc: float | None = None, n_freqs: int = 200):
    """GWB residuals [s] (realisations, ntoa), mean over the TOAs removed, and the configuration.

    Realisation i uses ``jax.random.fold_in(PRNGKey(seed), i)``.
    """
    from jaxtiming.gwb.fourier import simulate_fourier
    from jaxtiming.gwb.planewave import simulate_planewave
    from jaxtiming.gwb.spectra import BANDS, as_spectrum, band_from
    from jaxtiming.model.astrometry import tangent_basis

    spec = as_spectrum(spectrum)
    band = band_from(band) if band is not None else (spec.band or BANDS["normal"])
    if not amplitude > 0:
        raise JaxtimingError(f"amplitude must be positive, got {amplitude}")
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    n0, _, _ = tangent_basis(psr.params)
    if not pulsar_term:
        dist = 0.0
    elif distance_kpc is not None:
        dist = float(distance_kpc) * KPC_M
    elif psr.params.get("PX", 0.0) > 0:
        dist = KPC_M / psr.params["PX"]
    else:
        raise JaxtimingError("the pulsar term needs a distance: no positive PX in the par file; "
                             "give --distance-kpc or --no-pulsar-term")
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(seed), i))(np.arange(realisations))
    if generator == "planewave":
        f = jax.jit(jax.vmap(lambda k: simulate_planewave(k, t, np.asarray(n0), dist, spec, amplitude,
                                                          band=band, n_sources=sources,
                                                          pulsar_term=pulsar_term, fast=True)))
    elif generator == "fourier":
        f = jax.jit(jax.vmap(lambda k: simulate_fourier(k, t, np.asarray(n0)[None], spec, amplitude,
                                                        band=band, n_freqs=n_freqs,
                                                        pulsar_term=pulsar_term)))
    else:
        raise JaxtimingError(f"unknown generator {generator!r} (planewave, fourier)")
    res = np.asarray(f(keys)).reshape(realisations, -1)
    config = {"amplitude": amplitude, "spectrum": spec.name or spectrum, "band": list(band),
              "sources": sources, "generator": generator, "pulsar_term": pulsar_term,
              "realisations": realisations, "seed": seed, "distance_m": dist,
              "time_origin": "TDB PEPOCH of the par file", "pulsar": psr.name}
    return res, config


def shifted_tim(tim, residual_s):
    """A copy of ``tim`` whose arrival times are later by ``residual_s`` (what Tempo2's GWbkgrd
    plugin writes: the background added to the TOAs)."""
    from jaxtiming.simulate.schedule import normalise_mjd

    mi, mf = normalise_mjd(tim.mjd_int, np.asarray(tim.mjd_frac) + np.asarray(residual_s) / DAY_S)
    return replace(tim, mjd_int=mi, mjd_frac=mf)


def config_json(config) -> str:
    return json.dumps(config, sort_keys=True)
