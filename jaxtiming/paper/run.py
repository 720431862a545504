"""`jaxtiming paper`: run every computation of the reproduction, then the figures and report.

Each sweep's result is stored in ``DIR/runs/`` as soon as it is computed (keyed by a hash of
its inputs, with a checksum: a damaged or foreign one is recomputed), so an interrupted run loses
nothing already computed and a rerun with the same options reuses it.  The directory is checked
writable before any compute and locked for the run (:func:`jaxtiming.io.output.output_lock`:
a second run on it refuses); every file is written whole or not at all, and a full disk stops
the run with one line, keeping ``runs/``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import math
import multiprocessing as mp
import pathlib
import time
import warnings
from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.gwb.spectra import as_spectrum, tempo2_default_band
from jaxtiming.io.output import (
    DamagedPartError,
    check_output_dir,
    load_checked_npz,
    on_disk_full,
    output_lock,
    save_checked_npz,
)
from jaxtiming.montecarlo import default_workers
from jaxtiming.paper import compute as C
from jaxtiming.paper import figures, report
from jaxtiming.paper.config import PULSARS, PaperConfig
from jaxtiming.predict import (
    delta_exceedance_probability,
    delta_probability,
    predict,
    upper_limit,
    upper_limit_gradient,
)
from jaxtiming.pulsar import load_pulsar, with_flag_jumps
from jaxtiming.simulate.builtin import builtin_schedule, read_builtin_par
from jaxtiming.simulate.ellis2012 import published_table

__all__ = ["run_paper"]


class _Store:
    """Sweep results on disk: ``runs/<label>-<hash>.npz``, checked
    (:func:`~jaxtiming.io.output.save_checked_npz`: the arrays' SHA-256, the full hash of the
    sweep's key, and its other results as JSON metadata).  A damaged or foreign file is
    discarded with a warning naming it, and the sweep recomputed."""

    def __init__(self, root: pathlib.Path):
        self.root = root
        root.mkdir(parents=True, exist_ok=True)

    def get(self, label, key, fn):
        full = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
        npz = self.root / f"{label}-{full[:12]}.npz"
        if npz.exists():
            try:
                arrays, rest = load_checked_npz(npz, fingerprint=full)
            except DamagedPartError as e:
                warnings.warn(f"{npz}: stored sweep discarded, {e.reason}; it is recomputed", stacklevel=2)
                npz.unlink(missing_ok=True)
            else:
                out = {**arrays, **rest}
                out["parameters"] = tuple(out["parameters"])
                return out, True
        out = fn()
        arrays = {k: v for k, v in out.items() if isinstance(v, np.ndarray)}
        rest = json.loads(json.dumps({k: v for k, v in out.items() if not isinstance(v, np.ndarray)},
                                     default=float))
        save_checked_npz(npz, arrays, fingerprint=full, meta=rest,
                         note=f"the sweeps already computed are kept in {self.root}: a rerun reuses them")
        return out, False


def _psr_key(psr):
    """What a stored sweep depends on: the fit (names, and which TOAs each fitted JUMP selects:
    two JUMP structures can give the same names) and the TOAs."""
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    fitted = [i for i, k in enumerate(psr.spec.jumps) if k in psr.fit_names]
    jumps = (hashlib.sha256(np.asarray(psr.data["jump_masks"])[fitted].tobytes()).hexdigest()[:16]
             if fitted else None)
    return [psr.name, list(psr.fit_names), jumps, float(t.sum()), float(np.asarray(psr.sigma_s).sum()), len(t)]


@dataclass(frozen=True)
class _Job:
    """What every part of a run needs (picklable: a part may run in a process of its own)."""

    outdir: str
    cfg: PaperConfig
    data: str | None
    clock_dir: str | None
    switch_data: str | None
    workers: int


def run_paper(outdir, *, quick=False, data=None, clock_dir=None, switch_data=None, seed=0,
              workers=None, jumps="infer", common_random=False, log=print):
    """Reproduce the paper into ``outdir``; returns the summary dict (also ``summary.json``).

    Each pulsar's part (its sweeps and predictions) is independent of the other's.  In quick
    mode the sweeps are too small for the worker pool, so with two or more workers the second
    pulsar's part runs in a process of its own, beside the first; its log lines follow the first
    pulsar's, and ``timing_s``'s parts add the two processes' times.  (The gain is modest: XLA's
    compiler and runtime already keep a second core busy part of the time.)"""
    opts = dict(seed=seed, jumps=jumps, common_random=bool(common_random))
    cfg = PaperConfig.quick(**opts) if quick else PaperConfig(**opts)
    cfg.validate()
    workers = default_workers() if workers is None else int(workers)
    out = check_output_dir(outdir, option="-o")        # before any compute
    check_output_dir(out / "runs", option="-o")
    out.mkdir(parents=True, exist_ok=True)
    note = f"the sweeps already computed are kept in {out / 'runs'}: a rerun with the same options reuses them"
    with output_lock(out), on_disk_full(out, note):
        return _run_paper(out, cfg, data, clock_dir, switch_data, workers, log)


def _run_paper(out, cfg, data, clock_dir, switch_data, workers, log):
    job = _Job(str(out), cfg, None if data is None else str(data), None if clock_dir is None else str(clock_dir),
               None if switch_data is None else str(switch_data), workers)
    timer = C.Timer()
    names = list(PULSARS)
    pool = child = None
    if cfg.quick_mode and workers >= 2:
        pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"))
        name = names.pop()
        child = (name, pool.submit(_pulsar_part_in_process, name, job))
    try:
        log("loading pulsars" + (f" from {data}" if data else " (built-in)"))
        results = {"config": asdict(cfg), "pulsars": {}, "mode": "data" if data else "builtin"}
        for name in names:
            results["pulsars"][name] = _pulsar_part(name, job, log, timer)
        if child is not None:
            r, lines, parts = child[1].result()
            for line in lines:
                log(line)
            for k, v in parts.items():
                timer.parts[k] = timer.parts.get(k, 0.0) + v
            results["pulsars"][child[0]] = r
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    results["pulsars"] = {n: results["pulsars"][n] for n in PULSARS}
    if data is None:            # how much the built-in results depend on the schedule's draw
        results["schedule_spread"] = {n: r.pop("schedule_spread") for n, r in results["pulsars"].items()}
    # the sampling argument (Sect. 4.2): uniform bi-monthly 15-yr schedules
    results["sampling"] = _sampling({n: r.pop("sampling") for n, r in results["pulsars"].items()})
    t1 = time.perf_counter()
    results["figures"] = figures.make_all(out, results, cfg, log=log)
    timer.mark("figures", t1)
    results["timing_s"] = {"total": timer.total, **timer.parts}
    summary = report.write_all(out, results, cfg)
    C.clear_design_cache()
    log(f"wrote {out / 'README.md'} and {out / 'summary.json'} in {timer.total:.1f} s")
    return summary


def _pulsar_part_in_process(name, job):
    """:func:`_pulsar_part` in a worker process: (results without the Pulsar, log lines, timer
    parts)."""
    lines = []
    timer = C.Timer()
    r = _pulsar_part(name, job, lines.append, timer)
    r.pop("psr")
    C.clear_design_cache()
    return r, lines, timer.parts


def _pulsar_part(name, job, log, timer):
    """Everything of one pulsar: its tables, grids, limits, bands, leakage and wrapping sweeps,
    the exact predictions and switches, its schedule spread and its part of the sampling test."""
    cfg, data, switch_data = job.cfg, job.data, job.switch_data
    store = _Store(pathlib.Path(job.outdir) / "runs")
    base = asdict(cfg)

    def sweep(label, psr, **kw):
        key = [label, _psr_key(psr), base, {k: str(v) for k, v in kw.items()}]
        t0 = time.perf_counter()
        res, cached = store.get(f"{psr.name}-{label}", key,
                                lambda: C.run_sweep(psr, cfg, workers=job.workers, **kw))
        timer.mark("sweeps", t0)
        log(f"  {psr.name} {label}: {'reused' if cached else f'{time.perf_counter() - t0:.1f} s'}")
        return res

    t0 = time.perf_counter()
    psr, src = C.load_pulsar_named(name, data, clock_dir=job.clock_dir)
    real_psr = None
    if data is None and switch_data is not None:
        real_psr = C.load_real(name, switch_data, clock_dir=job.clock_dir)[0]
    for p in (psr, real_psr):       # the XDOT fit's design matrix first: every other fit's is its columns
        if p is not None:
            C.design(C.with_extra_fit(p, ("XDOT",)))
    timer.mark("load", t0)
    # the fit's JUMP structure (unpublished): inferred from the table's binary and DM rows
    t0 = time.perf_counter()
    structures = C.jump_structure_ratios(psr, cfg.table_amplitude, cfg.band)
    jumps = {**C.infer_jump_structure(name, structures), "chosen_by": "inferred"}
    if cfg.jumps != "infer":
        jumps.update(adopted=cfg.jumps, chosen_by="--jumps")
    label = jumps["adopted"]
    if label is not None:
        psr = C.with_jump_structure(psr, label)
        real_psr = C.with_jump_structure(real_psr, label) if real_psr is not None else None
    timer.mark("predict", t0)

    grid = C.grid(cfg.grid_amplitudes)
    lim_grid = C.grid(cfg.limit_amplitudes)
    band_grid = C.grid(cfg.band_amplitudes)
    spectra = C.spectra_for_limits()
    if cfg.quick_mode:          # the power law, svc08 and one shape of the robustness grid
        spectra = dict(list(spectra.items())[:3])
    psrx = C.with_extra_fit(psr, ("XDOT",))
    real_x = C.with_extra_fit(real_psr, ("XDOT",)) if real_psr is not None else None
    for p in (psrx, real_x):        # a cache hit unless the structure made new JUMPs
        if p is not None:
            C.design(p)
    log(f"{name}: {len(psr.toas)} TOAs, {len(psr.fit_names)} fitted ({src}); JUMPs: "
        + (f"{label} ({jumps['chosen_by']})" if label else "as loaded (no -f groups)"))
    r = {"source": src, "ntoa": len(psr.toas), "fit": list(psr.fit_names), "jumps": jumps,
         "ephemeris": psr.ephemeris_label}
    # Tables 1-2: exactly A = 1e-14
    tab = sweep("table", psr, amplitudes=(cfg.table_amplitude,), realisations=cfg.table_realisations)
    tabx = sweep("table-xdot", psrx, amplitudes=(cfg.table_amplitude,), realisations=cfg.table_realisations)
    r["table"] = C.table_rows(name, tab, tabx)
    r["table_sweep"] = tab
    # the main grid (Figures 2-4, claims)
    r["grid"] = sweep("grid", psr, amplitudes=grid, realisations=cfg.realisations)
    # Table 3 grids, one per spectrum
    px_true = float(psr.params["PX"])
    r["limits"] = {}
    for key, spec in spectra.items():
        res = sweep(f"limit-{key.replace(':', '_')}", psr, amplitudes=lim_grid,
                    realisations=cfg.limit_realisations, spectrum=spec)
        mc = C.upper_limits_mc(name, res, px_true)
        fine = C.grid((*cfg.limit_amplitudes[:2], 100 if cfg.quick_mode else 400))
        mc["predicted"] = C.upper_limits_predicted(name, psr, spec, cfg.band, px_true, fine)
        r["limits"][key] = mc
    t1 = time.perf_counter()
    r["limit_gradient"] = _limit_gradient(name, psr, cfg, px_true)
    timer.mark("predict", t1)
    r["limit_switches"] = _limit_switches(name, psr, cfg, real_psr, px_true)
    # Figure 7: PBDOT and XDOT in the normal and ultralow bands (fit with XDOT)
    r["bands"] = {b: sweep(f"band-{b}", psrx, amplitudes=band_grid, realisations=cfg.band_realisations,
                           band=rng) for b, rng in (("normal", (1e-9, 1e-7)), ("ultralow", (1e-12, 1e-9)))}
    # Sect. 4.1: narrow bands around 1/yr and 2/yr
    yr = 1.0 / (365.25 * 86400.0)
    r["leakage"] = {}
    for lab, band in (("normal", cfg.band), ("1/yr", (0.9 * yr, 1.1 * yr)), ("2/yr", (1.9 * yr, 2.1 * yr))):
        r["leakage"][lab] = sweep(f"leak-{lab.replace('/', '')}", psr, amplitudes=(cfg.leakage_amplitude,),
                                  realisations=cfg.leakage_realisations, band=band)
    # phase wrapping in the ultralow band (direct path, residuals modulo the period, tracked)
    r["wrap"] = sweep("wrap", psr, amplitudes=cfg.wrap_amplitudes, realisations=cfg.wrap_realisations,
                      band=(1e-12, 1e-9), phase_wrap=True)
    r["wrap_exceed"] = _exceed_half_period(psr, r["wrap"])
    r["wrap_linear"] = sweep("wrap-linear", psr, amplitudes=cfg.wrap_amplitudes,
                             realisations=cfg.wrap_realisations, band=(1e-12, 1e-9))
    # exact predictions beside the Monte Carlo
    t1 = time.perf_counter()
    r["predicted"] = {k: np.asarray(v) for k, v in C.predicted(psr, grid, band=cfg.band).items()
                      if k in ("ratio", "gwb_std", "chi2_reduced", "p_outside_2sigma", "formal_error")}
    # of the real TOAs, once for both fits: the data set's own JUMPs and its per-group EFACs
    real_toas = real_psr if real_psr is not None else (psr if data else None)
    own = None if real_toas is None else {
        "jumps": C.own_jump_masks(name, data or switch_data, real_toas), "efac": C.efac_factors(real_toas)}
    r["switches"] = _switches(name, psr, cfg, real_psr, tab, own, label, structures)
    # XDOT's row comes from the fit that includes it: its switches too
    for sw, vals in _switches(name, psrx, cfg, real_x, tabx, own, label).items():
        if "XDOT" in vals:
            r["switches"].setdefault(sw, {})["XDOT"] = vals["XDOT"]
    if data is None:            # how much the built-in results depend on the schedule's draw
        r["schedule_spread"] = _schedule_spread(name, cfg, 2 if cfg.quick_mode else 20, label)
    r["sampling"] = _sampling_one(name, psr, cfg, real_psr)
    timer.mark("predict", t1)
    r["psr"] = psr
    return r


def _switches(name, psr, cfg, real_psr, tab, own=None, label=None, structures=None):
    """Ratios at A = 1e-14 with one assumption changed at a time (exact Gaussian prediction;
    the χ²-scaling switch from the Monte Carlo itself).  ``own``: of the real TOAs (``real_psr``,
    or ``psr`` itself when it is real), ``{"jumps": the data set's own JUMP masks or None,
    "efac": per-group EFACs}``.  ``label``: the fit's JUMP structure (the others are switches);
    ``structures``: :func:`~jaxtiming.paper.compute.jump_structure_ratios` of ``psr``, when
    already computed."""
    A = [cfg.table_amplitude]
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    span = float(t.max() - t.min())
    names = list(psr.fit_names)

    def ratios(p, **kw):
        pr = C.predicted(p, A, **kw)
        return dict(zip(p.fit_names, map(float, np.asarray(pr["ratio"][0]))))

    out = {
        "exact prediction (no switch)": ratios(psr, band=cfg.band),
        "band: Tempo2 GWbkgrd default (0.01/T, 1/day)": ratios(psr, band=tempo2_default_band(span)),
        "band: 1e-10-1e-7 Hz": ratios(psr, band=(1e-10, 1e-7)),
        "pulsar term off": ratios(psr, band=cfg.band, pulsar_term=False),
        "white noise off (GWB spread / formal error)": ratios(psr, band=cfg.band, white=False),
    }
    fes = tab["formal_error_scaled"][0].mean(axis=0)
    std = tab["offset"][0].std(axis=0, ddof=1)
    out["chi2 scaling (error ratio against the chi2-scaled error, Monte Carlo)"] = dict(
        zip(names, map(float, std / fes)))
    if real_psr is not None:
        out["sampling: the real TOAs (paper's data set)"] = ratios(real_psr, band=cfg.band)
        out["sampling: the real TOAs, Tempo2 default band"] = ratios(
            real_psr, band=tempo2_default_band(span))
    for lab, p in (("frequency coverage: 20-cm TOAs only (the paper's Sect. 2)", psr),
                   ("sampling: the real TOAs at 20 cm only", real_psr)):
        sub = C.twenty_cm(p) if p is not None else None
        if sub is not None:
            out[lab] = ratios(sub if label is None else C.with_jump_structure(sub, label), band=cfg.band)
    # the JUMP structure (neither the paper nor its sources list the JUMPs they fitted)
    for pre, p, extra, done in (("", psr, own if real_psr is None else None, structures),
                                ("sampling: the real TOAs, ", real_psr, own, None)):
        if p is None:
            continue
        for lab, vals in (done if done is not None else C.jump_structure_ratios(p, A[0], cfg.band)).items():
            if lab != label:
                out[f"{pre}JUMPs: {lab}"] = vals
        if extra is None:
            continue
        if extra["jumps"] is not None:
            out[pre + "JUMPs: the data set's own par file"] = C.regrouped_ratios(p, extra["jumps"], A, cfg.band)
        # white noise as the paper's timing models had it (its Sect. 4.3)
        out[pre + "white noise: per-group EFACs (reduced chi2 = 1 per group)"] = ratios(
            C.with_error_factors(p, extra["efac"]), band=cfg.band)
    return out


def _schedule_spread(name, cfg, n, label=None):
    """Exact predicted error ratios at A = 1e-14 on ``n`` other draws of a built-in schedule
    (same backend groups, eras and counts; seeds 1000…; the JUMP structure ``label``): the
    sampling variance of a synthetic schedule, which the single built-in draw cannot show."""
    par0 = read_builtin_par(name)
    tab = published_table(name)
    vals = {}
    for k in range(n):
        tim = builtin_schedule(name, seed=1000 + k)
        psr = C._quiet_load(load_pulsar, with_flag_jumps(par0, tim, "f"), tim)
        C.design(C.with_extra_fit(psr, ("XDOT",)))   # the built-in XDOT fit's program: no new one
        if label is not None:
            psr = C.with_jump_structure(psr, label)
        r = np.asarray(C.predicted(psr, [cfg.table_amplitude], band=cfg.band)["ratio"][0])
        for p, v in zip(psr.fit_names, r):
            if p in C.TABLE_PARAMS and p in tab:
                vals.setdefault(p, []).append(float(v))
    return {p: {"median": float(np.median(v)), "min": float(np.min(v)), "max": float(np.max(v)),
                "published": float(tab[p]["ratio"]),
                "fraction_within_2": float(np.mean([0.5 <= x / tab[p]["ratio"] <= 2 for x in v])),
                "draws": len(v)} for p, v in vals.items()}


def _limit_gradient(name, psr, cfg, px_true):
    """The exact power-law limit (σ_T2 unscaled) and its derivatives by the implicit function
    theorem: d ln A*/dα, d ln A*/d ln f_lo, d ln A*/d ln f_hi and d ln A*/d ln n for n times the
    TOAs on the same schedule (σ → σ/√n)."""
    M = jnp.asarray(C.design(psr))
    t = psr.data["dt_hi"] + psr.data["dt_lo"]
    sig = psr.sigma_s
    j = list(psr.fit_names).index("PX")
    v = C.VLBI_PARALLAX[name][0]
    sref = C.vlbi_sigma(name, px_true)
    base = as_spectrum("powerlaw")

    @jax.jit
    def prob2(la, th):
        spec = dataclasses.replace(base, alpha=th["alpha"])
        return delta_probability(M, sig * jnp.exp(-0.5 * th["ln_n"]), t, la, j=j, mu=v - px_true, sigma_ref=sref,
                                 spectrum=spec, band=(jnp.exp(th["ln_flo"]), jnp.exp(th["ln_fhi"])), n_bins=100)

    th0 = {"alpha": jnp.asarray(base.alpha), "ln_flo": jnp.asarray(math.log(cfg.band[0])),
           "ln_fhi": jnp.asarray(math.log(cfg.band[1])), "ln_n": jnp.asarray(0.0)}
    # at fixed θ the probability depends on A only through the PX spread: solve on that closed
    # form (one prediction), differentiate the full function once at the solution

    pr = predict(M, sig, t, [1.0], spectrum=base, band=cfg.band, n_bins=100)
    c1 = float(pr["gwb_std"][0, j]) ** 2
    fe = float(pr["formal_error"][j])

    def prob(la):
        return float(delta_exceedance_probability(v - px_true, math.sqrt(math.exp(2 * la) * c1 + fe**2), sref, fe))

    a = upper_limit(prob, lo=cfg.limit_amplitudes[0] / 10, hi=cfg.limit_amplitudes[1])
    if a is None:
        return {"limit": None}
    g = upper_limit_gradient(prob2, a, th0)
    return {"limit": a, **{f"dlnA_d{k}": float(x) for k, x in g.items()}}


def _limit_switches(name, psr, cfg, real_psr, px_true):
    """Predicted power-law limits (unscaled σ_T2) with one assumption changed at a time."""
    t = np.asarray(psr.data["dt_hi"] + psr.data["dt_lo"])
    fine = C.grid((*cfg.limit_amplitudes[:2], 100 if cfg.quick_mode else 400))
    cases = {"no switch": (psr, cfg.band, True),
             "pulsar term off": (psr, cfg.band, False),
             "band: Tempo2 GWbkgrd default (0.01/T, 1/day)": (psr, tempo2_default_band(float(t.max() - t.min())), True)}
    if real_psr is not None:
        cases["sampling: the real TOAs (paper's data set)"] = (real_psr, cfg.band, True)
    out = {}
    for lab, (p, band, pt) in cases.items():
        lim = C.upper_limits_predicted(name, p, "powerlaw", band, px_true, fine, pulsar_term=pt)
        out[lab] = lim["unscaled"]["limit"]
    return out


def _exceed_half_period(psr, wrap):
    """Fraction of the phase-wrap sweep's realisations whose GWB residual exceeds half a pulse
    period at some TOA (where residuals taken modulo the period wrap), per amplitude: the same
    realisations as its ``phase_ok`` (None for a sweep stored without ``peak_gwb_s``)."""
    if "peak_gwb_s" not in wrap:
        return [None] * len(wrap["amplitudes"])
    half = 0.5 / float(psr.params["F0"])
    return [float(x) for x in np.mean(np.asarray(wrap["peak_gwb_s"]) > half, axis=1)]


def _sampling_one(name, study, cfg, real_psr):
    """PX error ratio and absolute GWB-induced PX error at A = 1e-14 of one pulsar on a uniform
    schedule, on the study's schedule, and on the real TOAs (fitting the uniform set), with the
    correlations of each."""
    A = [cfg.table_amplitude]
    u = C.uniform_pulsar(name)
    same = study.with_fit(C.UNIFORM_FIT)                 # this study's TOAs, the uniform fit
    pu = C.predicted(u, A, band=cfg.band)
    ps = C.predicted(same, A, band=cfg.band)
    ju, js = list(u.fit_names).index("PX"), list(same.fit_names).index("PX")
    res = {
        "ecliptic_latitude_deg": C.ecliptic_latitude_deg(study),
        "px_mas": float(study.params["PX"]),
        "uniform": {"px_ratio": float(pu["ratio"][0, ju]), "px_gwb_std_mas": float(pu["gwb_std"][0, ju]),
                    **C.correlation_summary(u)},
        "study": {"px_ratio": float(ps["ratio"][0, js]), "px_gwb_std_mas": float(ps["gwb_std"][0, js]),
                  **C.correlation_summary(same)},
    }
    if real_psr is not None:
        rs = real_psr.with_fit(C.UNIFORM_FIT)
        pr = C.predicted(rs, A, band=cfg.band)
        jr = list(rs.fit_names).index("PX")
        res["real"] = {"px_ratio": float(pr["ratio"][0, jr]), **C.correlation_summary(rs)}
    return res


def _sampling(res):
    """The two pulsars' :func:`_sampling_one` and the ratios the paper's argument compares."""
    a, b = res["J0437-4715"], res["J1713+0747"]
    res["expected_cosbeta_over_D"] = (math.cos(math.radians(a["ecliptic_latitude_deg"])) * a["px_mas"]
                                      / (math.cos(math.radians(b["ecliptic_latitude_deg"])) * b["px_mas"]))
    res["ratio_of_px_ratios"] = {k: a[k]["px_ratio"] / b[k]["px_ratio"] for k in ("uniform", "study")
                                 if k in a}
    res["ratio_of_px_gwb_std"] = {k: a[k]["px_gwb_std_mas"] / b[k]["px_gwb_std_mas"] for k in ("uniform", "study")}
    return res
