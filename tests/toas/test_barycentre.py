"""Barycentring inputs against PINT 1.1.8 (DE421, TT(TAI), no clock file, parkes)."""

import time
import warnings

import astropy.utils.data
import numpy as np
import pytest
from astropy.time import Time
from astropy.utils import iers

from jaxtiming.constants import DAY_S, C
from jaxtiming.errors import JaxtimingError
from jaxtiming.toas import clock
from jaxtiming.toas.barycentre import barycentre, build_toas, utc_time
from jaxtiming.toas.container import Toas
from jaxtiming.toas.ephemeris import earth_posvel, get_ephemeris, sun_posvel

PARKES_ITRF_M = np.array([-4554231.5, 2816759.1, -3454036.3])
# Tolerances against PINT.  Same algorithms (ERFA dtdb with the topocentric term, astropy
# get_gcrs_posvel, the same IERS tables, the same DE421 coefficients): what is left is PINT's
# longdouble vs our two float64s, and the ~0.5 ns rounding of the MJDs PINT wrote to the tim
# file.  (The target was "a few metres"; these bounds are far tighter.)
TDB_TOL_NS = 1.0               # measured 0.64 ns from the tim MJDs, 0.16 ns from PINT's own UTC
POS_TOL_M = 0.005              # measured 0.14 mm (obs), 0.15 mm (obs -> Sun)
VEL_TOL_M_S = 1e-8             # measured 4e-11 m/s
TIMING_5000_S = 5.0            # measured ~1 s on the 2-core CPU machine


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    monkeypatch.delenv(clock.CLOCK_DIR_ENV, raising=False)


def tim_mjds(path):
    """Site MJDs of a tempo2 tim file as (int, frac), parsed from the text (no float rounding
    of the integer part); PINT writes them in the 86400-s-day (pulsar_mjd) convention."""
    mi, mf = [], []
    for line in open(path):
        tok = line.split()
        if len(tok) >= 5 and tok[0] not in ("FORMAT", "C", "MODE"):
            a, b = tok[2].split(".")
            mi.append(int(a))
            mf.append(float("0." + b))
    return np.array(mi, dtype=np.int64), np.array(mf)


def deviations(b, t):
    dtdb_ns = ((b["tdb_int"] - t["mjd_tdb_int"]) + (b["tdb_frac"] - t["mjd_tdb_frac"])) * DAY_S * 1e9
    dpos = np.linalg.norm(b["ssb_obs_pos_ls"] * C - t["ssb_obs_pos_km"] * 1e3, axis=1)
    dvel = np.linalg.norm(b["ssb_obs_vel_c"] * C - t["ssb_obs_vel_km_s"] * 1e3, axis=1)
    dsun = np.linalg.norm(b["obs_sun_pos_ls"] * C - t["obs_sun_pos_km"] * 1e3, axis=1)
    return np.abs(dtdb_ns), dpos, dvel, dsun


@pytest.mark.parametrize("case", ["J0437_like", "J1713_like"])
def test_matches_pint(shared_data, case, record_property):
    ref = shared_data / "pint_reference"
    t = np.load(ref / f"{case}_toas.npz")
    mi, mf = tim_mjds(ref / f"{case}.tim")
    assert np.array_equal(mi, t["mjd_utc_int"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inside the IERS tables: no warning at all
        b = barycentre(mi, mf, PARKES_ITRF_M, kind="ground", ephem="DE421", clock="TT(TAI)")
    dtdb, dpos, dvel, dsun = deviations(b, t)
    for k, v in dict(tdb_ns=dtdb, pos_m=dpos, vel_m_s=dvel, sun_m=dsun).items():
        record_property(f"{case}_max_{k}", float(v.max()))
    print(f"{case}: max |dTDB| {dtdb.max():.3f} ns, |dpos| {dpos.max():.4f} m, "
          f"|dvel| {dvel.max():.2e} m/s, |dsun| {dsun.max():.4f} m")
    assert dtdb.max() < TDB_TOL_NS
    assert dpos.max() < POS_TOL_M
    assert dvel.max() < VEL_TOL_M_S
    assert dsun.max() < POS_TOL_M
    assert b["tdb_int"].dtype == np.int64
    assert np.all((0 <= b["tdb_frac"]) & (b["tdb_frac"] < 1))
    # the site vector is the GCRS position of Parkes: |r| = 6372.25 km
    e, _ = earth_posvel(get_ephemeris("DE421"), b["tdb_int"] + 2400000.5, b["tdb_frac"])
    r = np.linalg.norm(b["ssb_obs_pos_ls"] * C / 1e3 - e, axis=1)
    np.testing.assert_allclose(r, 6372.2463, atol=1e-3)


def test_pint_utc_and_leap_second_days(shared_data):
    """The npz UTC fractions are astropy's (86401-s day on leap-second days); the tim file's are
    tempo2/PINT pulsar_mjd (86400 s).  Both describe the same instants."""
    ref = shared_data / "pint_reference"
    t = np.load(ref / "J0437_like_toas.npz")
    mi, mf = tim_mjds(ref / "J0437_like.tim")
    leap = np.isin(mi, [50629, 51178, 53735])  # 1997-06-30, 1998-12-31, 2005-12-31
    assert leap.sum() == 2
    np.testing.assert_allclose(mf[leap] * 86400.0 / 86401.0, t["mjd_utc_frac"][leap], rtol=0, atol=1e-14)
    b = barycentre(t["mjd_utc_int"][~leap], t["mjd_utc_frac"][~leap], PARKES_ITRF_M, kind="ground")
    dtdb = np.abs(((b["tdb_int"] - t["mjd_tdb_int"][~leap]) + (b["tdb_frac"] - t["mjd_tdb_frac"][~leap]))
                  * DAY_S * 1e9)
    assert dtdb.max() < 0.5  # measured 0.16 ns: the float64 split itself


def test_utc_time_convention():
    # half past noon-ish on a leap-second day: 86400-s fraction -> 12:00:00 UTC exactly
    t = utc_time([50629, 50629, 55000], [0.5, 86399.5 / 86400.0, 0.25])
    ref = Time(["1997-06-30T12:00:00", "1997-06-30T23:59:59.5", "2009-06-18T06:00:00"], scale="utc")
    assert np.abs((t - ref).to_value("s")).max() < 1e-9
    t2 = utc_time([55000], [1.25])  # fractions outside [0, 1) are carried
    assert abs((t2 - Time("2009-06-19T06:00:00", scale="utc")).to_value("s")) < 1e-9


def test_geocentre_and_barycentre_kinds():
    mi = np.array([55000, 55000, 55000])
    mf = np.array([0.3, 0.3, 0.3])
    b = barycentre(mi, mf, PARKES_ITRF_M, kind=["ground", "geocentre", "barycentre"])
    # barycentric TOAs: TDB as given, vectors zero
    assert (b["tdb_int"][2], b["tdb_frac"][2]) == (55000, 0.3)
    for k in ("ssb_obs_pos_ls", "ssb_obs_vel_c", "obs_sun_pos_ls"):
        np.testing.assert_array_equal(b[k][2], 0.0)
    # geocentric: geocentric TDB (no topocentric term) and the ephemeris geocentre
    tdb = utc_time(mi[:1], mf[:1]).tdb
    assert b["tdb_int"][1] == int(np.floor(tdb.mjd[0]))
    assert abs(((b["tdb_int"][1] - 55000) + (b["tdb_frac"][1] - (tdb.jd1[0] - 2455000.5) - tdb.jd2[0]))
               * DAY_S) < 1e-10
    eph = get_ephemeris("DE421")
    e, ve = earth_posvel(eph, tdb.jd1, tdb.jd2)
    s, _ = sun_posvel(eph, tdb.jd1, tdb.jd2)
    np.testing.assert_allclose(b["ssb_obs_pos_ls"][1] * C / 1e3, e[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(b["ssb_obs_vel_c"][1] * C / 1e3, ve[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["obs_sun_pos_ls"][1] * C / 1e3, s[0] - e[0], rtol=0, atol=1e-6)
    # topocentric term: ground and geocentre TDB differ by < 2 us, not zero
    d = ((b["tdb_int"][0] - b["tdb_int"][1]) + (b["tdb_frac"][0] - b["tdb_frac"][1])) * DAY_S
    assert 1e-9 < abs(d) < 2e-6
    # ground site vector ~ Earth radius, velocity ~ 0.3 km/s added
    assert 6.3e6 < np.linalg.norm(b["ssb_obs_pos_ls"][0] - b["ssb_obs_pos_ls"][1]) * C < 6.4e6


def test_several_sites_in_one_call_equal_separate_calls():
    ao = np.array([2390490.0, -5564764.0, 1994727.0])
    mi = np.array([54000, 54001, 54002, 54003])
    mf = np.array([0.1, 0.2, 0.3, 0.4])
    itrf = np.array([PARKES_ITRF_M, ao, PARKES_ITRF_M, ao])
    b = barycentre(mi, mf, itrf, kind="ground")
    for sel in ([0, 2], [1, 3]):
        one = barycentre(mi[sel], mf[sel], itrf[sel[0]], kind="ground")
        for k, v in one.items():
            np.testing.assert_array_equal(b[k][sel], v)


def test_clock_and_bipm_corrections_shift_tdb():
    mi, mf = np.array([55000, 56000]), np.array([0.2, 0.7])
    b0 = barycentre(mi, mf, PARKES_ITRF_M, kind="ground")
    corr = np.array([1e-6, -3e-6])
    bipm = np.array([2.7e-5, 2.7e-5])
    b1 = barycentre(mi, mf, PARKES_ITRF_M, kind="ground", clock_corr_s=corr, bipm_corr_s=bipm)
    shift = ((b1["tdb_int"] - b0["tdb_int"]) + (b1["tdb_frac"] - b0["tdb_frac"])) * DAY_S
    np.testing.assert_allclose(shift, corr + bipm, rtol=0, atol=1e-11)
    # the observatory moved by v * dt (< 30 km/s * 30 us = 1 m)
    dpos = np.linalg.norm(b1["ssb_obs_pos_ls"] - b0["ssb_obs_pos_ls"], axis=1) * C
    assert np.all((0.1 < dpos) & (dpos < 1.0))


def test_bipm_clock_without_directory_warns():
    with pytest.warns(UserWarning, match="no BIPM correction"):
        barycentre([55000], [0.5], PARKES_ITRF_M, kind="ground", clock="TT(BIPM2015)")


def test_bipm_clock_from_directory(shared_data):
    mi, mf = np.array([55000]), np.array([0.5])
    b0 = barycentre(mi, mf, PARKES_ITRF_M, kind="ground")
    b1 = barycentre(mi, mf, PARKES_ITRF_M, kind="ground", clock="TT(BIPM2015)",
                    clock_dir=shared_data / "clock")
    bipm = clock.tt_bipm_correction_s(mi, mf, clock="TT(BIPM2015)", clock_dir=shared_data / "clock")
    shift = ((b1["tdb_int"] - b0["tdb_int"]) + (b1["tdb_frac"] - b0["tdb_frac"])) * DAY_S
    np.testing.assert_allclose(shift, bipm, rtol=0, atol=1e-11)


def test_build_toas_with_and_without_clock_files(shared_data):
    n = 6
    kw = dict(mjd_int=np.arange(53000, 53000 + n), mjd_frac=np.full(n, 0.4), freq_mhz=1400.0,
              error_us=np.full(n, 0.5), site_codes=["pks"] * 5 + ["@"],
              site_itrf_m=np.array([PARKES_ITRF_M] * 5 + [[0.0, 0.0, 0.0]]),
              site_kind=["ground"] * 5 + ["barycentre"], names=[f"t{i}" for i in range(n)],
              flags=tuple({"be": "X"} for _ in range(n)), source="test")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        t0 = build_toas(**kw)
    assert len(rec) == 1 and "no observatory clock correction" in str(rec[0].message)
    assert isinstance(t0, Toas) and len(t0) == n
    assert t0.mjd_int.dtype == np.int64 and t0.freq_mhz.shape == (n,)
    assert t0.ssb_obs_pos_ls.shape == (n, 3) and list(t0.site) == kw["site_codes"]
    assert t0.flags[0] == {"be": "X"} and t0.names[-1] == "t5" and t0.source == "test"
    t1 = build_toas(**kw, clock="TT(BIPM2015)", clock_dir=shared_data / "clock")
    cc = clock.clock_correction_s(kw["mjd_int"][:5], kw["mjd_frac"][:5], "pks",
                                  clock="TT(BIPM2015)", clock_dir=shared_data / "clock")
    shift = ((t1.tdb_int - t0.tdb_int) + (t1.tdb_frac - t0.tdb_frac)) * DAY_S
    np.testing.assert_allclose(shift[:5], cc.site_to_utc_s + cc.tt_bipm_s, rtol=0, atol=1e-11)
    assert shift[5] == 0.0  # barycentric TOA untouched
    sub = t1.select(t1.site == "pks")
    assert len(sub) == 5


def test_outside_iers_tables_warns_once_without_network():
    assert iers.conf.auto_download is False
    assert astropy.utils.data.conf.allow_internet is False
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        b = barycentre([70000, 30000], [0.5, 0.5], PARKES_ITRF_M, kind="ground")
    msg = str(rec[0].message)
    assert len(rec) == 1 and "IERS" in msg and "2 TOA(s) at MJD 30000.5-70000.5" in msg
    assert np.all(np.isfinite(b["ssb_obs_pos_ls"]))


def test_bad_inputs():
    with pytest.raises(JaxtimingError, match="unknown TOA kind"):
        barycentre([55000], [0.5], PARKES_ITRF_M, kind="moon")
    with pytest.raises(JaxtimingError, match="6000 km"):
        barycentre([55000], [0.5], [0.0, 0.0, 0.0], kind="ground")
    with pytest.raises(ValueError):
        barycentre([55000], [0.5], PARKES_ITRF_M, kind="ground", ephem="nonsense")


def test_5000_toas_take_a_few_seconds():
    n = 5000
    mi = np.linspace(50000, 59000, n).astype(np.int64)
    mf = np.random.default_rng(1).random(n)
    barycentre(mi[:10], mf[:10], PARKES_ITRF_M, kind="ground")  # ephemeris/IERS load
    t0 = time.perf_counter()
    b = barycentre(mi, mf, PARKES_ITRF_M, kind="ground")
    dt = time.perf_counter() - t0
    print(f"barycentre, {n} TOAs: {dt:.2f} s")
    assert b["tdb_frac"].shape == (n,)
    assert dt < TIMING_5000_S
