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
import types

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.special

from jaxtiming.caches import BoundedCache, fingerprint

__all__ = ["gwb_basis", "gwb_basis_interpolated", "InterpolatedBasis", "gwb_frequencies", "gwb_parameter_covariance",
           "predict", "predict_from_pulsar",
           "transfer_functions",
           "delta_probability", "upper_limit", "upper_limit_gradient",
           "delta_exceedance_probability", "plot_transfer_functions"]

_NODES_X, _NODES_W = np.polynomial.legendre.leggauss(8)


_OPS = ("asarray", "concatenate", "cos", "diag", "diagonal", "exp", "eye", "linalg", "linspace", "log", "max",
        "mean", "min", "outer", "sin", "sqrt", "sum")


def _namespace(xp, solve_triangular, erfc):
    return types.SimpleNamespace(**{k: getattr(xp, k) for k in _OPS}, solve_triangular=solve_triangular, erfc=erfc)


#: the few array operations of the response and the moments, on the host (numpy/scipy) and in JAX
_HostOps = _namespace(np, scipy.linalg.solve_triangular, scipy.special.erfc)
_JaxOps = _namespace(jnp, jax.scipy.linalg.solve_triangular, jax.scipy.special.erfc)


def _ops(*xs):
    """JAX for traced inputs, else the host: the prediction of concrete inputs is a few dense
    products that numpy does without compiling an XLA program for every new (TOAs, parameters)
    shape (the paper command predicts ~80 shapes; compiling them took longer than the rest)."""
    leaves = jax.tree_util.tree_leaves(xs)
    return _JaxOps if any(isinstance(x, jax.core.Tracer) for x in leaves) else _HostOps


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


def gwb_parameter_covariance(M, sigma_s, t_s, *, spectrum, amplitude=1.0, band=(1e-9, 1e-7),
                             pulsar_term=True, n_bins=200):
    """Cov(δp) of the GWB alone [par-file units²] and the white-noise covariance (MᵀWM)⁻¹.

    ``band`` edges may be traced (differentiable), and so may ``amplitude`` and ``spectrum.alpha``.
    """
    r = _response(M, sigma_s, t_s, band, n_bins)
    v = _column_variances(r, spectrum, amplitude, pulsar_term)
    return (r["G"] * v) @ r["G"].T, r["cov"]


def gwb_basis(t_s, *, spectrum, amplitude, band=(1e-9, 1e-7), pulsar_term=True, n_bins=200):
    """The background's covariance at the TOAs as a low-rank product: (F (N, 2J), v (2J,)) with
    C_gwb = F diag(v) Fᵀ [s²], the quadrature basis of this module (the demeaned cos/sin of
    J = 8 ``n_bins`` frequencies, variances weight · f · P(f)); host arrays.  Drawing
    F (√v ∘ z), z ~ N(0, 1), gives residuals of exactly this covariance."""
    from jaxtiming.gwb.spectra import as_spectrum

    f, q, F = _host_basis(np.asarray(t_s, dtype=np.float64), float(band[0]), float(band[1]), int(n_bins))
    v = _column_variances({"f": f, "q": q}, as_spectrum(spectrum), float(amplitude), pulsar_term)
    return F, np.asarray(v)


#: Chebyshev nodes of :func:`gwb_basis_interpolated`: m = ⌈1.2 ω⌉ + 40 for ω = 2π f_max T/2 (the
#: highest quadrature frequency's phase over half the span).  Interpolating cos(ωx) at m Chebyshev
#: points errs by ~ the Chebyshev coefficients beyond m, i.e. Bessel J_m(ω), which falls
#: super-exponentially once m > ω; at these m the largest error over the 9-year release's TOAs is
#: 3e-14 (ω ≈ 91: m = ω + 20 gives 5e-5, 1.1 ω + 30 gives 2e-11, measured).
INTERP_NODES = (1.2, 40)
#: the largest interpolation error allowed (unit-amplitude sinusoids), checked on up to
#: :data:`INTERP_CHECK_TOAS` TOAs spread over the span, against the direct cos/sin
INTERP_TOL = 1e-10
INTERP_CHECK_TOAS = 256
#: eigenvalues of the background's covariance at the nodes below this fraction of the largest are
#: dropped from :meth:`InterpolatedBasis.low_rank`: they are round-off (the spectrum of a smooth
#: kernel at ~130 nodes falls below 1e-16 of its top after ~80 terms for the 9-year release)
LOW_RANK_RTOL = 1e-14


@dataclasses.dataclass(frozen=True)
class InterpolatedBasis:
    """:func:`gwb_basis` as F = L F_nodes: ``L`` (N, m) the Chebyshev interpolation matrix from m
    nodes over the TOAs' span to the TOAs (with its column means removed, so L F_nodes is the
    demeaned basis), ``F_nodes`` (m, 2J) the cos/sin at the nodes, ``v`` (2J,) [s²] the column
    variances, ``f`` (J,) [Hz], ``max_error`` the largest |L F_nodes − F| found by the check.

    Everything the prediction needs costs O(N m) instead of O(N J): P F = (P L) F_nodes
    (:meth:`project`), and the background's covariance F diag(v) Fᵀ = L K Lᵀ with K (m × m) is
    of low numerical rank (:meth:`low_rank`), so a GLS fit that holds it works with ~m columns
    instead of 2J (16 J = 1600 at the default n_bins)."""

    L: np.ndarray
    F_nodes: np.ndarray
    v: np.ndarray
    f: np.ndarray
    max_error: float

    @property
    def ntoa(self) -> int:
        return self.L.shape[0]

    def columns(self) -> np.ndarray:
        """F (N, 2J), as :func:`gwb_basis` gives it (to :data:`INTERP_TOL`)."""
        return self.L @ self.F_nodes

    def project(self, P) -> np.ndarray:
        """P F (k, 2J) for a map P (k, N)."""
        return (np.asarray(P) @ self.L) @ self.F_nodes

    def low_rank(self, rtol: float = LOW_RANK_RTOL):
        """(B (N, r), λ (r,)) with B diag(λ) Bᵀ = F diag(v) Fᵀ to round-off: the eigenvectors of
        K = F_nodes diag(v) F_nodesᵀ whose eigenvalues exceed ``rtol`` of the largest, carried to
        the TOAs by L."""
        K = (self.F_nodes * self.v) @ self.F_nodes.T
        lam, U = np.linalg.eigh(0.5 * (K + K.T))
        keep = lam > rtol * lam[-1]
        return self.L @ U[:, keep], lam[keep]


def gwb_basis_interpolated(t_s, *, spectrum, amplitude, band=(1e-9, 1e-7), pulsar_term=True,
                           n_bins=200) -> InterpolatedBasis:
    """:func:`gwb_basis` through Chebyshev interpolation (:class:`InterpolatedBasis`): the same
    quadrature frequencies and variances, its sinusoids evaluated at m nodes (:data:`INTERP_NODES`)
    and carried to the TOAs by barycentric interpolation.  Host arrays.  The interpolation is
    checked against the direct cos/sin on up to :data:`INTERP_CHECK_TOAS` TOAs; an error above
    :data:`INTERP_TOL` (which the node count rules out) raises."""
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.gwb.spectra import as_spectrum

    t = np.asarray(t_s, dtype=np.float64)
    centre, half = 0.5 * (t.max() + t.min()), 0.5 * (t.max() - t.min())
    f, q = _nodes(_HostOps, float(band[0]), float(band[1]), int(n_bins))
    omega = 2.0 * math.pi * float(f.max()) * half
    m = max(int(math.ceil(INTERP_NODES[0] * omega)) + INTERP_NODES[1], 8)
    j = np.arange(m)
    xj = np.cos(math.pi * j / (m - 1))                       # Chebyshev points of the second kind
    w = np.where(j % 2 == 0, 1.0, -1.0)
    w[[0, -1]] *= 0.5
    x = (t - centre) / half if half > 0 else np.zeros_like(t)
    diff = x[:, None] - xj[None, :]
    hit = diff == 0.0
    L = w / np.where(hit, 1.0, diff)
    L /= np.sum(L, axis=1, keepdims=True)
    rows = np.any(hit, axis=1)
    L[rows] = hit[rows]                                       # a TOA on a node takes its value
    ph = 2.0 * math.pi * (xj * half)[:, None] * f[None, :]
    F_nodes = np.concatenate([np.cos(ph), np.sin(ph)], axis=1)
    idx = np.unique(np.linspace(0, len(t) - 1, min(len(t), INTERP_CHECK_TOAS)).astype(int))
    ph = 2.0 * math.pi * (t[idx] - centre)[:, None] * f[None, :]
    err = float(np.max(np.abs(L[idx] @ F_nodes - np.concatenate([np.cos(ph), np.sin(ph)], axis=1))))
    if not err <= INTERP_TOL:
        raise JaxtimingError(f"internal: GW basis interpolation error {err:.2g} > {INTERP_TOL:g} "
                             f"({m} nodes, ω = {omega:.1f})")
    L -= np.mean(L, axis=0)                                   # the demeaned basis, as gwb_basis's
    v = _column_variances({"f": f, "q": q}, as_spectrum(spectrum), float(amplitude), pulsar_term)
    return InterpolatedBasis(L=L, F_nodes=F_nodes, v=np.asarray(v), f=np.asarray(f), max_error=err)


def _column_variances(r, spectrum, amplitude, pulsar_term):
    """Variance [s²] of each (cos, sin) column of the quadrature basis: weight · f · P(f), halved
    without the pulsar term."""
    v = r["q"] * r["f"] * spectrum.psd(r["f"], amplitude) * (1.0 if pulsar_term else 0.5)
    return jnp.concatenate([v, v])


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


def _basis(xp, t_s, flo, fhi, n_bins):
    """(f, q, F): the quadrature frequencies, their ln-f weights and the demeaned sinusoid basis
    F (N, 2J) = [cos 2πfτ, sin 2πfτ] at the TOAs (τ from the centre of the TOAs)."""
    t = xp.asarray(t_s)
    tau = t - 0.5 * (xp.max(t) + xp.min(t))
    f, q = _nodes(xp, flo, fhi, n_bins)
    ph = 2.0 * math.pi * tau[:, None] * f[None, :]
    F = xp.concatenate([xp.cos(ph), xp.sin(ph)], axis=1)
    return f, q, F - xp.mean(F, axis=0)


def _nodes(xp, flo, fhi, n_bins):
    """Quadrature frequencies f and ln-f weights q: 8 Gauss–Legendre nodes in each of ``n_bins``
    equal bins of ln f over [flo, fhi]."""
    edges = xp.linspace(xp.log(flo), xp.log(fhi), n_bins + 1)
    half = 0.5 * (edges[1:] - edges[:-1])
    mid = 0.5 * (edges[1:] + edges[:-1])
    f = xp.exp((mid[:, None] + half[:, None] * xp.asarray(_NODES_X)[None, :]).ravel())
    q = (half[:, None] * xp.asarray(_NODES_W)[None, :]).ravel()
    return f, q


def gwb_frequencies(band, n_bins: int) -> np.ndarray:
    """The frequencies [Hz] of :func:`gwb_basis`'s columns (its cos half, then the same again for
    its sin half), host array."""
    return np.asarray(_nodes(_HostOps, float(band[0]), float(band[1]), int(n_bins))[0])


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


#: host bases of recent (TOA times, band, n_bins), up to _BASES_BYTES in all: the paper command's
#: ~40 switches of a pulsar refit the same TOAs (other JUMPs, errors, fitted sets), and the
#: sinusoids are most of the cost
_BASES = BoundedCache("predict.host_bases", max_bytes=768 * 1024**2, sizeof=lambda b: b[2].nbytes)


def _host_basis(t, flo, fhi, n_bins):
    key = (fingerprint(np.asarray(t)), flo, fhi, n_bins)
    hit = _BASES.pop(key, None)
    if hit is None:
        hit = _basis(_HostOps, t, flo, fhi, n_bins)
    return _BASES.put(key, hit)         # most recent last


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
    from jaxtiming.gwb.spectra import BANDS, as_spectrum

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


def transfer_functions(M, sigma_s, t_s, freqs):
    """Response of the linearised fit to a unit-amplitude sinusoid of each frequency [Hz].

    Returns ``response`` (F, npar) = |G_j(f)|²/σ_j² with G = P e^{2πift} (the sinusoid's
    absorption by parameter j in units of its formal error) and ``absorbed`` (F,) =
    ‖M P e‖²_W / ‖e‖²_W, the fraction of the sinusoid's (weighted) power the fit removes.
    The picture behind the paper's spectral-leakage argument (its Sect. 4.1).
    """
    t = jnp.asarray(t_s)
    tau = t - 0.5 * (jnp.max(t) + jnp.min(t))
    P, cov = _weighted_fit(M, sigma_s)
    e = jnp.exp(2j * math.pi * tau[:, None] * jnp.asarray(freqs)[None, :])        # (N, F)
    G = P.astype(e.dtype) @ e                                                    # (npar, F)
    w = 1.0 / sigma_s**2
    fitted = M.astype(e.dtype) @ G
    absorbed = jnp.sum(w[:, None] * jnp.abs(fitted) ** 2, 0) / jnp.sum(w[:, None] * jnp.abs(e) ** 2, 0)
    return {"response": (jnp.abs(G) ** 2 / jnp.diag(cov)[:, None]).T, "absorbed": absorbed}


def delta_exceedance_probability(mu, s, sigma_ref, sigma_fit, threshold=2.0):
    """P(Δ > threshold) for the paper's offset statistic Δ = |x_ref − x_fit|/(σ_ref + σ_fit),
    when x_ref − x_fit ~ N(mu, s²) (s the predicted spread of the fitted value, GWB + white;
    σ_fit the fit's formal error).  Gaussian: the upper limit follows without realisations."""
    c = threshold * (sigma_ref + sigma_fit)
    z = jnp.sqrt(2.0) * s
    return 0.5 * jax.scipy.special.erfc((c - mu) / z) + 0.5 * jax.scipy.special.erfc((c + mu) / z)


def plot_transfer_functions(freqs, tf, names, *, path=None, band=None, span_s=None, pb_days=None,
                            params=("F0", "F1", "PX", "PMRA", "PMDEC", "PB")):
    """Figure of :func:`transfer_functions` over ``freqs`` with the band edges, 1/T, 1/yr, 2/yr and
    1/PB marked (matplotlib, Agg).  Returns the figure; saved to ``path`` when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxtiming.constants import DAY_S, YEAR_S

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    resp = np.asarray(tf["response"])
    for k in params:
        if k in names:
            a1.loglog(freqs, resp[:, names.index(k)], label=k)
    a2.semilogx(freqs, np.asarray(tf["absorbed"]), color="k")
    marks = {"1/yr": 1 / YEAR_S, "2/yr": 2 / YEAR_S}
    if span_s:
        marks["1/T"] = 1 / span_s
    if pb_days:
        marks["1/PB"] = 1 / (pb_days * DAY_S)
    for ax in (a1, a2):
        for lab, f in marks.items():
            ax.axvline(f, ls=":", color="grey")
            ax.text(f, ax.get_ylim()[1], lab, fontsize=7, rotation=90, va="top")
        for f in band or ():
            ax.axvline(f, ls="--", color="r", lw=0.8)
    a1.set_ylabel("|G_j(f)|² / σ_j²  (unit sinusoid)")
    a1.legend(fontsize=7)
    a2.set_ylabel("fraction of power absorbed")
    a2.set_xlabel("frequency [Hz]")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig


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
