"""The orbit of a binary pulsar estimated from its Feather file's design matrix, and the candidate
spans of the orbital parameters (:mod:`jaxtiming.release.feather_binary` labels the columns).

The files carry no binary model and no parameter values: the metadata ``json`` of the 49 shared
files (NANOGrav 15-year, EPTA DR2) holds ``name``, ``pos``, ``phi``, ``theta``, ``pdist``, ``dm``,
``dmx`` and ``noisedict`` only — no par text, no ``fitpars``/``setpars``, no PB — and no column
names.  The orbit is therefore read from the columns themselves:

1. **The A1 column.**  The design matrix is in seconds per par-file unit (PINT's and tempo2's
   convention), so the column of A1 [lt-s] is ∂Δ/∂x = sin Φ + O(e) [s per lt-s], a sinusoid of
   amplitude 1 whatever the orbit's size; the TASC/T0 column's amplitude is x n · 86400 and OM's
   x π/180 (x = A1, n = 2π/PB), 1 only by chance.  Among the columns the other kinds left
   unnamed, those with 0.5 ≤ max |m| ≤ 2 are searched.
2. **The period.**  A periodogram of each searched column (the TOA times ``toas`` binned at
   :data:`PB_MIN_S`/8, FFT over periods from :data:`PB_MIN_S` to half the span), then its
   :data:`N_PEAKS` highest peaks refined in turn by Gauss–Newton on m ≈ c + a sin ωτ + b cos ωτ
   (the column has no noise: at the true period it fits to q ~ e, an alias to q ≳ 0.1; a fit
   below :data:`Q_FOUND` ends the column's search).  The A1 column is the one whose fitted
   shape has amplitude 1 within :data:`AMP_TOL` (over the shared files: A1 within 2.5e-5, the
   nearest other column 3.4e-2 away); another unit sinusoid at a multiple of its frequency
   (tempo2's ELL1H H4 column, cos 4Φ) is a harmonic, one at an unrelated frequency makes the
   orbit unknown (``None``).  Its fit gives the orbital phase Φ(t) (the mean longitude, Φ = 0
   at the ascending node up to the column's sign, i.e. up to π).  ``toas`` are barycentric TDB
   and stand in for the binary's time: what they lack (dispersion, Shapiro, the binary's own
   delays; < 1 s) moves Φ by < 2π · 1 s / PB (the shared files' A1 columns fit ``toas`` best as
   they are; with the Roemer delay added or removed again q grows 30-fold).
3. **Eccentric orbits.**  Where the sinusoid leaves q > :data:`Q_KEPLER` (e ≳ 6e-4), the A1
   column is fitted with Kepler's orbit: m ≈ c₀ + c₁ R(τ), R = (cos E − e) sin ω +
   √(1 − e²) sin E cos ω (Damour & Deruelle 1986, eq. 48 divided by x), E − e sin E = M,
   M = λ₀ − ω₀ + ω_b τ, ω = ω₀ + (ω̇/ω_b)(ν − ν₀) (DD's ω = ω₀ + k A_e), the five
   (ω_b, λ₀, η = e sin ω₀, κ = e cos ω₀, ω̇) by damped Gauss–Newton from the sinusoid's values
   (η, κ from its second harmonic); kept where it lowers q :data:`KEPLER_GAIN`-fold and c₁ is
   ±1 within :data:`AMP_TOL`.

Candidate spans (:func:`orbital_candidates`; τ = t − t_mid; every span also holds the constant,
which the Offset column absorbs; the epochs TASC/T0 are unknown, so a derivative's span holds
the lower powers of τ too):

* circular orbit, first order in e (Lange et al. 2001, eq. A5: Δ = x[sin Φ + (κ/2) sin 2Φ −
  (η/2) cos 2Φ], η = EPS1, κ = EPS2; the A1 column's inverse-timing terms, ~ n x, and the
  e-terms leave q ~ max(e, n x)): A1 {sin Φ} (∂Δ/∂x); TASC {cos Φ} (∂Δ/∂Φ · ∂Φ/∂TASC, also
  DD's T0 and OM at small e); PB {τ cos Φ, cos Φ} (∂Φ/∂PB = −n(t − TASC)/PB, also FB0 and, at
  small e, OMDOT); PBDOT {τ², τ, 1}·cos Φ (also FB1); FB<k> {τ^(k+1) … 1}·cos Φ (k = 2…5);
  A1DOT {τ, 1}·sin Φ; EPS1 {cos 2Φ} (−x/2 cos 2Φ); EPS2 {sin 2Φ} (x/2 sin 2Φ); EPS1DOT, EPS2DOT
  {τ, 1}·cos 2Φ, sin 2Φ; H3 {sin 3Φ}, H4 {cos 4Φ} (tempo2's ELL1H harmonics, Freire & Wex 2010
  eq. 19); DD's ECC {cos 2Φ, sin 2Φ} (∂Δ/∂e = x[−(3/2) sin ω + ½ sin(2Φ − ω)], any ω);
* Kepler's orbit: DD's own partials of R at the fitted orbit, by central differences:
  A1 {R}, T0 {∂R/∂M}, OM {∂R/∂ω}, ECC {∂R/∂e, ∂²R/∂e∂ω} (ω's fit error costs q ~ δω², not δω),
  PB {τ, 1}·∂R/∂M, PBDOT {τ², τ, 1}·∂R/∂M, OMDOT {ν, 1}·∂R/∂ω, A1DOT {τ, 1}·R, EDOT
  {τ, 1}·{∂R/∂e, ∂²R/∂e∂ω}, GAMMA {sin E}.

Not recognised: DDK/T2's KIN/KOM (the Kopeikin terms), PINT's ELL1H with H3 and H4 (harmonics
3–7 mixed by ς = H4/H3), orbital-frequency derivatives past FB5, a second companion, a period
longer than half the data span or shorter than :data:`PB_MIN_S`.

Host-side numpy (Kepler's equation by :func:`jaxtiming.model.kepler.eccentric_anomaly`).

References
----------
Lange et al. (2001), MNRAS 326, 274, eq. A5 (ELL1); Damour & Deruelle (1986), Ann. Inst. H.
Poincaré 44, 263, eqs. 46–52 (DD); Freire & Wex (2010), MNRAS 409, 199 (orthometric harmonics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jaxtiming.model.kepler import eccentric_anomaly

__all__ = ["Orbit", "estimate_orbit", "orbital_candidates", "kepler_shapes", "orbit_theta", "orbit_q",
           "PB_MIN_S", "N_PEAKS", "AMP_SEARCH", "AMP_TOL", "Q_KEPLER", "ORBITAL_NAMES"]

#: shortest orbital period searched [s] (1 hour; the shortest known pulsar binaries: ~75 min)
PB_MIN_S = 3600.0
#: periodogram peaks refined per column
N_PEAKS = 10
#: |amplitude − 1| of a column's sinusoid for it to be tried as A1's (e ≤ 0.6)
AMP_SEARCH = 0.3
#: |amplitude − 1| of the A1 column's fitted shape [s per lt-s] (sinusoid or Kepler orbit): the A1
#: columns of the 49 shared files lie within 2.5e-5 of 1, the nearest other sinusoid 3.4e-2 away
#: (EPTA J1640+2224's OM, x π/180 = 0.966); 1e-3 is their geometric middle
AMP_TOL = 1e-3
#: sinusoid q above which Kepler's orbit is fitted
Q_KEPLER = 3e-4
#: a peak that fits a column this well ends the search of that column's peaks (an alias of the
#: true period fits a noise-free column to q ≳ 0.1)
Q_FOUND = 1e-2
#: a Kepler fit is kept when it lowers q at least this many times
KEPLER_GAIN = 10.0
#: the highest orbital-frequency derivative recognised
MAX_FB = 5
#: every orbital label (feather_binary's kind "binary"; the Shapiro ones are feather_binary's)
ORBITAL_NAMES = ("A1", "PB", "TASC", "T0", "OM", "ECC", "EPS1", "EPS2", "EPS1DOT", "EPS2DOT", "A1DOT",
                 "PBDOT", "OMDOT", "EDOT", "GAMMA") + tuple(f"FB{k}" for k in range(MAX_FB + 1))


@dataclass(frozen=True)
class Orbit:
    """An orbit read from the A1 column (module notes).

    column : the A1 column's index; pb_s : orbital period [s] (2π/ω_b); t_mid_s : the reference
    time [s] (centre of ``toas``); phase0 : Φ at t_mid [rad]; quality : q of the A1 column against
    the fitted shape; amplitude : the fitted coefficient of that shape [s per lt-s] (±1);
    kepler : whether Kepler's orbit was fitted, then ecc, om_rad (ω₀), omdot (ω̇ [rad/s]).
    """

    column: int
    pb_s: float
    t_mid_s: float
    phase0: float
    quality: float
    amplitude: float
    kepler: bool = False
    ecc: float = 0.0
    om_rad: float = 0.0
    omdot: float = 0.0

    @property
    def pb_day(self) -> float:
        return self.pb_s / 86400.0


def orbit_q(m, B) -> float:
    """q of the column m (N,) against the span of B (N, k): ‖m − QQᵀm‖/‖m‖."""
    Q, _ = np.linalg.qr(B / np.linalg.norm(B, axis=0))
    mn = m / np.linalg.norm(m)
    return float(np.linalg.norm(mn - Q @ (Q.T @ mn)))


def _peaks(m, t, n_peaks):
    """The ``n_peaks`` frequencies [Hz] of the binned periodogram's highest peaks."""
    t0, span = t.min(), t.max() - t.min()
    dt = PB_MIN_S / 8.0
    size = 1 << int(math.ceil(math.log2(2 * (int(span / dt) + 1))))
    g = np.zeros(size)
    np.add.at(g, ((t - t0) / dt).astype(np.int64), m - m.mean())
    p = np.abs(np.fft.rfft(g)) ** 2
    f = np.fft.rfftfreq(size, dt)
    p[(f < 2.0 / span) | (f > 1.0 / PB_MIN_S)] = 0.0
    # local maxima only, so the peaks are distinct
    mx = np.flatnonzero((p[1:-1] > p[:-2]) & (p[1:-1] >= p[2:])) + 1
    return f[mx[np.argsort(p[mx])[::-1][:n_peaks]]]


def _sinusoid(m, tau, w, iters=40):
    """Gauss–Newton on m ≈ c + a sin wτ + b cos wτ from w [rad/s]: (w, a, b, q)."""
    span = np.ptp(tau)
    one = np.ones_like(tau)
    for _ in range(iters):
        s, c = np.sin(w * tau), np.cos(w * tau)
        coef = np.linalg.lstsq(np.stack([one, s, c], 1), m, rcond=None)[0]
        J = tau * (coef[1] * c - coef[2] * s)
        B = np.stack([one, s, c, J], 1)
        sc = np.linalg.norm(B, axis=0)
        dw = np.linalg.lstsq(B / sc, m, rcond=None)[0][3] / sc[3]
        dw = float(np.clip(dw, -1.0 / span, 1.0 / span))
        w += dw
        if abs(dw) * span < 1e-10:
            break
    s, c = np.sin(w * tau), np.cos(w * tau)
    coef = np.linalg.lstsq(np.stack([one, s, c], 1), m, rcond=None)[0]
    return w, float(coef[1]), float(coef[2]), orbit_q(m, np.stack([one, s, c], 1))


def _true_anomaly(E, e):
    """The true anomaly ν [rad], continuous in E: ν = E + 2 arctan(β sin E / (1 − β cos E)),
    β = e / (1 + √(1 − e²))."""
    beta = e / (1 + math.sqrt(1 - e * e))
    return E + 2 * np.arctan2(beta * np.sin(E), 1 - beta * np.cos(E))


def kepler_shapes(tau, th, dm=0.0, dom=0.0, de=0.0):
    """E, R, ν of the orbit th = (ω_b, λ₀, η, κ, ω̇) at times tau, with M, ω, e shifted by dm, dom,
    de: M = λ₀ − ω₀ + ω_b τ, ω = ω₀ + (ω̇/ω_b)(ν − ν(τ=0)) (DD's ω = ω₀ + k A_e),
    R = (cos E − e) sin ω + √(1 − e²) sin E cos ω."""
    w, lam0, eta, kap, omdot = th
    e = min(math.hypot(eta, kap), 0.95) + de
    om0 = math.atan2(eta, kap)
    M = lam0 - om0 + w * tau + dm
    E = np.asarray(eccentric_anomaly(M, np.full_like(M, e)))
    nu = _true_anomaly(E, e)
    nu0 = float(_true_anomaly(np.asarray(eccentric_anomaly(lam0 - om0 + dm, e)), e))
    om = om0 + dom + omdot / w * (nu - nu0)
    R = (np.cos(E) - e) * np.sin(om) + math.sqrt(1 - e * e) * np.sin(E) * np.cos(om)
    return E, R, nu


def _kepler_fit(m, tau, w, phase0, iters=30):
    """Damped Gauss–Newton of m ≈ c₀ + c₁ R(τ; w, λ₀, η, κ, ω̇) from the sinusoid's w, phase0:
    (th, c₁, q)."""
    one = np.ones_like(tau)
    span = np.ptp(tau)

    def resid(th):
        R = kepler_shapes(tau, th)[1]
        B = np.stack([one, R], 1)
        c = np.linalg.lstsq(B, m, rcond=None)[0]
        return m - B @ c, c

    # the second harmonic of the sinusoid's residual gives η, κ (R ≈ sin Φ + ½(κ sin 2Φ − η cos 2Φ) − 3η/2)
    phi = w * tau + phase0
    r = m - np.stack([one, np.sin(phi), np.cos(phi)], 1) @ np.linalg.lstsq(
        np.stack([one, np.sin(phi), np.cos(phi)], 1), m, rcond=None)[0]
    h = np.linalg.lstsq(np.stack([one, np.sin(2 * phi), np.cos(2 * phi)], 1), r, rcond=None)[0]
    th = np.array([w, phase0, -2 * h[2], 2 * h[1], 0.0])
    steps = np.array([1e-3 / span, 1e-6, 1e-6, 1e-6, 1e-3 / span])
    res, c = resid(th)
    cost, lam = float(res @ res), 1e-3
    for _ in range(iters):
        J = np.stack([(resid(th + d)[0] - resid(th - d)[0]) / (2 * d[k])
                      for k, d in enumerate(np.diag(steps))], 1)
        sc = np.linalg.norm(J, axis=0)
        sc[sc == 0] = 1.0
        Jn = J / sc
        A = Jn.T @ Jn
        g = Jn.T @ res
        improved = False
        for _ in range(8):
            d = -np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), g) / sc
            new, cn = resid(th + d)
            if float(new @ new) < cost:
                th, res, c, cost = th + d, new, cn, float(new @ new)
                lam = max(lam / 10, 1e-9)
                improved = True
                break
            lam *= 10
        if not improved or np.all(np.abs(d) < steps * 1e-3):
            break
    return th, float(c[1]), float(np.linalg.norm(res) / np.linalg.norm(m))


def _column_orbit(m, t, tau):
    """The best orbit of one column (module notes, steps 2–3), or None: (q, amplitude, Orbit fields)."""
    best = None
    for f in _peaks(m, t, N_PEAKS):
        w, a, b, q = _sinusoid(m, tau, 2 * math.pi * f)
        if abs(math.hypot(a, b) - 1.0) <= AMP_SEARCH and (best is None or q < best[0]):
            best = (q, w, a, b)
        if q < Q_FOUND:
            break                                   # no alias of a noise-free column fits this well
    if best is None:
        return None
    q, w, a, b = best
    # m ≈ a sin wτ + b cos wτ = A sin(wτ + φ₀) with A = √(a² + b²) > 0
    phase0 = math.atan2(b, a)
    out = (q, math.hypot(a, b), dict(pb_s=2 * math.pi / w, phase0=phase0))
    if q > Q_KEPLER:
        th, c1, qk = _kepler_fit(m, tau, w, phase0)
        if qk * KEPLER_GAIN < q:
            out = (qk, abs(c1), dict(pb_s=2 * math.pi / th[0], phase0=float(th[1]), kepler=True,
                                     ecc=min(math.hypot(th[2], th[3]), 0.95), om_rad=math.atan2(th[2], th[3]),
                                     omdot=float(th[4])))
    return out


def estimate_orbit(fp, columns) -> Orbit | None:
    """The orbit of ``fp`` read from one of ``columns`` (the indices the other kinds left unnamed),
    or ``None`` where no column is a unit-amplitude orbit (an isolated pulsar) or two are at
    unrelated periods (a TASC/T0/OM column whose scale is 1 ± AMP_TOL by chance): module notes."""
    t = np.asarray(fp.toas_s, dtype=np.float64)
    M = np.asarray(fp.Mmat, dtype=np.float64)
    if len(t) < 16 or np.ptp(t) < 4 * PB_MIN_S:
        return None
    t_mid = 0.5 * (t.max() + t.min())
    tau = t - t_mid
    found = []
    for i in columns:
        if 0.5 <= float(np.max(np.abs(M[:, i]))) <= 2.0:
            o = _column_orbit(M[:, i], t, tau)
            if o is not None and abs(o[1] - 1.0) <= AMP_TOL:
                found.append((i, o))
    if not found:
        return None
    # tempo2's ELL1H H4 column, cos 4Φ, also has amplitude 1: a unit sinusoid at a multiple of the
    # lowest such frequency is a harmonic; two at unrelated frequencies leave the orbit unknown
    found.sort(key=lambda x: x[1][2]["pb_s"], reverse=True)
    pb = found[0][1][2]["pb_s"]
    for _, o in found[1:]:
        k = pb / o[2]["pb_s"]
        if abs(k - round(k)) > 1e-6 * k:
            return None
    i, (q, amp, kw) = found[0]
    return Orbit(column=i, t_mid_s=t_mid, quality=q, amplitude=amp, **kw)


def _poly(tau, x, k):
    """{τ^k x, …, τ x, x} (τ scaled to [−1, 1]) with the constant: (N, k + 2)."""
    T = tau / max(np.max(np.abs(tau)), 1.0)
    return np.stack([np.ones_like(tau)] + [T**j * x for j in range(k, -1, -1)], 1)


def orbital_candidates(fp, orbit: Orbit) -> dict:
    """{name: (N, k) span} of the orbital parameters at ``orbit`` (module notes); the Shapiro
    shapes, with their free s, are :func:`shapiro_quality`'s."""
    tau = np.asarray(fp.toas_s, dtype=np.float64) - orbit.t_mid_s
    if orbit.kepler:
        return _kepler_candidates(tau, orbit)
    phi = 2 * math.pi / orbit.pb_s * tau + orbit.phase0
    s1, c1, s2, c2 = np.sin(phi), np.cos(phi), np.sin(2 * phi), np.cos(2 * phi)
    one = np.ones_like(tau)
    c = {"A1": _poly(tau, s1, 0), "TASC": _poly(tau, c1, 0), "PB": _poly(tau, c1, 1), "PBDOT": _poly(tau, c1, 2),
         "A1DOT": _poly(tau, s1, 1), "EPS1": _poly(tau, c2, 0), "EPS2": _poly(tau, s2, 0),
         "EPS1DOT": _poly(tau, c2, 1), "EPS2DOT": _poly(tau, s2, 1), "ECC": np.stack([one, c2, s2], 1),
         "H3": _poly(tau, np.sin(3 * phi), 0), "H4": _poly(tau, np.cos(4 * phi), 0)}
    for k in range(2, MAX_FB + 1):
        c[f"FB{k}"] = _poly(tau, c1, k + 1)
    return c


def orbit_theta(orbit) -> np.ndarray:
    """(ω_b, λ₀, η, κ, ω̇) of ``orbit`` (:func:`kepler_shapes`' th)."""
    return np.array([2 * math.pi / orbit.pb_s, orbit.phase0, orbit.ecc * math.sin(orbit.om_rad),
                     orbit.ecc * math.cos(orbit.om_rad), orbit.omdot])


def _kepler_candidates(tau, orbit):
    """DD's partials at the fitted orbit, by central differences of R in M, ω and e (module notes);
    OMDOT's through the true anomaly (ω = ω₀ + k A_e)."""
    th = orbit_theta(orbit)
    E, R, nu = kepler_shapes(tau, th)
    h = 1e-6

    def diff(**kw):
        k, v = next(iter(kw.items()))
        return (kepler_shapes(tau, th, **{k: v})[1] - kepler_shapes(tau, th, **{k: -v})[1]) / (2 * v)

    RM, Rw, Re = diff(dm=h), diff(dom=h), diff(de=h)
    # ∂R/∂e is the partial most sensitive to the fitted ω (its constant −(3/2) x sin ω): ECC's
    # span holds ∂²R/∂e∂ω too, so an ω off by δω (the inverse-timing terms of the A1 column
    # alias into ω by ~ n x / e) costs q ~ δω² rather than δω
    T = tau / max(np.max(np.abs(tau)), 1.0)
    Rew = _mixed(tau, th, h)
    nus = nu / max(np.max(np.abs(nu)), 1.0)
    one = np.ones_like(tau)
    return {"A1": _poly(tau, R, 0), "T0": _poly(tau, RM, 0), "OM": _poly(tau, Rw, 0),
            "ECC": np.stack([one, Re, Rew], 1), "PB": _poly(tau, RM, 1), "PBDOT": _poly(tau, RM, 2),
            "OMDOT": np.stack([one, nus * Rw, Rw], 1), "A1DOT": _poly(tau, R, 1),
            "EDOT": np.stack([one, T * Re, T * Rew, Re, Rew], 1), "GAMMA": _poly(tau, np.sin(E), 0)}


def _mixed(tau, th, h):
    """∂²R/∂e∂ω by central differences."""
    def R(de, dom):
        return kepler_shapes(tau, th, de=de, dom=dom)[1]
    k = 1e-3
    return (R(h, k) - R(-h, k) - R(h, -k) + R(-h, -k)) / (4 * h * k)
