# %% [markdown]
# # One pulsar, interactively: load, simulate, sweep, plot
#
# jupytext percent script (open it as a notebook with `jupytext --to notebook`, or run it with
# `python notebooks/explore_pulsar.py`).  `JAXTIMING_QUICK=1` (set by the tests) keeps it fast.
# Set `PAR` and `TIM` to your own files to explore them instead of a built-in pulsar.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxtiming as jt  # noqa: E402
from jaxtiming.montecarlo import inject_residuals  # noqa: E402
from jaxtiming.predict import predict_from_pulsar  # noqa: E402

QUICK = bool(os.environ.get("JAXTIMING_QUICK"))
PAR, TIM = os.environ.get("PAR"), os.environ.get("TIM")
psr = jt.load_pulsar(PAR, TIM) if PAR and TIM else jt.builtin_pulsar("J1713+0747")
print(psr.name, len(psr.toas), "TOAs; fitted:", ", ".join(psr.fit_names))

# %% [markdown]
# ## The unperturbed fit

# %%
fit = jt.fit(psr)
print(f"post-fit wrms {fit.wrms_us:.4f} us, reduced chi2 {fit.chi2_reduced:.3f} "
      "(a built-in pulsar's TOAs are noise-free: zero)")

# %% [markdown]
# ## One GWB realisation (Tempo2's plane-wave algorithm) and its refit

# %%
A = 1e-14
gw, cfg = inject_residuals(psr, A, sources=300 if QUICK else 1000, seed=1)
M = psr.design_matrix()
fac = jt.wls_factor(M, psr.sigma_s)
white = np.asarray(psr.sigma_s) * np.random.default_rng(1).standard_normal(len(psr.toas))
dp, post, chi2 = (np.asarray(x) for x in jt.wls_apply(fac, gw[0] + white))
t_yr = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"]) / 3.15576e7
fig, ax = plt.subplots(figsize=(7, 3))
ax.plot(t_yr, gw[0] * 1e6, ".", ms=2, label="injected GWB")
ax.plot(t_yr, post * 1e6, ".", ms=2, label="post-fit (GWB + white)")
ax.set_xlabel("years from PEPOCH")
ax.set_ylabel("µs")
ax.legend(fontsize=8)
fig.savefig(os.path.join(os.environ.get("TMPDIR", "/tmp"), "explore_realisation.png"), dpi=90)
print(f"one realisation at A = {A:g}: post-fit wrms {np.sqrt(chi2 / np.sum(psr.sigma_s ** -2.0)) * 1e6:.3f} us")

# %% [markdown]
# ## A small sweep, and the exact prediction beside it

# %%
amps = np.geomspace(1e-15, 1e-13, 4 if QUICK else 20)
out = jt.sweep(psr, jt.SweepConfig(amplitudes=tuple(amps), realisations=100 if QUICK else 1000,
                                   sources=300 if QUICK else 1000))
pred = predict_from_pulsar(psr, amps, M=M)
j = list(psr.fit_names).index("PX")
mc = out["offset"][:, :, j].std(axis=1, ddof=1) / out["formal_error"][:, 0, j]
for a, m, p in zip(amps, mc, np.asarray(pred["ratio"])[:, j]):
    print(f"A = {a:.2e}: PX error ratio Monte Carlo {m:.3g}, exact prediction {p:.3g}")
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.loglog(amps, mc, "o", label="Monte Carlo")
ax.loglog(amps, np.asarray(pred["ratio"])[:, j], "-", label="exact prediction")
ax.set_xlabel("A")
ax.set_ylabel("PX error ratio")
ax.legend(fontsize=8)
fig.savefig(os.path.join(os.environ.get("TMPDIR", "/tmp"), "explore_sweep.png"), dpi=90)
