"""The fitter: one call for every fit of one pulsar, :func:`fit`, returning a :class:`FitResult`.

``fit(psr, fitter="wls")`` is the weighted least-squares fit of the TOA uncertainties (the par
file's EFAC/EQUAD applied at load), relinearised ``iterations`` times; ``fit(psr, fitter="gls",
noise=...)`` the generalised least-squares fit with a noise model's covariance (white, ECORR,
red and DM noise), Gauss–Newton up to ``iterations`` steps with a convergence rule.  The model
and its autodiff design matrix are re-evaluated at every step; the algebra runs on the host
(:func:`~jaxtiming.fit.wls_solve_host`) or as one JAX factor (:func:`~jaxtiming.fit.gls_factor`).

Host-side loop around jitted model evaluations: call it, do not transform it.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import JaxtimingError, NoiseError
from jaxtiming.fit.gls import gls_apply, gls_factor, gls_formal_errors
from jaxtiming.fit.result import FitResult, weighted_rms
from jaxtiming.fit.wls import degeneracy_from_svd, wls_solve_host
from jaxtiming.model.design import residuals_and_design_jit
from jaxtiming.model.layout import pack
from jaxtiming.model.timing import residuals_jit
from jaxtiming.model.validate import check_fit_size
from jaxtiming.noise import DEFAULT_NMODES, NoiseModel, NoiseSpec, noise_model_for, resolve_noise
from jaxtiming.pulsar import FITTABLE, is_fittable

__all__ = ["fit", "wls_fit", "gls_fit", "GLS_TOL_SIGMA", "FITTERS"]

#: The fitters of :func:`fit`.
FITTERS = ("wls", "gls")


def fit(psr, *, fitter: str = "wls", noise=None, fit=None, iterations: int = 1,
        tol_sigma: float | None = None, nmodes: int = DEFAULT_NMODES) -> FitResult:
    """Fit ``psr`` (a :class:`~jaxtiming.pulsar.Pulsar`) from its parameter values.

    Parameters
    ----------
    fitter : {"wls", "gls"}
        ``wls``: weights 1/σ² of the TOA uncertainties (:func:`wls_fit`); ``gls``: the covariance
        of a noise model (:func:`gls_fit`).
    noise : NoiseModel, NoiseSpec, str or path, optional (``gls`` only)
        The GLS covariance: a bound :class:`~jaxtiming.noise.NoiseModel`, or a source that
        :func:`jaxtiming.noise.resolve_noise` reads (``None``/``"par"``: the par file's noise keys;
        ``"white"``: the TOA uncertainties; an enterprise JSON or a NANOGrav ``PSR_noise.txt``).
        The result's ``noise`` names a source given so (``"par"`` for None).
    fit : sequence of str, optional
        The columns (default the pulsar's ``fit_names``).
    iterations : int
        Linearised steps: WLS takes exactly this many; GLS at most this many, stopping once every
        step is below ``tol_sigma`` of its formal error.
    tol_sigma : float, optional
        The GLS convergence rule (default :data:`GLS_TOL_SIGMA`).
    nmodes : int
        Fourier modes of red/DM noise read from a source that names none (``resolve_noise``).
    """
    if fitter not in FITTERS:
        raise JaxtimingError(f"fitter must be one of {', '.join(FITTERS)}, got {fitter!r}")
    if fitter == "wls":
        if noise is not None:
            raise JaxtimingError("noise= needs fitter='gls' (the WLS fit weights by the TOA uncertainties)")
        if tol_sigma is not None:
            raise JaxtimingError("tol_sigma= applies to fitter='gls' only")
        return wls_fit(psr, fit=fit, iterations=iterations)
    if isinstance(noise, NoiseModel):
        return gls_fit(psr, noise, fit=fit, maxiter=iterations,
                       tol_sigma=GLS_TOL_SIGMA if tol_sigma is None else tol_sigma)
    spec = resolve_noise(noise, psr, nmodes=nmodes, option="noise")
    res = gls_fit(psr, noise_model_for(psr, spec), fit=fit, maxiter=iterations,
                  tol_sigma=GLS_TOL_SIGMA if tol_sigma is None else tol_sigma)
    return replace(res, noise=spec.source if isinstance(noise, NoiseSpec) else str(noise or "par"))


def wls_fit(psr, *, fit=None, iterations: int = 1) -> FitResult:
    """Weighted least-squares fit, relinearised ``iterations`` times (1 = linearised fit)."""
    if int(iterations) != iterations or iterations < 1:
        raise JaxtimingError(f"wls_fit: iterations must be an integer ≥ 1, got {iterations!r}")
    names = tuple(psr.fit_names if fit is None else fit)
    check_fit_size(len(psr.tim.names), names, str(psr.tim.path))
    sigma = psr.sigma_s
    p = dict(psr.params)
    total = np.zeros(len(names))
    r0 = None
    for _ in range(int(iterations)):
        out = _fit_step(p, psr.data, np.asarray(sigma), spec=psr.spec, fit=names, ntoa=len(psr.toas))
        if r0 is None:
            r0 = out["r"]
        total += out["dp"]
        p = out["params"]
    post = out["post"]
    return FitResult(fitter="wls", names=names, values={k: p[k] for k in names}, offsets=total,
                     formal_error=out["err"], formal_error_scaled=out["err_scaled"],
                     chi2=float(out["chi2"]), dof=len(r0) - len(names), wrms_us=weighted_rms(post, sigma) * 1e6,
                     prefit_wrms_us=weighted_rms(r0, sigma) * 1e6, postfit_residuals_s=post,
                     prefit_residuals_s=r0, refit_residuals_s=out["refit"], iterations=int(iterations))


def _fit_step(params, data, sigma_s, *, spec, fit, ntoa):
    """One linearised WLS step of :func:`wls_fit`: pre-fit residuals, design matrix, the fit
    (host numpy, :func:`~jaxtiming.fit.wls_solve_host`) and the residuals of the model
    re-evaluated at p + Δp.  The model runs in the shared layout of
    :func:`jaxtiming.model.layout.pack` (one compiled program for every pulsar of a binary model
    and TOA bucket) when it covers the model, else in the pulsar's own."""
    packed = pack(params, data, spec, fit, ntoa, fittable=is_fittable, order=FITTABLE)
    if packed is None:
        r, M = residuals_and_design_jit(params, data, spec=spec, fit=fit)
        r, M = np.asarray(r), np.asarray(M)
    else:
        pp, pd, ps, cols, index, rename = packed
        r, M = residuals_and_design_jit(pp, pd, spec=ps, fit=cols)
        r, M = np.asarray(r)[:ntoa], np.asarray(M)[:ntoa][:, index]
    out = wls_solve_host(M, sigma_s, r)
    degeneracy_from_svd(out["norms"], out["S"], out["v_last"], fit)
    dp = out["dp"]
    new = {**params, **{k: params[k] + dp[i] for i, k in enumerate(fit)}}
    if packed is None:
        refit = np.asarray(residuals_jit(new, data, spec=spec))
    else:
        pnew = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in pp.items()}
        for k in fit:
            if k in rename:
                vec, i = rename[k]
                pnew[vec][i] = new[k]
            else:
                pnew[k] = float(new[k])     # a Python float, as in the layout: one weak type
        refit = np.asarray(residuals_jit(pnew, pd, spec=ps))[:ntoa]
    return {"r": r, "M": M, **out, "refit": refit, "params": new}


#: Convergence rule of an iterated :func:`gls_fit`: stop when every parameter's last step is
#: below this fraction of its formal error, max_i |Δp_i| / σ_i < GLS_TOL_SIGMA.
GLS_TOL_SIGMA = 1e-3


def _gls_noise_arrays(psr, noise):
    """(σ, ECORR epoch, J, F, φ) of ``noise`` as JAX arrays, checked positive definite."""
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
    if "F0" not in names:
        return psr
    i = names.index("F0")
    lost = (psr.params["F0"] - p["F0"]) + float(total[i])      # exact: Sterbenz, then one rounding
    base = float(psr.data.get("f0_lo", 0.0))
    return replace(psr, data={**psr.data, "f0_lo": jnp.asarray(base + lost)})


def gls_fit(psr, noise, *, fit=None, maxiter: int = 1, tol_sigma: float = GLS_TOL_SIGMA) -> FitResult:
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
        warnings.warn(f"{psr.name}: GLS fit not converged after {maxiter} steps (last step "
             f"{np.max(np.abs(dp) / err):.2g} σ > {tol_sigma:g} σ)", stacklevel=3)
    return FitResult(fitter="gls", names=names, values={k: p[k] for k in names},
                     offsets=total, formal_error=err, chi2=float(chi2), dof=len(post) - len(names),
                     postfit_residuals_s=np.asarray(post), factor=fac, iterations=n, converged=converged,
                     noise=getattr(noise, "source", ""), tol_sigma=tol_sigma)
