"""BT binary (Blandford & Teukolsky 1976): PINT 1.1.8 reference at e = 0.8, analytic limits,
autodiff.  Reference case ``bt`` (tests/data/pint_binary/): PB = 10.12 d over 1100 days
(≈ 109 orbits), ECC 0.8 with EDOT, OMDOT 2.3°/yr, PBDOT, A1DOT, GAMMA."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from jaxtiming.constants import DAY_S, DEG_RAD

from .pint_binary_cases import (
    FD_RTOL,
    load_case,
    load_case_pulsar,
    max_fd_error,
)


def test_bt_circular_orbit_analytic():
    """e = 0, no time derivatives: Δ = x sin(ω + M)·[1 − (2π x/P_b) cos(ω + M)] exactly (E = M);
    float64 floor: ~1e-15 s for x = 20 lt-s over 10 orbits, bound 1e-12 s."""
    from jaxtiming.model.binary_bt import bt_delay

    pb, x, om = 10.0, 20.0, 30.0
    t = jnp.linspace(0.0, 10 * pb * DAY_S, 2001)
    M = 2 * math.pi * np.asarray(t) / (pb * DAY_S)
    u = om * DEG_RAD + M
    want = x * np.sin(u) * (1 - 2 * math.pi * x / (pb * DAY_S) * np.cos(u))
    got = np.asarray(bt_delay(t, {"PB": pb, "A1": x, "OM": om}))
    assert np.max(np.abs(got - want)) < 1e-12


def test_bt_roemer_equals_dd_roemer():
    """BT and DD share the Roemer term x[sin ω (cos E − e) + √(1 − e²) cos ω sin E]; with
    OMDOT = 0 (BT's linear ω and DD's ω + kν coincide) they differ only in the inverse-timing
    expansion, first order in BT and second order in DD, so by the second-order term
    ½ n̂² D D'' + (n̂ D')² ~ x (n x)² × (a function of e, E): bounded by 4 x (n x)² (1 + e)²/(1 − e)³
    (n̂ = n/(1 − e cos E) ≤ n/(1 − e), |D|, |D'|, |D''| ≤ x (1 + e)), and of order x (n x)² —
    here 4e-7 s — so more than a tenth of it (BT is not a copy of DD)."""
    from jaxtiming.model.binary_bt import bt_delay
    from jaxtiming.model.binary_dd import dd_delay

    p = {"PB": 10.0, "A1": 20.0, "ECC": 0.8, "OM": 120.0}
    t = jnp.linspace(0.0, 3 * p["PB"] * DAY_S, 3001)
    nx = 2 * math.pi / (p["PB"] * DAY_S) * p["A1"]
    bound = 4 * p["A1"] * nx**2 * (1 + p["ECC"]) ** 2 / (1 - p["ECC"]) ** 3
    d = np.max(np.abs(np.asarray(bt_delay(t, p)) - np.asarray(dd_delay(t, p))))
    print(f"BT − DD: {d:.2e} s, bound {bound:.2e} s")
    assert d < bound
    assert d > 0.1 * p["A1"] * nx**2


def test_bt_design_matrix_matches_central_differences(tmp_path):
    psr = load_case_pulsar(load_case("bt"), tmp_path)
    names = ("PB", "PBDOT", "T0", "A1", "XDOT", "OM", "OMDOT", "ECC", "EDOT", "GAMMA")
    err = max_fd_error(psr, names)
    print({k: f"{v:.1e}" for k, v in err.items()})
    assert max(err.values()) < FD_RTOL, err


@pytest.mark.parametrize("ecc", [0.6, 0.9])
def test_bt_kepler_solution_is_exact_at_high_e(ecc):
    """At e up to 0.9 the eccentric anomaly used by BT solves Kepler's equation to ≤ 1e-13 rad
    (the delay's sensitivity is x·|dΔ/dE| ≤ 20 lt-s · 2, so ≤ 4e-12 s)."""
    from jaxtiming.model.kepler import eccentric_anomaly

    M = jnp.linspace(0.0, 2 * math.pi, 10001)
    E = np.asarray(eccentric_anomaly(M, ecc))
    assert np.max(np.abs(E - ecc * np.sin(E) - np.asarray(M))) < 1e-13
