"""Built-in pulsars: the paper's timing models with synthesised schedules like the paper's data.

``builtin_pulsar("J0437-4715")`` and ``builtin_pulsar("J1713+0747")`` give a
:class:`~jaxtiming.pulsar.Pulsar` with the par file of Table 1 or 2 (``BINARY T2``, IAU KIN/KOM)
and noise-free TOAs made consistent with it (:func:`jaxtiming.fake.fake_toas`) on a schedule
with the paper's number of TOAs, MJD range and rms residual.

The schedules are synthetic and deterministic (fixed seed).  Their backend groups, eras,
frequencies and relative TOA errors are *informed* by the public data (the PPTA legacy set of
J0437-4715 has 13 ``-f`` groups, 2847 TOAs over 1295–1512 MHz in ~530 observing days of ~5 TOAs;
PPTA DR1E J1713+0747 to MJD 54546.8 has 20-, 50- and 10-cm groups) but no TOA is copied.  Each
group but the largest gets a fitted JUMP.  The TOA uncertainties are scaled so that the
weighted rms of white noise at those uncertainties, sqrt(N/Σσ⁻²), equals the paper's rms
residual (0.199 µs, 0.198 µs).
"""

from __future__ import annotations

import numpy as np

from jaxtiming.paper_tables import PULSARS, builtin_par_path, published_table, read_builtin_par

__all__ = ["builtin_pulsar", "builtin_schedule", "BACKENDS"]

#: Backend groups (the ``-f`` flags) of the built-in schedules: (group, first MJD, last MJD,
#: TOAs, observing days, (frequency range [MHz], standard deviation of the frequencies inside an
#: observing day [MHz]: a day's centre frequency is drawn from the range), median TOA error [µs]
#: before the overall scaling
#: to the paper's rms, group observed simultaneously with).  Aggregate statistics of the public
#: sets (the PPTA legacy set of J0437-4715, which is the paper's; PPTA DR1E J1713+0747 to MJD
#: 54546.8, groups of at least 5 TOAs; its TOA counts are scaled to the paper's 392); no TOA
#: is copied.  The eras matter: a fitted JUMP per group absorbs the slow GWB signal of its era,
#: and the real set's 12 JUMPs bring the orbital error ratios of J0437-4715 at A = 1e-14 from ~8
#: to ~1.5 (our prediction on the real TOAs, as the paper's Table 1 finds).
BACKENDS = {
    "J0437-4715": [
        ("H-OH_fptm1", 50191, 50588, 185, 41, (1361, 1501, 7.5), 0.48, None),
        ("MULTI_fptm1", 50362, 50539, 22, 7, (1295, 1428, 12.6), 0.47, None),
        ("MULTI_s21", 50640, 50786, 86, 22, (1420, 1420, 0.0), 0.17, None),
        ("H-OH_s21", 50874, 50878, 14, 4, (1420, 1428, 1.0), 0.16, None),
        ("H-OH_s22", 50928, 50933, 17, 4, (1420, 1512, 19.2), 0.16, None),
        ("H-OH_cpsr11", 51045, 51577, 78, 18, (1413, 1418, 0.0), 0.13, None),
        ("H-OH_cpsr12", 51255, 51479, 106, 22, (1413, 1423, 0.0), 0.26, None),
        ("MULTI_cpsr12", 51311, 51313, 6, 2, (1413, 1413, 0.0), 0.24, None),
        ("MULTI_cpsr1", 51619, 52495, 1592, 218, (1413, 1413, 0.0), 0.24, None),
        ("MULTI_cpsr2m", 52603, 53818, 304, 125, (1341, 1341, 0.0), 0.13, None),
        ("MULTI_cpsr2n", 52621, 53819.2, 258, 97, (1405, 1405, 1.0), 0.17, "MULTI_cpsr2m"),
        ("H-OH_cpsr2m", 52902, 53248, 104, 63, (1341, 1341, 0.0), 0.14, None),
        ("H-OH_cpsr2n", 52902, 53245, 75, 49, (1405, 1405, 0.0), 0.19, "H-OH_cpsr2m"),
    ],
    "J1713+0747": [
        ("H-OH_fptm", 49421.9, 51577, 77, 42, (1359, 1705, 96.6), 0.77, None),
        ("MULTI_fptm", 50539, 52217, 26, 20, (1285, 1426, 35.1), 0.88, None),
        ("MULTI_AFB", 52120, 52847, 16, 12, (1390, 1390, 0.0), 0.47, None),
        ("MULTI_cpsr2m", 52622, 53532, 34, 31, (1335, 1352, 0.0), 0.25, None),
        ("MULTI_cpsr2n", 52622, 53532, 34, 32, (1393, 1416, 1.0), 0.25, "MULTI_cpsr2m"),
        ("H-OH_cpsr2m", 53036, 53249, 15, 15, (1337, 1346, 0.0), 0.32, None),
        ("H-OH_cpsr2n", 53036, 53249, 18, 17, (1393, 1405, 0.0), 0.29, "H-OH_cpsr2m"),
        ("50CM_CPSR2", 53431, 54546, 46, 45, (689, 698, 0.0), 1.71, None),
        ("MULTI_CPSR2m", 53452, 54027, 13, 10, (1341, 1342, 0.0), 0.27, None),
        ("MULTI_CPSR2n", 53452, 54027, 16, 11, (1404, 1406, 0.0), 0.22, "MULTI_CPSR2m"),
        ("MULTI_WBCORR", 53483, 53586, 5, 5, (1418, 1429, 0.0), 0.31, None),
        ("10CM_WBCORR", 53532, 53819, 9, 9, (3102, 3102, 0.0), 0.20, None),
        ("MULTI_PDFB1", 53548, 54383, 37, 33, (1367, 1426, 0.0), 0.22, None),
        ("10CM_PDFB1", 53549, 54257, 24, 23, (3100, 3100, 0.0), 0.53, None),
        ("H-OH_PDFB1", 54086, 54225, 20, 14, (1422, 1431, 1.5), 0.29, None),
        ("MULTI_PDFB2", 54276, 54547, 34, 28, (1367, 1381, 1.6), 0.23, None),
        ("10CM_PDFB2", 54294, 54546.8, 16, 15, (3100, 3100, 0.0), 0.41, None),
    ],
}

#: log-normal scatter of the TOA errors inside a group, (between observing days, within a day):
#: the standard deviations of ln σ measured on the same public sets (J0437-4715: 0.10, 0.10;
#: J1713+0747: 0.58, 0.12 — its scintillation makes whole days bright or faint)
ERROR_SCATTER_LN = {"J0437-4715": (0.10, 0.10), "J1713+0747": (0.58, 0.12)}

_SEEDS = {"J0437-4715": 4715, "J1713+0747": 747}

#: Observing pattern inside a group, measured on the same public sets: consecutive observing
#: days a run (runs = days at most 2 days apart; J0437-4715 quartiles 1, 2, 3; J1713+0747 1,
#: 1.5, 2) and the hours a day's TOAs span (J0437-4715 median 1.3, 90% ≤ 9.6; J1713+0747 < 1).
#: Runs of consecutive days sample the binary orbit evenly.
_PATTERN = {"J0437-4715": dict(run_days=(1, 4), session_hours=3.0),
            "J1713+0747": dict(run_days=(1, 2), session_hours=1.0)}


def _run_days(lo, hi, n, run_days, rng):
    """``n`` distinct integer days in [lo, hi]: runs of consecutive days at random starts."""
    lo_d, hi_d = int(np.floor(lo)), int(np.floor(hi))
    n = min(n, hi_d - lo_d + 1)
    got = {lo_d, hi_d} if n >= 2 else {lo_d}
    while len(got) < n:
        d0 = int(rng.integers(lo_d, hi_d + 1))
        for k in range(int(rng.integers(run_days[0], run_days[1] + 1))):
            if d0 + k <= hi_d and len(got) < n:
                got.add(d0 + k)
    return np.array(sorted(got), dtype=np.int64)


def builtin_schedule(name: str, *, seed: int | None = None):
    """The synthesised TimFile (before being moved onto the model) of a built-in pulsar."""
    from jaxtiming.fake import make_timfile
    from jaxtiming.schedule import normalise_mjd

    if name not in PULSARS:
        raise ValueError(f"no built-in pulsar {name!r}; known: {', '.join(PULSARS)}")
    tab = published_table(name)
    ntoa, (lo, hi) = int(tab["ntoa"]), tab["mjd_range"]
    pat = _PATTERN[name]
    rng = np.random.default_rng(_SEEDS[name] if seed is None else seed)
    groups = BACKENDS[name]
    shares = np.array([g[3] for g in groups], dtype=float)
    counts = np.floor(shares / shares.sum() * ntoa).astype(int)
    counts[np.argmax(counts)] += ntoa - counts.sum()
    own_days, starts = {}, {}
    mi, mf, freq, err, flags = [], [], [], [], []
    for (g, g_lo, g_hi, _, ndays, (f_lo, f_hi, f_day), rel, partner), n in zip(groups, counts):
        ndays = max(1, min(int(ndays), int(n)))
        if partner is not None:             # observed simultaneously: the partner's days
            pool = own_days[partner]
            pool = pool[(pool >= np.floor(g_lo)) & (pool <= g_hi)]
            days = np.sort(rng.choice(pool, size=min(ndays, pool.size), replace=False))
        else:
            days = _run_days(g_lo, g_hi, ndays, pat["run_days"], rng)
            starts.update({int(d): rng.uniform(0.0, 24.0 - pat["session_hours"]) for d in days
                           if int(d) not in starts})
        own_days[g] = days
        # TOAs per day: at least one, the rest spread at random
        k = 1 + rng.multinomial(int(n) - days.size, np.full(days.size, 1.0 / days.size))
        s_day, s_toa = ERROR_SCATTER_LN[name]
        e_g, f_g = [], []
        for d, kk in zip(days, k):
            e_g.append(rel * np.exp(s_day * rng.standard_normal() + s_toa * rng.standard_normal(kk)))
            f_g.append(np.clip(rng.uniform(f_lo, f_hi) + f_day * rng.standard_normal(kk), f_lo, f_hi))
            h0 = starts.get(int(d))
            if h0 is None:
                h0 = starts[int(d)] = rng.uniform(0.0, 24.0 - pat["session_hours"])
            mi.append(np.full(kk, d))
            mf.append((h0 + np.sort(rng.uniform(0.0, pat["session_hours"], kk))) / 24.0)
        freq.append(np.concatenate(f_g))
        err.append(np.concatenate(e_g))
        flags += [{"f": g}] * int(n)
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


def cache_dir():
    """jaxtiming's cache directory: ``$JAXTIMING_CACHE``, else ``$XDG_CACHE_HOME/jaxtiming``,
    else ``~/.cache/jaxtiming`` (None when it cannot be created: nothing is cached then)."""
    import os
    import pathlib

    d = os.environ.get("JAXTIMING_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "jaxtiming")
    try:
        pathlib.Path(d).mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return pathlib.Path(d)


def _cached_consistent_toas(name, par, tim, clock_dir):
    """The schedule moved onto the model (fake_toas), cached by a hash of everything it depends
    on (package version, par file, schedule, clock directory)."""
    import hashlib
    import os
    from dataclasses import replace

    import jaxtiming
    from jaxtiming.fake import fake_toas

    h = hashlib.sha256()
    for part in (jaxtiming.__version__, builtin_par_path(name).read_text(), str(clock_dir),
                 tim.mjd_int.tobytes(), tim.mjd_frac.tobytes(), tim.freq_mhz.tobytes()):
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


def builtin_pulsar(name: str, *, fit=None, clock_dir=None):
    """A built-in pulsar ready to time: the paper's model, a synthesised schedule consistent with
    it (noise-free residuals < 1 ns), a fitted JUMP for every backend group but the largest."""
    import warnings

    from jaxtiming.pulsar import load_pulsar, with_flag_jumps

    par = read_builtin_par(name)
    tim = builtin_schedule(name)
    par = with_flag_jumps(par, tim, "f")
    tim = _cached_consistent_toas(name, par, tim, clock_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # no clock directory: none is wanted here
        return load_pulsar(par, tim, fit=fit, clock_dir=clock_dir)
