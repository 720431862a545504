"""JPL ephemerides from the de405/de421 packages and from SPK kernels."""

import warnings

import numpy as np
import pytest

from jaxtiming.errors import JaxtimingError
from jaxtiming.toas import ephemeris as E

# PINT read DE421 from the SPK file de421.bsp; we read the PyPI de421 coefficient package.
# Same coefficients: measured 0.12 mm (a few float64 ulps of 1 AU) and 3e-14 km/s.  The bound
# would catch jplephem's own one-float granule offset (~1-2 cm, see ephemeris._posvel).
SAME_EPHEM_POS_TOL_KM = 1e-6
SAME_EPHEM_VEL_TOL_KM_S = 1e-12
# DE405 and DE421 differ through new planetary masses and orbit fits: measured 1.7-2.1 km in
# the SSB Earth position over 1982-2028 (1.4-1.6 km heliocentric).  Bound above and below
# (the lower bound guards against both names loading the same tables).
DE405_DE421_MAX_KM = 3.0
DE405_DE421_MIN_KM = 0.01


def test_names_case_insensitive_and_cached():
    assert E.get_ephemeris("de421") is E.get_ephemeris("DE421")
    assert E.get_ephemeris("De405").name == "DE405"
    assert E.resolve_ephemeris_name("DE421") == "DE421"


@pytest.mark.parametrize("name", ["DE436", "DE430t", "DE200", "DE410"])
def test_missing_ephemeris_is_an_error_saying_how_to_supply_it(name):
    """No silent substitution: a DEnnn that is not installed is a one-line error naming it,
    the kernel-path remedy and the explicit-substitution remedy."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # and no warning-and-substitute either
        with pytest.raises(E.EphemerisError) as exc:
            E.get_ephemeris(name)
    msg = str(exc.value)
    key = name.upper()
    assert "\n" not in msg and key in msg and f"{key.lower()}.bsp" in msg and "ephem='DE421'" in msg


#: The SPK kernel PINT reads (skyfield-data's de421.bsp) holds the same DE421 coefficients as
#: the de421 package, but Earth comes from its EMB -> Earth segment instead of EMB − Moon/(1+EMRAT)
#: (JPL's own rounding of that difference): measured 0.075 mm, 2e-14 km/s; bound 1 mm, far below
#: the 1.7-2.1 km DE405-DE421 difference a wrong kernel would show.
SPK_POS_TOL_KM = 1e-6
SPK_VEL_TOL_KM_S = 1e-12


def _de421_bsp():
    skyfield_data = pytest.importorskip("skyfield_data")
    import pathlib

    path = pathlib.Path(skyfield_data.__file__).parent / "data" / "de421.bsp"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return path


def test_spk_kernel_path_gives_the_same_ephemeris():
    path = _de421_bsp()
    spk = E.get_ephemeris(path)
    assert isinstance(spk, E.SpkEphemeris) and E.get_ephemeris(str(path)) is spk
    pkg = E.get_ephemeris("DE421")
    jd = np.linspace(2445000.5, 2462000.5, 5001) + 0.123456789
    for f in (E.earth_posvel, E.sun_posvel):
        a, va = f(spk, jd, 0.0)
        b, vb = f(pkg, jd, 0.0)
        assert np.abs(a - b).max() < SPK_POS_TOL_KM
        assert np.abs(va - vb).max() < SPK_VEL_TOL_KM_S
    with pytest.raises(E.EphemerisError, match="de421.bsp covers JD"):
        E.earth_posvel(spk, [2200000.5], [0.0])


def test_missing_kernel_path_is_an_error(tmp_path):
    with pytest.raises(E.EphemerisError, match="not found"):
        E.get_ephemeris(tmp_path / "de440.bsp")


@pytest.mark.parametrize("name", ["nonsense", "", "DE", "JPL421"])
def test_unknown_name_is_value_error(name):
    with pytest.raises(ValueError):
        E.get_ephemeris(name)


def test_de405_vs_de421_earth():
    jd = 2400000.5 + np.linspace(45000.0, 62000.0, 1500)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a, va = E.earth_posvel(E.get_ephemeris("DE405"), jd, 0.0)
        b, vb = E.earth_posvel(E.get_ephemeris("DE421"), jd, 0.0)
    d = np.linalg.norm(a - b, axis=1)
    assert DE405_DE421_MIN_KM < d.max() < DE405_DE421_MAX_KM
    assert np.linalg.norm(va - vb, axis=1).max() < 1e-3  # km/s
    r = np.linalg.norm(b, axis=1)
    assert np.all((1.45e8 < r) & (r < 1.53e8))  # ~1 AU from the SSB


@pytest.mark.parametrize("case", ["J0437_like", "J1713_like"])
def test_earth_and_sun_match_pint_at_pint_tdb(shared_data, case):
    t = np.load(shared_data / "pint_reference" / f"{case}_toas.npz")
    eph = E.get_ephemeris("DE421")
    jd1 = t["mjd_tdb_int"] + 2400000.5
    pos, vel = E.earth_posvel(eph, jd1, t["mjd_tdb_frac"])
    sun, _ = E.sun_posvel(eph, jd1, t["mjd_tdb_frac"])
    assert np.abs(pos - t["ssb_earth_pos_km"]).max() < SAME_EPHEM_POS_TOL_KM
    assert np.abs(vel - t["ssb_earth_vel_km_s"]).max() < SAME_EPHEM_VEL_TOL_KM_S
    assert np.abs(sun - t["ssb_sun_pos_km"]).max() < SAME_EPHEM_POS_TOL_KM


def test_velocity_is_derivative_and_split_is_consistent():
    eph = E.get_ephemeris("DE421")
    jd1 = np.full(9, 2455000.5)
    # away from the 4-day Chebyshev granule edges of the Moon (2455000.5 is one), where the
    # tabulated velocity is only continuous to ~1e-7 km/s
    jd2 = np.linspace(0.1, 0.9, 9)
    h = 1e-3  # day; central difference error ~ |a| h^2 / 6 ~ 1e-10 km/s for the Earth
    p_plus, _ = E.earth_posvel(eph, jd1, jd2 + h)
    p_minus, _ = E.earth_posvel(eph, jd1, jd2 - h)
    _, v = E.earth_posvel(eph, jd1, jd2)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h * 86400.0), v, rtol=0, atol=1e-8)
    # the two-part date may be split anywhere
    p_a, _ = E.earth_posvel(eph, jd1, jd2)
    p_b, _ = E.earth_posvel(eph, jd1 + 0.5, jd2 - 0.5)
    assert np.abs(p_a - p_b).max() < 1e-7  # km: a few ulps of 1 AU
    # and agrees with jplephem's own evaluation to its ~2 cm granule-offset rounding
    p_j = eph.position("earthmoon", jd1, jd2) - eph.earth_share * eph.position("moon", jd1, jd2)
    assert np.abs(p_a - p_j.T).max() < 5e-5


def test_granule_edges_and_range():
    eph = E.get_ephemeris("DE421")
    edge = 2455000.5  # a Moon granule edge: both sides give the same position
    p, _ = E.earth_posvel(eph, [edge, edge, eph.jomega], [-1e-12, 1e-12, 0.0])
    assert np.abs(p[0] - p[1]).max() < 1e-5
    assert np.all(np.isfinite(p[2]))
    with pytest.raises(JaxtimingError, match="DE421"):
        E.earth_posvel(eph, [2200000.5], [0.0])
    with pytest.raises(JaxtimingError, match="DE421"):
        E.earth_posvel(eph, [eph.jomega], [1.0])
