"""Fits of one pulsar: one call, :func:`fit`, one result type, :class:`FitResult`.

* :func:`fit` — ``fitter="wls"`` (weights 1/σ²) or ``"gls"`` (a noise model's covariance),
  ``iterations`` Gauss–Newton steps; :func:`wls_fit` and :func:`gls_fit` are its two bodies.
* The batched algebra the Monte Carlo and the prediction use: :func:`wls_factor` /
  :func:`wls_apply` / :func:`formal_errors` (factor once, fit a batch of residual vectors by one
  product), :func:`gls_factor` / :func:`gls_apply` / :func:`gls_whiten` (C = N + U J Uᵀ + F Φ Fᵀ
  by Sherman–Morrison and Woodbury), :func:`fit_covariance` (P C Pᵀ); ``*_host``: the same bodies
  in numpy/LAPACK.
* :func:`residuals_report` and :func:`plot_residuals` — what ``jaxtiming residuals`` prints and draws.

Modules: ``_ops`` (the array operations in JAX and numpy) → ``wls``, ``gls`` → ``result`` →
``fitter`` → ``residuals``.
"""

from jaxtiming.fit.fitter import FITTERS, GLS_TOL_SIGMA, compile_fit, fit, gls_fit, wls_fit
from jaxtiming.fit.gls import (
    GLS,
    fit_covariance,
    fit_covariance_host,
    gls_apply,
    gls_cinv,
    gls_cinv_host,
    gls_factor,
    gls_factor_host,
    gls_formal_errors,
    gls_whiten,
)
from jaxtiming.fit.residuals import contributions, orbital_phase, plot_residuals, residuals_report
from jaxtiming.fit.result import FitResult, weighted_rms
from jaxtiming.fit.wls import (
    DEGENERACY_THRESHOLD,
    WLS,
    check_degeneracy,
    degeneracy_from_svd,
    formal_errors,
    wls_apply,
    wls_factor,
    wls_factor_host,
    wls_factor_svd,
    wls_solve_host,
)

__all__ = ["fit", "wls_fit", "gls_fit", "compile_fit", "FITTERS", "GLS_TOL_SIGMA", "FitResult", "weighted_rms",
           "WLS", "wls_factor", "wls_factor_host", "wls_factor_svd", "wls_solve_host", "wls_apply",
           "formal_errors", "check_degeneracy", "degeneracy_from_svd", "DEGENERACY_THRESHOLD",
           "GLS", "gls_factor", "gls_factor_host", "gls_apply", "gls_cinv", "gls_cinv_host", "gls_formal_errors",
           "gls_whiten",
           "fit_covariance", "fit_covariance_host",
           "residuals_report", "contributions", "orbital_phase", "plot_residuals"]
