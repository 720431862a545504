"""The computations of `jaxtiming paper`: every number of the report, from the Monte-Carlo sweep
(:func:`jaxtiming.montecarlo._sweep.sweep`) or, where stated, from the exact Gaussian prediction
(:mod:`jaxtiming.predict`).  Pure host-side orchestration; the batched work is the sweep's.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time
import warnings

import astropy.units as u
import jax.numpy as jnp
import numpy as np
from astropy.coordinates import BarycentricTrueEcliptic, SkyCoord

from jaxtiming.caches import BoundedCache, fingerprint
from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import wls_apply, wls_factor
from jaxtiming.gwb.spectra import as_spectrum, load_models
from jaxtiming.io.par import read_par
from jaxtiming.io.tim import read_tim
from jaxtiming.montecarlo import RNG_BLOCK, SweepConfig, sweep
from jaxtiming.paper.config import JUMP_EVIDENCE_ROWS, JUMP_STRUCTURES, ROBUSTNESS_GRID, VLBI_PARALLAX
from jaxtiming.predict import delta_exceedance_probability, predict, predict_from_pulsar
from jaxtiming.pulsar import jump_masks, load_pulsar, select_tim, with_flag_jumps
from jaxtiming.simulate.builtin import builtin_pulsar, read_builtin_par
from jaxtiming.simulate.builtin_epochs import REAL_DATA
from jaxtiming.simulate.ellis2012 import published_error, published_table
from jaxtiming.simulate.fake import make_timfile
from jaxtiming.simulate.schedule import uniform_schedule

__all__ = ["load_pulsar_named", "run_sweep", "table_rows", "fraction_above", "limit_from_fraction",
           "upper_limits_mc", "upper_limits_predicted", "spectra_for_limits", "moments"]

TABLE_PARAMS = ("RAJ", "DECJ", "PMRA", "PMDEC", "PX", "DM", "F0", "F1", "PB", "PBDOT", "T0", "A1",
                "XDOT", "OM", "OMDOT", "KOM", "KIN", "M2", "ECC")
ASTROMETRIC = ("RAJ", "DECJ", "PMRA", "PMDEC", "PX")


#: model_key -> (fitted names, design matrix)
_M_CACHE = BoundedCache("paper.design_matrices", max_items=64)
#: (toa_key, par fingerprint) -> the 20-cm subset Pulsar
_SUB_CACHE = BoundedCache("paper.twenty_cm_subsets", max_items=16)
#: a subset's model_key -> (parent Pulsar, TOA mask)
_ROWS = BoundedCache("paper.subset_rows", max_items=16)


def _par_key(par) -> str:
    return fingerprint(par.params, repr(par.jumps), sorted(par.fit), repr(par.noise))


def design(psr):
    """The pulsar's design matrix, computed once per TOA set and model (``psr.model_key``).  A
    pulsar that differs from one already computed only in its fitted set (``with_fit``: the XDOT
    fit, the uniform fit) gets that matrix's columns, and a TOA subset made by :func:`twenty_cm`
    its parent's rows: a TOA's row depends on nothing but that TOA and the model (PINT's
    convention, no mean subtracted).  Asking for a superset first (the XDOT fit) therefore costs
    one evaluation per TOA set instead of one per fit, and the evaluation runs in the shared
    layout (``Pulsar.design_matrix(shared=True)``, equal to the pulsar's own to round-off), so
    the built-in and real TOA sets of a pulsar and its JUMP structures share compiled programs."""
    names = tuple(psr.fit_names)
    key = psr.model_key
    hit = _M_CACHE.get(key)
    if hit is not None and set(names) <= set(hit[0]):
        return hit[1][:, [hit[0].index(n) for n in names]]
    want = tuple(hit[0]) + tuple(n for n in names if n not in hit[0]) if hit is not None else names
    rows = _ROWS.get(key)
    if rows is not None:
        M = design(rows[0].with_fit(want))[rows[1]]
    else:
        M = np.asarray(psr.design_matrix(fit=want, shared=True))
    _M_CACHE.put(key, (want, M))
    return M[:, [want.index(n) for n in names]]


def clear_design_cache():
    """Forget the cached design matrices and 20-cm subsets (and the Pulsars they keep alive)."""
    _M_CACHE.clear()
    _SUB_CACHE.clear()
    _ROWS.clear()


def predicted(psr, amplitudes, **kw):
    return predict_from_pulsar(psr, amplitudes, M=design(psr), **kw)


def _quiet_load(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return fn(*a, **k)


def load_real(name, data_dir, *, clock_dir=None):
    """The paper's timing model of ``name`` on real TOAs under ``data_dir`` (the shared-data
    layout, or ``DIR/NAME.tim``), a fitted JUMP per ``-f`` group (the largest held fixed)."""
    data_dir = pathlib.Path(data_dir)
    spec = REAL_DATA[name]
    cands = [data_dir / p for p in spec["tim"]]
    path = next((p for p in cands if p.is_file()), None)
    if path is None:
        raise JaxtimingError(f"--data {data_dir}: no TOAs for {name} (looked for "
                             f"{', '.join(str(p) for p in cands)})")
    tim = read_tim(path)
    if spec["mjd_max"] is not None:
        tim = select_tim(tim, tim.mjd <= spec["mjd_max"])
    par = read_builtin_par(name)
    if all("f" in f for f in tim.flags):
        par = with_flag_jumps(par, tim, "f")
    psr = _quiet_load(load_pulsar, par, tim, clock_dir=clock_dir)
    return psr, str(path) + (f" (MJD <= {spec['mjd_max']})" if spec["mjd_max"] else "")


#: the paper's data were "collected with the Parkes 64-m radio telescope at 20 cm" (its Sect. 2)
BAND_20CM_MHZ = (1000.0, 2000.0)


def twenty_cm(psr):
    """The same pulsar on its 20-cm TOAs only (JUMPs of the groups left out dropped, the fitted
    set otherwise kept); None when every TOA is already at 20 cm.  The subset is loaded (and
    barycentred) once per TOA set: a pulsar that differs only in its fitted set (``with_fit``,
    e.g. the XDOT fit) reuses it."""
    f = np.asarray(psr.tim.freq_mhz)
    m = (f > BAND_20CM_MHZ[0]) & (f < BAND_20CM_MHZ[1])
    if m.all() or not m.any():
        return None
    key = (psr.toa_key, _par_key(psr.par))
    if key not in _SUB_CACHE:
        sub = _SUB_CACHE.put(key, _quiet_load(load_pulsar, psr.par, select_tim(psr.tim, m)))
        _ROWS.put(sub.model_key, (psr, m))
    sub = _SUB_CACHE[key]
    return sub.with_fit([n for n in psr.fit_names if n in sub.params])   # the left-out groups' JUMPs go


def regrouped_jumps(psr, masks):
    """(design matrix, parameter names) of ``psr``'s fit with its JUMP columns replaced by one
    column per TOA mask of ``masks`` ({label: bool (N,)}; empty: no JUMPs).  When the masks
    cover every TOA the largest is left out (held fixed: with the offset it would be degenerate),
    the rule the default fit follows (:func:`jaxtiming.pulsar.with_flag_jumps`).  A JUMP's
    column is its mask, as in Tempo2 and PINT (the model's own JUMP column, the derivative of
    the full timing model, is ±(1 − O(v/c)) on the selected TOAs)."""
    M = design(psr)
    names = list(psr.fit_names)
    keep = [i for i, n in enumerate(names) if not n.startswith("JUMP")]
    masks = {k: np.asarray(m, dtype=bool) for k, m in masks.items() if np.any(m)}
    if masks and np.logical_or.reduce(list(masks.values())).all():
        masks.pop(max(masks, key=lambda k: int(masks[k].sum())))
    cols = [M[:, keep]] + [m.astype(float)[:, None] for m in masks.values()]
    return np.hstack(cols), [names[i] for i in keep] + [f"JUMP[{k}]" for k in masks]


def efac_factors(psr, *, n_iter=4, min_toas=3):
    """{``-f`` group: EFAC}: the factor on each group's TOA errors that makes its post-fit
    reduced χ² 1 (fixed point of ``n_iter`` reweighted linearised fits of the pulsar's residuals,
    with its cached design matrix), the normalisation the paper's timing models had (its Sect.
    4.3: "backend specific error-multiplication factors").  Meaningful on real TOAs only;
    groups of fewer than ``min_toas`` TOAs keep factor 1."""
    grp = np.array([fl.get("f") for fl in psr.tim.flags])
    r0 = jnp.asarray(psr.residuals())
    M = jnp.asarray(design(psr))
    s0 = np.asarray(psr.sigma_s)
    fac = np.ones_like(s0)
    for _ in range(n_iter):
        s = s0 * fac
        post = np.asarray(wls_apply(wls_factor(M, jnp.asarray(s)), r0)[1])
        for g in np.unique(grp):
            m = grp == g
            if m.sum() >= min_toas:
                fac[m] *= math.sqrt(float(np.mean((post[m] / s[m]) ** 2)))
    return {str(g): float(fac[grp == g][0]) for g in np.unique(grp)}


def with_error_factors(psr, factors):
    """The same pulsar with each ``-f`` group's TOA errors multiplied by ``factors[group]``."""
    f = np.array([factors[fl.get("f")] for fl in psr.tim.flags])
    return dataclasses.replace(psr, toas=dataclasses.replace(psr.toas, error_us=np.asarray(psr.toas.error_us) * f))


def group_masks(psr, label_of):
    """{label: TOA mask} merging the ``-f`` backend groups of ``psr`` by ``label_of(group)``."""
    labels = np.array([label_of(fl.get("f")) for fl in psr.tim.flags])
    return {lab: labels == lab for lab in np.unique(labels)}


def structure_masks(psr, label):
    """{label: TOA mask} of JUMP structure ``label`` (:data:`JUMP_STRUCTURES`) on ``psr``'s
    ``-f`` groups ({} for ``"none"``); raises :class:`JaxtimingError` where a group's
    instrument is unknown or a TOA has no ``-f`` flag."""
    if label not in JUMP_STRUCTURES:
        raise JaxtimingError(f"unknown JUMP structure {label!r} (known: {', '.join(JUMP_STRUCTURES)})")
    rule = JUMP_STRUCTURES[label]
    if rule is None:
        return {}
    if any("f" not in fl for fl in psr.tim.flags):
        raise JaxtimingError(f"{psr.tim.path}: JUMP structure {label!r} needs a -f flag on every TOA")
    return group_masks(psr, rule)


def with_jump_structure(psr, label):
    """``psr`` fitting JUMP structure ``label``: one per ``-f`` group is how a data set is
    loaded (returned as it is), ``"none"`` fits no JUMP, the others merge groups
    (:meth:`~jaxtiming.pulsar.Pulsar.with_jumps`; the loaded JUMPs stay, held fixed)."""
    if label == "one per -f group":
        return psr
    if label == "none":
        return psr.with_fit([n for n in psr.fit_names if not n.startswith("JUMP")])
    return psr.with_jumps(structure_masks(psr, label))


def regrouped_ratios(psr, masks, amplitudes, band):
    """Predicted ratios of the fit with the pulsar's JUMPs replaced by one per mask of ``masks``
    (none: no JUMPs); the timing parameters' rows only."""
    M, names = regrouped_jumps(psr, masks)
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    pr = predict(jnp.asarray(M), psr.sigma_s, t, amplitudes, spectrum=as_spectrum("powerlaw"), band=band)
    return {n: float(v) for n, v in zip(names, np.asarray(pr["ratio"][0])) if not n.startswith("JUMP")}


def jump_structure_ratios(psr, amplitude, band):
    """{structure label: predicted ratios at ``amplitude``} for every JUMP structure that applies
    to ``psr``'s ``-f`` groups (exact Gaussian prediction); {} when a TOA has no ``-f`` flag
    (the structures are made of the groups)."""
    out = {}
    if any("f" not in fl for fl in psr.tim.flags):
        return out
    for label in JUMP_STRUCTURES:
        try:
            masks = structure_masks(psr, label)
        except JaxtimingError:             # a group of unknown instrument: no such structure
            continue
        out[label] = regrouped_ratios(psr, masks, [amplitude], band)
    return out


def infer_jump_structure(name, ratios):
    """The JUMP structure of the paper's fit, inferred from its table: the structure whose
    predicted ratios (``ratios``: :func:`jump_structure_ratios`) lie nearest the published ones
    over :data:`JUMP_EVIDENCE_ROWS`, by the rms of ln(ours / published).  The astrometric rows
    are not used: they test the choice.  Returns {"adopted", "scores", "rows"}; "adopted" is
    None when no structure applies."""
    tab = published_table(name)
    scores = {}
    for label, r in ratios.items():
        rows = [p for p in JUMP_EVIDENCE_ROWS if p in tab and p in r and r[p] > 0]
        scores[label] = float(np.sqrt(np.mean([math.log(r[p] / float(tab[p]["ratio"])) ** 2 for p in rows])))
    rows = [p for p in JUMP_EVIDENCE_ROWS if p in tab]
    return {"adopted": min(scores, key=scores.get) if scores else None, "scores": scores, "rows": rows}


def own_jump_masks(name, data_dir, psr):
    """{JUMP name: TOA mask} of the fitted JUMPs in the data set's own par file (the file the
    real TOAs were published with: IPTA DR2, PPTA DR1E) applied to ``psr``'s TOAs; None when the
    data directory has no such file.  JUMPs selecting none of these TOAs are dropped."""
    cands = [pathlib.Path(data_dir) / p for p in REAL_DATA[name].get("par", ())]
    path = next((p for p in cands if p.is_file()), None)
    if path is None:
        return None
    par = _quiet_load(read_par, path)
    masks, _ = _quiet_load(jump_masks, par, psr.tim)
    return {j.name: masks[j.name] for j in par.jumps if j.fit and j.name in masks}


def load_pulsar_named(name, data=None, *, clock_dir=None):
    """(Pulsar, source description) of the built-in ``name``, or of its real data under ``data``."""
    if data is None:
        return builtin_pulsar(name, clock_dir=clock_dir), "built-in (paper's Table model, synthesised schedule)"
    return load_real(name, data, clock_dir=clock_dir)


def with_extra_fit(psr, extra):
    """The same pulsar also fitting ``extra`` (e.g. XDOT, for the tables' footnote c)."""
    return psr.with_fit(tuple(psr.fit_names) + tuple(x for x in extra if x not in psr.fit_names))


def run_sweep(psr, cfg, *, amplitudes, realisations, workers=1, **kw):
    """One sweep (see :func:`jaxtiming.montecarlo._sweep.sweep`) with the paper's options and ``kw``."""
    sc = SweepConfig(amplitudes=tuple(float(a) for a in amplitudes), realisations=int(realisations),
                     sources=cfg.sources, generator=cfg.generator, seed=cfg.seed,
                     common_random=cfg.common_random, band=kw.pop("band", cfg.band), **kw)
    big = len(sc.amplitudes) * sc.realisations >= 20_000
    # quick mode: tasks of 100 realisations and kernels padded to the pulsar's largest, so that
    # all its linear sweeps of one spectrum kind run one compiled program (neither changes the
    # results); at full size a narrow band's padded expansion would cost more than a compilation
    quick = cfg.quick_mode and not sc.nonlinear
    return sweep(psr, sc, workers=workers if big else 1, M=design(psr), chunk=2 * RNG_BLOCK if quick else None,
                 share_programs=quick)


def grid(spec):
    lo, hi, n = spec
    return tuple(float(x) for x in np.geomspace(lo, hi, int(n)))


# ---------------------------------------------------------------------------------------------
# Tables 1 and 2

def moments(x):
    """Skewness and excess kurtosis of each column of x (R, npar), with their standard errors
    under a Gaussian (sqrt(6/R), sqrt(24/R))."""
    x = np.asarray(x, dtype=float)
    d = x - x.mean(axis=0)
    m2 = np.mean(d**2, axis=0)
    skew = np.mean(d**3, axis=0) / m2**1.5
    kurt = np.mean(d**4, axis=0) / m2**2 - 3.0
    n = x.shape[0]
    return skew, kurt, math.sqrt(6.0 / n), math.sqrt(24.0 / n)


def table_rows(name, out, out_xdot):
    """Rows of Table 1/2 from the A = 1e-14 sweeps (fit without XDOT; with it for its row)."""
    tab = published_table(name)
    rows = {}
    for res in (out, out_xdot):
        names = list(res["parameters"])
        std = res["offset"][0].std(axis=0, ddof=1)
        fe = res["formal_error"][0, 0]
        fes = res["formal_error_scaled"][0].mean(axis=0)
        for p in TABLE_PARAMS:
            if p not in names or p not in tab:
                continue
            if (p == "XDOT") != (res is out_xdot):
                continue
            j = names.index(p)
            rows[p] = {"value": tab[p]["value"], "formal_error": float(fe[j]), "gwb_error": float(std[j]),
                       "ratio": float(std[j] / fe[j]), "ratio_scaled": float(std[j] / fes[j]),
                       "published_formal_error": published_error(name, p),
                       "published_gwb_error": published_error(name, p, "gwb_error"),
                       "published_ratio": float(tab[p]["ratio"]), "digit_par_units":
                       published_error(name, p) / tab[p]["tempo2_error"]}
    return rows


# ---------------------------------------------------------------------------------------------
# Table 3: the paper's parallax offset statistic

def vlbi_sigma(name, timing_px):
    """The VLBI error on the side of the timing value (Table 3 rule of the issue)."""
    v, up, lo = VLBI_PARALLAX[name]
    return up if timing_px > v else lo


def fraction_above(name, px_true, offsets, sigma_fit, threshold=2.0):
    """Fraction of realisations with Δ = |π_VLBI − π_T2|/(σ_VLBI + σ_T2) > threshold, per amplitude.

    offsets, sigma_fit : (A, R) fitted PX offsets and the fit's PX error [mas]."""
    v, _, _ = VLBI_PARALLAX[name]
    sv = vlbi_sigma(name, px_true)
    delta = np.abs(v - (px_true + offsets)) / (sv + sigma_fit)
    return np.mean(delta > threshold, axis=1)


def limit_from_fraction(amplitudes, frac, level=0.95):
    """The first amplitude where ``frac`` reaches ``level`` (log-linear interpolation between the
    bracketing grid points); (value, reached)."""
    a = np.asarray(amplitudes, dtype=float)
    f = np.asarray(frac, dtype=float)
    idx = np.flatnonzero(f >= level)
    if idx.size == 0:
        return None, False
    i = int(idx[0])
    if i == 0:
        return float(a[0]), True
    la, lb = math.log(a[i - 1]), math.log(a[i])
    w = (level - f[i - 1]) / (f[i] - f[i - 1])
    return float(math.exp(la + w * (lb - la))), True


def upper_limits_mc(name, res, px_true):
    """Upper limits from one Table-3 sweep, both conventions for σ_T2."""
    j = list(res["parameters"]).index("PX")
    off = res["offset"][:, :, j]
    amps = res["amplitudes"]
    out = {}
    for conv, key in (("scaled", "formal_error_scaled"), ("unscaled", "formal_error")):
        frac = fraction_above(name, px_true, off, res[key][:, :, j])
        val, reached = limit_from_fraction(amps, frac)
        out[conv] = {"limit": val, "reached": reached, "fraction": frac.tolist()}
    out["amplitudes"] = list(map(float, amps))
    out["realisations"] = int(off.shape[1])
    return out


def upper_limits_predicted(name, psr, spectrum, band, px_true, amplitudes, *, pulsar_term=True):
    """The same limits from the exact Gaussian prediction: P(Δ > 2) with the predicted spread
    of the fitted PX (GWB + white) and σ_T2 the formal error (unscaled) or the formal error
    times sqrt(expected reduced χ²) (scaled: the mean of Tempo2's scaling, an approximation)."""
    pr = predicted(psr, amplitudes, spectrum=spectrum, band=band, pulsar_term=pulsar_term)
    j = list(psr.fit_names).index("PX")
    s = np.sqrt(np.asarray(pr["covariance"])[:, j, j])
    fe = float(pr["formal_error"][j])
    v, _, _ = VLBI_PARALLAX[name]
    sv = vlbi_sigma(name, px_true)
    out = {}
    for conv, sig in (("unscaled", np.full_like(s, fe)), ("scaled", fe * np.sqrt(np.asarray(pr["chi2_reduced"])))):
        p = np.asarray(delta_exceedance_probability(v - px_true, jnp.asarray(s), sv, jnp.asarray(sig)))
        val, reached = limit_from_fraction(amplitudes, p)
        slope = None
        if reached and val is not None:
            la = np.log(np.asarray(amplitudes, dtype=float))
            slope = float(np.interp(math.log(val), la, np.gradient(p, la)))
        out[conv] = {"limit": val, "reached": reached, "dP_dlnA": slope}
    return out


def limit_implied_by_published_table(name, amplitudes, table_amplitude=1e-14):
    """The Table 3 limit that the paper's own Table 1/2 parallax row implies under its Δ rule,
    with no simulation of ours: the fitted PX ~ N(π_T2, s(A)²), s(A)² = σ_f² + (A/A_t)²
    (σ_g² − σ_f²) (the GWB part of the spread grows linearly with A; σ_f the published Tempo2
    error, σ_g the published spread at A_t = 1e-14), σ_T2 = σ_f (unscaled; the tables give
    nothing to scale it with).  Returns (limit or None, reached)."""
    row = published_table(name)["PX"]
    pt = float(row["value"])
    sf, sg = row["tempo2_error"] * row["digit"], row["gwb_error"] * row["digit"]
    a = np.asarray(amplitudes, dtype=float)
    s = np.sqrt(sf**2 + (a / table_amplitude) ** 2 * (sg**2 - sf**2))
    v = VLBI_PARALLAX[name][0]
    p = np.asarray(delta_exceedance_probability(v - pt, jnp.asarray(s), vlbi_sigma(name, pt), sf))
    return limit_from_fraction(a, p)


def limit_mc_error(slope, realisations, level=0.95):
    """Relative Monte-Carlo error of a limit found where a fraction of ``realisations`` crosses
    ``level``: the binomial error of the fraction over the slope dP/d ln A there."""
    if not slope or slope <= 0:
        return None
    return math.sqrt(level * (1 - level) / realisations) / slope


def spectra_for_limits():
    """Table-3 rows {key: spectrum string}: the power law, the one known broken fit (svc08),
    and the robustness grid of broken shapes (``broken:F0,GAMMA``)."""
    rows = {"powerlaw": "powerlaw"}
    for name in load_models():
        rows[f"broken:{name}"] = f"broken:{name}"
    for f0 in ROBUSTNESS_GRID["f0"]:
        for g in ROBUSTNESS_GRID["gamma"]:
            rows[f"broken:{f0:g},{g:g}"] = f"broken:{f0:g},{g:g}"
    return rows


# ---------------------------------------------------------------------------------------------
# Claims

def ecliptic_latitude_deg(psr):
    """Ecliptic latitude of the pulsar from astropy (BarycentricTrueEcliptic of J2000)."""
    c = SkyCoord(ra=psr.params["RAJ"] * 15.0 * u.deg, dec=psr.params["DECJ"] * u.deg, frame="icrs")
    return float(c.transform_to(BarycentricTrueEcliptic(equinox="J2000")).lat.deg)


#: parameters fitted on the uniform schedules: spin and astrometry only, so that the two pulsars
#: differ by nothing but their sky position and parallax (the binary models differ, and one
#: frequency cannot separate DM from the offset)
UNIFORM_FIT = ("RAJ", "DECJ", "PMRA", "PMDEC", "PX", "F0", "F1")


def uniform_pulsar(name, *, years=15.0, per_year=6, error_us=0.2):
    """The paper's sampling test: the built-in timing model on a uniform bi-monthly schedule of
    ``years`` centred on the par file's PEPOCH, one TOA an epoch at 1400 MHz, equal errors,
    fitting :data:`UNIFORM_FIT`."""
    par = read_builtin_par(name)
    pe = par.params["PEPOCH"]
    n = int(round(years * per_year)) + 1
    mi, mf = uniform_schedule(pe - years * 365.25 / 2, pe + years * 365.25 / 2, n)
    tim = make_timfile(mi, mf, freq_mhz=1400.0, error_us=error_us, site="pks", path=f"uniform:{name}")
    return _quiet_load(load_pulsar, par, tim, fit=UNIFORM_FIT)


def correlation_summary(psr):
    """Max and mean |correlation| of PX and of the astrometric block with all other fitted
    parameters, from the unperturbed formal covariance."""
    pr = predicted(psr, [1e-30])
    C = np.asarray(pr["correlation"][0])
    names = list(psr.fit_names)
    ast = [names.index(p) for p in ASTROMETRIC if p in names]
    others = [i for i in range(len(names)) if i not in ast and names[i] != "Offset"]
    px = names.index("PX")
    row = np.abs(C[px, [i for i in range(len(names)) if i != px and names[i] != "Offset"]])
    block = np.abs(C[np.ix_(ast, others)])
    return {"px_max_abs_corr": float(row.max()), "px_mean_abs_corr": float(row.mean()),
            "astrometric_mean_abs_corr_with_others": float(block.mean())}


class Timer:
    def __init__(self):
        self.t0 = time.perf_counter()
        self.parts = {}

    def mark(self, key, since):
        self.parts[key] = self.parts.get(key, 0.0) + time.perf_counter() - since

    @property
    def total(self):
        return time.perf_counter() - self.t0
