"""Semantic checks at the model boundary: values a file can spell but a timing model cannot use.

The readers (:mod:`jaxtiming.io.par`, :mod:`jaxtiming.io.tim`) refuse what cannot be read; this
module refuses what cannot be modelled or fitted, once, when :func:`jaxtiming.pulsar.load_pulsar`
has put a par file, its TOAs and the fit list together (a :class:`~jaxtiming.io.par.ParFile` or
:class:`~jaxtiming.io.tim.TimFile` built or edited in code never went through the readers).
Every failure is one line naming the file, line and parameter or TOA:

=====================================  ==========================================================
check                                  outcome
=====================================  ==========================================================
non-finite parameter value             :class:`ModelError` (TZRFRQ = inf, infinite frequency, ok)
F0 ≤ 0, PB ≤ 0                         :class:`ModelError`
ECC ∉ [0, 1), √(EPS1² + EPS2²) ≥ 1     :class:`ModelError` (a bound orbit needs e < 1)
|SINI| > 1, M2 < 0                     :class:`ModelError`
EFAC/T2EFAC/TNEF ≤ 0, EQUAD < 0        :class:`ModelError` (par-file noise terms)
σ ≤ 0 or non-finite                    :class:`ModelError` naming the first TOA (file:line)
no TOAs left                           :class:`ModelError`
duplicate TOAs (same site, frequency,  warning naming them: tempo2 and PINT accept them (each
MJD to the last bit)                   counts in the fit), which doubles their weight
fitted parameters > TOAs               :class:`FitError` (negative degrees of freedom)
fitted parameters = TOAs               warning: zero degrees of freedom, the reduced χ² and the
                                       scaled errors are undefined
=====================================  ==========================================================

All functions are host-side (numpy), pure, and return ``None`` or raise.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from jaxtiming.errors import FitError, ModelError
from jaxtiming.io.par import canonical_key

__all__ = ["validate_inputs", "check_params", "check_noise_terms", "check_toas", "check_fit_size",
           "DuplicateToaWarning", "ZeroDofWarning"]


class DuplicateToaWarning(UserWarning):
    """TOAs at the same site, frequency and MJD (exactly): each counts in the fit."""


class ZeroDofWarning(UserWarning):
    """As many fitted parameters as TOAs: no degree of freedom is left."""


def _where(par, key) -> str:
    """``file:line: KEY`` for a par-file key (``file: KEY`` when the line is unknown)."""
    path = getattr(par, "path", None) or "par"
    for ln in getattr(par, "lines", ()):
        if ln.key.upper() == key or _canon(ln.key) == key:
            return f"{path}:{ln.lineno}: {key}"
    return f"{path}: {key}"


def _canon(key):
    return canonical_key(key)


#: (key, test, requirement) of the physical ranges; the test is true for a usable value.
_RANGES = (
    ("F0", lambda v: v > 0, "must be > 0 (spin frequency, Hz)"),
    ("PB", lambda v: v > 0, "must be > 0 (orbital period, d)"),
    ("ECC", lambda v: 0 <= v < 1, "must be in [0, 1) (eccentricity of a bound orbit)"),
    ("SINI", lambda v: abs(v) <= 1, "must satisfy |SINI| <= 1 (sine of the inclination)"),
    ("M2", lambda v: v >= 0, "must be >= 0 (companion mass, Msun)"),
)


def check_params(params: dict, par=None) -> None:
    """ModelError for a non-finite value or one outside its physical range (table above).

    ``params``: model values keyed by par-file name; ``par`` (optional ParFile) names the file
    and line in the message.
    """
    for k, v in params.items():
        x = float(v)
        if math.isnan(x) or (math.isinf(x) and k != "TZRFRQ"):
            raise ModelError(f"{_where(par, k)} = {x!r}: every parameter value must be finite")
    for k, ok, req in _RANGES:
        if k in params and not ok(float(params[k])):
            raise ModelError(f"{_where(par, k)} = {float(params[k])!r} {req}")
    if "EPS1" in params or "EPS2" in params:
        e = math.hypot(float(params.get("EPS1", 0.0)), float(params.get("EPS2", 0.0)))
        if not e < 1:
            raise ModelError(f"{_where(par, 'EPS1')}: sqrt(EPS1^2 + EPS2^2) = {e!r} must be < 1 "
                             "(eccentricity of a bound orbit)")


def check_noise_terms(noise, path=None) -> None:
    """ModelError for a par-file white-noise factor ≤ 0 (T2EFAC/EFAC/TNEF) or an EQUAD/ECORR < 0."""
    for t in noise:
        bad = (not t.x > 0) if t.kind in ("T2EFAC", "TNEF") else \
            (not t.x >= 0) if t.kind in ("T2EQUAD", "ECORR") else not math.isfinite(t.x)
        if bad:
            req = "> 0" if t.kind in ("T2EFAC", "TNEF") else ">= 0" if t.kind != "TNEQ" else "finite"
            raise ModelError(f"{path or 'par'}:{t.lineno}: {t.kind} -{t.flag} {t.value} = {t.x!r} "
                             f"must be {req}")


def check_toas(tim) -> None:
    """ModelError for no TOAs or a σ that is ≤ 0 or non-finite (naming the first TOA's
    file:line); a :class:`DuplicateToaWarning` naming the repeated TOAs."""
    n = len(tim.names)
    if n == 0:
        raise ModelError(f"{tim.path}: no TOAs left to model")
    sig = np.asarray(tim.error_us, dtype=np.float64)
    bad = ~(np.isfinite(sig) & (sig > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(f"{tim.file[i]}:{tim.lineno[i]}: TOA uncertainty {float(sig[i])!r} us "
                         f"(after the noise terms) must be finite and > 0 ({int(bad.sum())} TOA(s))")
    key = np.rec.fromarrays([np.asarray(tim.site, dtype=str), np.asarray(tim.freq_mhz, dtype=float),
                             np.asarray(tim.mjd_int, dtype=np.int64),
                             np.asarray(tim.mjd_frac, dtype=float)])
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    dup = np.flatnonzero(first[inverse.ravel()] != np.arange(n))  # repeats of an earlier TOA
    if dup.size:
        where = ", ".join(f"{tim.file[i]}:{tim.lineno[i]} (as {tim.file[first[inverse[i]]]}:"
                          f"{tim.lineno[first[inverse[i]]]})" for i in dup[:3])
        warnings.warn(f"{tim.path}: {dup.size} duplicate TOA(s) (same site, frequency and MJD as "
                      f"an earlier one; each is counted in the fit), first {where}",
                      DuplicateToaWarning, stacklevel=3)


def check_fit_size(ntoa: int, fit_names, source: str = "") -> None:
    """FitError when more parameters are fitted than there are TOAs; :class:`ZeroDofWarning`
    when as many (``fit_names`` counts ``Offset``)."""
    npar = len(tuple(fit_names))
    what = f"{source}: " if source else ""
    if npar > ntoa:
        raise FitError(f"{what}{npar} fitted parameters ({', '.join(fit_names)}) but only {ntoa} "
                       f"TOAs: degrees of freedom {ntoa - npar} < 0")
    if npar == ntoa:
        warnings.warn(f"{what}{npar} fitted parameters and {ntoa} TOAs: zero degrees of freedom "
                      "(reduced chi2 and scaled errors undefined)", ZeroDofWarning, stacklevel=3)


def validate_inputs(par, tim, params: dict) -> None:
    """The parameter, noise-term and TOA checks (table above; first failure raised): called by
    :func:`~jaxtiming.pulsar.load_pulsar` before the model is built, :func:`check_fit_size`
    once the fit list is known."""
    check_params(params, par)
    check_noise_terms(getattr(par, "noise", ()), getattr(par, "path", None))
    check_toas(tim)
