"""The interpolated celestial-intermediate matrix against ERFA's own, per TOA.

Bound: 1 ps of light-travel time at an Earth radius, 1e-12 s · c / 6.378e6 m = 4.7e-11 rad per
matrix element (a rotation error ε moves the site by ≤ ε · R⊕); what the grid gives is
≲ 1e-13 rad (the module docstring), so a coarser grid or a wrong stencil fails by orders of
magnitude.  The reference is an independent computation: ERFA ``c2i06a`` and astropy's public
``EarthLocation.get_gcrs_posvel`` at every time.
"""

from __future__ import annotations

import astropy.units as u
import erfa
import numpy as np
import pytest
from astropy.coordinates import EarthLocation
from astropy.time import Time

import jaxtiming.toas.earth_rotation as er

C = 299792458.0
R_EARTH = 6.378137e6
BOUND_RAD = 1e-12 * C / R_EARTH


@pytest.fixture
def empty_cache():
    er._cache.clear()
    yield
    er._cache.clear()


def test_matrix_equals_erfa_within_a_picosecond(empty_cache):
    rng = np.random.default_rng(7)
    # 1980–2035 at random, plus times on and next to grid nodes
    mjd = np.concatenate([rng.uniform(44239, 64328, 3000), np.arange(55000, 55003, er.STEP_D),
                          np.arange(55000, 55003, er.STEP_D) + 1e-9])
    exact = erfa.c2i06a(2400000.5, mjd)
    err = np.max(np.abs(er.celestial_to_intermediate(mjd) - exact))
    assert err < BOUND_RAD, err


def test_cached_nodes_give_the_same_matrices(empty_cache):
    """Calls in pieces (the cache filling between them) equal one call, bit for bit."""
    mjd = np.sort(np.random.default_rng(3).uniform(53000, 53400, 400))
    whole = er.celestial_to_intermediate(mjd)
    er._cache.clear()
    parts = np.concatenate([er.celestial_to_intermediate(mjd[i::3]) for i in range(3)])
    order = np.concatenate([np.arange(400)[i::3] for i in range(3)])
    assert np.array_equal(parts, whole[order])
    assert np.all(np.diff(er._cache.nodes) > 0) and len(er._cache) > 0     # sorted, no node twice


def test_site_position_and_velocity_equal_astropy(empty_cache):
    """Two observatories (GBT, Arecibo ITRF), 1000 TOAs 2004–2020: position within 1 ps · c,
    velocity within 1e-8 m/s (ω R⊕ · 4.7e-11 rad = 2e-8 m/s)."""
    rng = np.random.default_rng(11)
    n = 1000
    mjd = np.sort(rng.uniform(53005, 58849, n))
    xyz = np.where(rng.random(n)[:, None] < 0.5, [882589.289, -4924872.368, 3943729.418],
                   [2390487.080, -5564731.357, 1994720.633])
    loc = EarthLocation.from_geocentric(xyz[:, 0], xyz[:, 1], xyz[:, 2], unit=u.m)
    t = Time(mjd, format="mjd", scale="utc", location=loc)
    p0, v0 = loc.get_gcrs_posvel(t)
    p1, v1 = er.gcrs_posvel_m(loc, t)
    assert np.max(np.abs(p1 - p0.xyz.to_value(u.m).T)) < 1e-12 * C
    assert np.max(np.abs(v1 - v0.xyz.to_value(u.m / u.s).T)) < 1e-8
