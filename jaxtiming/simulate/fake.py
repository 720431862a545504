"""Fake TOAs consistent with a timing model.

A schedule of site-arrival times is moved, by a few fixed-point iterations, until the
noise-free residuals of the model are zero (≤ 1 ns; in practice ~1e-11 s), then optional
white noise is added at the σ of the par file's white-noise model (EFAC/EQUAD in both
conventions; ECORR and red noise are not drawn here: :func:`jaxtiming.noise.draw_noise`).
Host-side (it barycentres), JAX for the model.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import jax
import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.observatory import get_site
from jaxtiming.io.tim import TimFile, with_dm_measurements
from jaxtiming.noise import draw_noise, noise_from_par, noise_model_for
from jaxtiming.pulsar import load_pulsar
from jaxtiming.toas.mjd import normalise_mjd

__all__ = ["fake_toas", "make_timfile", "correlated_noise"]


def make_timfile(mjd_int, mjd_frac, *, freq_mhz, error_us, site="pks", flags=None, names=None,
                 path="fake.tim"):
    """A :class:`~jaxtiming.io.tim.TimFile` from arrays (frequencies/errors scalar or (N,))."""
    n = len(mjd_int)
    freq = np.broadcast_to(np.asarray(freq_mhz, dtype=np.float64), (n,)).copy()
    err = np.broadcast_to(np.asarray(error_us, dtype=np.float64), (n,)).copy()
    if np.any(~(err > 0)):
        raise JaxtimingError("TOA uncertainties must be positive")
    if np.any(~(freq > 0)):
        raise JaxtimingError("observing frequencies must be positive")
    code = get_site(site).code
    return TimFile(path=str(path), names=np.array(names if names is not None else ["fake"] * n),
                   freq_mhz=freq, mjd_int=np.asarray(mjd_int, dtype=np.int64),
                   mjd_frac=np.asarray(mjd_frac, dtype=np.float64), error_us=err,
                   error_us_raw=err.copy(), site=np.array([code] * n),
                   flags=tuple(dict(f) for f in flags) if flags is not None else tuple({} for _ in range(n)),
                   lineno=np.zeros(n, dtype=np.int64), file=np.array([str(path)] * n),
                   time_offset_s=np.zeros(n))


def fake_toas(par, tim, *, noise: bool = True, seed: int | None = 0, clock_dir=None,
              ephem: str | None = None, n_iter: int = 4, tol_s: float = 1e-10,
              correlated: bool = False):
    """Move the TOAs of ``tim`` (a TimFile: schedule, frequencies, errors, sites, flags) onto the
    model of ``par`` and optionally add white noise (``noise``) at the σ of the par file's
    white-noise model and (``correlated``) its ECORR, red and DM noise
    (:func:`jaxtiming.noise.noise_from_par`, drawn by :func:`jaxtiming.noise.draw_noise` from
    ``jax.random.PRNGKey(seed)``; PINT's ``make_fake_toas(add_correlated_noise=True)``).

    Returns
    -------
    tim : TimFile
        The new TOAs (site arrival times).
    max_abs_resid_s : float
        Largest noise-free residual after the iterations (before noise).

    Notes
    -----
    Each iteration computes the residuals r (nearest-integer pulse numbering, no offset) and
    shifts the arrival times by −r; since the residual depends on the arrival time only through
    slowly varying delays (dr/dt ~ v/c ~ 1e-4), each iteration shrinks the error by ~1e-4.
    Phase zero is the PEPOCH (emission time = PEPOCH has phase 0); JUMPs are applied as in the
    model, so jumped groups carry their offsets.  A wideband par file (``DMDATA 1``) and tim get
    ``-pp_dm`` = the model's DM at each TOA (DMJUMPs included), plus, with ``noise``, a white draw
    at the DMEFAC/DMEQUAD-scaled ``-pp_dme`` (PINT's ``make_fake_toas`` for wideband TOAs).
    """
    mi, mf = np.asarray(tim.mjd_int), np.asarray(tim.mjd_frac)
    worst = np.inf
    for _ in range(n_iter):
        cur = replace(tim, mjd_int=mi, mjd_frac=mf)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            psr = load_pulsar(par, cur, clock_dir=clock_dir, ephem=ephem)
        r = psr.residuals()
        worst = float(np.max(np.abs(r)))
        if worst < tol_s:
            break
        mi, mf = normalise_mjd(mi, mf - r / 86400.0)
    if worst > 1e-9:
        raise JaxtimingError(f"fake TOAs did not converge: largest residual {worst:.2e} s after {n_iter} iterations")
    dm = None
    if psr.is_wideband:         # the model's DM at the TOAs: what a noise-free DM measurement reads
        dm = np.asarray(psr.data["dm_data"]) - psr.dm_residuals()
    if noise:
        # white noise at the σ of the par file's noise model (T2EFAC/T2EQUAD/TNEF/TNEQ applied
        # by load_pulsar to psr.toas), as PINT's make_fake_toas(add_noise=True) does; the tim
        # file written keeps the raw uncertainties
        sigma_us = np.asarray(psr.toas.error_us, dtype=np.float64)
        rng = np.random.default_rng(seed)
        mi, mf = normalise_mjd(mi, mf + rng.normal(size=len(mi)) * sigma_us * 1e-6 / 86400.0)
        if correlated:
            mi, mf = normalise_mjd(mi, mf + correlated_noise(par, psr, seed) / 86400.0)
        if dm is not None:      # the DM measurements' white noise at their DMEFAC/DMEQUAD-scaled σ
            dm = dm + rng.normal(size=len(dm)) * np.asarray(psr.dm_sigma)
    out = replace(tim, mjd_int=mi, mjd_frac=mf)
    return (out if dm is None else with_dm_measurements(out, dm)), worst


def correlated_noise(par, psr, seed) -> np.ndarray:
    """One draw [s] of the par file's ECORR + red + DM noise at ``psr``'s TOAs (zeros if none)."""
    nm = noise_model_for(psr, noise_from_par(par))
    comps = [c for c in nm.components() if c != "white"]
    if not comps:
        return np.zeros(nm.ntoa)
    return np.asarray(draw_noise(jax.random.PRNGKey(0 if seed is None else seed), nm, comps)["total"])
