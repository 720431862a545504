"""Names for the design-matrix columns of a Feather pulsar, which the files do not carry.

Each column ``Mmat[:, i]`` is compared with what the timing model predicts for that pulsar from
the file's own contents, up to a scale (sign and units are free) and, where the model has an
unknown epoch, up to the span of the lower powers:

* ``Offset``: a constant; ``F0``, ``F1``, ``F2``: the span {1, t, …, t^k} of the barycentric
  time ``toas`` (PINT's −∂r/∂F0 = −(t − PEPOCH)/F0, with PEPOCH unknown);
* astrometry, from the Earth's position r(t) (``planetssb[:, 2, :3]``, light-seconds; the
  observatory's offset from the geocentre, ~0.02 ls, is not in the file) and the pulsar's
  direction n(t) (``pos_t``): ``RAJ``/``DECJ``/``ELONG``/``ELAT`` r·e (e the unit tangent of
  the coordinate at n(t), ecliptic with the IERS2010 obliquity), ``PMRA``/``PMDEC``/``PMELONG``/
  ``PMELAT`` the span {t r·e, r·e} (POSEPOCH unknown), ``PX`` |r|² − (r·n)²;
* ``DM``, ``DM1``, ``DM2``: ν⁻² {1, t, t²}; ``FD<k>``: log(ν / 1 GHz)^k, k = 1…6;
* ``DMX_<key>``: ν⁻² inside one window of the ``dmx`` metadata, zero outside, the window's own
  key; inside is DMXR1 ≤ stoas/86400 ≤ DMXR2, the site arrival time's MJD (the design matrix's
  rule, PINT's and Tempo's: the windows are site MJDs; a TOA within the float64 rounding of
  stoas/86400, ~1e-11 day, of an edge could fall on either side);
* ``JUMP:<flag>=<value>``: the indicator of the TOAs whose ``backend_flags`` (or a ``flags_*``
  column) has that value, when the column is a constant on exactly those TOAs.

* orbital parameters (kind ``binary``: A1, PB/FB0…FB5, TASC or T0/OM, EPS1/EPS2 or ECC, their
  derivatives A1DOT, PBDOT, EPS1DOT, EPS2DOT, OMDOT, EDOT, GAMMA; kind ``shapiro``: M2, SINI,
  H3, H4, STIG), among the columns no other kind named: the files carry no binary model and no
  parameter values, so the orbit (period, phase, and at e ≳ 6e-4 Kepler's e, ω, ω̇) is read
  from the A1 column itself, the one unit-amplitude sinusoid [s per lt-s], and the candidate
  spans built from it (:mod:`jaxtiming.release.feather_orbit`; the labels, the family of names
  — ELL1 or DD — and the columns of one shape told apart by their scale in par-file units:
  :mod:`jaxtiming.release.feather_binary`).

The match quality of a candidate is q = ‖m − Q Qᵀ m‖ / ‖m‖ (Q an orthonormal basis of the
candidate's span, m the column): the sine of the angle between the column and the span.  A
column gets the label of the smallest span (then the smallest q) with q below the kind's
threshold (:data:`THRESHOLDS`), else ``col_<i>``; a label is never given twice (the better q
keeps it).  The thresholds come from the distribution measured over the 49 shared files
(NANOGrav 15-year, EPTA DR2; ``docs`` of :func:`label_columns`): matched columns lie at
q ≲ 1e-5 (the astrometric ones limited by the missing observatory offset, 2·0.02/500 ≈ 8e-5 at
most; the others at 1e-9 and below), the nearest wrong candidate at q ≳ 1e-2.  Orbital: the 200
``binary`` labels lie at q ≤ 9.5e-4 (median 7.5e-5; the first-order-in-e spans of a small-e
orbit leave q ~ e, the A1 column's inverse-timing terms q ~ n_b x ≲ 1e-4), the nearest wrong
span that does not contain the right one at q ≥ 1.1e-2 (PBDOT's column against PB's span when
the epoch lies far outside the data): threshold 3e-3, their geometric middle; the 31
``shapiro`` labels (s fitted) at q ≤ 3.1e-3, the nearest wrong at ≥ 4.7e-2: threshold 1e-2.

DMX: the shared files' DMX columns are ν⁻² on their windows to round-off (q ≤ 8e-13 over their
2662 windows: PINT's design matrix at ``freqs``, enterprise's barycentric radio frequency), the
nearest other column at q ≥ 0.60.  A file jaxtiming writes (:mod:`jaxtiming.release.feather_out`)
holds jaxtiming's exact derivative instead, K ν⁻² (1 − dΔ_b/dt): the binary delay Δ_b is
evaluated after the dispersion delay, so its rate enters, and q reaches the orbit's v/c (q ≤
ρ/(1 − ρ), ρ = max |dΔ_b/dt| ≤ 2πx/P_b (1 + e)/√(1 − e²)); over 19 NANOGrav 9-year pulsars
written so (750 windows) q ≤ 9.4e-5 (J1949+3106, ρ = 2.7e-4), ≤ 1e-10 for the isolated ones, the
nearest other column at q ≥ 0.11: threshold 3e-3, as the orbital one.

Host-side numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jaxtiming.release.feather_binary import BINARY_THRESHOLDS, binary_kind, binary_labels
from jaxtiming.release.feather_match import select, span_residuals

__all__ = ["ColumnLabel", "label_columns", "THRESHOLDS", "KINDS", "kind_of"]

#: IERS2010 obliquity of the ecliptic (PINT's ECL IERS2010) [arcsec]
OBLIQUITY_ARCSEC = 84381.406
#: the largest q at which a candidate of each kind names a column (module notes; binary and
#: shapiro: feather_orbit's spans)
THRESHOLDS = {"offset": 1e-6, "spin": 1e-5, "astrometry": 3e-4, "px": 3e-4, "dm": 1e-5, "fd": 1e-3,
              "dmx": 3e-3, "jump": 1e-9, **BINARY_THRESHOLDS}
#: report order of the kinds
KINDS = ("offset", "spin", "astrometry", "px", "dm", "fd", "dmx", "jump", "binary", "shapiro", "unmatched")
_MAX_FD = 6
_EARTH = 2
_ASTRO = ("RAJ", "DECJ", "ELONG", "ELAT")
_PM = {"RAJ": "PMRA", "DECJ": "PMDEC", "ELONG": "PMELONG", "ELAT": "PMELAT"}


@dataclass(frozen=True)
class ColumnLabel:
    """One column: ``index`` in the file, ``label`` (``col_<i>`` if unmatched), ``kind`` (one of
    :data:`KINDS`), ``quality`` q of the label (the best candidate's q if unmatched), ``candidate``
    the best candidate's name even when not below its threshold, ``next_quality`` the q of the
    best candidate of another name (how far the nearest alternative is)."""

    index: int
    label: str
    kind: str
    quality: float
    candidate: str
    next_quality: float

    @property
    def matched(self) -> bool:
        return self.kind != "unmatched"


def kind_of(name: str) -> str:
    """The kind of a label (:data:`KINDS`)."""
    if name == "Offset":
        return "offset"
    if name in ("F0", "F1", "F2"):
        return "spin"
    if name in _ASTRO or name in _PM.values():
        return "astrometry"
    if name == "PX":
        return "px"
    if name in ("DM", "DM1", "DM2"):
        return "dm"
    if name.startswith("FD"):
        return "fd"
    if name.startswith("DMX_"):
        return "dmx"
    if name.startswith("JUMP:"):
        return "jump"
    return binary_kind(name) or "unmatched"


def _tangents(n):
    """Unit tangents (N, 3) of RA, DEC, ecliptic longitude and latitude at directions n (N, 3)."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    ra = np.arctan2(y, x)
    dec = np.arcsin(np.clip(z, -1, 1))
    e_ra = np.stack([-np.sin(ra), np.cos(ra), np.zeros_like(ra)], axis=1)
    e_dec = np.stack([-np.sin(dec) * np.cos(ra), -np.sin(dec) * np.sin(ra), np.cos(dec)], axis=1)
    eps = math.radians(OBLIQUITY_ARCSEC / 3600.0)
    R = np.array([[1, 0, 0], [0, math.cos(eps), math.sin(eps)], [0, -math.sin(eps), math.cos(eps)]])
    ne = n @ R.T                                              # equatorial → ecliptic
    lam = np.arctan2(ne[:, 1], ne[:, 0])
    beta = np.arcsin(np.clip(ne[:, 2], -1, 1))
    e_lam = np.stack([-np.sin(lam), np.cos(lam), np.zeros_like(lam)], axis=1) @ R
    e_beta = np.stack([-np.sin(beta) * np.cos(lam), -np.sin(beta) * np.sin(lam), np.cos(beta)], axis=1) @ R
    return {"RAJ": e_ra, "DECJ": e_dec, "ELONG": e_lam, "ELAT": e_beta}


def _candidates(fp):
    """{name: (N, k) span} of every candidate of this pulsar (module notes), without the jumps."""
    t = np.asarray(fp.toas_s, dtype=np.float64)
    tc = (t - 0.5 * (t.max() + t.min())) / max(0.5 * (t.max() - t.min()), 1.0)
    one = np.ones_like(t)
    nu = np.asarray(fp.freqs_mhz, dtype=np.float64)
    c = {"Offset": one[:, None], "F0": np.stack([one, tc], 1), "F1": np.stack([one, tc, tc**2], 1),
         "F2": np.stack([one, tc, tc**2, tc**3], 1)}
    pl = np.asarray(fp.planetssb, dtype=np.float64)
    r = pl[:, _EARTH, :3] if pl.ndim == 3 and pl.shape[1] > _EARTH else np.full((len(t), 3), np.nan)
    n = np.asarray(fp.pos_t, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if np.isfinite(r).all():
        for k, e in _tangents(n).items():
            a = np.sum(r * e, axis=1)
            c[k] = a[:, None]
            c[_PM[k]] = np.stack([a * tc, a], 1)
        c["PX"] = (np.sum(r * r, axis=1) - np.sum(r * n, axis=1) ** 2)[:, None]
    inv2 = (1000.0 / nu) ** 2
    c["DM"] = inv2[:, None]
    # the DM polynomial is in the site's time (Tempo2 and PINT alike): q ~ 500 s / span in ``toas``
    st = np.asarray(fp.stoas_s, dtype=np.float64)
    sc = (st - 0.5 * (t.max() + t.min())) / max(0.5 * (t.max() - t.min()), 1.0)
    c["DM1"] = np.stack([inv2, inv2 * sc], 1)
    c["DM2"] = np.stack([inv2, inv2 * sc, inv2 * sc**2], 1)
    lg = np.log(nu / 1000.0)
    for k in range(1, _MAX_FD + 1):
        c[f"FD{k}"] = (lg**k)[:, None]
    # DMX windows select on the site arrival time (PINT's and Tempo's rule), not on ``toas``: the
    # barycentric time differs by up to ±500 s, more than a window that hugs one epoch's TOAs
    # leaves (the NANOGrav 9-year windows end within 1 s of their first and last TOA)
    mjd = st / 86400.0
    for key, w in (fp.dmx or {}).items():
        try:
            lo, hi = float(w["DMXR1"]), float(w["DMXR2"])
        except (KeyError, TypeError, ValueError):
            continue
        inside = (mjd >= lo) & (mjd <= hi)
        if inside.any():
            c[key if key.startswith("DMX_") else f"DMX_{key}"] = np.where(inside, inv2, 0.0)[:, None]
    return c


def _jump_sets(fp):
    """{support bytes: label} of every value of ``backend_flags`` and each flags_* column (file
    order: the first flag that selects a set names it)."""
    out = {}
    cols = [("backend_flags", np.asarray(fp.backend_flags))] + [(k, np.asarray(v)) for k, v in fp.flags.items()]
    n = len(fp.toas_s)
    for name, col in cols:
        vals, inv = np.unique(col, return_inverse=True)
        if len(vals) > max(64, n // 4):                 # per-TOA values (snr, tobs, …): no JUMP selects them
            continue
        for j, v in enumerate(vals):
            if v == "":
                continue
            mask = inv == j
            out.setdefault(np.packbits(mask).tobytes(), f"JUMP:{name}={v}")
    return out


def label_columns(fp) -> list[ColumnLabel]:
    """Label every column of ``fp.Mmat`` (a :class:`~jaxtiming.io.feather.FeatherPulsar`): module
    notes.  Returns one :class:`ColumnLabel` per column, in file order."""
    M = np.asarray(fp.Mmat, dtype=np.float64)
    N, m = M.shape
    norms = np.linalg.norm(M, axis=0)
    Mn = M / np.where(norms > 0, norms, 1.0)
    cands = _candidates(fp)
    names = list(cands)
    dims = np.array([cands[k].shape[1] for k in names])
    q = np.full((len(names), m), np.inf)
    # one-vector candidates: |cos| for all at once, then the exact residual where it is close
    one = [i for i, k in enumerate(names) if dims[i] == 1]
    B1 = np.stack([cands[names[i]][:, 0] for i in one], 1)
    B1 = B1 / np.linalg.norm(B1, axis=0)
    cos = np.abs(B1.T @ Mn)
    for a, b in zip(*np.nonzero(cos > 0.9)):
        v = Mn[:, b] - B1[:, a] * (B1[:, a] @ Mn[:, b])
        q[one[a], b] = np.linalg.norm(v)
    q[one] = np.where(np.isinf(q[one]), np.sqrt(np.clip(1 - cos**2, 0, 1)), q[one])
    for i, k in enumerate(names):
        if dims[i] > 1:
            q[i] = span_residuals(Mn, cands[k])
    # jumps: a column constant on its support, the support one flag value's TOAs
    jumps = _jump_sets(fp)
    jq, jname = np.full(m, np.inf), [None] * m
    for b in range(m):
        nz = M[:, b] != 0
        if not nz.any() or nz.all():
            continue
        lab = jumps.get(np.packbits(nz).tobytes())
        if lab is not None:
            ind = nz / math.sqrt(nz.sum())
            jq[b] = np.linalg.norm(Mn[:, b] - ind * (ind @ Mn[:, b]))
            jname[b] = lab
    kinds = [kind_of(k) for k in names]
    opts = {}
    for b in range(m):
        opts[b] = [(dims[i], q[i, b], names[i], kinds[i]) for i in range(len(names))]
        if jname[b] is not None:
            opts[b].append((1, jq[b], jname[b], "jump"))
    best = select(opts, THRESHOLDS)
    unmatched = [b for b in range(m) if not best[b][1]]
    best.update(binary_labels(fp, M, Mn, unmatched))
    out = []
    for b in range(m):
        pick, ok, nxt = best[b]
        out.append(ColumnLabel(index=b, label=pick[2] if ok else f"col_{b}", kind=pick[3] if ok else "unmatched",
                               quality=float(pick[1]), candidate=pick[2], next_quality=nxt))
    return out
