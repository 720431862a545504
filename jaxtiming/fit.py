"""Weighted least squares: factor once, apply to a batch of residual vectors.

With whitened, column-normalised A = W^½ M D⁻¹ (D the column norms) and its SVD
A = U S Vᵀ, the WLS solution of r ≈ M Δp is Δp = D⁻¹ V S⁻¹ Uᵀ W^½ r = P r, and the
parameter covariance (MᵀWM)⁻¹ = D⁻¹ V S⁻² Vᵀ D⁻¹.  ``P`` is computed once per pulsar;
a batch of residual vectors (…, N) is fitted by one matrix product.
Transforms: :func:`wls_factor` and :func:`wls_apply` are pure JAX (jit, vmap safe).
The degeneracy check and JUMP bookkeeping are host-side.
"""

from __future__ import annotations

import types
import warnings
from dataclasses import dataclass, fields

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.sparse

from jaxtiming.errors import DegenerateFitError

__all__ = ["WLS", "wls_factor", "wls_factor_svd", "wls_factor_host", "wls_solve_host", "wls_apply",
           "check_degeneracy", "degeneracy_from_svd", "DEGENERACY_THRESHOLD", "formal_errors", "fit_iterated"]

#: A fit is degenerate when σ_min/σ_max of the normalised design matrix is below this.
DEGENERACY_THRESHOLD = 1e-12


def _host_segment_sum(x, ids, num_segments):
    """Σ of the rows of ``x`` (N,) or (N, m) per segment id (N,) in [0, num_segments) (numpy's
    counterpart of ``jax.ops.segment_sum``: one sparse product)."""
    x = np.asarray(x)
    if x.ndim == 1:
        return np.bincount(ids, weights=x, minlength=num_segments)
    U = scipy.sparse.csr_matrix((np.ones(len(ids)), (np.asarray(ids), np.arange(len(ids)))),
                                shape=(num_segments, len(ids)))
    return np.asarray(U @ x)


def _host_cholesky(a):
    """Lower Cholesky factor, NaN where ``a`` is not positive definite (as XLA's)."""
    try:
        return np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        return np.full_like(a, np.nan)


#: The few operations of the factors below, in JAX (jit/vmap, differentiable) and on the host
#: (numpy/LAPACK: no XLA program to compile for each new problem shape, which is what a loop over
#: the pulsars of a release, each its own (N, npar, k), wants).  One body per algorithm runs in both.
_JAX = types.SimpleNamespace(xp=jnp, cholesky=jnp.linalg.cholesky, cho_solve=jax.scipy.linalg.cho_solve,
                             segment_sum=lambda x, ids, n: jax.ops.segment_sum(x, ids, num_segments=n))
_HOST = types.SimpleNamespace(xp=np, cholesky=_host_cholesky, cho_solve=scipy.linalg.cho_solve,
                              segment_sum=_host_segment_sum)


class _Factor:
    """A factored fit (WLS or GLS): a pytree of its array fields (jit/vmap pass it through), with
    ``P`` (npar, N) mapping residuals to offsets, ``cov`` and the design matrix ``M``."""

    def tree_flatten(self):
        return tuple(getattr(self, f.name) for f in fields(self)), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)

    @property
    def npar(self) -> int:
        return self.M.shape[1]

    @property
    def ntoa(self) -> int:
        return self.M.shape[0]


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
    host-side fit of one pulsar: no XLA program to compile for its (N, npar) shape.  Returns
    ``dp``, ``post``, ``chi2``, ``err`` (unscaled), ``err_scaled``, ``cov``, and ``norms``, ``S``,
    ``v_last`` for :func:`degeneracy_from_svd`."""
    M = np.asarray(M, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    fac, raw, S, v_last = _wls_svd(_HOST, M, np.asarray(sigma_s, dtype=np.float64))
    dp = fac.P @ r
    post = r - M @ dp
    chi2 = float(np.sum(post * post * fac.weights))
    err = np.sqrt(np.diag(fac.cov))
    dof = M.shape[0] - M.shape[1]
    return {"dp": dp, "post": post, "chi2": chi2, "err": err, "err_scaled": err * np.sqrt(chi2 / dof),
            "cov": fac.cov, "norms": raw, "S": S, "v_last": v_last}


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


# ---------------------------------------------------------------------------------------------
# Generalised least squares: C = N + U J Uᵀ + F Φ Fᵀ, factored once, applied to a batch.
# ---------------------------------------------------------------------------------------------
#
# N is diagonal (white σ²), U J Uᵀ block diagonal (one rank-one block j 11ᵀ per ECORR epoch),
# F Φ Fᵀ low rank (k Fourier columns).  With D = N + U J Uᵀ, Sherman–Morrison per epoch gives
#     D⁻¹x = x/d − d⁻¹ c_e Σ_{i∈e} x_i/d_i,   c_e = j_e / (1 + j_e Σ_{i∈e} 1/d_i)      (O(N))
# and Woodbury gives C⁻¹ = D⁻¹ − G Σ⁻¹ Gᵀ with G = D⁻¹F, Σ = Φ⁻¹ + Fᵀ D⁻¹ F (k × k):
# O(N k²) work, no N × N matrix.  The GLS estimate is Δp = (MᵀC⁻¹M)⁻¹ MᵀC⁻¹ r = P r.
# PINT's GLSFitter instead appends [U, F] to M as extra columns with prior Φ⁻¹ (and J⁻¹) and
# solves the augmented normal equations; the timing block of that solution is the Schur
# complement MᵀD₀⁻¹M − … = MᵀC⁻¹M, so both give the same Δp, covariance and χ².

__all__ += ["GLS", "gls_factor", "gls_factor_host", "gls_apply", "gls_cinv", "gls_formal_errors",
            "fit_covariance", "fit_covariance_host", "gls_fit", "GLSResult", "GLS_TOL_SIGMA"]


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


@dataclass(frozen=True)
class GLSResult:
    """A GLS fit of a pulsar: names, fitted values, offsets Δp (fitted − starting values), formal
    errors, χ², dof, post-fit residuals [s], the factor (for :func:`gls_apply` on more residual
    vectors), the number of linearised steps taken and whether the last step met the
    convergence rule (:data:`GLS_TOL_SIGMA`; for ``maxiter=1`` it only says so)."""

    names: tuple
    values: dict
    offsets: np.ndarray
    formal_error: np.ndarray
    chi2: float
    dof: int
    postfit_residuals_s: np.ndarray
    factor: GLS
    iterations: int = 1
    converged: bool = True


#: Convergence rule of an iterated :func:`gls_fit`: stop when every parameter's last step is
#: below this fraction of its formal error, max_i |Δp_i| / σ_i < GLS_TOL_SIGMA.
GLS_TOL_SIGMA = 1e-3


def _gls_noise_arrays(psr, noise):
    """(σ, ECORR epoch, J, F, φ) of ``noise`` as JAX arrays, checked positive definite."""
    from jaxtiming.errors import NoiseError

    if noise.ntoa != len(psr.toas):
        raise NoiseError(f"{psr.name}: noise model has {noise.ntoa} TOAs, the pulsar {len(psr.toas)}")
    sig = noise.sigma_s()
    ep, J = noise.ecorr()
    F, phi = noise.basis()
    bad = [what for what, ok in (("white σ", np.all(sig > 0) and np.all(np.isfinite(sig))),
                                 ("ECORR weights", np.all(J >= 0) and np.all(np.isfinite(J))),
                                 ("GP prior Φ", np.all(phi > 0) and np.all(np.isfinite(phi))))
           if not ok]
    if bad:
        raise NoiseError(f"{psr.name}: noise covariance is not positive definite: {', '.join(bad)} "
                         "not all positive and finite")
    return tuple(jnp.asarray(x) for x in (sig, ep, J, F, phi))


def _gls_step(psr, params, names, arrays):
    """One linearised GLS step at ``params``: (Δp, post-fit residuals, χ², formal errors, factor)."""
    from jaxtiming.errors import NoiseError

    r = jnp.asarray(psr.residuals() if params is None else psr.residuals(params))
    M = jnp.asarray(psr.design_matrix(fit=names) if params is None else psr.design_matrix(params, fit=names))
    fac = gls_factor(M, *arrays)
    dp, post, chi2 = gls_apply(fac, r)
    err = np.asarray(gls_formal_errors(fac))
    if not (np.all(np.isfinite(np.asarray(fac.Lsig))) and np.all(np.isfinite(err)) and np.isfinite(float(chi2))):
        raise NoiseError(f"{psr.name}: noise covariance (or MᵀC⁻¹M) is not positive definite: "
                         "the Cholesky/eigen factor failed")
    return np.asarray(dp), post, chi2, err, fac


def _carry_f0(psr, names, p, total):
    """``psr`` whose spin phase uses F0 = ``p["F0"]`` + f0_lo with f0_lo such that F0 equals the
    starting F0 plus the accumulated offset exactly: a float64 F0 of ~200 Hz moves in steps of
    ~3e-14 Hz (1e-2 of J1713+0747's σ(F0)), so a converging fit's last F0 steps would be lost.
    The f0_lo mechanism is the one that keeps the par file's decimal F0 (``pulsar.f0_remainder``)."""
    from dataclasses import replace

    if "F0" not in names:
        return psr
    i = names.index("F0")
    lost = (psr.params["F0"] - p["F0"]) + float(total[i])      # exact: Sterbenz, then one rounding
    base = float(psr.data.get("f0_lo", 0.0))
    return replace(psr, data={**psr.data, "f0_lo": jnp.asarray(base + lost)})


def gls_fit(psr, noise, *, fit=None, maxiter: int = 1, tol_sigma: float = GLS_TOL_SIGMA) -> GLSResult:
    """GLS fit of ``psr`` (a :class:`~jaxtiming.pulsar.Pulsar`) from its parameter values with a
    :class:`~jaxtiming.noise.NoiseModel` ``noise`` (held fixed).

    ``maxiter=1`` (default): one linearised step (PINT's ``GLSFitter.fit_toas(maxiter=1)``).
    ``maxiter > 1``: Gauss–Newton — the nonlinear model and its (autodiff) design matrix are
    re-evaluated at the updated values and the step repeated until every parameter's last step
    is below ``tol_sigma`` of its formal error (:data:`GLS_TOL_SIGMA`; a first step already
    that small ends the fit) or ``maxiter`` steps were taken (``converged`` False, a warning).
    The result's χ², post-fit residuals, errors and factor are those of the last linearised step.

    Raises :class:`~jaxtiming.errors.NoiseError` when the noise covariance (or MᵀC⁻¹M) is not
    positive definite, naming the pulsar; :class:`~jaxtiming.errors.JaxtimingError` for
    ``maxiter < 1`` or ``tol_sigma <= 0``.

    ``offsets`` are exact sums of the steps; ``values["F0"]`` is the nearest float64 (the phase
    of the iterated model keeps F0's sub-ulp part, see :func:`_carry_f0`).
    """
    from jaxtiming.errors import JaxtimingError

    if int(maxiter) != maxiter or maxiter < 1:
        raise JaxtimingError(f"gls_fit: maxiter must be an integer ≥ 1, got {maxiter!r}")
    if not tol_sigma > 0:
        raise JaxtimingError(f"gls_fit: tol_sigma must be > 0, got {tol_sigma!r}")
    names = tuple(psr.fit_names if fit is None else fit)
    arrays = _gls_noise_arrays(psr, noise)
    dp, post, chi2, err, fac = _gls_step(psr, None, names, arrays)
    total = dp
    p = {**psr.params, **{k: psr.params[k] + dp[i] for i, k in enumerate(names)}}
    n, converged = 1, bool(np.max(np.abs(dp) / err) < tol_sigma)
    while not converged and n < maxiter:
        cur = _carry_f0(psr, names, p, total)            # from the starting pulsar every step
        dp, post, chi2, err, fac = _gls_step(cur, p, names, arrays)
        n += 1
        total = total + dp
        p = {**p, **{k: p[k] + dp[i] for i, k in enumerate(names)}}
        converged = bool(np.max(np.abs(dp) / err) < tol_sigma)
    if not converged and maxiter > 1:
        warn(f"{psr.name}: GLS fit not converged after {maxiter} steps (last step "
             f"{np.max(np.abs(dp) / err):.2g} σ > {tol_sigma:g} σ)")
    return GLSResult(names=names, values={k: p[k] for k in names},
                     offsets=total, formal_error=err, chi2=float(chi2), dof=len(post) - len(names),
                     postfit_residuals_s=np.asarray(post), factor=fac, iterations=n, converged=converged)


__all__ += ["gls_whiten"]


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
