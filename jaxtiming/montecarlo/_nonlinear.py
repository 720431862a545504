"""The sweep's nonlinear options: an iterated (Gauss–Newton) fit of the full timing model and
phase-wrap emulation.  Direct path only: every realisation's residuals are explicit.

A realisation shifts every TOA's emission time by its injected residual (GWB plus explicit white
noise at the TOA uncertainties), then refits the model from the true parameters, relinearising
``n_iter`` times.  The solar-system vectors are not recomputed for the shifted times (an error
of ≲ |v/c|·R ≈ 1e-4 R).  Pulse numbers:

* without phase-wrap emulation, the true ones (perfect phase connection, however large R);
* with it, the residuals are first taken modulo the pulse period (nearest pulse), then
  re-connected by phase tracking: in time order, each residual is moved by whole periods to within
  half a period of the previous one (``jnp.unwrap``).  ``phase_ok`` is false when the tracked pulse
  numbers differ from the true ones by more than one common integer (phase connection lost).

The first Gauss–Newton step is the linearised fit, with the design matrix of the true parameters
at the unshifted TOAs (the sweep kernel's: the shift changes it by ≲ |R|·|∂M/∂t|/|M|, below 1e-8
relative for residuals of a few pulse periods, and Tempo2 and PINT take it the same way); each
later one relinearises (a ``jax.jacfwd`` at the current parameters) and is halved up to three
times when it would increase χ² (the best candidate is kept), so χ² never increases after it.
Transforms: jit/vmap-safe.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.fit import WLS, formal_errors, wls_apply, wls_factor
from jaxtiming.model.design import design_matrix
from jaxtiming.model.timing import phase, residuals
from jaxtiming.montecarlo._kernel import direct_residuals, source_sinusoids

__all__ = ["NonlinearModel", "nonlinear_batch"]


class NonlinearModel:
    """Host-side pieces of the nonlinear refit of one pulsar (static under jit by identity)."""

    def __init__(self, psr):
        self.params = {k: jnp.asarray(v) for k, v in psr.params.items()}
        big, small = phase(psr.params, psr.data, spec=psr.spec)
        self.pulse_number = jnp.asarray(np.round(np.asarray(big) + np.asarray(small)))
        self.data = dict(psr.data)
        self.spec = psr.spec
        self.fit = tuple(psr.fit_names)
        self.sigma = jnp.asarray(psr.toas.error_us * 1e-6)
        self.order = jnp.asarray(np.argsort(psr.toas.tdb_mjd, kind="stable"))
        self.period = float(1.0 / psr.params["F0"])

    def __hash__(self):
        return id(self)

    def __eq__(self, other):
        return self is other


def _refit_one(model: NonlinearModel, r_inj, n_iter: int, phase_wrap: bool, fac0):
    # the TOA arrives r_inj later: the emission time, hence the phase, moves by +r_inj
    data = dict(model.data, dt_lo=model.data["dt_lo"] + r_inj)
    p0 = model.params
    if phase_wrap:
        big, small = phase(p0, data, spec=model.spec)
        wrapped = (big - jnp.round(big)) + small
        wrapped = wrapped - jnp.round(wrapped)                     # cycles, |.| ≤ ½
        o = model.order
        tracked = jnp.zeros_like(wrapped).at[o].set(jnp.unwrap(wrapped[o], period=1.0))
        pn = jnp.round(big + small - tracked)
        shift = pn - model.pulse_number
        ok = jnp.all(shift == jnp.round(jnp.mean(shift)))
    else:
        pn, ok = model.pulse_number, jnp.asarray(True)
    data["pulse_number"] = pn
    w = 1.0 / model.sigma**2

    def chi2_of(q):
        r = residuals(q, data, spec=model.spec)
        return jnp.sum(w * r * r)

    p = dict(p0)
    chi2 = chi2_of(p)
    for it in range(n_iter):
        r = residuals(p, data, spec=model.spec)
        if it == 0:
            fac = fac0
        else:
            fac = wls_factor(design_matrix(p, data, spec=model.spec, fit=model.fit), model.sigma)
        dp, _, _ = wls_apply(fac, r)
        if it == 0:                      # the first step is the linearised fit, as Tempo2/PINT take it
            p = {**p, **{k: p[k] + dp[i] for i, k in enumerate(model.fit)}}
            chi2 = chi2_of(p)
            continue
        # later steps with step halving: the best of 1, 1/2, 1/4, 1/8 of the step (or no step)
        # by chi2, so that they never increase chi2 (jit-able: fixed candidates)
        cands = [{**p, **{k: p[k] + h * dp[i] for i, k in enumerate(model.fit)}} for h in (1.0, 0.5, 0.25, 0.125)]
        c2 = jnp.stack([chi2_of(q) for q in cands] + [chi2])
        best = jnp.argmin(c2)
        p = {k: jnp.stack([q[k] for q in cands] + [p[k]])[best] for k in p}
        chi2 = c2[best]
    un, sc = formal_errors(fac, chi2)
    offsets = jnp.stack([p[k] - p0[k] for k in model.fit])
    wrms = jnp.sqrt(chi2 / jnp.sum(w)) * 1e6
    return offsets, un, sc, chi2, wrms, ok


def nonlinear_batch(model: NonlinearModel, kern, u, g, white, amplitude, *, spectrum, pulsar_term: bool,
                    poly_sine: bool, n_sources: int, n_iter: int, phase_wrap: bool, with_white: bool):
    """A batch of nonlinear realisations: plane-wave inputs ``u``, ``g`` as the fast path,
    ``white`` (B, N) standard normals for the explicit white noise → (offsets, formal errors,
    scaled formal errors, χ², wrms, phase_ok, largest |GWB residual| over the TOAs [s])."""
    amp, w, psi = source_sinusoids(u, g, amplitude, band=kern.band, spectrum=spectrum, dist_m=kern.dist_m,
                                   pulsar_term=pulsar_term, n_sources=n_sources, poly_sine=poly_sine)
    R = direct_residuals(kern, amp, w, psi)
    peak = jnp.max(jnp.abs(R), axis=-1)           # the GWB's largest |residual| (before the white noise)
    if with_white:
        R = R + white * model.sigma
    fac0 = WLS(P=kern.P, cov=kern.L @ kern.L.T, M=kern.M, weights=kern.weights)
    return (*jax.vmap(lambda r: _refit_one(model, r, n_iter, phase_wrap, fac0))(R), peak)
