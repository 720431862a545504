"""The result of a fit, one type for every fitter (WLS, GLS), and the weighted rms.

Host-side numpy: no JAX transforms apply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from jaxtiming.io.par import format_exact

__all__ = ["FitResult", "weighted_rms"]


def weighted_rms(r, sigma):
    """Weighted rms [same unit as r] about the weighted mean, weights 1/σ²."""
    w = 1.0 / np.asarray(sigma) ** 2
    r = np.asarray(r)
    mean = np.sum(w * r) / np.sum(w)
    return float(np.sqrt(np.sum(w * (r - mean) ** 2) / np.sum(w)))


@dataclass
class FitResult:
    """A fit of one pulsar (values in par-file units).

    Attributes
    ----------
    fitter : ``"wls"`` or ``"gls"``
    names : the fitted columns (``Offset`` first)
    values : {name: fitted value}; offsets : Δp (fitted − starting values), exact sums of the steps
    formal_error : 1-σ errors of the last linearised step, unscaled
    chi2, dof : χ² and its degrees of freedom: of the model re-evaluated at the fitted values
        (``refit_residuals_s``; GLS: rᵀC⁻¹r with the noise model's covariance), the number every
        command reports
    chi2_linearised : χ² of the last linearised step, r − MΔp (what PINT's ``fit_toas`` returns;
        equal to ``chi2`` unless the step is nonlinear)
    postfit_residuals_s : r − M Δp of the last step [s]
    prefit_residuals_s : the residuals at the starting values [s] (WLS)
    refit_residuals_s : the model re-evaluated at the fitted values [s] (WLS: what PINT's
        ``WLSFitter`` and Tempo2 report after a fit; equal to ``postfit_residuals_s`` unless the
        step is nonlinear)
    wrms_us, prefit_wrms_us : weighted rms [µs] of the re-evaluated post-fit residuals
        (``refit_residuals_s``) and of the pre-fit residuals (WLS)
    factor : the GLS factor (:class:`~jaxtiming.fit.GLS`, for :func:`~jaxtiming.fit.gls_apply`
        on more residual vectors); None for WLS
    iterations : linearised steps taken; converged : whether the last met the convergence rule
        (:data:`~jaxtiming.fit.GLS_TOL_SIGMA`; for one step it only says so)
    noise : what the GLS covariance is (the source of the noise model); empty for WLS
    remainders : {name: r} the part of a fitted value below its float64 ``values[name]`` that the
        model adds (F0's ``f0_lo``, the sub-ulp remainder of F0 the spin phase carries; a fitted
        epoch's exact reference, T0/TASC): the model's value is ``values[name] + r``, exactly
        (:meth:`exact_value`).  A float64 F0 of ~300 Hz is resolved to ½ ulp ≈ 3e-14 Hz (1e-3 of
        J2317+1439's published NANOGrav 12.5-year σ(F0), and the size of a converging fit's last
        steps): a value written without its remainder moves by up to that much.
    dm_prefit_residuals, dm_postfit_residuals, dm_refit_residuals : wideband fits only (else
        None): the DM block [pc cm⁻³] as the time block above (pre-fit WLS, last linearised
        step, re-evaluated WLS); dm_wrms [pc cm⁻³] of the re-evaluated DM residuals.  χ² and dof
        then count both blocks (dof = 2 N_TOA − npar, PINT's ``WidebandTOAFitter``); ``wrms_us``
        is the time block's.
    """

    names: tuple
    values: dict
    offsets: np.ndarray
    formal_error: np.ndarray
    chi2: float
    dof: int
    postfit_residuals_s: np.ndarray = field(repr=False)
    fitter: str = "wls"
    formal_error_scaled: np.ndarray | None = None
    wrms_us: float = math.nan
    prefit_wrms_us: float = math.nan
    prefit_residuals_s: np.ndarray | None = field(default=None, repr=False)
    refit_residuals_s: np.ndarray | None = field(default=None, repr=False)
    factor: object = field(default=None, repr=False)
    iterations: int = 1
    converged: bool = True
    noise: str = ""
    tol_sigma: float | None = None
    chi2_linearised: float | None = None
    remainders: dict = field(default_factory=dict)
    dm_prefit_residuals: np.ndarray | None = field(default=None, repr=False)
    dm_postfit_residuals: np.ndarray | None = field(default=None, repr=False)
    dm_refit_residuals: np.ndarray | None = field(default=None, repr=False)
    dm_wrms: float | None = None

    def __post_init__(self):
        if self.chi2_linearised is None:
            self.chi2_linearised = self.chi2
        if self.formal_error_scaled is None:
            self.formal_error_scaled = np.asarray(self.formal_error) * math.sqrt(self.chi2_reduced)

    @property
    def chi2_reduced(self) -> float:
        """χ² / dof (NaN without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else math.nan

    def exact_value(self, name: str) -> Fraction:
        """The fitted value of ``name`` as the model holds it, exactly: ``values[name]`` plus its
        remainder (:attr:`remainders`)."""
        return Fraction(float(self.values[name])) + Fraction(float(self.remainders.get(name, 0.0)))

    def value_text(self, name: str) -> str:
        """The fitted value of ``name`` as a decimal string with every digit the model holds
        (:func:`jaxtiming.io.par.format_exact`: ``repr`` of the float64 where there is no
        remainder), in par-file units as ``values``."""
        return format_exact(self.exact_value(name))

    def par_values(self) -> dict:
        """``{name: value}`` of the fitted par-file parameters (``Offset`` left out) for
        :func:`jaxtiming.io.par.write_par`'s ``params``: exact (a Fraction) where the value has a
        remainder, so that the par file written reads back as the fitted value."""
        return {k: self.exact_value(k) if self.remainders.get(k) else float(self.values[k])
                for k in self.names if k != "Offset"}

    def to_dict(self) -> dict:
        """The ``jaxtiming fit --json`` layout: per parameter its value (``value`` the float64,
        ``value_text`` the decimal string with every digit, :meth:`value_text`), formal error and
        the error scaled by √χ²ᵣ; χ², dof, χ²ᵣ; the WLS weighted rms, or the GLS noise and
        iterations."""
        out = {"fitter": self.fitter}
        if self.fitter == "gls":
            out["noise"] = self.noise
        out["parameters"] = {k: {"value": float(self.values[k]), "value_text": self.value_text(k),
                                 "formal_error": float(e), "formal_error_scaled": float(s)}
                             for k, e, s in zip(self.names, self.formal_error, self.formal_error_scaled)}
        if self.fitter == "wls":
            out["wrms_us"] = float(self.wrms_us)
        if self.dm_wrms is not None:
            out["dm_wrms"] = float(self.dm_wrms)
        out.update({"chi2_reduced": float(self.chi2_reduced), "chi2": float(self.chi2), "dof": int(self.dof)})
        if self.fitter == "gls":
            out.update({"iterations": int(self.iterations), "converged": bool(self.converged),
                        "tol_sigma": self.tol_sigma})
        return out
