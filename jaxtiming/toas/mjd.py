"""MJD arithmetic on (int64 day, float64 fraction) pairs: the exact form in which TOAs are kept.

Host-side numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["normalise_mjd", "split_float_mjd"]


def normalise_mjd(mjd_int, mjd_frac):
    """Carry whole days from the fraction into the integer part so that 0 ≤ frac < 1."""
    mjd_int = np.asarray(mjd_int, dtype=np.int64)
    mjd_frac = np.asarray(mjd_frac, dtype=np.float64)
    carry = np.floor(mjd_frac).astype(np.int64)
    return mjd_int + carry, mjd_frac - carry


def split_float_mjd(mjd):
    """float MJD array → (int, frac).  Only for times that are themselves float64 numbers."""
    mjd = np.asarray(mjd, dtype=np.float64)
    i = np.floor(mjd).astype(np.int64)
    return i, mjd - i
