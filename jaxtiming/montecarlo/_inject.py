"""Inject a GW background into a pulsar's TOAs: the library side of ``jaxtiming inject``.

The residuals are exactly those :func:`~jaxtiming.montecarlo.sweep` injects, drawn with the same
random-number convention (:func:`~jaxtiming.montecarlo._sweep.draw_inputs`: a PCG64 stream per
(seed, amplitude index, block of :data:`RNG_BLOCK` realisations)), so ``inject --seed S``
realisation i is the background of ``sweep --seed S`` realisation i at the first amplitude (at
every amplitude with ``common_random``).  Plane-wave realisations are GWbkgrd's reduced to the
pulsar (:func:`~jaxtiming.montecarlo._kernel.source_sinusoids`); Gaussian ones are the Fourier
generator's (:func:`~jaxtiming.gwb.fourier.fourier_basis` on the sweep's frequency grid).
Times are TDB seconds from the centre of the TOAs (the sweep kernels' τ); the mean over the TOAs
is removed.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.constants import DAY_S
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.fourier import fourier_basis, fourier_grid
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.montecarlo._kernel import N_UNIFORM, direct_residuals, source_sinusoids
from jaxtiming.montecarlo._sweep import RNG_BLOCK, SweepConfig, _pulsar_distance_m, draw_gaussian_inputs, draw_inputs
from jaxtiming.toas.mjd import normalise_mjd

__all__ = ["inject_residuals", "shifted_tim", "config_json"]


def _blocks(realisations: int):
    return range(-(-realisations // RNG_BLOCK))


def inject_residuals(psr, amplitude: float, *, spectrum="powerlaw", band=None, sources: int = 1000,
                     generator: str = "planewave", pulsar_term: bool = True, realisations: int = 1,
                     seed: int = 0, distance_kpc: float | None = None, n_freqs: int = 200,
                     amplitude_index: int = 0):
    """GWB residuals [s] (realisations, ntoa), mean over the TOAs removed, and the configuration.

    ``amplitude_index`` picks the random stream of that amplitude of a sweep grid (0: the first;
    a sweep with ``common_random`` uses 0 at every amplitude).
    """
    cfg = SweepConfig(amplitudes=(float(amplitude),), realisations=int(realisations), sources=int(sources),
                      spectrum=spectrum, band=band, generator=generator, pulsar_term=pulsar_term, seed=int(seed),
                      distance_kpc=distance_kpc, n_freqs=int(n_freqs)).resolved()
    dist = _pulsar_distance_m(psr, cfg)
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"], dtype=np.float64)
    tau = t - 0.5 * (t.max() + t.min())
    spec = as_spectrum(cfg.spectrum)
    R, n = cfg.realisations, cfg.realisations
    if cfg.generator == "planewave":
        K = cfg.sources
        u = np.empty((RNG_BLOCK * len(_blocks(R)), N_UNIFORM, K))
        g = np.empty((u.shape[0], K))
        for b in _blocks(R):
            sl = slice(b * RNG_BLOCK, (b + 1) * RNG_BLOCK)
            draw_inputs(cfg.seed, amplitude_index, b, K, 1, 2,
                        out=(u[sl], g[sl], np.empty((RNG_BLOCK, 1)), np.empty((RNG_BLOCK, 2))))
        kern = SimpleNamespace(tau=jnp.asarray(tau))

        @jax.jit
        def run(u, g):
            amp, w, psi = source_sinusoids(u, g, cfg.amplitudes[0], band=cfg.band, spectrum=spec.shape(),
                                           dist_m=dist, pulsar_term=cfg.pulsar_term, n_sources=K)
            return direct_residuals(kern, amp, w, psi)

        res = np.asarray(run(jnp.asarray(u[:n]), jnp.asarray(g[:n])))
    else:
        grid = fourier_grid(cfg.band, spec, cfg.n_freqs)
        F = np.asarray(fourier_basis(tau, grid.f_fixed))
        F = F - F.mean(axis=0)
        sd = np.repeat(np.sqrt(grid.var_fixed), 2) * (1.0 if cfg.pulsar_term else math.sqrt(0.5))
        xi = np.empty((RNG_BLOCK * len(_blocks(R)), F.shape[1]))
        for b in _blocks(R):
            sl = slice(b * RNG_BLOCK, (b + 1) * RNG_BLOCK)
            draw_gaussian_inputs(cfg.seed, amplitude_index, b, F.shape[1], 1, 2,
                                 out=(xi[sl], np.empty((RNG_BLOCK, 1)), np.empty((RNG_BLOCK, 2))))
        res = (cfg.amplitudes[0] * sd * xi[:n]) @ F.T
    if not np.all(np.isfinite(res)):
        raise JaxtimingError(f"{psr.name}: the injected residuals overflowed at amplitude {amplitude:g} "
                             "(not finite); use a physical amplitude")
    config = {"amplitude": float(amplitude), "spectrum": spec.name or str(spectrum), "band": list(cfg.band),
              "sources": cfg.sources, "generator": cfg.generator, "pulsar_term": cfg.pulsar_term,
              "realisations": R, "seed": cfg.seed, "amplitude_index": int(amplitude_index), "distance_m": dist,
              "rng": "sweep convention: PCG64(SeedSequence(seed, spawn_key=(amplitude_index, block)))",
              "time_origin": "TDB, centre of the TOAs", "pulsar": psr.name}
    return res, config


def shifted_tim(tim, residual_s):
    """A copy of ``tim`` whose arrival times are later by ``residual_s`` (what Tempo2's GWbkgrd
    plugin writes: the background added to the TOAs)."""
    mi, mf = normalise_mjd(tim.mjd_int, np.asarray(tim.mjd_frac) + np.asarray(residual_s) / DAY_S)
    return replace(tim, mjd_int=mi, mjd_frac=mf)


def config_json(config) -> str:
    return json.dumps(config, sort_keys=True)
