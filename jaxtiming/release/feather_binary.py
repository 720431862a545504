"""The orbital labels of a Feather file's design-matrix columns (kinds ``binary`` and ``shapiro``
of :mod:`jaxtiming.release.feather_columns`), from the orbit and spans of
:mod:`jaxtiming.release.feather_orbit`.

Among the columns no other kind named: the orbit is read from the A1 column
(:func:`~jaxtiming.release.feather_orbit.estimate_orbit`); every column is matched against the
orbital spans (:func:`~jaxtiming.release.feather_orbit.orbital_candidates`) and, where none of
them matches, against the Shapiro shapes with their s fitted (:func:`shapiro_quality`: M2, SINI,
and the orthometric span of H3/STIG); labels are chosen as for the other kinds
(:func:`jaxtiming.release.feather_match.select`) within one family of names:

* circular orbit: ELL1 (TASC, EPS1, EPS2, EPS1DOT, EPS2DOT, H3/H4 harmonics, FB2…) or DD at small
  e (T0, ECC; OM by its scale, :func:`_om_pair`), whichever names more columns (ELL1 on a tie);
* Kepler's orbit (e ≳ 6e-4): DD's names (T0, OM, ECC, OMDOT, EDOT, GAMMA) from their own shapes.

Then the scales, in par-file units (the design matrix is in seconds per par-file unit), tell
apart the columns of one shape: PB [day], FB0 [Hz] or OMDOT [deg/yr] (:func:`period_parameter`;
FB0 renames PBDOT FB1, FB2… only go with FB0); T0 [day] and OM [deg] at small e; H3 (∂Δ/∂H3
dimensionless, O(1)) and STIG (∂Δ/∂STIG ∝ H3, seconds).  A column whose scale fits no name, or
names one twice, stays unnamed.

Thresholds (:data:`BINARY_THRESHOLDS`, measured over the 49 shared files: feather_columns' module
notes): ``binary`` 3e-3, ``shapiro`` 1e-2.

Host-side numpy.

References
----------
Lange et al. (2001), MNRAS 326, 274, eq. A6 (ELL1 Shapiro); Freire & Wex (2010), MNRAS 409, 199,
eqs. 19, 29 (orthometric Shapiro: H3, H4, STIG).
"""

from __future__ import annotations

import math

import numpy as np

from jaxtiming.constants import YEAR_S
from jaxtiming.release.feather_match import select, span_residuals
from jaxtiming.release.feather_orbit import (
    ORBITAL_NAMES,
    Orbit,
    estimate_orbit,
    kepler_shapes,
    orbit_theta,
    orbital_candidates,
)

__all__ = ["binary_labels", "binary_kind", "shapiro_quality", "shapiro_shapes", "period_parameter",
           "BINARY_THRESHOLDS", "SHAPIRO_NAMES", "ORTHO_SPLIT", "S_MIN", "S_MIN_ORTHO"]

#: the largest q at which an orbital (``binary``) or Shapiro (``shapiro``, s fitted) span names a
#: column (module notes)
BINARY_THRESHOLDS = {"binary": 3e-3, "shapiro": 1e-2}
#: the Shapiro labels (kind ``shapiro``)
SHAPIRO_NAMES = ("M2", "SINI", "H3", "H4", "STIG")
#: a column of the orthometric span is H3's (∂Δ/∂H3 dimensionless, O(1)) where max |m| is above
#: this, else STIG's (∂Δ/∂STIG ∝ H3 ≲ 1e-5 s)
ORTHO_SPLIT = 1e-2
#: the Shapiro shapes' s (sin i) is searched in ±[S_MIN, 1) for M2/SINI; the orthometric span
#: (H3/STIG) in ±[S_MIN_ORTHO, 1): at small s it becomes the harmonic series {1, S, S², S³, …}
#: and would match any low-harmonic column (the orthometric form is fitted where s is not small)
S_MIN = 0.05
S_MIN_ORTHO = 0.3


def binary_kind(name: str) -> str | None:
    """``"binary"``, ``"shapiro"`` or ``None`` (not an orbital label)."""
    if name in ORBITAL_NAMES:
        return "binary"
    if name in SHAPIRO_NAMES or name == "ORTHO":
        return "shapiro"
    return None


def shapiro_shapes(fp, orbit: Orbit) -> tuple:
    """(S, D₀, cos 2Φ) with Δ_S ∝ log(D₀ − s S): ELL1's S = sin Φ, D₀ = 1 or DD's R, 1 − e cos E."""
    tau = np.asarray(fp.toas_s, dtype=np.float64) - orbit.t_mid_s
    phi = 2 * math.pi / orbit.pb_s * tau + orbit.phase0
    if not orbit.kepler:
        return np.sin(phi), np.ones_like(tau), np.cos(2 * phi)
    E, R, _ = kepler_shapes(tau, orbit_theta(orbit))
    return R, 1.0 - orbit.ecc * np.cos(E), np.cos(2 * phi)


def _shapiro_span(S, D0, s, name, cos2):
    d = D0 - s * S
    if name == "M2":
        return np.log(d)[:, None]
    if name == "SINI":
        return (S / d)[:, None]
    # ORTHO: the partials of −2(h3/ς³)[log(1 + ς² − 2ςS) + …] in (h3, ς), whatever harmonics are removed
    return np.stack([np.ones_like(S), np.log(d), S, cos2, 1.0 / d, S / d], 1)


def shapiro_quality(m, shapes, name) -> tuple:
    """(q, s) of the column m against the Shapiro span ``name`` at the s in ±[S_MIN, 1) that fits
    best (a grid in log(1 − |s|), then golden section): M2 {log(D₀ − sS)}, SINI {S/(D₀ − sS)},
    ORTHO (H3 or STIG, Freire & Wex 2010) {1, log D, S, cos 2Φ, 1/D, S/D} (D = D₀ − sS);
    ``shapes`` = (S, D₀, cos 2Φ) from :func:`shapiro_shapes`."""
    S, D0, cos2 = shapes
    mn = m / np.linalg.norm(m)

    def q_of(x, sign):
        B = _shapiro_span(S, D0, sign * (1 - math.exp(x)), name, cos2)
        if B.shape[1] == 1:
            v = B[:, 0] / np.linalg.norm(B[:, 0])
            return float(np.linalg.norm(mn - v * float(v @ mn)))
        return float(span_residuals(mn[:, None], B)[0])

    u = np.linspace(math.log(1e-7), math.log(1 - (S_MIN_ORTHO if name == "ORTHO" else S_MIN)), 48)  # log(1 − |s|)
    g = (math.sqrt(5) - 1) / 2
    best = (np.inf, 0.0)
    for sign in (1.0, -1.0):
        qs = [q_of(x, sign) for x in u]
        j = int(np.argmin(qs))
        lo, hi = u[max(j - 1, 0)], u[min(j + 1, len(u) - 1)]
        for _ in range(30):
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            if q_of(a, sign) < q_of(b, sign):
                hi = b
            else:
                lo = a
        x = 0.5 * (lo + hi)
        best = min(best, (q_of(x, sign), sign * (1 - math.exp(x))), (qs[j], sign * (1 - math.exp(u[j]))))
    return best


def period_parameter(m_period, m_phase, orbit: Orbit, tau) -> str | None:
    """Whether the column ``m_period`` (∝ τ cos Φ) is PB [day], FB0 [Hz] or OMDOT [deg/yr], from its
    τ cos Φ coefficient over the amplitude of the TASC/T0 column ``m_phase`` [s/day] (module
    notes): 1/PB[s] for PB, PB[s]/86400 for FB0, PB[s]/(360 · 86400 · yr[s]) for OMDOT (ω̇ moves
    Φ as ∂Φ/∂ω = 1); ``None`` unless exactly one is within a factor 2."""
    phi = 2 * math.pi / orbit.pb_s * tau + orbit.phase0
    one, c1, s1 = np.ones_like(tau), np.cos(phi), np.sin(phi)
    a = np.linalg.lstsq(np.stack([one, c1, s1], 1), m_phase, rcond=None)[0]
    b = np.linalg.lstsq(np.stack([one, c1, tau * c1, s1, tau * s1], 1), m_period, rcond=None)[0]
    amp, coef = math.hypot(a[1], a[2]), math.hypot(b[2], b[4])
    if amp == 0 or coef == 0:
        return None
    r = coef / amp
    want = {"PB": 1.0 / orbit.pb_s, "FB0": orbit.pb_s / 86400.0, "OMDOT": orbit.pb_s / (360.0 * 86400.0 * YEAR_S)}
    hits = [k for k, v in want.items() if abs(math.log(r / v)) < math.log(2.0)]
    return hits[0] if len(hits) == 1 else None


#: the circular orbit's two families of names (module notes); DD's OM is found by its scale
_ELL1 = ("A1", "TASC", "PB", "PBDOT", "A1DOT", "EPS1", "EPS2", "EPS1DOT", "EPS2DOT", "H3", "H4", "FB2", "FB3",
         "FB4", "FB5")
_DD = ("A1", "T0", "PB", "PBDOT", "A1DOT", "ECC")
#: the Shapiro spans with a fitted s (:func:`shapiro_quality`); ORTHO names H3 or STIG
_FITTED = ("M2", "SINI", "ORTHO")
#: |log| of the measured over the expected scale ratio accepted (T0/OM pair)
_PAIR_TOL = math.log(1.1)


def binary_labels(fp, M, Mn, cols) -> dict:
    """{column: (pick, ok, next q)} of the orbital labels of the columns ``cols`` (those no other
    kind named): :mod:`jaxtiming.release.feather_orbit`'s orbit and spans, the family (ELL1 or DD
    names) that names more columns, T0/OM and PB/FB0 by their scale."""
    if not cols:
        return {}
    orbit = estimate_orbit(fp, cols)
    if orbit is None:
        return {}
    cands = orbital_candidates(fp, orbit)
    if not orbit.kepler:
        cands["T0"] = cands["TASC"]
    q = {k: dict(zip(cols, span_residuals(Mn[:, cols], B))) for k, B in cands.items()}
    dims = {k: B.shape[1] for k, B in cands.items()}
    thr = BINARY_THRESHOLDS["binary"]
    shapes = shapiro_shapes(fp, orbit)
    # the fitted Shapiro spans, each only where no fixed span (nor M2/SINI, for ORTHO) matched
    for k in _FITTED:
        q[k], dims[k] = {}, (6 if k == "ORTHO" else 1)
        for b in cols:
            if not any(q[n][b] <= thr for n in cands) and not (
                    k == "ORTHO" and any(q[n].get(b, np.inf) <= BINARY_THRESHOLDS["shapiro"] for n in ("M2", "SINI"))):
                q[k][b] = shapiro_quality(M[:, b], shapes, k)[0]
    families = [tuple(cands)] if orbit.kepler else [_ELL1, _DD]
    tau = np.asarray(fp.toas_s, dtype=np.float64) - orbit.t_mid_s
    best = None
    for fam in families:
        names = [k for k in fam if k in q] + list(_FITTED)
        opts = {b: [(dims[k], q[k][b], k, binary_kind(k)) for k in names if b in q[k]] for b in cols}
        sel = select(opts, BINARY_THRESHOLDS)
        if fam is _DD:
            _om_pair(sel, q["T0"], M, orbit)
        _period_names(sel, q["PB"], M, orbit, tau)
        _ortho_names(sel, q["ORTHO"], M)
        n = sum(ok for _, ok, _ in sel.values())
        if best is None or n > best[0]:
            best = (n, sel)
    return best[1]


def _relabel(sel, b, name, q=None):
    pick, _, nxt = sel[b]
    sel[b] = ((pick[0], pick[1] if q is None else q, name, binary_kind(name)), True, nxt)


def _drop(sel, b):
    pick, _, nxt = sel[b]
    sel[b] = (pick, False, nxt)


def _om_pair(sel, qT0, M, orbit):
    """DD at small e: T0 [day] and OM [deg] columns have one shape, T0's 360/PB[day] times OM's
    (module notes of feather_orbit); the second column matching it becomes OM, or both go unnamed
    where the scales say neither order."""
    thr = BINARY_THRESHOLDS["binary"]
    a = next((b for b, (p, ok, _) in sel.items() if ok and p[2] == "T0"), None)
    if a is None:
        return
    others = sorted((qT0[b], b) for b, (_, ok, _) in sel.items() if not ok and qT0[b] <= thr)
    if not others:
        return
    b = others[0][1]
    want = math.log(360.0 / orbit.pb_day)
    r = math.log(np.linalg.norm(M[:, a]) / np.linalg.norm(M[:, b]))
    if abs(r - want) < _PAIR_TOL and abs(want) > 2 * _PAIR_TOL:
        _relabel(sel, b, "OM", qT0[b])
    elif abs(-r - want) < _PAIR_TOL and abs(want) > 2 * _PAIR_TOL:
        _relabel(sel, a, "OM")
        _relabel(sel, b, "T0", qT0[b])
    else:
        _drop(sel, a)


def _period_names(sel, qPB, M, orbit, tau):
    """PB, FB0 or OMDOT (and PBDOT or FB1; FB2… only with FB0) for the columns of the period's
    shape, by their scale against the TASC/T0 column (:func:`~jaxtiming.release.feather_orbit.
    period_parameter`); unnamed where the scale says none, or names one twice."""
    thr = BINARY_THRESHOLDS["binary"]
    lab = {p[2]: b for b, (p, ok, _) in sel.items() if ok}
    phase = lab.get("TASC", lab.get("T0"))
    named = {}
    if orbit.kepler:
        # the shapes named PB and OMDOT; their scales must agree (PB, not FB0, in the Kepler regime)
        for k in ("PB", "OMDOT"):
            if k in lab:
                got = None if phase is None else period_parameter(M[:, lab[k]], M[:, phase], orbit, tau)
                if got == k:
                    named[k] = lab[k]
                else:
                    _drop(sel, lab[k])
        cols = []
    else:
        cols = [b for b, (p, ok, _) in sel.items() if (ok and p[2] == "PB") or (not ok and qPB[b] <= thr)]
    for b in sorted(cols, key=lambda c: qPB[c]):
        name = None if phase is None else period_parameter(M[:, b], M[:, phase], orbit, tau)
        if name is None or name in named:
            _drop(sel, b)
        else:
            named[name] = b
            _relabel(sel, b, name, qPB[b])
    fb = [k for k in lab if k.startswith("FB")]
    if "FB0" in named:
        if "PBDOT" in lab:
            _relabel(sel, lab["PBDOT"], "FB1")
        return
    for k in fb + ([] if "PB" in named else ["PBDOT"]):
        if k in lab:
            _drop(sel, lab[k])


def _ortho_names(sel, qO, M):
    """The columns of the orthometric Shapiro span: H3 where max |m| > ORTHO_SPLIT (dimensionless),
    else STIG (seconds); each name once (the better q), and not where the harmonic H3 is named."""
    thr = BINARY_THRESHOLDS["shapiro"]
    taken = {p[2] for p, ok, _ in sel.values() if ok}
    cols = [b for b, (p, ok, _) in sel.items() if b in qO and qO[b] <= thr and (p[2] == "ORTHO" or not ok)]
    for b in sorted(cols, key=lambda c: qO[c]):
        name = "H3" if np.max(np.abs(M[:, b])) > ORTHO_SPLIT else "STIG"
        if name in taken:
            _drop(sel, b)
        else:
            taken.add(name)
            _relabel(sel, b, name, qO[b])
