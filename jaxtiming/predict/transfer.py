"""Transfer functions: the fraction of a sinusoid of each frequency that survives the fit, per parameter."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from jaxtiming.constants import DAY_S, YEAR_S
from jaxtiming.predict.wls import _weighted_fit


def transfer_functions(M, sigma_s, t_s, freqs):
    """Response of the linearised fit to a unit-amplitude sinusoid of each frequency [Hz].

    Returns ``response`` (F, npar) = |G_j(f)|²/σ_j² with G = P e^{2πift} (the sinusoid's
    absorption by parameter j in units of its formal error) and ``absorbed`` (F,) =
    ‖M P e‖²_W / ‖e‖²_W, the fraction of the sinusoid's (weighted) power the fit removes.
    The picture behind the paper's spectral-leakage argument (its Sect. 4.1).
    """
    t = jnp.asarray(t_s)
    tau = t - 0.5 * (jnp.max(t) + jnp.min(t))
    P, cov = _weighted_fit(M, sigma_s)
    e = jnp.exp(2j * math.pi * tau[:, None] * jnp.asarray(freqs)[None, :])        # (N, F)
    G = P.astype(e.dtype) @ e                                                    # (npar, F)
    w = 1.0 / sigma_s**2
    fitted = M.astype(e.dtype) @ G
    absorbed = jnp.sum(w[:, None] * jnp.abs(fitted) ** 2, 0) / jnp.sum(w[:, None] * jnp.abs(e) ** 2, 0)
    return {"response": (jnp.abs(G) ** 2 / jnp.diag(cov)[:, None]).T, "absorbed": absorbed}


def plot_transfer_functions(freqs, tf, names, *, path=None, band=None, span_s=None, pb_days=None,
                            params=("F0", "F1", "PX", "PMRA", "PMDEC", "PB")):
    """Figure of :func:`transfer_functions` over ``freqs`` with the band edges, 1/T, 1/yr, 2/yr and
    1/PB marked (matplotlib, Agg).  Returns the figure; saved to ``path`` when given."""
    # lazy: matplotlib costs 0.4 s to import and only the figures need it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib, once the Agg backend is chosen

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    resp = np.asarray(tf["response"])
    for k in params:
        if k in names:
            a1.loglog(freqs, resp[:, names.index(k)], label=k)
    a2.semilogx(freqs, np.asarray(tf["absorbed"]), color="k")
    marks = {"1/yr": 1 / YEAR_S, "2/yr": 2 / YEAR_S}
    if span_s:
        marks["1/T"] = 1 / span_s
    if pb_days:
        marks["1/PB"] = 1 / (pb_days * DAY_S)
    for ax in (a1, a2):
        for lab, f in marks.items():
            ax.axvline(f, ls=":", color="grey")
            ax.text(f, ax.get_ylim()[1], lab, fontsize=7, rotation=90, va="top")
        for f in band or ():
            ax.axvline(f, ls="--", color="r", lw=0.8)
    a1.set_ylabel("|G_j(f)|² / σ_j²  (unit sinusoid)")
    a1.legend(fontsize=7)
    a2.set_ylabel("fraction of power absorbed")
    a2.set_xlabel("frequency [Hz]")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig
