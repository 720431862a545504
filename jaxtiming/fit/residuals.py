"""Pre- and post-fit timing residuals of real data: weighted rms, reduced χ², the size of each
delay component, and the residual plot (``jaxtiming residuals``).

Which uncertainties: every weighted quantity here (weighted rms, χ², the WLS fit) uses the TOA
uncertainties σ of :attr:`jaxtiming.toas.container.Toas.error_us`, that is the tim file's errors after its
own EFAC/EQUAD/T2EFAC/T2EQUAD/GLOBAL_EFAC commands **and** the par file's white-noise terms
(``T2EFAC``/``T2EQUAD``, TempoNest ``TNEF``/``TNEQ``; see :func:`jaxtiming.noise.apply_par_white_noise`).
``ECORR`` and red-noise terms are reported but not in the weights.  The weighted rms is taken about
the weighted mean, with weights 1/σ² (Tempo2's "rms" with ``MODE 1``).

Host-side glue: numpy and matplotlib (Agg); the model functions it calls are pure JAX.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from jaxtiming.fit.fitter import wls_fit
from jaxtiming.fit.result import weighted_rms
from jaxtiming.model.timing import delays

if TYPE_CHECKING:       # annotations only: the fit layer does not import the pulsar layer's astropy
    from jaxtiming.pulsar import Pulsar

__all__ = ["residuals_report", "contributions", "orbital_phase", "plot_residuals"]


def residuals_report(psr: Pulsar, *, fit: bool = True, iterations: int = 2, downhill: bool = False) -> dict:
    """Pre-fit (and with ``fit``, post-fit) residuals of a pulsar.

    Returns
    -------
    dict
        ``ntoa``; ``prefit``: ``wrms_us``, ``residuals_s``; with ``fit``, ``postfit``:
        ``wrms_us``, ``chi2_reduced``, ``chi2``, ``chi2_linearised``, ``dof``, ``residuals_s``,
        ``fit`` (the FitResult).  Post-fit is the model re-evaluated at the fitted values
        (``FitResult.refit_residuals_s``, the wrms and χ² every command reports), not the
        linearised r − MΔp.  Residuals are in seconds, weighted mean not removed.  A wideband
        pulsar's report adds ``dm``: ``prefit_wrms``, ``postfit_wrms`` [pc cm⁻³] of its DM residuals,
        ``residuals`` (pre-fit, pc cm⁻³) and ``ndm`` (the fit is the joint one of both blocks).

    Raises
    ------
    FitError
        When the fit leaves the model's domain or its solve fails (:func:`jaxtiming.fit.wls_fit`);
        ``downhill=True`` halves such steps instead (PINT's ``DownhillWLSFitter`` rule, warned).
    """
    sigma = np.asarray(psr.toas.error_us) * 1e-6
    r0 = psr.residuals()
    out = {"ntoa": len(r0), "prefit": {"wrms_us": weighted_rms(r0, sigma) * 1e6, "residuals_s": r0}}
    if psr.is_wideband:
        d0 = psr.dm_residuals()
        out["dm"] = {"ndm": len(d0), "residuals": d0, "prefit_wrms": weighted_rms(d0, psr.dm_sigma)}
    if fit:
        res = wls_fit(psr, iterations=iterations, downhill=downhill)
        out["postfit"] = {"wrms_us": float(res.wrms_us), "chi2_reduced": float(res.chi2_reduced),
                          "chi2": float(res.chi2), "chi2_linearised": float(res.chi2_linearised),
                          "dof": int(res.dof), "residuals_s": np.asarray(res.refit_residuals_s), "fit": res}
        if psr.is_wideband:
            out["dm"]["postfit_wrms"] = float(res.dm_wrms)
    return out


def contributions(psr: Pulsar, components=None, *, iterations: int = 2) -> dict:
    """How large each delay component is, shown by switching it off.

    For each component (keys of :func:`jaxtiming.model.timing.delays`; default all but
    ``astrometry`` and ``binary``, which cannot be switched off without losing phase
    connection), the model is refitted with that component set to zero (columns that become
    identically zero are dropped) and the post-fit weighted rms is reported beside the full
    model's, with the component's own rms and peak-to-peak [µs].

    Returns
    -------
    dict name -> {"std_us", "ptp_us", "wrms_off_us", "wrms_us", "delta_us"}
    """
    d = {k: np.asarray(v) for k, v in delays(psr.params, psr.data, spec=psr.spec).items()}
    if components is None:
        components = [k for k in d if k not in ("astrometry", "binary")]
    base = wls_fit(psr, iterations=iterations).wrms_us
    sigma = np.asarray(psr.toas.error_us) * 1e-6
    out = {}
    for k in components:
        if k not in d:
            continue
        q = dataclasses.replace(psr, spec=dataclasses.replace(psr.spec, off=(*psr.spec.off, k)))
        M = q.design_matrix()
        keep = tuple(n for n, c in zip(q.fit_names, np.linalg.norm(M / sigma[:, None], axis=0)) if c > 0)
        wr = wls_fit(q, fit=keep, iterations=iterations).wrms_us
        out[k] = {"std_us": float(d[k].std() * 1e6), "ptp_us": float(np.ptp(d[k]) * 1e6),
                  "wrms_off_us": float(wr), "wrms_us": float(base), "delta_us": float(wr - base)}
    return out


def orbital_phase(psr: Pulsar) -> np.ndarray | None:
    """Orbital phase in [0, 1) from T0 and PB (PBDOT neglected; for plots), None if not binary."""
    p = psr.params
    if psr.spec.binary is None or "PB" not in p or "T0" not in p:
        return None
    t = (np.asarray(psr.toas.tdb_int) - np.floor(p["T0"])) + (np.asarray(psr.toas.tdb_frac) - (p["T0"] % 1.0))
    return np.mod(t / p["PB"], 1.0)


def plot_residuals(psr: Pulsar, report: dict, path) -> None:
    """Residuals [µs] with error bars against MJD and, for a binary, against orbital phase
    (pre-fit, and post-fit when present), to ``path`` (matplotlib, Agg backend)."""
    # lazy: matplotlib costs 0.4 s to import and only the figures need it
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib, once the Agg backend is chosen

    mjd = psr.toas.tdb_mjd
    err = np.asarray(psr.toas.error_us)
    phase = orbital_phase(psr)
    rows = [("pre-fit", report["prefit"])] + ([("post-fit", report["postfit"])] if "postfit" in report else [])
    ncol = 2 if phase is not None else 1
    fig, axes = plt.subplots(len(rows), ncol, figsize=(6 * ncol, 3.2 * len(rows)), squeeze=False)
    w = 1.0 / err**2
    for i, (label, rep) in enumerate(rows):
        r = np.asarray(rep["residuals_s"]) * 1e6
        r = r - np.sum(w * r) / np.sum(w)
        title = f"{psr.name} {label}: wrms {rep['wrms_us']:.3f} µs"
        if "chi2_reduced" in rep:
            title += f", χ²/dof {rep['chi2_reduced']:.2f}"
        xs = [("MJD (TDB)", mjd)] + ([("orbital phase", phase)] if phase is not None else [])
        for j, (xl, x) in enumerate(xs):
            ax = axes[i, j]
            ax.errorbar(x, r, yerr=err, fmt=".", ms=2, lw=0.5, alpha=0.7)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel(xl)
            ax.set_ylabel("residual (µs)")
            ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


