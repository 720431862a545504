"""A Monte Carlo of the exact prediction: Gaussian noise and background drawn at the TOAs and fitted by
fixed factors (the check of :func:`jaxtiming.predict.predict_fit`)."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.fourier import simulate_fourier
from jaxtiming.noise import inject_noise
from jaxtiming.predict import GWBTruth


def mc_ratio_error(ratio, realisations):
    """Monte-Carlo standard error of a ratio estimated as sqrt(Σ δp²/R)/σ from R independent
    zero-mean Gaussian draws: R s²/s_true² ~ χ²_R, so var(s²)/s_true⁴ = 2/R and, to first
    order, the relative error of s is 1/sqrt(2R)."""
    return np.asarray(ratio) / np.sqrt(2.0 * realisations)


def gaussian_monte_carlo(key, noise, gwb: GWBTruth | None, factors, *, realisations, chunk=250, generator="direct"):
    """Draw ``realisations`` residual vectors (the noise model's white + ECORR + GPs by
    :func:`jaxtiming.noise.inject_noise`, plus the background: ``generator="direct"`` F_g (√v ∘ z),
    exactly the covariance of the prediction; ``"fourier"`` the library's generator
    :func:`jaxtiming.gwb.fourier.simulate_fourier` (``sampling="fixed"``, ``n_bins`` bins over the
    same band: exactly Gaussian, its own one-point-per-bin quadrature of the same integral), fit each with
    every factor of ``factors`` (a dict name → factor with ``.P``), and return for each name the
    sample spread sqrt(Σ δp²/R) (the offsets have mean zero exactly: a linear map of zero-mean
    noise) and the sample mean, plus the seconds taken."""
    if generator not in ("direct", "fourier"):
        raise JaxtimingError(f"generator must be 'direct' or 'fourier', got {generator!r}")
    if gwb is not None and generator == "fourier":
        t_gw = jnp.asarray(gwb.t_s)
        fourier_draw = jax.jit(jax.vmap(lambda k: simulate_fourier(
            k, t_gw, None, gwb.spectrum, gwb.amplitude, band=gwb.band, n_freqs=gwb.n_bins,
            pulsar_term=gwb.pulsar_term, sampling="fixed")))
    t0 = time.perf_counter()
    Ps = {k: np.asarray(f.P) for k, f in factors.items()}
    s2 = {k: np.zeros(P.shape[0]) for k, P in Ps.items()}
    s1 = {k: np.zeros(P.shape[0]) for k, P in Ps.items()}
    kn, kg = jax.random.split(key)
    done = 0
    while done < realisations:
        n = min(chunk, realisations - done)
        r = np.asarray(inject_noise(jax.random.fold_in(kn, done), noise, n)["total"])
        if gwb is not None and generator == "direct":
            z = np.asarray(jax.random.normal(jax.random.fold_in(kg, done), (n, len(gwb.v))))
            r = r + (z * np.sqrt(gwb.v)) @ gwb.F.T
        elif gwb is not None:
            r = r + np.asarray(fourier_draw(jax.vmap(lambda i: jax.random.fold_in(kg, done + i))(jnp.arange(n))))
        for k, P in Ps.items():
            dp = r @ P.T
            s2[k] += np.sum(dp * dp, axis=0)
            s1[k] += np.sum(dp, axis=0)
        done += n
    return ({k: {"std": np.sqrt(s2[k] / realisations), "mean": s1[k] / realisations} for k in Ps},
            time.perf_counter() - t0)
