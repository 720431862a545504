"""The background at the TOAs as a quadrature basis: F diag(v) Fᵀ = C_gwb."""

from __future__ import annotations

import dataclasses
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.special

from jaxtiming.caches import BoundedCache, fingerprint
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import as_spectrum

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


def gwb_basis(t_s, *, spectrum, amplitude, band=(1e-9, 1e-7), pulsar_term=True, n_bins=200):
    """The background's covariance at the TOAs as a low-rank product: (F (N, 2J), v (2J,)) with
    C_gwb = F diag(v) Fᵀ [s²], the quadrature basis of this module (the demeaned cos/sin of
    J = 8 ``n_bins`` frequencies, variances weight · f · P(f)); host arrays.  Drawing
    F (√v ∘ z), z ~ N(0, 1), gives residuals of exactly this covariance."""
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
