# %% [markdown]
# # Exact, differentiable predictions of GWB-induced parameter corruption
#
# jupytext percent script (open it as a notebook with `jupytext --to notebook`, or run it with
# `python notebooks/predict_gradients.py`).  `JAXTIMING_QUICK=1` (set by the tests) keeps it fast.
#
# For the linearised fit δp = P r a Gaussian background of covariance C gives Cov(δp) = P C Pᵀ,
# so every error ratio of the paper's tables is a closed-form, differentiable function of the
# amplitude, the spectrum, the band and the TOA uncertainties.

# %%
import os

import jax
import jax.numpy as jnp
import numpy as np

import jaxtiming as jt
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.predict import predict

QUICK = bool(os.environ.get("JAXTIMING_QUICK"))
psrs = {name: jt.builtin_pulsar(name) for name in ("J0437-4715", "J1713+0747")}
spec = as_spectrum("powerlaw")


def setup(psr):
    return jnp.asarray(psr.design_matrix()), psr.sigma_s, psr.data["dt_hi"] + psr.data["dt_lo"]


# %% [markdown]
# ## Error ratios against amplitude (no Monte Carlo)

# %%
amps = np.geomspace(1e-15, 1e-13, 20 if QUICK else 200)
for name, psr in psrs.items():
    M, s, t = setup(psr)
    pr = predict(M, s, t, amps, spectrum=spec)
    j = list(psr.fit_names).index("PX")
    print(f"{name}: PX error ratio at A = 1e-15, 1e-14, 1e-13:",
          np.round(np.interp([1e-15, 1e-14, 1e-13], amps, np.asarray(pr["ratio"][:, j])), 2))

# %% [markdown]
# ## Gradients: amplitude, spectral index, and which TOAs matter most

# %%
psr = psrs["J1713+0747"]
M, s, t = setup(psr)
j = list(psr.fit_names).index("PX")


def px_ratio(A, alpha, sigma):
    import dataclasses

    return predict(M, sigma, t, jnp.atleast_1d(A), spectrum=dataclasses.replace(spec, alpha=alpha))["ratio"][0, j]


dA, dalpha, dsigma = jax.grad(px_ratio, argnums=(0, 1, 2))(1e-14, -2.0 / 3.0, s)
print(f"d ratio / d ln A = {float(dA) * 1e-14:.3f},  d ratio / d alpha = {float(dalpha):.3f}")
top = np.argsort(-np.abs(np.asarray(dsigma * s)))[:5]
print("TOAs whose uncertainty matters most (index, MJD, d ratio/d ln sigma):")
for i in top:
    print(f"  {i:4d} {psr.toas.tdb_mjd[i]:.1f} {float(dsigma[i] * s[i]):+.4f}")

# %% [markdown]
# ## How much denser must J1713+0747 be observed for its parallax error ratio at A = 1e-14 to
# ## match J0437-4715's?
#
# Observing k times as densely (same schedule, k TOAs where there was one) acts on the fit as
# σ → σ/√k.  Newton's method on k with the exact derivative from `jax.grad`:

# %%
M0, s0, t0 = setup(psrs["J0437-4715"])
j0 = list(psrs["J0437-4715"].fit_names).index("PX")
target = float(predict(M0, s0, t0, jnp.atleast_1d(1e-14), spectrum=spec)["ratio"][0, j0])


def gap(lnk):
    return px_ratio(1e-14, -2.0 / 3.0, s / jnp.sqrt(jnp.exp(lnk))) - target


lnk = 0.0
for _ in range(6 if QUICK else 12):
    lnk = lnk - float(gap(lnk)) / float(jax.grad(gap)(lnk))
print(f"J0437-4715 PX error ratio at 1e-14: {target:.2f}; J1713+0747 reaches it with "
      f"k = {np.exp(lnk):.2f} times the observations (residual {float(gap(lnk)):.1e})")
