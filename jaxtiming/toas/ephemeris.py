"""JPL solar-system ephemerides (DE405, DE421) from the PyPI packages ``de405``/``de421``.

The packages hold the Chebyshev coefficients as ``.npy`` files that
``jplephem.ephem.Ephemeris`` loads (with the constants, e.g. EMRAT); nothing is downloaded.
Positions are barycentric (w.r.t. the solar-system barycentre, SSB) on ICRF axes (the DE
axes are aligned with the ICRF), in km; velocities in km/s.  The time argument is TDB
(strictly T_eph, which IAU 2006 Resolution B3 defines TDB to match) as a Julian date in two
parts.  The Chebyshev series are summed here, with jplephem's recurrences but with the
offset inside the granule formed from the exact integer part (see ``_posvel``): positions
agree with PINT's DE421 SPK evaluation to ~0.1 mm (float64 rounding of 1 AU), against
~1-2 cm for ``Ephemeris.position(name, tdb, tdb2)``, which sums the two parts in one float.

Only DE405 and DE421 are installed.  Any other ``DEnnn`` falls back to the nearest installed
number with a warning naming both (e.g. DE436 → DE421).  DE405 and DE421 themselves differ
by 1.7-2.1 km in the SSB Earth position over 1982-2028 (~6 µs of Roemer delay, mostly a
slow drift absorbed by astrometric/spin fits).

References
----------
Standish 1998, JPL IOM 312.F-98-048 (DE405); Folkner, Williams & Boggs 2009, IPN PR 42-178
(DE421); Rhodes, jplephem (https://github.com/brandon-rhodes/python-jplephem).
"""

from __future__ import annotations

import functools
import importlib
import re
import warnings

import numpy as np
from jplephem.ephem import Ephemeris

from jaxtiming.caches import register
from jaxtiming.constants import DAY_S
from jaxtiming.errors import JaxtimingError

__all__ = ["AVAILABLE_EPHEMERIDES", "resolve_ephemeris_name", "get_ephemeris", "earth_posvel",
           "sun_posvel"]

AVAILABLE_EPHEMERIDES = ("DE405", "DE421")
_NAME_RE = re.compile(r"^DE(\d{3,4})[A-Z]*$")


def resolve_ephemeris_name(name: str) -> str:
    """Installed ephemeris to use for ``name``: itself, or the nearest by number (warned).

    Parameters
    ----------
    name : str
        ``'DE405'``, ``'de421'``, ``'DE436'``, ``'DE440'``... (case-insensitive; a suffix
        such as ``t`` in ``DE430t`` is ignored).

    Returns
    -------
    str
        One of :data:`AVAILABLE_EPHEMERIDES`.

    Warns
    -----
    UserWarning
        When a different ephemeris is substituted; the message names both.

    Raises
    ------
    JaxtimingError
        If ``name`` is not of the form ``DEnnn``.
    """
    key = str(name).strip().upper()
    m = _NAME_RE.match(key)
    if not m:
        raise JaxtimingError(f"unknown ephemeris {name!r}: expected 'DEnnn', installed "
                             f"{', '.join(AVAILABLE_EPHEMERIDES)}")
    if f"DE{m.group(1)}" in AVAILABLE_EPHEMERIDES:
        return f"DE{m.group(1)}"
    num = int(m.group(1))
    best = min(AVAILABLE_EPHEMERIDES, key=lambda e: (abs(int(e[2:]) - num), -int(e[2:])))
    warnings.warn(f"ephemeris {key} is not installed: using {best} instead (nearest of "
                  f"{', '.join(AVAILABLE_EPHEMERIDES)})", stacklevel=2)
    return best


@functools.cache
def _load(name: str) -> Ephemeris:
    return Ephemeris(importlib.import_module(name.lower()))


def get_ephemeris(name: str = "DE421") -> Ephemeris:
    """The jplephem ``Ephemeris`` for ``name`` (see :func:`resolve_ephemeris_name`).

    Loaded once per process; the coefficient arrays are read lazily by jplephem.
    """
    return _load(resolve_ephemeris_name(name))


def _posvel(eph: Ephemeris, body: str, jd1, jd2) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev evaluation of one body, (3, N) km and km/day.

    jplephem's ``position(name, tdb, tdb2)`` adds ``(tdb − jalpha) + tdb2`` in one float64
    before locating the granule: ~7e-12 day (0.6 µs, 2 cm of Earth motion) of rounding.  Here
    the offset inside the granule is formed from the exact integer part first, so the
    Chebyshev argument keeps ~1e-15 day (µm).  Same coefficients and recurrences as jplephem.
    """
    jd1 = np.atleast_1d(np.asarray(jd1, dtype=np.float64))
    jd2 = np.broadcast_to(np.asarray(jd2, dtype=np.float64), jd1.shape)
    sets = eph.load(body)                                  # (n_sets, 3, n_coef)
    n_sets, _, n_coef = sets.shape
    span = (eph.jomega - eph.jalpha) / n_sets              # days per granule (exact: 4, 16, 32)
    a = jd1 - eph.jalpha                                   # exact (Sterbenz)
    ai = np.floor(a)
    af = (a - ai) + jd2
    k = np.floor((ai + af) / span)
    off = (ai - k * span) + af                             # ai - k*span is exact
    k = k + np.floor(off / span)                           # repair a rounding across an edge
    off = (ai - k * span) + af
    idx = k.astype(np.int64)
    total = ai + af
    if np.any(total < 0) or np.any(total > eph.jomega - eph.jalpha) or not np.all(np.isfinite(off)):
        raise JaxtimingError(f"{eph.name} covers JD {eph.jalpha:.1f}-{eph.jomega:.1f} only")
    last = idx == n_sets
    idx[last] -= 1
    off = np.where(last, off + span, off)
    coef = sets[idx]                                       # (N, 3, n_coef)
    x = 2.0 * off / span - 1.0
    T = np.empty((n_coef, x.size))
    dT = np.empty_like(T)
    T[0], T[1] = 1.0, x
    dT[0], dT[1] = 0.0, 1.0
    for i in range(2, n_coef):
        T[i] = 2.0 * x * T[i - 1] - T[i - 2]
        dT[i] = 2.0 * x * dT[i - 1] - dT[i - 2] + 2.0 * T[i - 1]
    pos = np.einsum("nic,cn->in", coef, T)
    vel = np.einsum("nic,cn->in", coef, dT) * (2.0 / span)
    return pos, vel


def earth_posvel(eph: Ephemeris, tdb_jd_int, tdb_jd_frac) -> tuple[np.ndarray, np.ndarray]:
    """Geocentre relative to the SSB, ICRF axes.

    Parameters
    ----------
    eph : jplephem.ephem.Ephemeris
        From :func:`get_ephemeris`.
    tdb_jd_int, tdb_jd_frac : (N,) array_like
        TDB Julian date in two parts (any split; e.g. astropy's ``jd1, jd2``).

    Returns
    -------
    pos_km : (N, 3) float64
        SSB → geocentre [km].
    vel_km_s : (N, 3) float64
        Geocentre velocity w.r.t. the SSB [km/s].

    Notes
    -----
    The DE files tabulate the Earth–Moon barycentre (EMB) w.r.t. the SSB and the Moon w.r.t.
    the geocentre, so ``r_E = r_EMB − r_Moon / (1 + EMRAT)`` (jplephem's ``earth_share``).
    """
    pe, ve = _posvel(eph, "earthmoon", tdb_jd_int, tdb_jd_frac)
    pm, vm = _posvel(eph, "moon", tdb_jd_int, tdb_jd_frac)
    pos = pe - eph.earth_share * pm
    vel = (ve - eph.earth_share * vm) / DAY_S
    return pos.T.copy(), vel.T.copy()


def sun_posvel(eph: Ephemeris, tdb_jd_int, tdb_jd_frac) -> tuple[np.ndarray, np.ndarray]:
    """Sun relative to the SSB, ICRF axes: ``(pos_km (N,3), vel_km_s (N,3))``.

    Parameters as :func:`earth_posvel`.
    """
    p, v = _posvel(eph, "sun", tdb_jd_int, tdb_jd_frac)
    return p.T.copy(), (v / DAY_S).T.copy()


register("toas.ephemeris_kernels", _load)
