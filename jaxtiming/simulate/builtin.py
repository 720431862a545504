"""Built-in pulsars: the paper's timing models with synthesised schedules like the paper's data.

``builtin_pulsar("J0437-4715")`` and ``builtin_pulsar("J1713+0747")`` give a
:class:`~jaxtiming.pulsar.Pulsar` with the par file of Table 1 or 2 (``BINARY T2``, IAU KIN/KOM)
and noise-free TOAs made consistent with it (:func:`jaxtiming.simulate.fake.fake_toas`) on a schedule
with the paper's number of TOAs, MJD range and rms residual.

The schedules are synthetic and deterministic (fixed seed).  *When* they observe follows the
public data: every backend group (``-f`` flag) observes, in every 15-day bin, as many days and
TOAs as the public set does (:mod:`jaxtiming.simulate.builtin_epochs`: the PPTA legacy set of
J0437-4715, which is the paper's, 2847 TOAs; PPTA DR1E J1713+0747 to MJD 54546.8, thinned at
random to the paper's 392 TOAs), the days drawn afresh inside the bin as runs of consecutive
days.  Frequencies and relative TOA errors per group are informed by the same sets; no TOA is
copied.  Each group but the largest gets a fitted JUMP.  The TOA uncertainties are scaled so
that the weighted rms of white noise at those uncertainties, sqrt(N/Σσ⁻²), equals the paper's
rms residual (0.199 µs, 0.198 µs).
"""

from __future__ import annotations

import hashlib
import importlib.resources as ir
import os
import pathlib
import warnings
from dataclasses import replace

import numpy as np

from jaxtiming.caches import BoundedCache, cache_dir
from jaxtiming.errors import JaxtimingError
from jaxtiming.io.par import TCBConversionWarning, read_par
from jaxtiming.pulsar import load_pulsar, with_flag_jumps
from jaxtiming.simulate.builtin_epochs import load_epochs
from jaxtiming.simulate.ellis2012 import PULSARS, published_table
from jaxtiming.simulate.fake import fake_toas, make_timfile
from jaxtiming.toas.mjd import normalise_mjd

__all__ = ["builtin_pulsar", "builtin_schedule", "builtin_par_path", "read_builtin_par", "BACKENDS"]

#: Backend groups (the ``-f`` flags) of the built-in schedules: (group, (frequency range [MHz],
#: standard deviation of the frequencies inside an observing day [MHz]: a day's centre frequency
#: is drawn from the range), group observed simultaneously with).  Aggregate statistics of the
#: public sets (see the module notes); when, how often and how precisely each group observes is
#: in :mod:`jaxtiming.simulate.builtin_epochs`.  The
#: groups matter: a fitted JUMP per group absorbs the slow GWB signal of its era, and the real
#: set's 12 JUMPs bring the orbital error ratios of J0437-4715 at A = 1e-14 from ~8 to ~1.5 (our
#: prediction on the real TOAs, as the paper's Table 1 finds).
BACKENDS = {
    "J0437-4715": [
        ("H-OH_fptm1", (1361, 1501, 7.5), None),
        ("MULTI_fptm1", (1295, 1428, 12.6), None),
        ("MULTI_s21", (1420, 1420, 0.0), None),
        ("H-OH_s21", (1420, 1428, 1.0), None),
        ("H-OH_s22", (1420, 1512, 19.2), None),
        ("H-OH_cpsr11", (1413, 1418, 0.0), None),
        ("H-OH_cpsr12", (1413, 1423, 0.0), None),
        ("MULTI_cpsr12", (1413, 1413, 0.0), None),
        ("MULTI_cpsr1", (1413, 1413, 0.0), None),
        ("MULTI_cpsr2m", (1341, 1341, 0.0), None),
        ("MULTI_cpsr2n", (1405, 1405, 1.0), "MULTI_cpsr2m"),
        ("H-OH_cpsr2m", (1341, 1341, 0.0), None),
        ("H-OH_cpsr2n", (1405, 1405, 0.0), "H-OH_cpsr2m"),
    ],
    "J1713+0747": [
        ("H-OH_fptm", (1359, 1705, 96.6), None),
        ("MULTI_fptm", (1285, 1426, 35.1), None),
        ("MULTI_AFB", (1390, 1390, 0.0), None),
        ("MULTI_cpsr2m", (1335, 1352, 0.0), None),
        ("MULTI_cpsr2n", (1393, 1416, 1.0), "MULTI_cpsr2m"),
        ("H-OH_cpsr2m", (1337, 1346, 0.0), None),
        ("H-OH_cpsr2n", (1393, 1405, 0.0), "H-OH_cpsr2m"),
        ("50CM_CPSR2", (689, 698, 0.0), None),
        ("MULTI_CPSR2m", (1341, 1342, 0.0), None),
        ("MULTI_CPSR2n", (1404, 1406, 0.0), "MULTI_CPSR2m"),
        ("MULTI_WBCORR", (1418, 1429, 0.0), None),
        ("10CM_WBCORR", (3102, 3102, 0.0), None),
        ("MULTI_PDFB1", (1367, 1426, 0.0), None),
        ("10CM_PDFB1", (3100, 3100, 0.0), None),
        ("H-OH_PDFB1", (1422, 1431, 1.5), None),
        ("MULTI_PDFB2", (1367, 1381, 1.6), None),
        ("10CM_PDFB2", (3100, 3100, 0.0), None),
    ],
}

#: log-normal scatter of the TOA errors inside an observing day (standard deviation of ln σ),
#: measured on the same public sets; the scatter between days is the epoch density's (the
#: weighted-rms error of each group in each 15-day bin)
ERROR_SCATTER_LN = {"J0437-4715": 0.10, "J1713+0747": 0.12}

_SEEDS = {"J0437-4715": 4715, "J1713+0747": 747}

#: Observing pattern inside a group, measured on the same public sets: consecutive observing
#: days a run (runs = days at most 2 days apart; J0437-4715 quartiles 1, 2, 3; J1713+0747 1,
#: 1.5, 2) and the hours a day's TOAs span (J0437-4715 median 1.3, 90% ≤ 9.6; J1713+0747 < 1).
#: Runs of consecutive days sample the binary orbit evenly.
_PATTERN = {"J0437-4715": dict(run_days=(1, 4), session_hours=3.0),
            "J1713+0747": dict(run_days=(1, 2), session_hours=1.0)}


def builtin_par_path(psr: str):
    """Path of the built-in par file with the paper's timing model of ``psr``."""
    if psr not in PULSARS:
        raise JaxtimingError(f"no built-in pulsar {psr}; known: {', '.join(PULSARS)}")
    return ir.files("jaxtiming") / "data" / "pulsars" / f"{psr}.par"


def read_builtin_par(psr: str):
    """The built-in par file of ``psr``, read: its Tempo2 (TCB) values converted to TDB without
    the conversion warning, which is expected here (the file says why it is TCB)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TCBConversionWarning)
        return read_par(builtin_par_path(psr))


def _run_days(lo, hi, n, run_days, rng, exclude=()):
    """``n`` distinct integer days in [lo, hi] (not in ``exclude``): runs of consecutive days
    at random starts."""
    free = np.setdiff1d(np.arange(int(lo), int(hi) + 1), np.asarray(list(exclude), dtype=np.int64))
    n = min(int(n), free.size)
    got: set = set()
    while len(got) < n:
        d0 = int(rng.choice(free))
        for k in range(int(rng.integers(run_days[0], run_days[1] + 1))):
            if d0 + k <= hi and d0 + k not in exclude and len(got) < n:
                got.add(d0 + k)
    return np.array(sorted(got), dtype=np.int64)


def _slots(name, ntoa, rng):
    """[(group, bin, days, TOAs, error [µs])] of the epoch density, the TOAs brought to ``ntoa`` (thinned
    without replacement, or the surplus spread in proportion to the counts)."""
    dens = load_epochs()[name]
    rows = [(g, b, nd, nt, e) for g, *_ in BACKENDS[name] for b, nd, nt, e in dens["groups"][g]]
    nt = np.array([r[3] for r in rows])
    if nt.sum() >= ntoa:
        kept = rng.multivariate_hypergeometric(nt, ntoa)
    else:
        kept = nt + rng.multinomial(ntoa - nt.sum(), nt / nt.sum())
    return ([(g, b, min(nd, int(k)), int(k), e) for (g, b, nd, _, e), k in zip(rows, kept) if k > 0],
            dens["bin_days"])


def builtin_schedule(name: str, *, seed: int | None = None):
    """The synthesised TimFile (before being moved onto the model) of a built-in pulsar."""
    if name not in PULSARS:
        raise JaxtimingError(f"no built-in pulsar {name!r}; known: {', '.join(PULSARS)}")
    tab = published_table(name)
    ntoa, (lo, hi) = int(tab["ntoa"]), tab["mjd_range"]
    pat = _PATTERN[name]
    rng = np.random.default_rng(_SEEDS[name] if seed is None else seed)
    slots, width = _slots(name, ntoa, rng)
    spec = {g: (fr, partner) for g, fr, partner in BACKENDS[name]}
    s_toa = ERROR_SCATTER_LN[name]
    own_days: dict = {}
    starts: dict = {}
    mi, mf, freq, err, flags = [], [], [], [], []
    for g, b, ndays, n, rel in slots:
        (f_lo, f_hi, f_day), partner = spec[g]
        # the bin, inside the published MJD range (so the final stretch onto it moves little)
        b_lo, b_hi = max(b * width, int(np.floor(lo))), min((b + 1) * width - 1, int(np.floor(hi)))
        days = np.zeros(0, dtype=np.int64)
        if partner is not None:             # observed simultaneously: the partner's days
            pool = own_days.get(partner, days)
            pool = pool[(pool >= b_lo) & (pool <= b_hi)]
            days = np.sort(rng.choice(pool, size=min(ndays, pool.size), replace=False))
        if days.size < ndays:
            days = np.union1d(days, _run_days(b_lo, b_hi, ndays - days.size, pat["run_days"], rng, exclude=days))
        own_days[g] = np.union1d(own_days.get(g, days[:0]), days)
        # TOAs per day: at least one, the rest spread at random
        k = 1 + rng.multinomial(n - days.size, np.full(days.size, 1.0 / days.size))
        for d, kk in zip(days, k):
            err.append(rel * np.exp(s_toa * rng.standard_normal(kk)))
            freq.append(np.clip(rng.uniform(f_lo, f_hi) + f_day * rng.standard_normal(kk), f_lo, f_hi))
            h0 = starts.get(int(d))
            if h0 is None:
                h0 = starts[int(d)] = rng.uniform(0.0, 24.0 - pat["session_hours"])
            mi.append(np.full(kk, d))
            mf.append((h0 + np.sort(rng.uniform(0.0, pat["session_hours"], kk))) / 24.0)
            flags += [{"f": g}] * int(kk)
    mi, mf = normalise_mjd(np.concatenate(mi), np.concatenate(mf))
    order = np.lexsort((mf, mi))
    err = np.concatenate(err)[order]
    err *= tab["rms_us"] / np.sqrt(len(err) / np.sum(err**-2.0))
    mi, mf = mi[order], mf[order]
    # the first and last TOAs fall exactly on the published MJD range
    t = mi + mf
    t = lo + (t - t.min()) * (hi - lo) / (t.max() - t.min())
    mi = np.floor(t).astype(np.int64)
    mf = t - mi
    return make_timfile(mi, mf, freq_mhz=np.concatenate(freq)[order], error_us=err, site="pks",
                        flags=[flags[i] for i in order], names=[f"{name}_sim"] * ntoa,
                        path=f"builtin:{name}")


#: the code that turns a schedule into TOAs consistent with a model: its sources key the disk cache
_GENERATOR_SOURCES = ("simulate/fake.py", "pulsar", "io/par.py", "io/tim.py", "io/observatory.py", "constants.py",
                      "model", "toas")


def _generator_code_hash() -> str:
    """sha256 of the source files of the TOA generator (:data:`_GENERATOR_SOURCES`): a change to
    the timing model, the barycentring or the fake-TOA code gives new cache entries."""
    root = pathlib.Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for rel in _GENERATOR_SOURCES:
        q = root / rel
        for f in sorted(q.rglob("*.py")) if q.is_dir() else [q]:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _clock_dir_hash(clock_dir) -> str:
    """sha256 of the clock directory's ``*.clk`` files (names and contents); "" for none."""
    if clock_dir is None:
        return ""
    h = hashlib.sha256()
    for f in sorted(pathlib.Path(clock_dir).glob("*.clk")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _cached_consistent_toas(name, par, tim, clock_dir):
    """The schedule moved onto the model (fake_toas), cached on disk by a hash of everything it
    depends on: the generator's code (:func:`_generator_code_hash`), the par file, the schedule
    (site MJDs, frequencies, sites) and the clock files."""
    h = hashlib.sha256()
    for part in (_generator_code_hash(), builtin_par_path(name).read_text(), _clock_dir_hash(clock_dir),
                 tim.mjd_int.tobytes(), tim.mjd_frac.tobytes(), tim.freq_mhz.tobytes(),
                 "|".join(map(str, tim.site))):
        h.update(part if isinstance(part, bytes) else part.encode())
    d = cache_dir()
    path = None if d is None else d / f"builtin-{name}-{h.hexdigest()[:16]}.npz"
    if path is not None and path.exists():
        z = np.load(path)
        return replace(tim, mjd_int=z["mjd_int"], mjd_frac=z["mjd_frac"])
    tim, _ = fake_toas(par, tim, noise=False, clock_dir=clock_dir)
    if path is not None:
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, mjd_int=tim.mjd_int, mjd_frac=tim.mjd_frac)
        os.replace(tmp, path)
    return tim


_PULSARS = BoundedCache("simulate.builtin_pulsars", max_items=8)


def builtin_pulsar(name: str, *, fit=None, clock_dir=None):
    """A built-in pulsar ready to time: the paper's model, a synthesised schedule consistent with
    it (noise-free residuals < 1 ns), a fitted JUMP for every backend group but the largest.

    Pulsars are immutable, so each (name, fit, clock directory) is built once per process and
    kept in a registered cache (:func:`jaxtiming.clear_caches` drops it)."""
    key = (name, None if fit is None else tuple(fit), None if clock_dir is None else str(clock_dir))
    if key not in _PULSARS:
        _PULSARS.put(key, _build_builtin_pulsar(name, fit=fit, clock_dir=clock_dir))
    return _PULSARS[key]


def _build_builtin_pulsar(name, *, fit, clock_dir):

    par = read_builtin_par(name)
    tim = builtin_schedule(name)
    par = with_flag_jumps(par, tim, "f")
    tim = _cached_consistent_toas(name, par, tim, clock_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # no clock directory: none is wanted here
        return load_pulsar(par, tim, fit=fit, clock_dir=clock_dir)
