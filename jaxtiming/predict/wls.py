"""Exact Gaussian prediction of GWB-induced parameter corruption, differentiable in its inputs.

For the linearised fit δp = P r, a Gaussian background with covariance C gives
Cov(δp) = P C Pᵀ exactly, and white noise adds (MᵀWM)⁻¹.  C is the covariance of the residuals
(mean over the TOAs removed) for the one-sided PSD P(f) = h_c(f)²/(12π²f³) over the band:
C(t, t') = ∫ P(f) cos 2πf(t − t') df, integrated by Gauss–Legendre quadrature in ln f over
log-spaced bins (``n_bins`` × ``n_nodes`` frequencies: every node is one sinusoid pair of
variance w·P, so C is a sum of rank-2 terms and P C Pᵀ = G diag(v) Gᵀ with G = P F).  With the
pulsar term the autocorrelation is 1, without it ½ (as the generators).

Everything is a pure JAX function of (amplitudes, spectral index, band edges, TOA
uncertainties), so ``jax.grad``/``jax.jacfwd`` give the derivatives of every error ratio.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.caches import BoundedCache, fingerprint
from jaxtiming.gwb.spectra import BANDS, as_spectrum
from jaxtiming.predict.basis import _basis, _column_variances, _host_basis, _HostOps, _JaxOps, _ops

__all__ = ["predict", "predict_from_pulsar"]


def _qr_fit(M, sigma_s, xp=_JaxOps):
    """(Q, R⁻¹, d): QR factorisation of the whitened, column-normalised design matrix
    W^½M/d = QR (normal equations would square its condition number)."""
    A = M / sigma_s[:, None]
    d = xp.sqrt(xp.sum(A * A, axis=0))
    Q, R = xp.linalg.qr(A / d)
    return Q, xp.solve_triangular(R, xp.eye(R.shape[0]), lower=False), d


def _weighted_fit(M, sigma_s, xp=_JaxOps):
    """(P, cov) of the WLS fit from :func:`_qr_fit`; differentiable in σ."""
    Q, Rinv, d = _qr_fit(M, sigma_s, xp)
    P = (Rinv @ Q.T) / d[:, None] / sigma_s[None, :]
    return P, (Rinv @ Rinv.T) / xp.outer(d, d)


def _response(M, sigma_s, t_s, band, n_bins):
    """What the prediction needs of the fit, for any spectrum over ``band``: the quadrature
    frequencies f and weights q (ln-f measure), G = P F (npar, 2J), the whitened post-fit norm
    of every column of F (2J,), the formal covariance and the degrees of freedom.  Traced
    inputs: one compiled program per shape (run eagerly, its ~25 operations would each compile
    for every new shape); concrete inputs: on the host (:func:`_ops`), the basis F of a TOA set
    and band computed once (:func:`_host_basis`)."""
    if _ops(M, sigma_s, t_s, band) is _HostOps:
        f, q, F = _host_basis(np.asarray(t_s, dtype=np.float64), float(band[0]), float(band[1]), n_bins)
        r = {"f": f, "q": q, **_host_fit_response(np.asarray(M, dtype=np.float64),
                                                  np.asarray(sigma_s, dtype=np.float64), F)}
    else:
        r = _response_jit(jnp.asarray(M), jnp.asarray(sigma_s), jnp.asarray(t_s),
                          jnp.asarray(band[0], dtype=jnp.float64), jnp.asarray(band[1], dtype=jnp.float64), n_bins)
    return {**r, "dof": M.shape[0] - M.shape[1]}


def _fit_response(xp, M, sigma_s, F):
    """G = P F, the whitened post-fit norm |W^½(I − MP)F_j|² of every column and the formal
    covariance (traced inputs: explicit and differentiable)."""
    P, cov = _weighted_fit(M, sigma_s, xp)
    G = P @ F
    post = (F - M @ G) / sigma_s[:, None]
    return {"G": G, "post2": xp.sum(post * post, axis=0), "cov": cov}


#: host post-fit norms: columns whose post-fit norm is below this fraction of their norm are
#: recomputed explicitly (the identity's relative error is ε/fraction, the explicit one's ~ε/√fraction)
_ABSORBED = 1e-8


def _host_fit_response(M, sigma_s, F):
    """:func:`_fit_response` on the host: with the QR
    factorisation W^½M/d = QR, |W^½(I − MP)F_j|² = |W^½F_j|² − |Qᵀ W^½F_j|², one (npar, N, 2J)
    product instead of three passes over F (~25× faster); columns the fit absorbs to within
    :data:`_ABSORBED` of their norm (frequencies far below 1/T) are recomputed explicitly."""
    Q, Rinv, d = _qr_fit(M, sigma_s, _HostOps)
    Z = (Q / sigma_s[:, None]).T @ F
    G = (Rinv @ Z) / d[:, None]
    norm2 = np.einsum("ij,ij,i->j", F, F, sigma_s**-2.0)
    post2 = norm2 - np.sum(Z * Z, axis=0)
    bad = np.flatnonzero(post2 < _ABSORBED * norm2)
    if bad.size:
        post = (F[:, bad] - M @ G[:, bad]) / sigma_s[:, None]
        post2[bad] = np.sum(post * post, axis=0)
    return {"G": G, "post2": post2, "cov": (Rinv @ Rinv.T) / np.outer(d, d)}


@functools.partial(jax.jit, static_argnames=("n_bins",))
def _response_jit(M, sigma_s, t_s, flo, fhi, n_bins):
    f, q, F = _basis(_JaxOps, t_s, flo, fhi, n_bins)
    return {"f": f, "q": q, **_fit_response(_JaxOps, M, sigma_s, F)}


def _predict_from_response(r, amplitudes, spectrum, pulsar_term, white):
    v = _column_variances(r, spectrum, 1.0, pulsar_term)
    if _ops(r["G"], v, amplitudes) is _HostOps:
        return _moments_body(_HostOps, r["G"], r["post2"], r["cov"], float(r["dof"]), np.asarray(v),
                             np.atleast_1d(np.asarray(amplitudes, dtype=np.float64)), white)
    return _moments(r["G"], r["post2"], r["cov"], float(r["dof"]), v,
                    jnp.atleast_1d(jnp.asarray(amplitudes, dtype=jnp.float64)), white)


def _moments_body(xp, G, post2, cov, dof, v, A, white):
    """The predicted moments from a response and the spectrum's per-column variances ``v``."""
    C1 = (G * v) @ G.T
    # expected post-fit χ² of the GWB part: Σ_columns v·|W^½(I − MP)F|²
    chi2_gw = xp.sum(post2 * v)
    fe = xp.sqrt(xp.diag(cov))
    g2 = A[:, None] ** 2 * xp.diag(C1)[None, :]
    s2 = g2 + (fe**2 if white else 0.0)
    tot = A[:, None, None] ** 2 * C1[None] + (cov[None] if white else 0.0)
    sd = xp.sqrt(xp.diagonal(tot, axis1=1, axis2=2))
    chi2r = (A**2 * chi2_gw + (dof if white else 0.0)) / dof
    return {"formal_error": fe, "gwb_std": xp.sqrt(g2), "ratio": xp.sqrt(s2) / fe,
            "covariance": tot, "correlation": tot / (sd[:, :, None] * sd[:, None, :]),
            "chi2_reduced": chi2r,
            "p_outside_2sigma": xp.erfc(2.0 * fe / (math.sqrt(2.0) * xp.sqrt(s2)))}


_moments = jax.jit(functools.partial(_moments_body, _JaxOps), static_argnames=("white",))


def predict(M, sigma_s, t_s, amplitudes, *, spectrum, band=(1e-9, 1e-7), pulsar_term=True,
            white=True, n_bins=200):
    """Expected GWB-induced standard deviations and error ratios at every amplitude.

    Returns a dict of JAX arrays: ``formal_error`` (npar,), ``gwb_std`` (A, npar), ``ratio``
    (A, npar) = sqrt(formal² + gwb²)/formal (white) or gwb/formal, ``covariance`` (A, npar,
    npar) of the fitted offsets (GWB + white), ``correlation``, ``chi2_reduced`` (A,) expected
    post-fit reduced χ² (the paper's EFAC claim) and ``p_outside_2sigma`` (A, npar), the Gaussian
    probability that a fitted value lies outside its formal 2σ (the detection curve).
    """
    return _predict_from_response(_response(M, sigma_s, t_s, band, n_bins), amplitudes, spectrum,
                                  pulsar_term, white)


#: responses of recent (pulsar, design matrix, band, n_bins): the spectrum, amplitudes, pulsar
#: term and white noise change only the weights, so a pulsar's later predictions over the same
#: band skip the basis and the fit (the paper command predicts ~10 spectra/switches a pulsar)
_RESPONSES = BoundedCache("predict.responses", max_items=8)


def _cached_response(psr, M, t, band, n_bins):
    try:
        edges = tuple(float(b) for b in band)
        key = (psr.toa_key, fingerprint(np.asarray(M)), fingerprint(np.asarray(t)), edges, int(n_bins))
    except (TypeError, jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return None                      # traced inputs: no caching
    hit = _RESPONSES.get(key)
    if hit is not None:
        return hit
    return _RESPONSES.put(key, _response(jnp.asarray(M), psr.sigma_s, t, band, n_bins))


def predict_from_pulsar(psr, amplitudes, *, spectrum="powerlaw", band=None, pulsar_term=True,
                        white=True, n_bins=200, alpha=None, M=None):
    """:func:`predict` for a :class:`~jaxtiming.pulsar.Pulsar` (TDB seconds from PEPOCH).
    ``M``: its design matrix, when already at hand (computing it is the slow part).  With
    ``M`` given and a concrete band, the fit's response is cached per (pulsar, M, band), so
    further spectra, amplitudes and switches of the same pulsar cost a few small products."""
    spec = as_spectrum(spectrum)
    if alpha is not None:
        spec = dataclasses.replace(spec, alpha=alpha)
    band = tuple(band) if band is not None else (spec.band or BANDS["normal"])
    t = psr.data["dt_hi"] + psr.data["dt_lo"]
    r = None
    if M is not None and not isinstance(M, jax.core.Tracer):
        r = _cached_response(psr, M, t, band, n_bins)
    if r is None:
        M = psr.design_matrix() if M is None else M
        r = _response(jnp.asarray(M), psr.sigma_s, t, band, n_bins)
    return _predict_from_response(r, amplitudes, spec, pulsar_term, white)


