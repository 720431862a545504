"""JPL solar-system ephemerides (DE405, DE421) from the PyPI packages ``de405``/``de421``.

The packages hold the Chebyshev coefficients as ``.npy`` files that
``jplephem.ephem.Ephemeris`` evaluates; nothing is downloaded.  Positions are
barycentric (w.r.t. the solar-system barycentre, SSB) on ICRF axes (the DE axes are
aligned with the ICRF), in km; velocities in km/day from jplephem, returned here in km/s.
The time argument is TDB (strictly the ephemeris time T_eph, which IAU 2006 Resolution B3
defines TDB to match), as a Julian date in two parts kept separate down to the Chebyshev argument.

Only DE405 and DE421 are installed.  Any other ``DEnnn`` falls back to the nearest installed
number with a warning naming both (e.g. DE436 → DE421: the DE4xx Earth orbits differ by
≲ 1 km, a few µs of Roemer delay, mostly absorbed by astrometric fits).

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
from jplephem.ephem import DateError, Ephemeris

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


@functools.lru_cache(maxsize=None)
def _load(name: str) -> Ephemeris:
    return Ephemeris(importlib.import_module(name.lower()))


def get_ephemeris(name: str = "DE421") -> Ephemeris:
    """The jplephem ``Ephemeris`` for ``name`` (see :func:`resolve_ephemeris_name`).

    Loaded once per process; the coefficient arrays are read lazily by jplephem.
    """
    return _load(resolve_ephemeris_name(name))


def _posvel(eph: Ephemeris, body: str, jd1, jd2) -> tuple[np.ndarray, np.ndarray]:
    jd1 = np.atleast_1d(np.asarray(jd1, dtype=np.float64))
    jd2 = np.broadcast_to(np.asarray(jd2, dtype=np.float64), jd1.shape)
    try:
        p, v = eph.position_and_velocity(body, jd1, jd2)
    except DateError as exc:
        raise JaxtimingError(f"{eph.name}: {exc}") from None
    return p, v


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
