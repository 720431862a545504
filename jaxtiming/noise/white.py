"""White noise: EFAC and EQUAD in the Tempo2 and TempoNest conventions.

Per TOA with raw uncertainty σ [s]:

* Tempo2 ``T2EFAC`` f, ``T2EQUAD`` q [s]:  σ'² = f² (σ² + q²)   (EQUAD added before EFAC);
* TempoNest ``TNEF`` f, ``TNEQ`` e [s]:     σ'² = f² σ² + e²     (EQUAD added after EFAC).

Both combine into σ'² = f² (σ² + q²) + e², f = (Π T2EFAC)·TNEF (see :func:`white_arrays`)
(:func:`white_sigma`).  Note PINT 1.1.8 reads ``TNEQ`` as an EQUAD added *before* EFAC
(``ScaleToaError.setup`` turns it into an ``EQUAD``); TempoNest and enterprise's separate
``TNEquadNoise`` signal (``log10_tnequad``, beside ``MeasurementNoise``'s EFAC) add it after,
as here; enterprise's ``log10_t2equad`` is the Tempo2 form.
Transforms: :func:`white_sigma` is pure JAX (jit, vmap, grad safe).
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import jax.numpy as jnp
import numpy as np

__all__ = ["white_sigma", "white_arrays", "apply_par_white_noise", "apply_white_noise", "apply_dm_white_noise"]


def white_sigma(sigma_s, efac, t2equad_s, tnequad_s):
    """White-noise σ [s] per TOA: sqrt(efac² (σ² + t2equad²) + tnequad²); arrays (N,) [s]."""
    return jnp.sqrt(efac**2 * (sigma_s**2 + t2equad_s**2) + tnequad_s**2)


def white_arrays(terms, masks):
    """Host side: per-TOA efac, T2EQUAD [s] and TNEQ [s] from white terms and their TOA masks.

    Several terms on one TOA combine as :func:`jaxtiming.noise.apply_par_white_noise` (and Tempo2)
    applies them: T2EFACs multiply, T2EQUADs add in quadrature, and for TNEF and TNEQ the last
    matching line wins; then efac = (Π T2EFAC) · TNEF.
    """
    n = len(masks[0]) if masks else 0
    t2f, tnf, q2, e = np.ones(n), np.ones(n), np.zeros(n), np.zeros(n)
    for t, m in zip(terms, masks):
        if t.kind == "T2EFAC":
            t2f[m] *= t.x
        elif t.kind == "TNEF":
            tnf[m] = t.x
        elif t.kind == "T2EQUAD":
            q2[m] += (t.x * 1e-6) ** 2                       # µs → s
        elif t.kind == "TNEQ":
            e[m] = 10.0 ** t.x                               # log10 s → s
    return t2f * tnf, np.sqrt(q2), e


def apply_par_white_noise(par, tim):
    """The tim file with the par file's white-noise terms applied to its uncertainties.

    Per TOA, in this order (each term applies where the TOA's flag matches):
    ``T2EQUAD``/``EQUAD`` q [µs]: σ → √(σ² + q²); ``T2EFAC``/``EFAC`` f: σ → f σ (Tempo2:
    σ' = f √(σ² + q²)); then TempoNest ``TNEF`` f and ``TNEQ`` e [log10 s]:
    σ'² = (f σ)² + 10^(2e) s².  ``ECORR`` (epoch-correlated jitter) is not a white term: it is
    counted in the report but left out of the weighted least squares.

    Returns
    -------
    tim : TimFile with ``error_us`` replaced; report : dict (counts per kind, ECORR terms)
    """
    sig = np.asarray(tim.error_us, dtype=np.float64).copy()
    n = len(sig)
    terms = {k: [t for t in par.noise if t.kind == k] for k in ("T2EQUAD", "T2EFAC", "TNEF", "TNEQ", "ECORR")}
    report = {"applied": {}, "unmatched": [], "ecorr": [(t.flag, t.value, t.x) for t in terms["ECORR"]]}

    def masks(kind):
        out = []
        for t in terms[kind]:
            m = t.selects(tim)
            if not m.any():
                report["unmatched"].append(f"{t.kind} -{t.flag} {t.value}")
            out.append((t, m))
        report["applied"][kind] = int(sum(int(m.sum()) for _, m in out))
        return out

    for t, m in masks("T2EQUAD"):
        sig[m] = np.sqrt(sig[m] ** 2 + t.x**2)
    for t, m in masks("T2EFAC"):
        sig[m] = sig[m] * t.x
    ef, eq = np.ones(n), np.zeros(n)
    for t, m in masks("TNEF"):
        ef[m] = t.x
    for t, m in masks("TNEQ"):
        eq[m] = 10.0 ** t.x * 1e6                       # log10 s → µs
    sig = np.sqrt((ef * sig) ** 2 + eq**2)
    masks("ECORR")
    if report["unmatched"]:
        warnings.warn(f"{par.path}: {len(report['unmatched'])} noise term(s) select no TOA: "
                      + ", ".join(report["unmatched"][:5]) + (" ..." if len(report["unmatched"]) > 5 else ""),
                      stacklevel=3)
    return replace(tim, error_us=sig), report


def apply_white_noise(tim, noise: dict, *, flag: str = "f", source=""):
    """The tim file with σ' = EFAC·√(σ² + EQUAD²) for each TOA whose ``-flag`` value has terms.

    This is Tempo2's T2EFAC/T2EQUAD convention and PINT's ``ScaleToaError``; enterprise's
    ``efac``/``log10_t2equad``.  Returns ``(tim, report)``: report lists the TOA count per
    backend, the backends of the file that select no TOA and the TOAs that no EFAC reaches.
    """
    sig = np.asarray(tim.error_us, dtype=np.float64).copy()
    vals = np.array([fl.get(flag, "") for fl in tim.flags], dtype=object)
    report = {"applied": {}, "unmatched": [], "no_efac": 0, "ecorr_backends": sorted(noise["ecorr_s"])}
    for be in sorted(set(noise["efac"]) | set(noise["equad_s"])):
        m = vals == be
        if not m.any():
            report["unmatched"].append(be)
            continue
        q = noise["equad_s"].get(be, 0.0) * 1e6
        sig[m] = noise["efac"].get(be, 1.0) * np.sqrt(sig[m] ** 2 + q**2)
        report["applied"][be] = int(m.sum())
    report["no_efac"] = int((~np.isin(vals, list(noise["efac"]))).sum())
    if report["unmatched"]:
        warnings.warn(f"{source}: noise terms select no TOA: {', '.join(report['unmatched'])}", stacklevel=2)
    if report["no_efac"]:
        warnings.warn(f"{source}: {report['no_efac']} TOAs have no EFAC term (-{flag} value not in the "
                      "noise file): their uncertainties are left unscaled", stacklevel=2)
    return replace(tim, error_us=sig), report


def apply_dm_white_noise(par, tim, dm_error):
    """The wideband DM uncertainties [pc cm⁻³] after the par file's ``DMEQUAD`` and ``DMEFAC``.

    PINT 1.1.8's ``ScaleDmError.scale_dm_sigma``: every ``DMEQUAD`` q whose flag selects the TOA
    first, σ → √(σ² + q²), then every ``DMEFAC`` f, σ → f σ (tempo's wideband convention; the
    same order as Tempo2's T2EQUAD before T2EFAC).  ``dm_error`` is the tim file's ``-pp_dme``.

    Returns ``(sigma, report)``: report counts the TOAs each kind reached and lists the terms
    that select no TOA (warned).
    """
    sig = np.asarray(dm_error, dtype=np.float64).copy()
    report = {"applied": {}, "unmatched": []}
    for kind, apply in (("DMEQUAD", lambda s, x: np.hypot(s, x)), ("DMEFAC", lambda s, x: s * x)):
        count = 0
        for t in (t for t in par.dm_noise if t.kind == kind):
            m = t.selects(tim)
            if not m.any():
                report["unmatched"].append(f"{t.kind} -{t.flag} {t.value}")
            sig[m] = apply(sig[m], t.x)
            count += int(m.sum())
        report["applied"][kind] = count
    if report["unmatched"]:
        warnings.warn(f"{par.path}: {len(report['unmatched'])} DM noise term(s) select no TOA: "
                      + ", ".join(report["unmatched"][:5]) + (" ..." if len(report["unmatched"]) > 5 else ""),
                      stacklevel=3)
    return sig, report
