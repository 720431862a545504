"""Observing schedules for fake TOAs: uniform, irregular (sessions with gaps), or copied.

All functions return site-arrival MJDs as exact (int64, float64 fraction) pairs, sorted.
Host-side numpy only.
"""

from __future__ import annotations

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.toas.mjd import normalise_mjd, split_float_mjd

__all__ = ["uniform_schedule", "session_schedule"]


def uniform_schedule(start_mjd: float, end_mjd: float, ntoa: int):
    """``ntoa`` TOAs evenly spaced from ``start_mjd`` to ``end_mjd`` inclusive."""
    if ntoa < 1:
        raise JaxtimingError(f"ntoa must be at least 1, got {ntoa}")
    if not end_mjd > start_mjd and ntoa > 1:
        raise JaxtimingError(f"end MJD {end_mjd} must be after start MJD {start_mjd}")
    i0 = int(np.floor(start_mjd))
    frac = (start_mjd - i0) + np.linspace(0.0, end_mjd - start_mjd, ntoa)
    return normalise_mjd(np.full(ntoa, i0), frac)


def session_schedule(start_mjd: float, end_mjd: float, ntoa: int, *, rng: np.random.Generator,
                     per_session: tuple[int, int] = (2, 8), cadence_days: float = 14.0,
                     gap_fraction: float = 0.1, n_gaps: int = 3, session_hours: float = 2.0):
    """Irregular schedule: observing sessions of several TOAs each, with long gaps.

    Sessions are spaced by ``cadence_days`` with ±30% jitter; ``n_gaps`` gaps together covering
    ``gap_fraction`` of the span have no sessions; each session holds a random number of TOAs
    in ``per_session`` spread over ``session_hours``; the total is exactly ``ntoa`` (the first
    and last TOAs fall on ``start_mjd`` and ``end_mjd``).
    """
    span = end_mjd - start_mjd
    if span <= 0 or ntoa < 2:
        raise JaxtimingError("session_schedule needs end > start and at least 2 TOAs")
    # never more sessions than the TOAs can fill with at least per_session[0] each
    n_sess_nominal = max(2, min(int(span / cadence_days), ntoa // max(1, per_session[0])))
    centres = start_mjd + np.arange(n_sess_nominal) * span / (n_sess_nominal - 1)
    centres[1:-1] += rng.uniform(-0.3, 0.3, n_sess_nominal - 2) * cadence_days
    gap_len = gap_fraction * span / max(n_gaps, 1)
    keep = np.ones_like(centres, dtype=bool)
    for g0 in rng.uniform(start_mjd + 0.05 * span, end_mjd - 0.05 * span - gap_len, n_gaps):
        keep &= ~((centres > g0) & (centres < g0 + gap_len))
    keep[0] = keep[-1] = True
    centres = np.sort(centres[keep])
    counts = rng.integers(per_session[0], per_session[1] + 1, centres.size)
    # rescale the counts to the exact total (at least one TOA a session)
    counts = np.maximum(1, np.round(counts * ntoa / counts.sum()).astype(int))
    while counts.sum() != ntoa:
        j = rng.integers(0, counts.size)
        if counts.sum() > ntoa and counts[j] > 1:
            counts[j] -= 1
        elif counts.sum() < ntoa:
            counts[j] += 1
    t = []
    for c, n in zip(centres, counts):
        t.append(c + np.sort(rng.uniform(0.0, session_hours / 24.0, n)))
    t = np.sort(np.concatenate(t))
    t = start_mjd + (t - t[0]) * span / (t[-1] - t[0])
    return split_float_mjd(t)
