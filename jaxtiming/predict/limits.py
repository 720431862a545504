"""Upper limits on the background from a timing–reference comparison (the paper's Sect. 4.3)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.predict.wls import predict


def delta_exceedance_probability(mu, s, sigma_ref, sigma_fit, threshold=2.0):
    """P(Δ > threshold) for the paper's offset statistic Δ = |x_ref − x_fit|/(σ_ref + σ_fit),
    when x_ref − x_fit ~ N(mu, s²) (s the predicted spread of the fitted value, GWB + white;
    σ_fit the fit's formal error).  Gaussian: the upper limit follows without realisations."""
    c = threshold * (sigma_ref + sigma_fit)
    z = jnp.sqrt(2.0) * s
    return 0.5 * jax.scipy.special.erfc((c - mu) / z) + 0.5 * jax.scipy.special.erfc((c + mu) / z)


def delta_probability(M, sigma_s, t_s, log_amplitude, *, j, mu, sigma_ref, spectrum, band=(1e-9, 1e-7),
                      pulsar_term=True, scaled=False, n_bins=200, threshold=2.0):
    """P(Δ > threshold) at amplitude exp(log_amplitude) for parameter column ``j`` (the paper's
    VLBI-parallax statistic, :func:`delta_exceedance_probability`), with σ_T2 the formal error
    (``scaled=False``) or the formal error times sqrt(expected reduced χ²).  Traced in every
    argument but ``j``."""
    pr = predict(M, sigma_s, t_s, jnp.exp(jnp.atleast_1d(log_amplitude)), spectrum=spectrum, band=band,
                 pulsar_term=pulsar_term, n_bins=n_bins)
    s = jnp.sqrt(pr["covariance"][0, j, j])
    fe = pr["formal_error"][j] * (jnp.sqrt(pr["chi2_reduced"][0]) if scaled else 1.0)
    return delta_exceedance_probability(mu, s, sigma_ref, fe, threshold)


def upper_limit(prob, *, level=0.95, lo=1e-16, hi=1e-11, n_scan=60, tol=1e-13):
    """The first amplitude where ``prob(ln A)`` reaches ``level``: a scan of ``n_scan`` points
    in ln A over [lo, hi], then bisection to ``tol`` in ln A inside the first bracketing
    interval.  Returns None when the level is never reached on [lo, hi]."""
    x = np.linspace(math.log(lo), math.log(hi), n_scan)
    p = np.array([float(prob(v)) for v in x])
    idx = np.flatnonzero(p >= level)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(lo)
    a, b = x[i - 1], x[i]
    while b - a > tol:
        m = 0.5 * (a + b)
        a, b = (m, b) if float(prob(m)) < level else (a, m)
    return float(math.exp(0.5 * (a + b)))


def upper_limit_gradient(prob2, amplitude, theta):
    """d ln A*/dθ of the limit A* defined by prob2(ln A*, θ) = level (implicit function
    theorem: −∂P/∂θ / ∂P/∂ln A at the solution); ``theta`` any pytree of arrays."""
    la = jnp.asarray(math.log(amplitude))
    g_a, g_t = jax.grad(prob2, (0, 1))(la, theta)      # one program for both
    return jax.tree_util.tree_map(lambda g: -g / g_a, g_t)
