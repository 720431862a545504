"""The GW background under any linear fit (WLS or GLS): exact prediction and its Monte-Carlo check.

Every fit here is a fixed linear map of the residuals, δp = P r: WLS, P = (MᵀWM)⁻¹MᵀW with the
noise model's white σ; GLS, P = (MᵀC_fit⁻¹M)⁻¹MᵀC_fit⁻¹ with C_fit the noise model's
covariance (white + ECORR + red/DM) and, with ``gls_gwb=True``, the background's own
covariance too.  For residuals of any true covariance C_true the fitted offsets have, exactly,

    Cov(δp) = P C_true Pᵀ,     C_true = N + U J Uᵀ + F_n Φ_n F_nᵀ + F_g diag(v) F_gᵀ,

(white, ECORR, the noise model's Fourier GPs and the background's quadrature basis of
:func:`jaxtiming.predict.gwb_basis`), assembled term by term from P and the low-rank pieces
(:func:`jaxtiming.fit.fit_covariance`: no N × N matrix).  The error ratio of parameter j is
sqrt(Cov(δp)_jj) / σ_j, σ_j that fit's formal error (WLS: sqrt diag (MᵀWM)⁻¹, unscaled; GLS:
sqrt diag (MᵀC_fit⁻¹M)⁻¹).  When C_fit = C_true, P C_true Pᵀ = (MᵀC⁻¹M)⁻¹ and every ratio is 1.

The GLS factor with the background is the Woodbury factor of :func:`jaxtiming.fit.gls_factor`:
O(N k²) work and N × k memory for k basis columns (2J = 16 n_bins with the quadrature basis as
it is; ~70–80 for the 9-year pulsars with its low-rank form,
:meth:`jaxtiming.predict.InterpolatedBasis.low_rank`, which the impact report uses).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import fit_covariance, fit_covariance_host, gls_factor, gls_factor_host, wls_factor, wls_factor_host
from jaxtiming.gwb.spectra import BANDS, as_spectrum
from jaxtiming.noise import stack_dm_rows
from jaxtiming.predict.basis import gwb_basis

__all__ = ["FITTERS", "GWBTruth", "fit_factor", "exact_covariance", "FitPrediction", "predict_fit",
           "predict_fit_from_pulsar", "pulsar_fit_inputs"]

FITTERS = ("wls", "gls")

# one compiled program per problem shape (eagerly, each of their operations would compile alone)
_wls_factor = jax.jit(wls_factor)
_fit_covariance = jax.jit(fit_covariance)


@dataclass(frozen=True)
class GWBTruth:
    """The background as a low-rank covariance F diag(v) Fᵀ at the TOAs (F (N, k), v (k,) [s²]),
    with what it was made from (for reports)."""

    F: np.ndarray
    v: np.ndarray
    amplitude: float
    spectrum: object
    band: tuple
    n_bins: int
    pulsar_term: bool = True
    t_s: np.ndarray | None = None

    @classmethod
    def from_times(cls, t_s, *, spectrum, amplitude, band=(1e-9, 1e-7), pulsar_term=True, n_bins=200):
        spec = as_spectrum(spectrum)
        F, v = gwb_basis(t_s, spectrum=spec, amplitude=amplitude, band=band, pulsar_term=pulsar_term,
                         n_bins=n_bins)
        return cls(F=F, v=v, amplitude=float(amplitude), spectrum=spec, band=tuple(float(b) for b in band),
                   n_bins=int(n_bins), pulsar_term=bool(pulsar_term), t_s=np.asarray(t_s, dtype=np.float64))

    def with_dm_rows(self) -> GWBTruth:
        """The background on a wideband pulsar's stacked data [time; DM]: the same basis on the
        TOA rows and zero rows for the DM measurements (the background delays the pulses; it
        does not change the dispersion measured with them)."""
        return dataclasses.replace(self, F=np.vstack([self.F, np.zeros_like(self.F)]))


def fit_factor(M, noise, *, fitter="wls", gwb: GWBTruth | None = None, host: bool = False):
    """The factored fit (``.P``, ``.cov``) of design matrix ``M`` (N, npar) under noise model
    ``noise`` (a :class:`~jaxtiming.noise.NoiseModel`): ``"wls"`` with its white σ, or ``"gls"``
    with its full covariance plus, when ``gwb`` is given, the background's.

    ``host=True`` factors in numpy (:func:`jaxtiming.fit.gls_factor_host`, the same body as the
    jitted factor): no XLA program is compiled for the problem's shapes, which is what a loop over
    the pulsars of a release (each its own N, npar and k) wants."""
    sig = np.asarray(noise.sigma_s())
    if fitter not in FITTERS:
        raise JaxtimingError(f"fitter must be one of {FITTERS}, got {fitter!r}")
    if fitter == "wls" and gwb is not None:
        raise JaxtimingError("gls_gwb applies to the GLS fitter only (--fitter gls)")
    ep, J = noise.ecorr()
    F, phi = noise.basis()
    if gwb is not None:
        F, phi = np.hstack([F, gwb.F]), np.concatenate([phi, gwb.v])
    if host:
        fac = (wls_factor_host(M, sig) if fitter == "wls" else gls_factor_host(M, sig, ep, J, F, phi))
    elif fitter == "wls":
        fac = _wls_factor(jnp.asarray(M), jnp.asarray(sig))
    else:
        fac = gls_factor(jnp.asarray(M), jnp.asarray(sig), jnp.asarray(ep), jnp.asarray(J), jnp.asarray(F),
                         jnp.asarray(phi))
    if not np.all(np.isfinite(np.asarray(fac.cov))):
        raise JaxtimingError(f"{noise.psr}: {fitter.upper()} factor failed (covariance or MᵀC⁻¹M not "
                             "positive definite)")
    return fac


def exact_covariance(P, noise, gwb: GWBTruth | None, *, host: bool = False):
    """P C_true Pᵀ [par units²] for C_true = the noise model's covariance (+ the background's);
    ``host=True`` in numpy (:func:`jaxtiming.fit.fit_covariance_host`)."""
    ep, J = noise.ecorr()
    bases = [(F, phi) for F, phi in [noise.basis()] + ([(gwb.F, gwb.v)] if gwb is not None else [])
             if F.shape[1]]
    var = noise.sigma_s() ** 2
    ecorr = (ep, J) if len(J) else None
    if host:
        return fit_covariance_host(P, white_var=var, ecorr=ecorr, bases=bases)
    return np.asarray(_fit_covariance(jnp.asarray(P), white_var=jnp.asarray(var),
                                      ecorr=None if ecorr is None else tuple(jnp.asarray(x) for x in ecorr),
                                      bases=[(jnp.asarray(F), jnp.asarray(phi)) for F, phi in bases]))


@dataclass(frozen=True)
class FitPrediction:
    """Exact prediction for one fit: ``formal_error`` (npar,), ``covariance`` = P C_true Pᵀ
    (npar, npar), ``std`` = sqrt of its diagonal, ``ratio`` = std / formal_error, and the factor."""

    names: tuple
    fitter: str
    gls_gwb: bool
    formal_error: np.ndarray
    covariance: np.ndarray
    std: np.ndarray
    ratio: np.ndarray
    factor: object
    seconds: float


def predict_fit(M, noise, gwb: GWBTruth | None, *, names, fitter="wls", gls_gwb=False,
                fit_noise=None) -> FitPrediction:
    """Exact error ratios of the ``fitter`` fit when the residuals hold the noise model's noise
    plus the background ``gwb`` (None: noise only).  ``gls_gwb``: the GLS covariance includes
    the background (needs ``gwb``).  ``fit_noise``: the noise model the fit assumes, when it is
    not the true one (e.g. with a ``gw`` block on the k/T basis, as enterprise and PINT fit a
    common process); default ``noise``."""
    if gls_gwb and gwb is None:
        raise JaxtimingError("gls_gwb=True needs a background (an amplitude)")
    if fit_noise is not None and fit_noise.ntoa != noise.ntoa:
        raise JaxtimingError(f"{noise.psr}: fit_noise has {fit_noise.ntoa} TOAs, the noise model {noise.ntoa}")
    t0 = time.perf_counter()
    fac = fit_factor(M, noise if fit_noise is None else fit_noise, fitter=fitter, gwb=gwb if gls_gwb else None)
    cov = exact_covariance(fac.P, noise, gwb)
    fe = np.sqrt(np.diag(np.asarray(fac.cov)))
    std = np.sqrt(np.diag(cov))
    return FitPrediction(names=tuple(names), fitter=fitter, gls_gwb=bool(gls_gwb), formal_error=fe,
                         covariance=cov, std=std, ratio=std / fe, factor=fac,
                         seconds=time.perf_counter() - t0)




def predict_fit_from_pulsar(psr, amplitudes, noise, *, spectrum="powerlaw", band=None, pulsar_term=True,
                            fitter="wls", gls_gwb=False) -> list:
    """:func:`predict_fit` for a :class:`~jaxtiming.pulsar.Pulsar` at each of ``amplitudes``: the
    true covariance is the bound noise model ``noise`` plus the background of ``spectrum`` (a
    name or :class:`~jaxtiming.gwb.spectra.Spectrum`) in ``band`` [Hz] (default the spectrum's
    band, else 1e-9–1e-7 Hz), at the pulsar's TDB times; one :class:`FitPrediction` per amplitude."""
    spec = as_spectrum(spectrum)
    band = band or spec.band or BANDS["normal"]
    t = np.asarray(psr.data["dt_hi"]) + np.asarray(psr.data["dt_lo"])
    M, noise = pulsar_fit_inputs(psr, noise)
    names = list(psr.fit_names)

    def truth(A):
        g = GWBTruth.from_times(t, spectrum=spec, amplitude=A, band=band, pulsar_term=pulsar_term)
        return g.with_dm_rows() if psr.is_wideband else g

    return [predict_fit(M, noise, truth(A), names=names, fitter=fitter, gls_gwb=gls_gwb) for A in amplitudes]


def pulsar_fit_inputs(psr, noise):
    """``(M, noise)`` of a pulsar's fit: its design matrix and bound noise model, or for a wideband
    pulsar the stacked [time; DM] design matrix and :func:`~jaxtiming.noise.stack_dm_rows` of the
    noise model (the joint fit of :func:`jaxtiming.fit.fit`)."""
    if not psr.is_wideband:
        return np.asarray(psr.design_matrix()), noise
    _, _, M, Md = psr.wideband_blocks()
    return np.vstack([M, Md]), stack_dm_rows(noise, psr.dm_sigma)
