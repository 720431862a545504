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
from fractions import Fraction

import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import FitError, JaxtimingError, NoiseError
from jaxtiming.fit.gls import gls_apply, gls_cinv_host, gls_factor, gls_formal_errors
from jaxtiming.fit.result import FitResult, weighted_rms
from jaxtiming.fit.wls import degeneracy_from_svd, wls_solve_host
from jaxtiming.io.par import EPOCH_KEYS
from jaxtiming.model.design import residuals_and_design_jit, wideband_residuals_and_design_jit
from jaxtiming.model.fittable import FITTABLE, is_fittable
from jaxtiming.model.layout import chunks, in_chunks, pack
from jaxtiming.model.timing import dm_residuals_jit, residuals_jit
from jaxtiming.model.validate import check_fit_size
from jaxtiming.noise import DEFAULT_NMODES, NoiseModel, NoiseSpec, noise_model_for, resolve_noise, stack_dm_rows

__all__ = ["fit", "wls_fit", "gls_fit", "compile_fit", "check_domain", "GLS_TOL_SIGMA", "FITTERS",
           "DOWNHILL_MIN_LAMBDA", "DOWNHILL_CHI2_TOL"]

#: The fitters of :func:`fit`.
FITTERS = ("wls", "gls")

#: ``downhill=True``: the smallest fraction of a step tried (halving from 1, as PINT's
#: ``DownhillWLSFitter``, whose ``min_lambda`` is 1e-3) before the fit stops at its last values.
DOWNHILL_MIN_LAMBDA = 1e-3
#: ``downhill=True``: a step is downhill when χ² rises by no more than this (absolute; PINT's
#: ``required_chi2_decrease`` default): at the minimum, round-off alone moves χ² by ~1e-9 of itself.
DOWNHILL_CHI2_TOL = 1e-2


def _domain_problem(params, names):
    """``(parameter, value, rule)`` of the first fitted parameter outside the timing model's
    domain, else None: |SINI| ≤ 1, M2 ≥ 0, 0 ≤ ECC < 1, 0 ≤ KIN ≤ 180 (degrees)."""
    rules = (("SINI", lambda v: abs(v) <= 1.0, "|SINI| <= 1"), ("M2", lambda v: v >= 0.0, "M2 >= 0"),
             ("ECC", lambda v: 0.0 <= v < 1.0, "0 <= ECC < 1"),
             ("KIN", lambda v: 0.0 <= v <= 180.0, "0 <= KIN <= 180 deg"))
    for key, ok, rule in rules:
        if key in names and key in params:
            v = float(params[key])
            if not (np.isfinite(v) and ok(v)):
                return key, v, rule
    bad = [k for k in names if k in params and not np.all(np.isfinite(np.asarray(params[k], dtype=float)))]
    if bad:
        return bad[0], float(np.asarray(params[bad[0]], dtype=float).ravel()[0]), "a finite value"
    return None


def stepped(params: dict, names, dp) -> dict:
    """``params`` with ``dp[i]`` added to ``names[i]``.  A Python float stays a Python float (the
    exact value of the float64 sum): JAX types it weakly, as the starting parameters, so the next
    iteration's model runs the program the first one compiled; a ``np.float64`` is strongly typed
    and would compile the same program a second time."""
    def add(old, d):
        new = old + d
        return float(new) if type(old) is float else new
    return {**params, **{k: add(params[k], dp[i]) for i, k in enumerate(names)}}


def check_domain(name, params, names, iteration, residuals=None) -> None:
    """Raise a one-line :class:`~jaxtiming.errors.FitError` when the fitted ``params`` of
    ``iteration`` leave the model's domain (see :func:`_domain_problem`), or when the model
    ``residuals`` at them are not finite at some TOA; the message names the pulsar ``name``, the
    parameter, the iteration and the value."""
    bad = _domain_problem(params, names)
    if bad is not None:
        key, v, rule = bad
        raise FitError(f"{name}: fit iteration {iteration} left the timing model's domain: {key} = {v:.6g} "
                       f"(needs {rule}); fit fewer parameters, start nearer the solution, or fit(..., downhill=True) "
                       "(--downhill)")
    if residuals is not None:
        nonfinite = int(np.count_nonzero(~np.isfinite(np.asarray(residuals))))
        if nonfinite:
            raise FitError(f"{name}: fit iteration {iteration}: the model at the fitted values is not finite at "
                           f"{nonfinite} of {np.size(residuals)} TOAs; fit fewer parameters, start nearer the "
                           "solution, or fit(..., downhill=True) (--downhill)")


def fit(psr, *, fitter: str = "wls", noise=None, fit=None, iterations: int = 1,
        tol_sigma: float | None = None, nmodes: int = DEFAULT_NMODES, downhill: bool = False) -> FitResult:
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
    downhill : bool
        WLS only: PINT's ``DownhillWLSFitter`` safeguard (:func:`wls_fit`): a step that raises
        χ², leaves the model's domain or makes the model non-finite is halved (and warned).
        Default False: the plain Gauss–Newton steps, and a step that leaves the domain is a
        :class:`~jaxtiming.errors.FitError`.

    Raises
    ------
    FitError
        One line naming the pulsar, the parameter, the iteration and the value, when an iterated
        fit leaves the model's domain (|SINI| > 1, M2 < 0, ECC outside [0, 1), KIN outside
        [0, 180]) or the model is not finite at some TOA; or when the solve is singular or its
        step not finite.
    """
    if fitter not in FITTERS:
        raise JaxtimingError(f"fitter must be one of {', '.join(FITTERS)}, got {fitter!r}")
    if fitter == "wls":
        if noise is not None:
            raise JaxtimingError("noise= needs fitter='gls' (the WLS fit weights by the TOA uncertainties)")
        if tol_sigma is not None:
            raise JaxtimingError("tol_sigma= applies to fitter='gls' only")
        return wls_fit(psr, fit=fit, iterations=iterations, downhill=downhill)
    if downhill:
        raise JaxtimingError("downhill=True applies to fitter='wls' only")
    if isinstance(noise, NoiseModel):
        return gls_fit(psr, noise, fit=fit, maxiter=iterations,
                       tol_sigma=GLS_TOL_SIGMA if tol_sigma is None else tol_sigma)
    spec = resolve_noise(noise, psr, nmodes=nmodes, option="noise")
    res = gls_fit(psr, noise_model_for(psr, spec), fit=fit, maxiter=iterations,
                  tol_sigma=GLS_TOL_SIGMA if tol_sigma is None else tol_sigma)
    return replace(res, noise=spec.source if isinstance(noise, NoiseSpec) else str(noise or "par"))


def wls_fit(psr, *, fit=None, iterations: int = 1, downhill: bool = False) -> FitResult:
    """Weighted least-squares fit, relinearised ``iterations`` times (1 = linearised fit).

    The result's ``wrms_us`` and ``chi2`` are those of the model re-evaluated at the fitted
    values (``refit_residuals_s``, what PINT's ``WLSFitter`` and Tempo2 report; χ² about their
    weighted mean when ``Offset`` is fitted, see :func:`_refit_chi2`); the χ² of the
    last linearised step, r − MΔp, is ``chi2_linearised`` (equal unless the step is nonlinear).
    ``formal_error_scaled`` is scaled by the linearised χ² (the step's own covariance).

    Every step is checked (:func:`check_domain`): a fitted value outside the model's domain, or a
    model not finite at some TOA, is a one-line :class:`~jaxtiming.errors.FitError` naming the
    pulsar, parameter, iteration and value; a singular solve or a non-finite step too.

    ``downhill=True``: PINT's ``DownhillWLSFitter`` rule instead — each step is tried at
    λ = 1, ½, ¼, … of its length until the re-evaluated χ² does not rise (by more than
    :data:`DOWNHILL_CHI2_TOL`) and the model stays in
    its domain and finite; a shortened step is warned.  Below λ = :data:`DOWNHILL_MIN_LAMBDA`
    the fit stops at the last accepted values (``converged`` False, warned).  For a fit whose
    full steps are downhill the result is the same as without it.
    """
    if int(iterations) != iterations or iterations < 1:
        raise JaxtimingError(f"wls_fit: iterations must be an integer ≥ 1, got {iterations!r}")
    names = tuple(psr.fit_names if fit is None else fit)
    check_fit_size(len(psr.tim.names), names, str(psr.tim.path))
    n = len(psr.toas)
    sigma = np.asarray(psr.sigma_s)
    if psr.is_wideband:                      # the joint fit: time block, then DM block
        sigma = np.concatenate([sigma, np.asarray(psr.dm_sigma, dtype=np.float64)])
    w = 1.0 / sigma**2
    p = dict(psr.params)
    total = np.zeros(len(names))
    r0 = None
    converged, taken, last = True, 0, None
    for it in range(1, int(iterations) + 1):
        out = _fit_step(p, psr.data, sigma, spec=psr.spec, fit=names, ntoa=n,
                        name=psr.name, iteration=it, wideband=psr.is_wideband)
        if r0 is None:
            r0 = out["r"]
        if not downhill:
            check_domain(psr.name, out["params"], names, it, out["refit"])
        else:
            chi2_now = float(np.sum(out["r"] ** 2 * w))
            lam, why = 1.0, None
            while True:
                if lam < 1.0:
                    new = stepped(p, names, lam * out["dp"])
                    out = {**out, "params": new, "refit": out["evaluate"](new), "dp": lam * out["dp_full"],
                           "post": out["r"] - lam * (out["r"] - out["post_full"])}
                bad = _domain_problem(out["params"], names)
                refit = out["refit"]
                downhill_ok = float(np.sum(refit ** 2 * w)) <= chi2_now + DOWNHILL_CHI2_TOL
                if bad is None and np.all(np.isfinite(refit)) and downhill_ok:
                    break
                why = why or (f"{bad[0]} = {bad[1]:.6g} outside {bad[2]}" if bad is not None else
                              "model not finite" if not np.all(np.isfinite(refit)) else "χ² rose")
                lam *= 0.5
                if lam < DOWNHILL_MIN_LAMBDA:
                    break
            if lam < DOWNHILL_MIN_LAMBDA:
                warnings.warn(f"{psr.name}: downhill WLS fit: no step of iteration {it} lowers χ² within the "
                              f"model's domain ({why}, λ down to {DOWNHILL_MIN_LAMBDA:g}); stopped at the values "
                              f"of iteration {it - 1}", stacklevel=2)
                converged = False
                if last is None:                 # not even the first step: the starting values
                    last = {**out, "params": dict(p), "refit": out["r"], "dp": np.zeros(len(names)),
                            "post": out["r"], "chi2": float(np.sum(out["r"] ** 2 * w))}
                out = last
                break
            if lam < 1.0:
                warnings.warn(f"{psr.name}: downhill WLS fit: step of iteration {it} halved to λ = {lam:g} "
                              f"({why} at the full step)", stacklevel=2)
                post = out["post"]
                out["chi2"] = float(np.sum(post * post * w))
        last = out
        taken = it
        total += out["dp"]
        p = out["params"]
    post, refit = out["post"], out["refit"]
    chi2 = _refit_chi2(refit[:n], w[:n], "Offset" in names) + float(np.sum(refit[n:] ** 2 * w[n:]))
    return FitResult(fitter="wls", names=names, values={k: p[k] for k in names}, offsets=total,
                     formal_error=out["err"], formal_error_scaled=out["err_scaled"],
                     chi2=chi2, chi2_linearised=float(out["chi2"]),
                     dof=len(r0) - len(names), wrms_us=weighted_rms(refit[:n], sigma[:n]) * 1e6,
                     prefit_wrms_us=weighted_rms(r0[:n], sigma[:n]) * 1e6, postfit_residuals_s=post[:n],
                     prefit_residuals_s=r0[:n], refit_residuals_s=refit[:n], iterations=taken, converged=converged,
                     remainders=_remainders(psr, names, psr.data.get("f0_lo", 0.0)),
                     **_dm_block(psr, r0, post, refit, sigma))


def _remainders(psr, names, f0_lo) -> dict:
    """:attr:`FitResult.remainders`: what the model adds to the fitted float64 values — F0's
    ``f0_lo`` (the spin phase uses F0 + f0_lo) and, for a fitted epoch (T0, TASC), its exact
    reference (the par file's ``(int, frac)``) minus the float64 the model is taken about
    (``data[KEY_ref]``: the model's epoch is that exact reference + (value − KEY_ref))."""
    out = {"F0": float(f0_lo)} if "F0" in names and float(f0_lo) else {}
    for k in names:
        ref = psr.data.get(f"{k}_ref") if k in EPOCH_KEYS else None
        if ref is not None and k in psr.par.epochs:
            i, f = psr.par.epochs[k]
            r = float(Fraction(int(i)) + Fraction(float(f)) - Fraction(float(ref)))
            if r:
                out[k] = r
    return out


def _wideband(psr) -> bool:
    """A wideband pulsar (its DM measurements are data); False for objects without the attribute."""
    return bool(getattr(psr, "is_wideband", False))


def _dm_block(psr, r0, post, refit, sigma) -> dict:
    """The DM-block fields of a wideband :class:`FitResult` (stacked arrays: time rows, then DM rows;
    ``sigma`` the stacked white σ)."""
    if not _wideband(psr):
        return {}
    n = len(psr.toas)
    out = {"dm_postfit_residuals": np.asarray(post)[n:]}
    if r0 is not None:
        out["dm_prefit_residuals"] = np.asarray(r0)[n:]
    if refit is not None:
        out["dm_refit_residuals"] = np.asarray(refit)[n:]
        out["dm_wrms"] = weighted_rms(np.asarray(refit)[n:], sigma[n:])
    return out


def compile_fit(psr, *, fit=None) -> bool:
    """Compile the design program that :func:`wls_fit` (and each GLS step) will run for
    ``psr`` — the shared layout's :func:`~jaxtiming.model.design.residuals_and_design_jit`, for
    one chunk of TOAs (:func:`~jaxtiming.model.layout.in_chunks`) — ahead of time, for the
    arguments the fit will give it, without evaluating it.  JAX keeps compiled programs in the
    cache its calls use, so the fit (and ``Pulsar.design_matrix(shared=True)``) runs it without
    compiling again, and a loop over a release can compile one pulsar's program in a thread
    while it reads and barycentres the next (XLA compiles with the GIL released):
    :func:`jaxtiming.release.load_release` does.  Returns False, doing nothing, where the fit
    does not use the shared layout (wideband data, a DMMODEL, overlapping DMX ranges)."""
    names = tuple(psr.fit_names if fit is None else fit)
    if psr.is_wideband:
        return False
    packed = pack(dict(psr.params), psr.data, psr.spec, names, len(psr.toas), fittable=is_fittable, order=FITTABLE)
    if packed is None:
        return False
    pp, pd, ps, cols, _, _ = packed
    # every chunk has the same shapes: one program
    residuals_and_design_jit.lower(pp, chunks(pd)[0], spec=ps, fit=cols).compile()
    return True


def _refit_chi2(refit, w, offset: bool) -> float:
    """χ² of the re-evaluated residuals; with ``Offset`` fitted, about their weighted mean (the
    model wraps each TOA to the nearest pulse *before* subtracting Offset, so a fitted Offset
    near ½ cycle can leave the re-evaluated residuals one constant cycle away)."""
    if offset:
        refit = refit - np.sum(w * refit) / np.sum(w)
    return float(np.sum(refit * refit * w))


def _fit_step(params, data, sigma_s, *, spec, fit, ntoa, name="", iteration=1, wideband=False):
    """One linearised WLS step of :func:`wls_fit`: pre-fit residuals, design matrix, the fit
    (host numpy, :func:`~jaxtiming.fit.wls_solve_host`) and the residuals of the model
    re-evaluated at p + Δp.  The model runs in the shared layout of
    :func:`jaxtiming.model.layout.pack` (one compiled program for every pulsar of a binary model
    run on blocks of TOAs, :func:`~jaxtiming.model.layout.in_chunks`) when it covers the model, else in
    the pulsar's own.

    ``wideband``: residuals, design matrix and ``sigma_s`` are the two blocks stacked — time
    [s] rows, then DM [pc cm⁻³] rows (:func:`~jaxtiming.model.design.wideband_residuals_and_design`);
    the weighted least squares of that stack is PINT's ``WidebandTOAFitter`` without red noise."""
    packed = None if wideband else pack(params, data, spec, fit, ntoa, fittable=is_fittable, order=FITTABLE)
    if wideband:
        r, d, M, Md = wideband_residuals_and_design_jit(params, data, spec=spec, fit=fit)
        r, M = np.concatenate([np.asarray(r), np.asarray(d)]), np.vstack([np.asarray(M), np.asarray(Md)])
    elif packed is None:
        r, M = residuals_and_design_jit(params, data, spec=spec, fit=fit)
        r, M = np.asarray(r), np.asarray(M)
    else:
        pp, pd, ps, cols, index, rename = packed
        r, M = in_chunks(residuals_and_design_jit, pp, pd, ntoa, spec=ps, fit=cols)
        M = M[:, index]
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(M))):
        raise FitError(f"{name}: fit iteration {iteration}: the model or its design matrix is not finite at "
                       f"{int(np.count_nonzero(~np.isfinite(r) | ~np.all(np.isfinite(M), axis=1)))} of {len(r)} TOAs")
    try:
        out = wls_solve_host(M, sigma_s, r)
    except np.linalg.LinAlgError as e:
        raise FitError(f"{name}: fit iteration {iteration}: the WLS solve failed ({e})") from None
    degeneracy_from_svd(out["norms"], out["S"], out["v_last"], fit)
    dp = out["dp"]
    if not np.all(np.isfinite(dp)):
        raise FitError(f"{name}: fit iteration {iteration}: the WLS step is not finite "
                       f"({', '.join(k for k, x in zip(fit, dp) if not np.isfinite(x))})")
    new = stepped(params, fit, dp)

    def evaluate(new):
        if wideband:
            return np.concatenate([np.asarray(residuals_jit(new, data, spec=spec)),
                                   np.asarray(dm_residuals_jit(new, data, spec=spec))])
        if packed is None:
            return np.asarray(residuals_jit(new, data, spec=spec))
        pnew = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in pp.items()}
        for k in fit:
            if k in rename:
                vec, i = rename[k]
                pnew[vec][i] = new[k]
            else:
                pnew[k] = float(new[k])     # a Python float, as in the layout: one weak type
        # the layout's design program again (its residuals are the primal): one compiled
        # program per layout instead of two, and the same rounding as the pre-fit residuals
        # (a residual-only program, fused differently, moves them by ~1e-11 s)
        return in_chunks(residuals_and_design_jit, pnew, pd, ntoa, spec=ps, fit=cols)[0]

    return {"r": r, "M": M, **out, "refit": evaluate(new), "params": new, "evaluate": evaluate,
            "dp_full": dp, "post_full": out["post"]}


#: Convergence rule of an iterated :func:`gls_fit`: stop when every parameter's last step is
#: below this fraction of its formal error, max_i |Δp_i| / σ_i < GLS_TOL_SIGMA.
GLS_TOL_SIGMA = 1e-3


def _gls_noise_arrays(psr, noise):
    """(σ, ECORR epoch, J, F, φ) of ``noise`` as JAX arrays, checked positive definite."""
    if noise.ntoa != len(psr.toas):
        raise NoiseError(f"{psr.name}: noise model has {noise.ntoa} TOAs, the pulsar {len(psr.toas)}")
    if _wideband(psr):          # the stacked blocks' covariance (PINT's WidebandTOAFitter)
        noise = stack_dm_rows(noise, psr.dm_sigma)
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


def _gls_step(psr, params, names, arrays, iteration=1):
    """One linearised GLS step at ``params``: (Δp, post-fit residuals, χ², formal errors, factor)."""
    if _wideband(psr):                       # both blocks stacked, as in the noise arrays
        r, d, M, Md = psr.wideband_blocks(params, fit=names)
        r, M = jnp.asarray(np.concatenate([r, d])), jnp.asarray(np.vstack([M, Md]))
    else:
        r = jnp.asarray(psr.residuals() if params is None else psr.residuals(params))
    nonfinite = int(np.count_nonzero(~np.isfinite(np.asarray(r))))
    if nonfinite:
        raise FitError(f"{psr.name}: fit iteration {iteration}: the model is not finite at {nonfinite} of "
                       f"{r.shape[0]} TOAs" + (" (at the values of the previous step)" if iteration > 1 else ""))
    if not _wideband(psr):
        M = jnp.asarray(psr.design_matrix(fit=names) if params is None else psr.design_matrix(params, fit=names))
    fac = gls_factor(M, *arrays)
    dp, post, chi2 = gls_apply(fac, r)
    err = np.asarray(gls_formal_errors(fac))
    if not (np.all(np.isfinite(np.asarray(fac.Lsig))) and np.all(np.isfinite(err)) and np.isfinite(float(chi2))):
        raise NoiseError(f"{psr.name}: noise covariance (or MᵀC⁻¹M) is not positive definite: "
                         "the Cholesky/eigen factor failed")
    dp = np.asarray(dp)
    if not np.all(np.isfinite(dp)):
        raise FitError(f"{psr.name}: fit iteration {iteration}: the GLS step is not finite "
                       f"({', '.join(k for k, x in zip(names, dp) if not np.isfinite(x))})")
    return dp, post, chi2, err, fac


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
    positive definite, naming the pulsar; :class:`~jaxtiming.errors.FitError` (one line: pulsar,
    parameter, iteration, value) when a step leaves the model's domain (:func:`check_domain`),
    the model is not finite at some TOA, or the step is not finite; :class:`~jaxtiming.errors.JaxtimingError` for
    ``maxiter < 1`` or ``tol_sigma <= 0``.

    ``offsets`` are exact sums of the steps; ``values["F0"]`` is the nearest float64 (the phase
    of the iterated model keeps F0's sub-ulp part, see :func:`_carry_f0`), and the result's
    ``remainders`` hold that part (:meth:`FitResult.exact_value`, :meth:`FitResult.par_values`).
    """
    if int(maxiter) != maxiter or maxiter < 1:
        raise JaxtimingError(f"gls_fit: maxiter must be an integer ≥ 1, got {maxiter!r}")
    if not tol_sigma > 0:
        raise JaxtimingError(f"gls_fit: tol_sigma must be > 0, got {tol_sigma!r}")
    names = tuple(psr.fit_names if fit is None else fit)
    arrays = _gls_noise_arrays(psr, noise)
    dp, post, chi2, err, fac = _gls_step(psr, None, names, arrays)
    total = dp
    p = stepped(psr.params, names, dp)
    check_domain(psr.name, p, names, 1)
    n, converged = 1, bool(np.max(np.abs(dp) / err) < tol_sigma)
    while not converged and n < maxiter:
        cur = _carry_f0(psr, names, p, total)            # from the starting pulsar every step
        dp, post, chi2, err, fac = _gls_step(cur, p, names, arrays, iteration=n + 1)
        n += 1
        total = total + dp
        p = stepped(p, names, dp)
        check_domain(psr.name, p, names, n)
        converged = bool(np.max(np.abs(dp) / err) < tol_sigma)
    if not converged and maxiter > 1:
        warnings.warn(f"{psr.name}: GLS fit not converged after {maxiter} steps (last step "
             f"{np.max(np.abs(dp) / err):.2g} σ > {tol_sigma:g} σ)", stacklevel=3)
    # the model's F0 = p["F0"] + f0_lo
    f0_lo = _carry_f0(psr, names, p, total).data.get("f0_lo", 0.0) if "F0" in names else 0.0
    post = np.asarray(post)
    ntoa = len(psr.toas)
    refit, chi2_refit = _gls_refit(psr, names, p, total, fac)
    sig = np.asarray(noise.sigma_s())
    r0 = np.asarray(psr.residuals())
    extra = {} if refit is None else {
        "refit_residuals_s": refit[:ntoa], "wrms_us": weighted_rms(refit[:ntoa], sig) * 1e6,
        "prefit_residuals_s": r0, "prefit_wrms_us": weighted_rms(r0, sig) * 1e6}
    return FitResult(fitter="gls", names=names, values={k: p[k] for k in names},
                     offsets=total, formal_error=err, chi2=float(chi2) if refit is None else chi2_refit,
                     chi2_linearised=float(chi2), dof=len(post) - len(names),
                     postfit_residuals_s=post[:ntoa], factor=fac, iterations=n, converged=converged,
                     noise=getattr(noise, "source", ""), tol_sigma=tol_sigma,
                     remainders=_remainders(psr, names, f0_lo), **extra,
                     **_dm_block(psr, None, post, refit, None if refit is None else
                                 np.concatenate([sig, np.asarray(psr.dm_sigma)]) if _wideband(psr) else sig))


def _gls_refit(psr, names, p, total, fac):
    """The model re-evaluated at the fitted values (stacked [time; DM] for a wideband pulsar) and
    its χ² = rᵀC⁻¹r, with the Offset's direction projected out in the C⁻¹ metric when it is fitted
    (the residuals wrap each TOA to its nearest pulse before the Offset, as in :func:`_refit_chi2`);
    ``(None, nan)`` for objects that cannot be re-evaluated (test doubles without a model)."""
    if not hasattr(psr, "data"):
        return None, float("nan")
    cur = _carry_f0(psr, names, p, total)
    r = np.asarray(cur.residuals(p))
    if _wideband(psr):
        r = np.concatenate([r, np.asarray(cur.dm_residuals(p))])
    if "Offset" in names:
        u = np.asarray(fac.M)[:, names.index("Offset")]
        cu = gls_cinv_host(fac, u)
        r = r - u * (float(cu @ r) / float(cu @ u))
    return r, float(r @ gls_cinv_host(fac, r))
