"""Barycentring inputs of TOAs, on the host: TDB and the SSB → observatory vectors.

For each TOA this module computes, with astropy/ERFA and a JPL ephemeris (numpy only, no JAX):

1. the site arrival time, read as UTC (after the observatory clock correction), in TT
   (``TAI + 32.184 s``, plus the BIPM correction for ``TT(BIPMyyyy)``);
2. TDB, with ERFA ``dtdb`` including the topocentric term for ground sites (astropy
   ``Time(..., location=...).tdb``, PINT's default ``tdb_method``);
3. the observatory's GCRS position and velocity (astropy ``EarthLocation.get_gcrs_posvel``'s
   construction, IERS Earth orientation from the bundled tables, with the precession-nutation
   matrix interpolated from a grid: :mod:`jaxtiming.toas.earth_rotation`, ≲ 1e-13 rad), added
   to the geocentre from the ephemeris at that TDB; and the Sun from the ephemeris.

The two-part Julian dates (``jd1``, ``jd2``) are kept split all the way to the ephemeris.

UTC MJDs follow the tempo2/PINT (``pulsar_mjd``) convention: the fraction is of an
86400-s day even on a day that ends with a leap second, so ``frac`` is turned into
hours, minutes and seconds and encoded with ERFA ``dtf2d`` (which knows the leap seconds).

**No network.**  Importing this module (and every call of :func:`barycentre`) sets
``astropy.utils.iers.conf.auto_download = False`` and
``astropy.utils.data.conf.allow_internet = False``, so astropy uses only the IERS and
leap-second tables of the installed ``astropy-iers-data`` package.  These are process-wide
astropy settings.  TOAs outside those tables (polar motion and UT1 − UTC default to 50-yr means
or end values, leap seconds unknown after the table) get one warning that names the MJD range.

References
----------
Hobbs, Edwards & Manchester 2006, MNRAS 369, 655, sects. 2.3–2.5 (clock, TT → TDB, observatory
position); Fairhead & Bretagnon 1990, A&A 229, 240 (``dtdb``); Petit & Luzum 2010, IERS
Conventions, ch. 5 (ITRS → GCRS); Luo et al. 2021, ApJ 911, 45 (PINT).
"""

from __future__ import annotations

import warnings

import astropy.units as u
import astropy.utils.data
import erfa
import numpy as np
from astropy.coordinates import EarthLocation
from astropy.time import Time
from astropy.utils import iers
from astropy.utils.exceptions import AstropyWarning

from jaxtiming.constants import DAY_S, C
from jaxtiming.errors import JaxtimingError
from jaxtiming.toas.clock import clock_correction_s, resolve_clock_dir, tt_bipm_correction_s, tt_clock_name
from jaxtiming.toas.container import Toas
from jaxtiming.toas.earth_rotation import gcrs_posvel_m
from jaxtiming.toas.ephemeris import earth_posvel, get_ephemeris, sun_posvel
from jaxtiming.toas.iers_table import prime_iers_table

__all__ = ["KINDS", "configure_offline", "utc_time", "barycentre", "build_toas"]

KINDS = ("ground", "geocentre", "barycentre")
_KIND_ALIASES = {"ground": "ground", "topocentric": "ground", "geocentre": "geocentre",
                 "geocenter": "geocentre", "barycentre": "barycentre", "barycenter": "barycentre"}
_MJD0_JD = 2400000.5


def configure_offline() -> None:
    """Forbid astropy any download: bundled IERS / leap-second tables only (process-wide)."""
    iers.conf.auto_download = False
    astropy.utils.data.conf.allow_internet = False


configure_offline()


class _WarningSummary:
    """Collects astropy/ERFA table-range warnings and re-issues them as one."""

    def __enter__(self):
        self._cm = warnings.catch_warnings(record=True)
        self.caught = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        self.table = [w for w in self.caught
                      if (issubclass(w.category, erfa.ErfaWarning) and "dubious year" in str(w.message))
                      or (issubclass(w.category, AstropyWarning) and "IERS" in str(w.message))]
        for w in self.caught:
            if w not in self.table:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return False


def _split_mjd(mjd_int, mjd_frac) -> tuple[np.ndarray, np.ndarray]:
    """(int64, float64 in [0, 1)) with the same sum."""
    i = np.asarray(mjd_int)
    f = np.asarray(mjd_frac, dtype=np.float64)
    if np.issubdtype(i.dtype, np.floating):
        ii = np.floor(i)
        f = f + (i - ii)
        i = ii
    c = np.floor(f)
    return i.astype(np.int64) + c.astype(np.int64), f - c


def utc_time(mjd_int, mjd_frac, location=None) -> Time:
    """astropy UTC ``Time`` of tempo2/PINT-convention UTC MJDs (86400-s fraction on leap days).

    Parameters
    ----------
    mjd_int, mjd_frac : (N,) array_like
        UTC MJD = int + frac (frac may lie outside [0, 1); it is carried).
    location : astropy.coordinates.EarthLocation, optional
        Attached to the Time (used by ``.tdb`` for the topocentric term).

    Returns
    -------
    astropy.time.Time, scale ``'utc'``, shape (N,)
    """
    i, f = _split_mjd(mjd_int, mjd_frac)
    y, mo, d, _ = erfa.jd2cal(_MJD0_JD, i.astype(np.float64))
    sec = f * DAY_S
    h = np.clip(np.floor(sec / 3600.0), 0, 23)
    mi = np.clip(np.floor((sec - 3600.0 * h) / 60.0), 0, 59)
    s = sec - 3600.0 * h - 60.0 * mi
    jd1, jd2 = erfa.dtf2d("UTC", y, mo, d, h.astype(int), mi.astype(int), s)
    return Time(jd1, jd2, format="jd", scale="utc", location=location)


def _tdb_split(t: Time) -> tuple[np.ndarray, np.ndarray]:
    """TDB MJD (int64, frac in [0, 1)) from a Time's jd1/jd2, without adding them in one float."""
    a = t.tdb.jd1 - _MJD0_JD            # exact: jd1 is integral (or half-integral)
    ia = np.floor(a)
    s = (a - ia) + t.tdb.jd2
    is_ = np.floor(s)
    return (ia + is_).astype(np.int64), s - is_


def _kinds(kind, n: int) -> np.ndarray:
    k = np.broadcast_to(np.asarray(kind, dtype=str), (n,))
    out = np.empty(n, dtype=object)
    for name in np.unique(k):
        canon = _KIND_ALIASES.get(str(name).strip().lower())
        if canon is None:
            raise JaxtimingError(f"unknown TOA kind {name!r}: use one of {', '.join(KINDS)}")
        out[k == name] = canon
    return out.astype(str)


def barycentre(mjd_int, mjd_frac, site_itrf_m, *, kind, ephem: str = "DE421",
               clock: str = "TT(TAI)", clock_corr_s=None, bipm_corr_s=None,
               clock_dir=None) -> dict[str, np.ndarray]:
    """TDB and the SSB/observatory/Sun vectors of TOAs.

    Parameters
    ----------
    mjd_int, mjd_frac : (N,) array_like
        Arrival time, MJD = int + frac: UTC at the site for ``'ground'`` and ``'geocentre'``
        TOAs; TDB at the SSB for ``'barycentre'`` TOAs (returned unchanged, vectors zero).
    site_itrf_m : (N, 3) or (3,) array_like
        Observatory ITRF position [m] (rows may differ: several observatories).  Ignored for
        non-ground TOAs (give zeros there).
    kind : (N,) array_like of str, or str
        ``'ground'``, ``'geocentre'`` or ``'barycentre'`` per TOA.
    ephem : str
        JPL ephemeris (see :func:`jaxtiming.toas.ephemeris.get_ephemeris`).
    clock : str
        ``'TT(TAI)'`` or ``'TT(BIPMyyyy)'`` / ``'TT(BIPM)'``.
    clock_corr_s : (N,) array_like, optional
        Site clock → UTC correction [s] (from :func:`jaxtiming.toas.clock.clock_correction_s`),
        added to the arrival time first.  Not applied to barycentric TOAs.
    bipm_corr_s : (N,) array_like, optional
        ``TT(clock) − TT(TAI)`` [s], added to TT.  When omitted and ``clock`` is a BIPM scale,
        it is read from ``clock_dir`` / ``$JAXTIMING_CLOCK_DIR`` (without one: warning, none).
    clock_dir : path-like, optional
        Clock-file directory, only used to compute ``bipm_corr_s``.

    Returns
    -------
    dict
        ``tdb_int`` (N,) int64 and ``tdb_frac`` (N,) float64 in [0, 1): TDB MJD;
        ``ssb_obs_pos_ls`` (N, 3): SSB → observatory [light-seconds];
        ``ssb_obs_vel_c`` (N, 3): observatory velocity w.r.t. the SSB [c];
        ``obs_sun_pos_ls`` (N, 3): observatory → Sun [light-seconds].
        ICRS axes.  Barycentric TOAs have all three vectors exactly zero (the timing model must
        skip the solar Shapiro delay there, as PINT does); geocentric TOAs have the geocentre.

    Notes
    -----
    ``t_TT = t_UTC(+clock) + (TAI − UTC) + 32.184 s (+ BIPM)``;
    ``t_TDB = t_TT + dtdb(t_TT, UT1, site)`` (Fairhead & Bretagnon 1990 with the topocentric
    term); ``r_obs = r_E(TDB) + R_GCRS(t)``; ``v_obs = v_E + V_GCRS``; ``r_obs→Sun = r_Sun − r_obs``.
    Host-side numpy: no JAX transforms apply.
    """
    configure_offline()
    prime_iers_table()
    mi, mf = _split_mjd(np.atleast_1d(mjd_int), np.atleast_1d(mjd_frac))
    n = mi.shape[0]
    mf = np.broadcast_to(mf, (n,))
    kinds = _kinds(kind, n)
    itrf = np.broadcast_to(np.asarray(site_itrf_m, dtype=np.float64), (n, 3))
    corr = np.zeros(n) if clock_corr_s is None else np.broadcast_to(
        np.asarray(clock_corr_s, dtype=np.float64), (n,))
    earthbound = kinds != "barycentre"
    if bipm_corr_s is None:
        bipm = np.zeros(n)
        if tt_clock_name(clock) != "TT(TAI)" and earthbound.any():
            if resolve_clock_dir(clock_dir) is None:
                warnings.warn(f"clock {clock} requested but no clock directory (clock_dir or "
                              "$JAXTIMING_CLOCK_DIR): no BIPM correction, TT(TAI) used", stacklevel=2)
            else:
                bipm[earthbound] = tt_bipm_correction_s(mi[earthbound], mf[earthbound],
                                                        clock=clock, clock_dir=clock_dir)
    else:
        bipm = np.broadcast_to(np.asarray(bipm_corr_s, dtype=np.float64), (n,))

    tdb_int, tdb_frac = mi.copy(), mf.copy()
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    sun = np.zeros((n, 3))
    eph = get_ephemeris(ephem) if earthbound.any() else None
    with _WarningSummary() as ws:
        for k in ("ground", "geocentre"):
            sel = np.flatnonzero(kinds == k)
            if sel.size == 0:
                continue
            loc = None
            if k == "ground":
                r = itrf[sel]
                if np.any(np.linalg.norm(r, axis=1) < 6.0e6):
                    raise JaxtimingError("a 'ground' TOA has a site ITRF position less than "
                                         "6000 km from the geocentre: give ITRF metres, or "
                                         "kind 'geocentre'")
                loc = EarthLocation.from_geocentric(r[:, 0], r[:, 1], r[:, 2], unit=u.m)
            t_utc = utc_time(mi[sel], mf[sel] + corr[sel] / DAY_S, location=loc)
            t_tt = t_utc.tt
            t_tt = Time(t_tt.jd1, t_tt.jd2 + bipm[sel] / DAY_S, format="jd", scale="tt",
                        location=loc)
            t_tdb = t_tt.tdb
            tdb_int[sel], tdb_frac[sel] = _tdb_split(t_tdb)
            e_pos, e_vel = earth_posvel(eph, t_tdb.jd1, t_tdb.jd2)
            s_pos, _ = sun_posvel(eph, t_tdb.jd1, t_tdb.jd2)
            o_pos, o_vel = e_pos * 1e3, e_vel * 1e3          # m, m/s
            if loc is not None:
                g_pos, g_vel = gcrs_posvel_m(loc, t_utc)
                o_pos = o_pos + g_pos
                o_vel = o_vel + g_vel
            pos[sel] = o_pos / C
            vel[sel] = o_vel / C
            sun[sel] = (s_pos * 1e3 - o_pos) / C
    if ws.table:
        mjd = (mi + mf)[earthbound]
        tab = iers.earth_orientation_table.get()["MJD"]
        lo, hi = float(tab[0].value), float(tab[-1].value)
        out = (mjd < lo) | (mjd > hi)
        span = mjd[out] if out.any() else mjd
        warnings.warn(f"{int(out.sum())} TOA(s) at MJD {span.min():.1f}-{span.max():.1f} lie outside "
                      f"the bundled IERS table (MJD {lo:.0f}-{hi:.0f}, astropy-iers-data; no "
                      "download): polar motion and UT1-UTC use defaults there, and leap seconds "
                      "after the table are unknown", stacklevel=2)
    return {"tdb_int": tdb_int, "tdb_frac": tdb_frac, "ssb_obs_pos_ls": pos,
            "ssb_obs_vel_c": vel, "obs_sun_pos_ls": sun}


def build_toas(*, mjd_int, mjd_frac, freq_mhz, error_us, site_codes, site_itrf_m, site_kind,
               flags=(), names=None, ephem: str = "DE421", clock: str = "TT(TAI)",
               clock_dir=None, source: str = "") -> Toas:
    """A filled :class:`jaxtiming.toas.container.Toas`: clock corrections, then :func:`barycentre`.

    Parameters
    ----------
    mjd_int, mjd_frac : (N,) array_like
        Site arrival times as in the tim file (UTC; TDB for barycentric TOAs).
    freq_mhz, error_us : (N,) or scalar
        Observing frequency [MHz] and TOA uncertainty [µs].
    site_codes : (N,) array_like of str, or str
        Tempo2 observatory codes (stored in ``Toas.site``; used for the clock chain).
    site_itrf_m : (N, 3) or (3,)
        ITRF positions [m]; site_kind : (N,) or str, ``'ground'|'geocentre'|'barycentre'``.
    flags : tuple of dict, optional
        Per-TOA ``-flag value`` pairs (empty or length N).
    names : (N,) array_like of str, optional
    ephem, clock : str
        Ephemeris and TT realisation (as :func:`barycentre`).
    clock_dir : path-like, optional
        Clock files; default ``$JAXTIMING_CLOCK_DIR``.  Without either, one warning says that no
        observatory clock (or BIPM) correction is applied.
    source : str
        Provenance string.

    Returns
    -------
    jaxtiming.toas.container.Toas
    """
    mi, mf = _split_mjd(np.atleast_1d(mjd_int), np.atleast_1d(mjd_frac))
    n = mi.shape[0]
    mf = np.broadcast_to(mf, (n,)).copy()
    kinds = _kinds(site_kind, n)
    sites = np.broadcast_to(np.asarray(site_codes, dtype=str), (n,)).copy()
    if flags and len(flags) != n:
        raise JaxtimingError(f"flags has {len(flags)} entries for {n} TOAs")
    earthbound = kinds != "barycentre"
    site_corr, bipm = np.zeros(n), np.zeros(n)
    if earthbound.any():
        codes = np.where(kinds == "ground", sites, "@")
        cc = clock_correction_s(mi[earthbound], mf[earthbound], codes[earthbound], clock=clock,
                                clock_dir=clock_dir)
        site_corr[earthbound], bipm[earthbound] = cc.site_to_utc_s, cc.tt_bipm_s
    b = barycentre(mi, mf, site_itrf_m, kind=kinds, ephem=ephem, clock=clock,
                   clock_corr_s=site_corr, bipm_corr_s=bipm)
    return Toas(
        mjd_int=mi, mjd_frac=mf, tdb_int=b["tdb_int"], tdb_frac=b["tdb_frac"],
        freq_mhz=np.broadcast_to(np.asarray(freq_mhz, dtype=np.float64), (n,)).copy(),
        error_us=np.broadcast_to(np.asarray(error_us, dtype=np.float64), (n,)).copy(),
        ssb_obs_pos_ls=b["ssb_obs_pos_ls"], ssb_obs_vel_c=b["ssb_obs_vel_c"],
        obs_sun_pos_ls=b["obs_sun_pos_ls"], site=sites, flags=tuple(flags),
        names=None if names is None else np.asarray(names, dtype=str), source=str(source),
    )
