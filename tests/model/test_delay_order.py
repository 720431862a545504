"""Where FD and JUMPs sit relative to the binary (PINT's order), and the ecliptic DDK KOM.

PINT 1.1.8 (``DEFAULT_ORDER``): astrometry, solar Shapiro, solar wind, dispersion, DMX →
``pulsar_system`` (the binary) → ``frequency_dependent`` (FD) → … → ``phase_jump``.  The binary
therefore sees neither FD nor the JUMPs.  The old order (both before the binary) moved the
binary's time by −(FD + JUMP) and its delay by that times dΔ_b/dt.
"""

import warnings

import jax
import numpy as np
import pytest

from conftest import DATA

from .pint_binary_cases import PINT_TOL_S, REF, load_case, load_case_pulsar, our_binary_delay, residual_difference_s

CLOCK = DATA / "clock"
#: Real-data bounds (PINT vs ours, means removed; DE421 both): the brief's 1 ns rms, 3 ns max.
REAL_RMS_S, REAL_MAX_S = 1e-9, 3e-9


def test_delay_components_in_pints_order(tmp_path):
    psr = load_case_pulsar(load_case("dd_fd_jump"), tmp_path)
    from jaxtiming.model.timing import delays

    keys = list(delays(psr.params, psr.data, spec=psr.spec))
    assert keys == ["astrometry", "solar_shapiro", "dispersion", "binary", "fd", "jump"]


def test_binary_does_not_see_fd_or_jumps(tmp_path):
    """∂(binary delay)/∂FDk = ∂(binary delay)/∂JUMP = 0 exactly; with the old order they were
    −dΔ_b/dt · ∂(FD + JUMP)/∂p ≠ 0.  ∂/∂DM is not zero (dispersion precedes the binary)."""
    from jaxtiming.model.timing import delays

    psr = load_case_pulsar(load_case("dd_fd_jump"), tmp_path)
    names = ("FD1", "FD2", "JUMP1", "DM")
    sub = {k: psr.params[k] for k in names}
    jac = jax.jacfwd(lambda q: delays({**psr.params, **q}, psr.data, spec=psr.spec)["binary"])(sub)
    for k in ("FD1", "FD2", "JUMP1"):
        assert np.all(np.asarray(jac[k]) == 0.0), k
    assert np.max(np.abs(np.asarray(jac["DM"]))) > 0


def test_fd_and_jump_case_matches_pint(tmp_path):
    """DD with DM, FD1–FD2 and a 1 ms JUMP on the 800-MHz TOAs against PINT ≤ 1 ns; the old order
    would have been off by |(FD + JUMP)·dΔ_b/dt|, computed here from our own binary delay, which
    is ≫ 1 ns (so this test fails on the old code)."""
    from jaxtiming.model.timing import delays

    case = load_case("dd_fd_jump")
    psr = load_case_pulsar(case, tmp_path)
    d = residual_difference_s(case, psr)
    print(f"DD+FD+JUMP vs PINT: rms {np.std(d):.2e} s, max {np.max(np.abs(d)):.2e} s")
    assert np.max(np.abs(d)) < PINT_TOL_S
    dl = delays(psr.params, psr.data, spec=psr.spec)
    shift = np.asarray(dl["fd"]) + np.asarray(dl["jump"])
    h = 1.0                                                   # s; Δ_b is smooth on this scale
    old_error = shift * _binary_rate(case, h)
    old_error = old_error - old_error.mean()
    print(f"old-order error would be up to {np.max(np.abs(old_error)):.2e} s")
    assert np.max(np.abs(old_error)) > 20 * PINT_TOL_S


def _binary_rate(case, h):
    """dΔ_b/dt [s/s] at the case's TOAs by a central difference of our binary delay."""
    up = dict(case, delay_before_binary_s=case["delay_before_binary_s"] - h)
    dn = dict(case, delay_before_binary_s=case["delay_before_binary_s"] + h)
    return (our_binary_delay(up) - our_binary_delay(dn)) / (2 * h)


# ------------------------------------------------------------------ real data (shared folder)
def _real(name, par, tim, shared_data):
    from jaxtiming.pulsar import load_pulsar

    path = REF / f"real_{name}.npz"
    if not path.is_file():
        pytest.skip(f"{path} not found (tools/make_pint_binary_reference.py real_{name})")
    z = np.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psr = load_pulsar(par, tim, clock_dir=CLOCK, ephem="DE421")
    ours = psr.residuals()
    mjd = np.asarray(psr.toas.mjd_int, float) + np.asarray(psr.toas.mjd_frac)
    # both codes keep the tim file's order; PINT's MJDs include the clock corrections (~30 µs)
    assert len(mjd) == len(z["mjd"]) and np.max(np.abs(mjd - z["mjd"])) * 86400 < 1e-3
    d = ours - z["residual_s"]
    d = d - d.mean()
    print(name, f"rms {np.sqrt(np.mean(d**2)):.2e} s, max {np.max(np.abs(d)):.2e} s")
    return psr, d


def test_real_dd_with_fd_and_jumps_matches_pint(shared_data):
    """J1640+2224 (NANOGrav 9-yr: DD, FD1–FD4, JUMP -fe): 147 ns max / 91 ns rms with the old
    order; the bound is the brief's 1 ns rms / 3 ns max."""
    ng = shared_data / "NANOGrav_9yv1"
    _, d = _real("J1640+2224", ng / "J1640+2224_NANOGrav_9yv1.gls.par",
                 ng / "J1640+2224_NANOGrav_9yv1.tim", shared_data)
    assert np.sqrt(np.mean(d**2)) < REAL_RMS_S and np.max(np.abs(d)) < REAL_MAX_S


# ------------------------------------------------------------------ ecliptic DDK KOM
def _basis(lon, lat):
    n = np.array([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])
    e = np.array([-np.sin(lon), np.cos(lon), 0.0])
    return n, e, np.cross(n, e)                    # north = n × east (right-handed on the sky)


def test_ecliptic_kom_keeps_the_node_direction():
    """Geometric check of the KOM rotation: the DDK node vector cos KOM·east + sin KOM·north
    (the direction the Kopeikin terms use, model.binary_ddk) built in the ecliptic frame and
    rotated to ICRS (rotation about x by the IERS2003 obliquity 84381.4059″) must equal the one
    built from the converted KOM in the equatorial frame, to 1e-12 (float64 trigonometry).  The
    old +ψ rotation misses by 2|ψ| (10.6° here: KOM 88° → 82.69°, not 93.31°)."""
    from jaxtiming.io.par import parse_par
    from jaxtiming.pulsar import ecliptic_to_equatorial

    text = ("PSR X\nELONG 256.668695\nELAT 30.700360\nF0 218.8\nPEPOCH 55000\nBINARY DDK\n"
            "PB 67.8\nA1 32.3\nT0 55000\nECC 7e-5\nOM 176\nKIN 71.0\nKOM 88.0\nM2 0.3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ecl = parse_par(text)
        eq = ecliptic_to_equatorial(ecl)
    eps = np.radians(84381.4059 / 3600.0)
    rot = np.array([[1, 0, 0], [0, np.cos(eps), -np.sin(eps)], [0, np.sin(eps), np.cos(eps)]])
    _, e1, n1 = _basis(np.radians(256.668695), np.radians(30.700360))
    _, e2, n2 = _basis(np.radians(eq.params["RAJ"] * 15.0), np.radians(eq.params["DECJ"]))
    k1, k2 = np.radians(88.0), np.radians(eq.params["KOM"])
    want = rot @ (np.cos(k1) * e1 + np.sin(k1) * n1)
    got = np.cos(k2) * e2 + np.sin(k2) * n2
    print("KOM ecl 88.0 → eq", eq.params["KOM"])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_real_ecliptic_ddk_matches_pint(shared_data):
    """J1713+0747 NANOGrav 11-yr excerpt (ecliptic DDK, FD1–FD5, DMX): 836 ns max / 489 ns rms
    with the old +ψ KOM rotation and the old order; the bound is 1 ns rms / 3 ns max."""
    ng = shared_data / "J1713+0747_NANOGrav_11yv0_short"
    psr, d = _real("J1713+0747", ng / "J1713+0747_NANOGrav_11yv0_short.gls.par",
                   ng / "J1713+0747_NANOGrav_11yv0_short.tim", shared_data)
    assert psr.spec.binary == "DDK"
    assert np.sqrt(np.mean(d**2)) < REAL_RMS_S and np.max(np.abs(d)) < REAL_MAX_S

