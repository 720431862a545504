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

from jaxtiming.paper_tables import PULSARS, builtin_par_path, published_table

__all__ = ["builtin_pulsar", "builtin_schedule", "BACKENDS"]

#: (group, first MJD, last MJD, share of the TOAs, frequency range [MHz], median TOA error [µs]
#: before the overall scaling to the paper's rms); informed by the public sets' -f groups
BACKENDS = {
    "J0437-4715": [
        ("fptm", 50191.0, 50590.0, 0.07, (1295.0, 1501.0), 0.48),
        ("s2", 50640.0, 50935.0, 0.04, (1420.0, 1428.0), 0.16),
        ("cpsr1", 51046.0, 52500.0, 0.62, (1413.0, 1413.0), 0.24),
        ("cpsr2m", 52600.0, 53819.2, 0.14, (1341.0, 1341.0), 0.13),
        ("cpsr2n", 52600.0, 53819.2, 0.13, (1405.0, 1405.0), 0.17),
    ],
    "J1713+0747": [
        ("fptm", 49421.9, 52216.0, 0.26, (1285.0, 1705.0), 0.80),
        ("afb", 52120.0, 52847.0, 0.05, (1390.0, 1390.0), 0.47),
        ("cpsr2m", 52622.0, 54026.0, 0.16, (1335.0, 1352.0), 0.27),
        ("cpsr2n", 52622.0, 54026.0, 0.16, (1393.0, 1416.0), 0.25),
        ("pdfb", 53549.0, 54546.8, 0.19, (1367.0, 1431.0), 0.22),
        ("50cm", 53432.0, 54546.8, 0.10, (689.0, 698.0), 1.70),
        ("10cm", 53533.0, 54546.8, 0.08, (3100.0, 3102.0), 0.45),
    ],
}

#: log-normal scatter of the TOA errors inside a group (the real groups' errors spread widely)
ERROR_SCATTER_LN = 0.4

_SEEDS = {"J0437-4715": 4715, "J1713+0747": 747}
#: TOAs per observing session (J0437-4715: ~5 a day in the legacy set; J1713+0747: ~2)
_PER_SESSION = {"J0437-4715": (2, 8), "J1713+0747": (1, 3)}


def builtin_schedule(name: str, *, seed: int | None = None):
    """The synthesised TimFile (before being moved onto the model) of a built-in pulsar."""
    from jaxtiming.fake import make_timfile
    from jaxtiming.schedule import normalise_mjd, session_schedule

    if name not in PULSARS:
        raise ValueError(f"no built-in pulsar {name!r}; known: {', '.join(PULSARS)}")
    tab = published_table(name)
    ntoa, (lo, hi) = int(tab["ntoa"]), tab["mjd_range"]
    rng = np.random.default_rng(_SEEDS[name] if seed is None else seed)
    groups = BACKENDS[name]
    shares = np.array([g[3] for g in groups])
    counts = np.floor(shares / shares.sum() * ntoa).astype(int)
    counts[np.argmax(counts)] += ntoa - counts.sum()
    mi, mf, freq, err, flags = [], [], [], [], []
    for (g, g_lo, g_hi, _, (f_lo, f_hi), rel), n in zip(groups, counts):
        a, b = session_schedule(g_lo, g_hi, int(n), rng=rng, per_session=_PER_SESSION[name], cadence_days=10.0)
        mi.append(a)
        mf.append(b)
        freq.append(rng.uniform(f_lo, f_hi, int(n)))
        err.append(rel * np.exp(ERROR_SCATTER_LN * rng.standard_normal(int(n))))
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

    from jaxtiming.io.par import read_par
    from jaxtiming.pulsar import load_pulsar, with_flag_jumps

    par = read_par(builtin_par_path(name))
    tim = builtin_schedule(name)
    par = with_flag_jumps(par, tim, "f")
    tim = _cached_consistent_toas(name, par, tim, clock_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # no clock directory: none is wanted here
        return load_pulsar(par, tim, fit=fit, clock_dir=clock_dir)
