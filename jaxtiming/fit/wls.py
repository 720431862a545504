"""Weighted least squares: factor once, apply to a batch of residual vectors.

With whitened, column-normalised A = W^½ M D⁻¹ (D the column norms) and its SVD
A = U S Vᵀ, the WLS solution of r ≈ M Δp is Δp = D⁻¹ V S⁻¹ Uᵀ W^½ r = P r, and the
parameter covariance (MᵀWM)⁻¹ = D⁻¹ V S⁻² Vᵀ D⁻¹.  ``P`` is computed once per pulsar;
a batch of residual vectors (…, N) is fitted by one matrix product.
Transforms: :func:`wls_factor` and :func:`wls_apply` are pure JAX (jit, vmap safe).
The degeneracy check and JUMP bookkeeping are host-side.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import DegenerateFitError
from jaxtiming.fit._ops import _HOST, _JAX, _Factor

__all__ = ["WLS", "wls_factor", "wls_factor_svd", "wls_factor_host", "wls_solve_host", "wls_apply",
           "check_degeneracy", "degeneracy_from_svd", "DEGENERACY_THRESHOLD", "formal_errors"]

#: A fit is degenerate when σ_min/σ_max of the normalised design matrix is below this.
DEGENERACY_THRESHOLD = 1e-12


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class WLS(_Factor):
    """A factored weighted least-squares problem.

    Attributes
    ----------
    P : (npar, N) maps residuals [s] to fitted offsets Δp (par-file units).
    cov : (npar, npar) unscaled parameter covariance (MᵀWM)⁻¹.
    M : (N, npar) the design matrix.
    weights : (N,) 1/σ² [1/s²].
    """

    P: jax.Array
    cov: jax.Array
    M: jax.Array
    weights: jax.Array


@jax.jit
def wls_factor(M, sigma_s) -> WLS:
    """Factor the WLS problem for design matrix ``M`` (N, npar) and TOA errors ``sigma_s`` (N,) [s]."""
    return wls_factor_svd(M, sigma_s)[0]


def wls_factor_host(M, sigma_s) -> WLS:
    """:func:`wls_factor` in numpy (the same body, LAPACK's SVD; numpy arrays in the WLS)."""
    return _wls_svd(_HOST, np.asarray(M, dtype=np.float64), np.asarray(sigma_s, dtype=np.float64))[0]


def wls_factor_svd(M, sigma_s):
    """:func:`wls_factor` and the pieces of its SVD that :func:`degeneracy_from_svd` needs:
    ``(WLS, column norms of W^½M, singular values of the normalised matrix, its last right
    singular vector)``.  A TOA with σ = ∞ has weight 0: its row of W^½M is zero and it takes no
    part in the fit (how padded TOAs are left out).  Pure JAX (jit, vmap safe)."""
    return _wls_svd(_JAX, M, sigma_s)


def _wls_svd(ops, M, sigma_s):
    xp = ops.xp
    w_half = 1.0 / sigma_s
    A = M * w_half[:, None]
    raw = xp.sqrt(xp.sum(A * A, axis=0))
    norms = xp.where(raw > 0, raw, 1.0)
    U, S, Vt = xp.linalg.svd(A / norms, full_matrices=False)
    Vs = Vt.T / S                                   # V S⁻¹
    P = (Vs @ U.T) * w_half[None, :] / norms[:, None]
    cov = (Vs @ Vs.T) / xp.outer(norms, norms)
    return WLS(P=P, cov=cov, M=M, weights=w_half**2), raw, S, Vt[-1]


def wls_solve_host(M, sigma_s, r) -> dict:
    """:func:`wls_factor_host` + :func:`wls_apply` + :func:`formal_errors` in numpy, for one
    host-side fit of one pulsar: no XLA program to compile for its (N, npar) shape, and no
    (npar, N) factor either (a Householder QR of the weighted, normalised design matrix with the
    residuals beside it, then the SVD of its R: the same singular values and solution).  Returns
    ``dp``, ``post``, ``chi2``, ``err`` (unscaled), ``err_scaled``, ``cov``, and ``norms``, ``S``,
    ``v_last`` for :func:`degeneracy_from_svd`."""
    M = np.asarray(M, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    w_half = 1.0 / np.asarray(sigma_s, dtype=np.float64)
    A = M * w_half[:, None]
    raw = np.sqrt(np.sum(A * A, axis=0))
    norms = np.where(raw > 0, raw, 1.0)
    # the SVD of W^½M/norms is that of R in its QR; the R of [W^½M/norms | W^½r] carries Qᵀ W^½r
    # in its last column, so neither Q nor U (N × npar each) is formed: ~⅓ of the thin SVD's work
    npar = M.shape[1]
    R = np.linalg.qr(np.column_stack([A / norms, r * w_half]), mode="r")
    Ur, S, Vt = np.linalg.svd(R[:npar, :npar])
    Vs = Vt.T / S                                   # V S⁻¹
    dp = (Vs @ (Ur.T @ R[:npar, npar])) / norms
    cov = (Vs @ Vs.T) / np.outer(norms, norms)
    post = r - M @ dp
    chi2 = float(np.sum(post * post * w_half**2))
    err = np.sqrt(np.diag(cov))
    dof = M.shape[0] - M.shape[1]
    return {"dp": dp, "post": post, "chi2": chi2, "err": err, "err_scaled": err * np.sqrt(chi2 / dof),
            "cov": cov, "norms": raw, "S": S, "v_last": Vt[-1]}


def wls_apply(fac: WLS, r):
    """Fit residuals ``r`` (…, N) [s]: returns Δp (…, npar), post-fit residuals (…, N), χ² (…)."""
    dp = jnp.einsum("pn,...n->...p", fac.P, r)
    post = r - jnp.einsum("np,...p->...n", fac.M, dp)
    chi2 = jnp.sum(post * post * fac.weights, axis=-1)
    return dp, post, chi2


def formal_errors(fac: WLS, chi2=None):
    """Unscaled formal errors sqrt(diag (MᵀWM)⁻¹) and, given χ², the Tempo2-scaled ones
    (× sqrt(χ²/(N − npar)))."""
    unscaled = jnp.sqrt(jnp.diag(fac.cov))
    if chi2 is None:
        return unscaled
    dof = fac.ntoa - fac.npar
    return unscaled, unscaled * jnp.sqrt(jnp.asarray(chi2)[..., None] / dof)


def check_degeneracy(M, sigma_s, names) -> float:
    """Raise :class:`DegenerateFitError` when σ_min/σ_max of the normalised, whitened design
    matrix is below :data:`DEGENERACY_THRESHOLD`; return that ratio otherwise.

    The message names the parameters that make up the null direction (components of the
    right singular vector above 0.1 in the normalised basis).
    """
    A = np.asarray(M) / np.asarray(sigma_s)[:, None]
    norms = np.linalg.norm(A, axis=0)
    _zero_columns(norms, names)
    _, S, Vt = np.linalg.svd(A / norms, full_matrices=False)
    return degeneracy_from_svd(norms, S, Vt[-1], names)


def _zero_columns(norms, names):
    zero = [n for n, v in zip(names, np.asarray(norms)) if v == 0]
    if zero:
        raise DegenerateFitError(f"degenerate fit: column(s) {', '.join(zero)} are identically zero "
                                 "(no TOA constrains them)")


def degeneracy_from_svd(norms, S, v_last, names) -> float:
    """:func:`check_degeneracy` from an SVD already made (:func:`wls_factor_svd`): ``norms`` the
    column norms of the whitened design matrix, ``S`` the singular values of its normalised form
    and ``v_last`` the last right singular vector.  Same errors, same ratio."""
    _zero_columns(norms, names)
    S = np.asarray(S)
    ratio = float(S[-1] / S[0])
    if ratio < DEGENERACY_THRESHOLD:
        v = np.asarray(v_last)
        involved = [f"{n} ({c:+.2f})" for n, c in zip(names, v) if abs(c) > 0.1]
        raise DegenerateFitError(
            f"degenerate fit: singular-value ratio {ratio:.1e} < {DEGENERACY_THRESHOLD:.0e}; "
            f"null direction: {', '.join(involved)}")
    return ratio
