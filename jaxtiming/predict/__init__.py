"""The exact Gaussian prediction of what a background does to a linear fit (no Monte Carlo).

For the linearised fit δp = P r and Gaussian residuals of covariance C, Cov(δp) = P C Pᵀ exactly.

* :func:`predict` / :func:`predict_from_pulsar` — the WLS fit with white noise, as a pure JAX
  function of amplitudes, spectral index, band and TOA uncertainties (differentiable: the
  paper's gradients and upper limits);
* :func:`predict_fit` / :func:`fit_factor` / :func:`exact_covariance` — any linear fit (WLS, GLS
  with a noise model, GLS that also models the background) against a truth of noise plus
  background (:class:`GWBTruth`), on the host;
* :func:`gwb_basis` / :func:`gwb_basis_interpolated` — the background's covariance at the TOAs
  as a quadrature basis (directly, or through Chebyshev nodes);
* :func:`delta_probability`, :func:`upper_limit`, :func:`upper_limit_gradient`,
  :func:`delta_exceedance_probability` — the paper's limit from a timing–reference comparison;
* :func:`transfer_functions` / :func:`plot_transfer_functions`.

Modules: ``basis`` → ``wls`` → ``limits``, ``transfer``; ``general``.
"""

from jaxtiming.predict.basis import (
    INTERP_CHECK_TOAS,
    INTERP_NODES,
    INTERP_TOL,
    LOW_RANK_RTOL,
    InterpolatedBasis,
    gwb_basis,
    gwb_basis_interpolated,
)
from jaxtiming.predict.general import (
    FitPrediction,
    GWBTruth,
    exact_covariance,
    fit_factor,
    predict_fit,
    predict_fit_from_pulsar,
    pulsar_fit_inputs,
)
from jaxtiming.predict.limits import (
    delta_exceedance_probability,
    delta_probability,
    upper_limit,
    upper_limit_gradient,
)
from jaxtiming.predict.transfer import plot_transfer_functions, transfer_functions
from jaxtiming.predict.wls import predict, predict_from_pulsar

__all__ = ["predict", "predict_from_pulsar", "predict_fit", "predict_fit_from_pulsar", "pulsar_fit_inputs",
           "fit_factor",
           "exact_covariance", "GWBTruth",
           "FitPrediction", "gwb_basis", "gwb_basis_interpolated", "InterpolatedBasis", "INTERP_NODES",
           "INTERP_TOL", "INTERP_CHECK_TOAS", "LOW_RANK_RTOL", "delta_probability", "upper_limit",
           "upper_limit_gradient", "delta_exceedance_probability", "transfer_functions",
           "plot_transfer_functions"]
