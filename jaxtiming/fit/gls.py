"""Generalised least squares: C = N + U J Uᵀ + F Φ Fᵀ, factored once, applied to a batch.

N is diagonal (white σ²), U J Uᵀ block diagonal (one rank-one block j 11ᵀ per ECORR epoch),
F Φ Fᵀ low rank (k Fourier columns).  With D = N + U J Uᵀ, Sherman–Morrison per epoch gives
    D⁻¹x = x/d − d⁻¹ c_e Σ_{i∈e} x_i/d_i,   c_e = j_e / (1 + j_e Σ_{i∈e} 1/d_i)      (O(N))
and Woodbury gives C⁻¹ = D⁻¹ − G Σ⁻¹ Gᵀ with G = D⁻¹F, Σ = Φ⁻¹ + Fᵀ D⁻¹ F (k × k):
O(N k²) work, no N × N matrix.  The GLS estimate is Δp = (MᵀC⁻¹M)⁻¹ MᵀC⁻¹ r = P r.
PINT's GLSFitter instead appends [U, F] to M as extra columns with prior Φ⁻¹ (and J⁻¹) and
solves the augmented normal equations; the timing block of that solution is the Schur
complement MᵀD₀⁻¹M − … = MᵀC⁻¹M, so both give the same Δp, covariance and χ².
Transforms: :func:`gls_factor`, :func:`gls_apply` and :func:`gls_whiten` are pure JAX (jit, vmap
safe); the ``_host`` variants run the same bodies in numpy/LAPACK.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.fit._ops import _HOST, _JAX, _Factor

__all__ = ["GLS", "gls_factor", "gls_factor_host", "gls_apply", "gls_cinv", "gls_cinv_host", "gls_formal_errors",
           "fit_covariance", "fit_covariance_host", "gls_whiten"]


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class GLS(_Factor):
    """A factored GLS problem (all arrays; a pytree, so it passes through jit/vmap).

    Attributes
    ----------
    P : (npar, N) residuals [s] → Δp (par-file units).
    cov : (npar, npar) parameter covariance (MᵀC⁻¹M)⁻¹.
    M : (N, npar) design matrix.
    d : (N,) white variances [s²]; epoch : (N,) ECORR epoch (n_epoch for none);
    c : (n_epoch + 1,) Sherman–Morrison coefficients; G : (N, k) D⁻¹F; Lsig : (k, k)
    Cholesky factor of the Jacobi-scaled Σ; ssc : (k,) that scaling.
    """

    P: jax.Array
    cov: jax.Array
    M: jax.Array
    d: jax.Array
    epoch: jax.Array
    c: jax.Array
    G: jax.Array
    Lsig: jax.Array
    ssc: jax.Array


def _dinv(x, d, epoch, c, ops=_JAX):
    """D⁻¹ x for x (N, m): white + ECORR inverse by Sherman–Morrison per epoch."""
    y = x / d[:, None]
    z = ops.segment_sum(y, epoch, c.shape[0])                             # Σ_{i∈e} x_i/d_i
    return y - (c[:, None] * z)[epoch] / d[:, None]


def _cinv_cols(x, d, epoch, c, G, Lsig, ssc, ops=_JAX):
    """C⁻¹ x for x (N, m) (Woodbury on top of D⁻¹)."""
    y = _dinv(x, d, epoch, c, ops)
    if G.shape[1] == 0:
        return y
    b = (G.T @ x) / ssc[:, None]
    s = ops.cho_solve((Lsig, True), b) / ssc[:, None]
    return y - G @ s


@jax.jit
def gls_factor(M, sigma_s, ecorr_epoch, ecorr_weight_s2, F, phi_s2) -> GLS:
    """Factor the GLS problem.

    Parameters
    ----------
    M : (N, npar) design matrix [s per par-file unit].
    sigma_s : (N,) white σ [s].
    ecorr_epoch : (N,) int, ECORR epoch per TOA, −1 for none; ecorr_weight_s2 : (n_epoch,) J [s²].
    F : (N, k) GP basis; phi_s2 : (k,) its prior variances [s²] (k may be 0).

    Notes
    -----
    Jit/vmap safe; a non-positive-definite input gives NaNs (:func:`gls_fit` checks).
    """
    return _gls_factor(_JAX, M, sigma_s, ecorr_epoch, ecorr_weight_s2, F, phi_s2)


def gls_factor_host(M, sigma_s, ecorr_epoch, ecorr_weight_s2, F, phi_s2) -> GLS:
    """:func:`gls_factor` in numpy (the same body; numpy arrays in the GLS, NaNs where a factor
    is not positive definite): no XLA program to compile for each pulsar's shapes."""
    a = [np.asarray(x, dtype=np.float64) for x in (M, sigma_s)]
    return _gls_factor(_HOST, *a, np.asarray(ecorr_epoch, dtype=np.int64),
                       *[np.asarray(x, dtype=np.float64) for x in (ecorr_weight_s2, F, phi_s2)])


def _gls_factor(ops, M, sigma_s, ecorr_epoch, ecorr_weight_s2, F, phi_s2) -> GLS:
    xp = ops.xp
    d = sigma_s**2
    ne = ecorr_weight_s2.shape[0]
    epoch = xp.where(ecorr_epoch < 0, ne, ecorr_epoch)
    J = xp.concatenate([ecorr_weight_s2, xp.zeros(1)])
    s_e = ops.segment_sum(1.0 / d, epoch, ne + 1)
    c = J / (1.0 + J * s_e)
    k = F.shape[1]
    if k:
        G = _dinv(F, d, epoch, c, ops)
        Sig = xp.diag(1.0 / phi_s2) + F.T @ G
        ssc = xp.sqrt(xp.diag(Sig))
        Lsig = ops.cholesky(Sig / xp.outer(ssc, ssc))
    else:
        G, Lsig, ssc = xp.zeros((M.shape[0], 0)), xp.zeros((0, 0)), xp.zeros(0)
    if xp is np and not np.all(np.isfinite(Lsig)):     # as XLA's factor: NaNs, which the caller checks
        nan = np.full((M.shape[1], M.shape[1]), np.nan)
        return GLS(P=np.full(M.T.shape, np.nan), cov=nan, M=M, d=d, epoch=epoch, c=c, G=G, Lsig=Lsig, ssc=ssc)
    CM = _cinv_cols(M, d, epoch, c, G, Lsig, ssc, ops)                    # C⁻¹M (N, npar)
    A = M.T @ CM
    A = 0.5 * (A + A.T)
    norms = xp.sqrt(xp.abs(xp.diag(A)))
    norms = xp.where(norms > 0, norms, 1.0)
    w, V = xp.linalg.eigh(A / xp.outer(norms, norms))
    Ainv = (V / w) @ V.T
    cov = Ainv / xp.outer(norms, norms)
    P = cov @ CM.T
    return GLS(P=P, cov=cov, M=M, d=d, epoch=epoch, c=c, G=G, Lsig=Lsig, ssc=ssc)


def gls_cinv(fac: GLS, x):
    """C⁻¹ x for a batch x (…, N) [s] → (…, N) [1/s]."""
    x = jnp.asarray(x)
    flat = x.reshape(-1, x.shape[-1]).T
    out = _cinv_cols(flat, fac.d, fac.epoch, fac.c, fac.G, fac.Lsig, fac.ssc)
    return out.T.reshape(x.shape)


def gls_cinv_host(fac: GLS, x) -> np.ndarray:
    """:func:`gls_cinv` in numpy/LAPACK (the same body): no XLA program, or eager per-operation
    dispatch, for each new problem shape — what a single host-side evaluation wants."""
    x = np.asarray(x, dtype=np.float64)
    flat = x.reshape(-1, x.shape[-1]).T
    a = [np.asarray(v) for v in (fac.d, fac.epoch, fac.c, fac.G, fac.Lsig, fac.ssc)]
    return _cinv_cols(flat, *a, ops=_HOST).T.reshape(x.shape)


def gls_apply(fac: GLS, r):
    """Fit residuals ``r`` (…, N) [s]: Δp (…, npar), post-fit residuals (…, N) and
    χ² = postᵀ C⁻¹ post (…)."""
    dp = jnp.einsum("pn,...n->...p", fac.P, r)
    post = r - jnp.einsum("np,...p->...n", fac.M, dp)
    chi2 = jnp.sum(post * gls_cinv(fac, post), axis=-1)
    return dp, post, chi2


def gls_formal_errors(fac: GLS):
    """Formal errors sqrt(diag (MᵀC⁻¹M)⁻¹) (PINT's GLSFitter uncertainties; not χ²-scaled)."""
    return jnp.sqrt(jnp.diag(fac.cov))


def fit_covariance(P, *, white_var=None, ecorr=None, bases=(), dense=None):
    """Exact covariance of fitted offsets Δp = P r when r has covariance C_true: P C_true Pᵀ.

    Any linear fit (WLS or GLS, ``fac.P``) is a fixed map of the residuals, so this holds for
    every C_true; it is assembled from the structure without an N × N matrix:
    ``white_var`` (N,) [s²]: P diag(v) Pᵀ; ``ecorr`` = (epoch (N,), J (n_epoch,)): (PU) J (PU)ᵀ;
    ``bases`` = [(F (N, k), φ (k,)), …]: (PF) Φ (PF)ᵀ; ``dense`` (N, N): P C Pᵀ.
    """
    return _fit_covariance(_JAX, jnp.asarray(P), white_var, ecorr, bases, dense)


def fit_covariance_host(P, *, white_var=None, ecorr=None, bases=(), dense=None):
    """:func:`fit_covariance` in numpy (the same body)."""
    return _fit_covariance(_HOST, np.asarray(P, dtype=np.float64), white_var, ecorr, bases, dense)


def _fit_covariance(ops, P, white_var, ecorr, bases, dense):
    xp = ops.xp
    out = xp.zeros((P.shape[0], P.shape[0]))
    if white_var is not None:
        out = out + (P * xp.asarray(white_var)) @ P.T
    if ecorr is not None:
        ep, J = ecorr
        ep = xp.asarray(ep)
        ne = len(J)
        PU = ops.segment_sum(P.T, xp.where(ep < 0, ne, ep), ne + 1)[:ne]
        out = out + (PU.T * xp.asarray(J)) @ PU
    for F, phi in bases:
        PF = P @ xp.asarray(F)
        out = out + (PF * xp.asarray(phi)) @ PF.T
    if dense is not None:
        out = out + P @ xp.asarray(dense) @ P.T
    return out


def gls_whiten(fac: GLS, F, phi_s2, ecorr_weight_s2, r):
    """A whitening map of the GLS covariance: w(r) (…, N + k + n_epoch) with |w(r)|² = rᵀ C⁻¹ r.

    C = N + U J Uᵀ + F Φ Fᵀ is the covariance of r = n + U b + F a with n ~ N(0, diag d),
    b ~ N(0, J), a ~ N(0, Φ), and rᵀ C⁻¹ r = min over (a, b) of
    |d^{-½}(r − F a − U b)|² + aᵀΦ⁻¹a + bᵀJ⁻¹b (the conditional-mean identity); the minimiser is
    a* = Σ⁻¹ Gᵀ r (Woodbury, as :func:`gls_cinv`) and, given a*, b*_e = c_e Σ_{i∈e} (r − F a*)_i / d_i
    (Sherman–Morrison per epoch), so w(r) = (d^{-½}(r − F a* − U b*), Φ^{-½} a*, J^{-½} b*) with
    J_e^{-½} b*_e = √J_e z_e / (1 + J_e s_e) (finite for J_e = 0).  Linear in r, no N × N matrix
    (O(N k)); used to SVD-compress a GLS fit's post-fit residual basis as the WLS sweep does with
    W^½.  ``F``, ``phi_s2`` and ``ecorr_weight_s2`` are those given to :func:`gls_factor`.
    Pure JAX (jit/vmap safe).
    """
    r = jnp.asarray(r)
    x = r.reshape(-1, r.shape[-1]).T                                      # (N, m)
    d, epoch, c = fac.d, fac.epoch, fac.c
    ne = c.shape[0] - 1
    if F.shape[1]:
        b = (fac.G.T @ x) / fac.ssc[:, None]
        a = jax.scipy.linalg.cho_solve((fac.Lsig, True), b) / fac.ssc[:, None]     # (k, m)
        q = x - F @ a
        wf = a / jnp.sqrt(phi_s2)[:, None]
    else:
        q, wf = x, jnp.zeros((0, x.shape[1]))
    if ne == 0:                     # no ECORR epoch: b* = 0 (skips the scatter-add, slow on CPUs)
        return jnp.concatenate([q / jnp.sqrt(d)[:, None], wf], axis=0).T.reshape(*r.shape[:-1], -1)
    z = jax.ops.segment_sum(q / d[:, None], epoch, num_segments=ne + 1)             # (ne + 1, m)
    bstar = c[:, None] * z
    ww = (q - bstar[epoch]) / jnp.sqrt(d)[:, None]
    J = jnp.asarray(ecorr_weight_s2)
    s_e = jax.ops.segment_sum(1.0 / d, epoch, num_segments=ne + 1)[:ne]
    we = (jnp.sqrt(J) / (1.0 + J * s_e))[:, None] * z[:ne]
    out = jnp.concatenate([ww, wf, we], axis=0)
    return out.T.reshape(*r.shape[:-1], out.shape[0])
