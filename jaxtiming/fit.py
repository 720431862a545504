"""Weighted least squares: factor once, apply to a batch of residual vectors.

With whitened, column-normalised A = W^½ M D⁻¹ (D the column norms) and its SVD
A = U S Vᵀ, the WLS solution of r ≈ M Δp is Δp = D⁻¹ V S⁻¹ Uᵀ W^½ r = P r, and the
parameter covariance (MᵀWM)⁻¹ = D⁻¹ V S⁻² Vᵀ D⁻¹.  ``P`` is computed once per pulsar;
a batch of residual vectors (…, N) is fitted by one matrix product.
Transforms: :func:`wls_factor` and :func:`wls_apply` are pure JAX (jit, vmap safe).
The degeneracy check and JUMP bookkeeping are host-side.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import DegenerateFitError

__all__ = ["WLS", "wls_factor", "wls_apply", "check_degeneracy", "DEGENERACY_THRESHOLD",
           "formal_errors", "fit_iterated"]

#: A fit is degenerate when σ_min/σ_max of the normalised design matrix is below this.
DEGENERACY_THRESHOLD = 1e-12


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class WLS:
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

    def tree_flatten(self):
        return (self.P, self.cov, self.M, self.weights), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)

    @property
    def npar(self) -> int:
        return self.M.shape[1]

    @property
    def ntoa(self) -> int:
        return self.M.shape[0]


@jax.jit
def wls_factor(M, sigma_s) -> WLS:
    """Factor the WLS problem for design matrix ``M`` (N, npar) and TOA errors ``sigma_s`` (N,) [s]."""
    w_half = 1.0 / sigma_s
    A = M * w_half[:, None]
    norms = jnp.sqrt(jnp.sum(A * A, axis=0))
    norms = jnp.where(norms > 0, norms, 1.0)
    An = A / norms
    U, S, Vt = jnp.linalg.svd(An, full_matrices=False)
    Vs = Vt.T / S                                   # V S⁻¹
    P = (Vs @ U.T) * w_half[None, :] / norms[:, None]
    cov = (Vs @ Vs.T) / jnp.outer(norms, norms)
    return WLS(P=P, cov=cov, M=M, weights=w_half**2)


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
    zero = [n for n, v in zip(names, norms) if v == 0]
    if zero:
        raise DegenerateFitError(f"degenerate fit: column(s) {', '.join(zero)} are identically zero "
                                 "(no TOA constrains them)")
    _, S, Vt = np.linalg.svd(A / norms, full_matrices=False)
    ratio = float(S[-1] / S[0])
    if ratio < DEGENERACY_THRESHOLD:
        v = Vt[-1]
        involved = [f"{n} ({c:+.2f})" for n, c in zip(names, v) if abs(c) > 0.1]
        raise DegenerateFitError(
            f"degenerate fit: singular-value ratio {ratio:.1e} < {DEGENERACY_THRESHOLD:.0e}; "
            f"null direction: {', '.join(involved)}")
    return ratio


def fit_iterated(params, data, *, spec, fit: tuple, sigma_s, n_iter: int = 4):
    """Gauss–Newton fit of the nonlinear model: relinearise and re-solve ``n_iter`` times.

    Returns the fitted parameter dict, the last factorisation and the post-fit χ².
    Pure apart from the Python loop over a fixed number of iterations (jit-able as a whole).
    """
    from jaxtiming.model.design import design_matrix
    from jaxtiming.model.timing import residuals

    p = dict(params)
    for _ in range(n_iter):
        r = residuals(p, data, spec=spec)
        M = design_matrix(p, data, spec=spec, fit=fit)
        fac = wls_factor(M, sigma_s)
        dp, _, _ = wls_apply(fac, r)
        p = {**p, **{k: p[k] + dp[i] for i, k in enumerate(fit)}}
    r = residuals(p, data, spec=spec)
    chi2 = jnp.sum(r * r / sigma_s**2)
    return p, fac, chi2


def warn(msg: str) -> None:
    warnings.warn(msg, stacklevel=3)
