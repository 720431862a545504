"""Exact prediction of what a GW background does to every fitted parameter of a real array.

For each pulsar and each of three linear fits (every fit is a fixed map δp = P r of the residuals;
:mod:`jaxtiming.predict`):

* ``wls`` — weighted least squares with the noise model's white σ (EFAC/EQUAD applied);
* ``gls`` — GLS with the release's own noise model (white, ECORR, red/DM noise): the fit the
  published values and uncertainties come from;
* ``gls_gwb`` — GLS whose covariance also holds the background at the reference amplitude,

the parameter covariance under residuals that hold the noise model's noise and a background of
amplitude A is, exactly, P C_n Pᵀ + (A/A₀)² G diag(v) Gᵀ with G = P F_g the fit's response to the
background's quadrature basis (:func:`jaxtiming.predict.gwb_basis`, v its column variances at A₀)
— the PSD of every spectrum here scales as A².  The error ratio is the square root of its
diagonal over the fit's formal error.

Across pulsars the background's earth term is common: with C_ab(t, t') = Γ_ab Σ_k v_k cos 2πf_k(t − t')
(Γ_ab the Hellings–Downs coefficient, Γ → 1/2 as ζ → 0; v includes the pulsar term, which adds
the other 1/2 to each pulsar's own covariance and nothing across pulsars), the induced offsets of
two pulsars have Cov(δp_a, δp_b) = Γ_ab (A/A₀)² Σ_k v_k [Gc_a Gc_bᵀ cos Δ_k + Gs_a Gs_bᵀ cos Δ_k
+ Gc_a Gs_bᵀ sin Δ_k − Gs_a Gc_bᵀ sin Δ_k], where Gc/Gs are the cos/sin halves of G (each pulsar's
basis is centred on its own TOAs) and Δ_k = 2πf_k (c_a − c_b) turns one centre into the other
(:func:`cross_covariance`; derivation in ``docs/algorithms.md``).  The noise is independent
between pulsars.

Parameters are reported in the par file's own frame: a par file in ecliptic coordinates
(ELONG/ELAT/PMELONG/PMELAT, as all NANOGrav releases) is fitted in equatorial coordinates
(:func:`jaxtiming.pulsar.ecliptic_to_equatorial`), and the maps' astrometric rows are turned back
by the Jacobian of that transformation (central differences of it at the par file's values:
one linear map T, applied as T P and T cov Tᵀ), so the published uncertainties compare like with like.

Host-side numpy/LAPACK throughout (:func:`jaxtiming.predict.fit_factor` with ``host=True``): a
release's 30 pulsars each have their own (TOAs, parameters, basis) shapes, and compiling an XLA
program for each took longer than the algebra itself.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.orf import hd, unit_vector
from jaxtiming.gwb.spectra import as_spectrum
from jaxtiming.predict import GWBTruth, exact_covariance, fit_factor, gwb_basis_interpolated, pulsar_fit_inputs
from jaxtiming.pulsar import ecliptic_to_equatorial
from jaxtiming.release import ECLIPTIC_NAMES

__all__ = ["FITS", "PulsarImpact", "predict_pulsar", "predict_array", "cross_covariance", "hd_matrix",
           "ecliptic_jacobian", "is_summarised"]

#: the three fits, in report order
FITS = ("wls", "gls", "gls_gwb")


def is_summarised(name: str) -> bool:
    """DMX ranges and JUMPs are summarised (count, largest and median ratio), not listed."""
    return name.startswith("DMX_") or name.startswith("JUMP") or name == "Offset"


@dataclass
class PulsarImpact:
    """The exact prediction for one pulsar (arrays over its fitted parameters, par-file frame).

    ``names``/``units`` the parameters; ``published_value``/``published_error`` from the par file
    (NaN where it has none); per fit (``FITS``): ``formal_error`` (k,), ``noise_cov`` (k, k) =
    P C_n Pᵀ, ``G`` (k, 2J) = P F_g; ``v`` (2J,) [s²] the background's column variances at
    ``amplitude``; ``f`` (J,) [Hz]; ``centre_s`` the centre of the TOAs from the array's origin
    [s]; ``direction`` (3,); ``maps`` (optional) P (k, N) per fit, kept for the Monte Carlo."""

    name: str
    names: tuple
    units: tuple
    published_value: np.ndarray
    published_error: np.ndarray
    formal_error: dict
    noise_cov: dict
    G: dict
    v: np.ndarray
    f: np.ndarray
    centre_s: float
    direction: np.ndarray
    amplitude: float
    ntoa: int
    pulsar_term: bool = True
    seconds: dict = field(default_factory=dict)
    maps: dict | None = None
    #: {"wls": (k, k)} P C_white Pᵀ of the WLS fit with the noise model's white part only: with
    #: :meth:`ratio_white` the background-only WLS ratio (no red noise or ECORR, which a WLS fit
    #: ignores but the true covariance holds)
    white_cov: dict | None = None
    #: per fit, Σ_j G_ij² v_j at the reference amplitude (:meth:`gwb_var`, which a report asks
    #: for at every amplitude of its grids); filled on first use, empty in a copy
    _gwb_var_ref: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def restricted(self, js) -> PulsarImpact:
        """The same prediction for the parameters ``js`` only (rows of every array)."""
        js = list(js)
        return replace(self, names=tuple(self.names[j] for j in js), units=tuple(self.units[j] for j in js),
                       published_value=self.published_value[js], published_error=self.published_error[js],
                       formal_error={f: v[js] for f, v in self.formal_error.items()},
                       noise_cov={f: v[np.ix_(js, js)] for f, v in self.noise_cov.items()},
                       G={f: v[js] for f, v in self.G.items()},
                       maps=None if self.maps is None else {f: v[js] for f, v in self.maps.items()},
                       white_cov=None if self.white_cov is None else
                       {f: v[np.ix_(js, js)] for f, v in self.white_cov.items()})

    def gwb_cov(self, fit: str, amplitude: float | None = None) -> np.ndarray:
        """(k, k) covariance of the offsets the background alone induces in ``fit``."""
        s = 1.0 if amplitude is None else (float(amplitude) / self.amplitude) ** 2
        G = self.G[fit]
        return s * (G * self.v) @ G.T

    def gwb_var(self, fit: str, amplitude: float | None = None) -> np.ndarray:
        """The diagonal of :meth:`gwb_cov` (k,), without the k × k product."""
        s = 1.0 if amplitude is None else (float(amplitude) / self.amplitude) ** 2
        if fit not in self._gwb_var_ref:
            self._gwb_var_ref[fit] = np.sum(self.G[fit] ** 2 * self.v, axis=1)
        return s * self._gwb_var_ref[fit]

    def total_std(self, fit: str, amplitude: float | None = None) -> np.ndarray:
        return np.sqrt(np.diag(self.noise_cov[fit]) + self.gwb_var(fit, amplitude))

    def gwb_std(self, fit: str, amplitude: float | None = None) -> np.ndarray:
        return np.sqrt(self.gwb_var(fit, amplitude))

    def ratio(self, fit: str, amplitude: float | None = None) -> np.ndarray:
        """True spread / formal error of every parameter under noise + background."""
        return self.total_std(fit, amplitude) / self.formal_error[fit]

    def ratio_white(self, amplitude: float | None = None) -> np.ndarray | None:
        """The WLS fit's spread under the white noise + the background (the release's red noise
        and ECORR left out) over its formal error: what the background alone does to a WLS fit."""
        if not self.white_cov or "wls" not in self.white_cov:
            return None
        return np.sqrt(np.diag(self.white_cov["wls"]) + self.gwb_var("wls", amplitude)) / self.formal_error["wls"]


def ecliptic_jacobian(par) -> tuple[tuple, np.ndarray]:
    """(names, T): T = ∂(ELONG, ELAT, PMELONG, PMELAT)/∂(RAJ, DECJ, PMRA, PMDEC) at the par file's
    values, the inverse of the central-difference Jacobian of
    :func:`jaxtiming.pulsar.ecliptic_to_equatorial` (units: deg, deg, mas/yr, mas/yr per hour,
    deg, mas/yr, mas/yr).  ``names`` the ecliptic names present in the par file."""
    ecl = [k for k in ECLIPTIC_NAMES if k in par.params]
    if ecl != list(ECLIPTIC_NAMES):
        # a position without proper motion (or the reverse): give the missing ones a value of 0
        par = replace(par, params={**{k: 0.0 for k in ECLIPTIC_NAMES}, **par.params})
    # central differences: truncation ~ (h [rad])² ~ 3e-12, round-off ~ ε·360°/h ~ 4e-10 (relative)
    steps = {"ELONG": 1e-4, "ELAT": 1e-4, "PMELONG": 1.0, "PMELAT": 1.0}

    def eq(p):
        q = ecliptic_to_equatorial(replace(par, params=p)).params
        return np.array([q[ECLIPTIC_NAMES[k]] for k in ECLIPTIC_NAMES])

    J = np.zeros((4, 4))
    for j, k in enumerate(ECLIPTIC_NAMES):
        h = steps[k]
        up, dn = dict(par.params), dict(par.params)
        up[k] += h
        dn[k] -= h
        J[:, j] = (eq(up) - eq(dn)) / (2 * h)
    return tuple(ECLIPTIC_NAMES), np.linalg.inv(J)


def _frame_transform(member, names):
    """(reported names, A): A (k, k) turns equatorial rows into the par file's frame."""
    k = len(names)
    A = np.eye(k)
    out = list(names)
    if not member.ecliptic:
        return tuple(out), A
    eq = [ECLIPTIC_NAMES[e] for e in ECLIPTIC_NAMES]
    idx = [names.index(n) if n in names else -1 for n in eq]
    ecl_names, T = ecliptic_jacobian(member.published)
    present = [i for i, j in enumerate(idx) if j >= 0]
    if len(present) not in (2, 4) or (len(present) == 2 and present not in ([0, 1], [2, 3])):
        raise JaxtimingError(f"{member.name}: fitted astrometric parameters {[eq[i] for i in present]} "
                             "cannot be turned into the par file's ecliptic ones (fit both of a pair)")
    # rows of the ecliptic parameters: sum over the equatorial ones fitted (the others are fixed,
    # so their offsets are 0; the proper motions depend slightly on the position, T[2:, :2] ≠ 0)
    for i in present:
        A[idx[i], :] = 0.0
        for j in present:
            A[idx[i], idx[j]] = T[i, j]
        out[idx[i]] = ecl_names[i]
    return tuple(out), A


def _published(member, names):
    par = member.published
    val = np.array([par.params.get(n, np.nan) if not n.startswith("JUMP") else np.nan for n in names], dtype=float)
    err = np.array([par.uncertainties.get(n, np.nan) if not n.startswith("JUMP") else np.nan for n in names],
                   dtype=float)
    return val, err


def predict_pulsar(member, *, spectrum, amplitude: float, band, n_bins: int, pulsar_term: bool = True,
                   origin_mjd: float, keep_maps: bool = False) -> PulsarImpact:
    """The exact prediction for one :class:`~jaxtiming.release.ArrayMember` or
    :class:`~jaxtiming.release.feather_members.FeatherMember` (the file's design matrix and
    noise dictionary, its column labels as names, no published values: the published error is
    the GLS formal error).

    On the host (numpy/LAPACK; no XLA program per pulsar shape), with the background's basis in
    its interpolated form (:func:`jaxtiming.predict.gwb_basis_interpolated`): G = P F is
    (P L) F_nodes, and the ``gls_gwb`` fit holds the background's covariance as its low-rank
    factor (~m columns rather than 2J; equal to it to round-off)."""
    feather = getattr(member, "feather", False)      # a FeatherMember: design(), names, t_mjd, direction
    nm = member.noise
    sec = {}
    t0 = time.perf_counter()
    if feather:
        M = member.design()
        names = tuple(member.names)
        t = (np.asarray(member.t_mjd, dtype=np.float64) - origin_mjd) * 86400.0
    else:
        psr = member.psr
        if psr.is_wideband:     # the joint fit of both blocks (jaxtiming.fit.fit): stacked rows
            M, nm = pulsar_fit_inputs(psr, nm)
        else:
            M = np.asarray(psr.design_matrix(shared=True), dtype=np.float64)
        names = tuple(psr.fit_names)
        t = ((np.asarray(psr.toas.tdb_int, dtype=np.float64) - math.floor(origin_mjd)) * 86400.0
             + (np.asarray(psr.toas.tdb_frac) - (origin_mjd - math.floor(origin_mjd))) * 86400.0)
    sec["design"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    basis = gwb_basis_interpolated(t, spectrum=spectrum, amplitude=amplitude, band=band, pulsar_term=pulsar_term,
                                   n_bins=n_bins)
    B, lam = basis.low_rank()
    gw = GWBTruth(F=B, v=lam, amplitude=float(amplitude), spectrum=as_spectrum(spectrum),
                  band=tuple(float(b) for b in band), n_bins=int(n_bins), pulsar_term=bool(pulsar_term), t_s=t)
    n = len(t)
    if M.shape[0] != n:         # wideband: the background is on the TOA rows only
        gw = gw.with_dm_rows()
    sec["basis"] = time.perf_counter() - t0
    rep, A = _frame_transform(member, list(names))
    formal, ncov, G, maps = {}, {}, {}, {}
    for fit in FITS:
        t0 = time.perf_counter()
        fac = fit_factor(M, nm, fitter="wls" if fit == "wls" else "gls", gwb=gw if fit == "gls_gwb" else None,
                         host=True)
        P = A @ fac.P
        cov = A @ fac.cov @ A.T
        formal[fit] = np.sqrt(np.diag(cov))
        ncov[fit] = exact_covariance(P, nm, None, host=True)
        if fit == "wls":
            white = replace(nm, ecorr_epoch=np.full(nm.ntoa, -1), ecorr_s=np.zeros(0), F=np.zeros((nm.ntoa, 0)),
                            phi_s2=np.zeros(0), blocks=())
            wcov = exact_covariance(P, white, None, host=True)
        G[fit] = basis.project(P[:, :n])
        if keep_maps:
            maps[fit] = P
        sec[fit] = time.perf_counter() - t0
        del fac
    if feather:
        # no values or uncertainties in the file: the published σ is the GLS formal error of its own model
        val, err = member.published_arrays(rep)
        err = formal["gls"].copy()
        units, direction = tuple(member.units), np.asarray(member.direction)
    else:
        val, err = _published(member, rep)
        units = tuple(_unit(n, u) for n, u in zip(rep, psr.column_units()))
        direction = np.asarray(unit_vector(psr.params["RAJ"] * math.pi / 12.0, psr.params["DECJ"] * math.pi / 180.0))
    return PulsarImpact(name=member.name, names=rep, units=units, published_value=val, published_error=err,
                        formal_error=formal, noise_cov=ncov, G=G, v=basis.v, f=basis.f,
                        centre_s=0.5 * (float(t.max()) + float(t.min())),
                        direction=direction,
                        amplitude=float(amplitude), ntoa=int(len(t)), pulsar_term=bool(pulsar_term), seconds=sec,
                        maps=maps if keep_maps else None, white_cov={"wls": wcov})


def _unit(name, unit):
    """The par file's unit of a reported parameter (the ecliptic ones replace equatorial columns)."""
    return {"ELONG": "deg", "ELAT": "deg", "PMELONG": "mas/yr", "PMELAT": "mas/yr"}.get(name, unit)


def hd_matrix(directions) -> np.ndarray:
    """Hellings–Downs coefficients Γ_ab of unit vectors (P, 3): Γ → 1/2 as ζ → 0, diagonal 1/2
    (earth term only; :func:`jaxtiming.gwb.orf.hd`)."""
    d = np.asarray(directions)
    c = np.clip(d @ d.T, -1.0, 1.0)
    G = np.array(hd(c))
    np.fill_diagonal(G, 0.5)
    return G


def cross_covariance(a: PulsarImpact, b: PulsarImpact, fit: str, gamma_ab: float,
                     amplitude: float | None = None) -> np.ndarray:
    """(k_a, k_b) covariance of the background-induced offsets of two different pulsars (module
    notes): the earth term, weighted by their Hellings–Downs coefficient ``gamma_ab``."""
    s = 1.0 if amplitude is None else (float(amplitude) / a.amplitude) ** 2
    if not (np.array_equal(a.f, b.f) and np.array_equal(a.v, b.v) and a.pulsar_term == b.pulsar_term):
        raise JaxtimingError("cross_covariance needs the same background basis for both pulsars")
    J = a.f.size
    v = a.v[:J]
    dphi = 2.0 * math.pi * a.f * (a.centre_s - b.centre_s)
    ca, sa = a.G[fit][:, :J], a.G[fit][:, J:]
    cb, sb = b.G[fit][:, :J], b.G[fit][:, J:]
    wc, ws = v * np.cos(dphi), v * np.sin(dphi)
    out = (ca * wc) @ cb.T + (sa * wc) @ sb.T + (ca * ws) @ sb.T - (sa * ws) @ cb.T
    # v holds the earth and pulsar terms (each half of it); the common earth term is 2 Γ_ab of
    # its half.  Without the pulsar term v is the earth term alone.
    return s * gamma_ab * (1.0 if a.pulsar_term else 2.0) * out


def predict_array(members, *, spectrum, amplitude: float, band, n_bins: int, pulsar_term: bool = True,
                  keep_maps: bool = False, progress=None):
    """:func:`predict_pulsar` for every member, from one common time origin (the integer TDB day
    nearest the middle of all TOAs).  Returns ``(impacts, origin_mjd)``."""
    mjd = [m.t_mjd if getattr(m, "feather", False) else m.psr.toas.tdb_mjd for m in members]
    lo = min(float(np.min(t)) for t in mjd)
    hi = max(float(np.max(t)) for t in mjd)
    origin = float(round(0.5 * (lo + hi)))
    out = []
    for i, m in enumerate(members):
        out.append(predict_pulsar(m, spectrum=spectrum, amplitude=amplitude, band=band, n_bins=n_bins,
                                  pulsar_term=pulsar_term, origin_mjd=origin, keep_maps=keep_maps))
        if progress is not None:
            progress(i + 1, len(members), m.name)
    return out, origin
