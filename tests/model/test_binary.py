"""Binary delays (DD, DDK, T2): PINT reference, analytic limits, transforms."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401  (enables float64)
from conftest import PINT_REF
from jaxtiming.constants import DAY_S, DEG_RAD, HOUR_RAD, C
from jaxtiming.errors import ModelError
from jaxtiming.model.binary_dd import dd_delay_components, orbit_anomalies
from jaxtiming.model.binary_ddk import binary_delay, ddk_kopeikin_terms, ddk_to_t2, t2_to_ddk

# ---------------------------------------------------------------- tolerances (and why)
# PINT works in 80-bit longdouble; we work in float64 with tt0 ~ 1.6e8 s (ulp 3e-8 s, i.e.
# ~1e-12 s of Roemer delay).  The brief's target is 1 ns; we measure ~3-4 ps.
PINT_TOL_S = 1e-9
# DDK with PX = PM = 0 runs the same arithmetic as DD with SINI = sin(KIN).
DD_LIMIT_TOL_S = 1e-12
# e = 0 analytic check: float64 phase of ≤ 130 orbits (≤ 3e-14 rad) times A1 = 3.4 s.
ANALYTIC_TOL_S = 1e-12
# jacfwd vs central differences, relative to each column's largest value (see the test).
JAC_RTOL = 1e-6


def _phase_floor_s(tt0, params):
    """Float64 resolution of the Roemer delay: one ulp of the orbit count (XLA's f64 division
    is not always correctly rounded, and jit fuses differently from eager, so the orbit count
    may differ by an ulp) times 2π·A1.  Used, ×4, as the jit/eager and vmap/loop tolerance."""
    orbits = np.max(np.abs(np.asarray(tt0))) / (params["PB"] * DAY_S)
    return 4 * np.spacing(orbits) * 2 * np.pi * params["A1"]

# ---------------------------------------------------------------- PINT reference cases
# Transcribed from /work/shared/data/pint_reference/<case>_like.input.par (par-file units).
# T0 is kept as its decimal string split into (int, frac) days; RAJ/DECJ are the POSEPOCH
# position (PINT moves the direction with the proper motion; the effect on the Kopeikin
# terms' Δ_I0/Δ_J0 is < 1e-12 s here).
PINT_CASES = {
    "J0437": dict(
        params=dict(PB=5.74104646, PBDOT=3.73e-12, A1=3.36669708, XDOT=1.2e-14, OM=1.2224,
                    OMDOT=0.01600, ECC=1.9179e-5, KOM=207.8, KIN=137.58, M2=0.25,
                    PX=6.65, PMRA=121.453, PMDEC=-71.457),
        t0=(52009, "0.852429"), raj="04:37:15.8147635", decj="-47:15:08.624170"),
    "J1713": dict(
        params=dict(PB=67.825130963, PBDOT=4.1e-12, A1=32.3424236, XDOT=-1.6e-15,
                    OM=176.190, ECC=7.4940e-5, KOM=67.0, KIN=78.6, M2=0.20,
                    PX=0.94, PMRA=4.924, PMDEC=-3.82),
        t0=(54303, "0.6328"), raj="17:13:49.532628", decj="07:47:37.50165"),
}


def _sexagesimal(text):
    sign = -1.0 if text.strip().startswith("-") else 1.0
    a, b, c = (float(x) for x in text.strip().lstrip("+-").split(":"))
    return sign * (a + b / 60.0 + c / 3600.0)


def _sky_basis(raj, decj):
    ra = _sexagesimal(raj) * HOUR_RAD
    dec = _sexagesimal(decj) * DEG_RAD
    n = np.array([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)])
    east = np.array([-np.sin(ra), np.cos(ra), 0.0])
    north = np.array([-np.sin(dec) * np.cos(ra), -np.sin(dec) * np.sin(ra), np.cos(dec)])
    return n, east, north


def _load_case(name):
    path = PINT_REF / f"{name}_like_toas.npz"
    if not path.is_file():
        pytest.skip(f"PINT reference data not found at {path}")
    case = PINT_CASES[name]
    d = np.load(path)
    before_binary = (d["delay_Astrometry_solar_system_geometric_delay_s"]
                     + d["delay_SolarSystemShapiro_solar_system_shapiro_delay_s"]
                     + d["delay_DispersionDM_constant_dispersion_delay_s"])
    t0_int, t0_frac = case["t0"][0], float(case["t0"][1])
    # two parts keep the precision: (int − int) is exact, (frac − frac) is < 1 day.
    tt0 = ((d["mjd_tdb_int"] - t0_int) * DAY_S + (d["mjd_tdb_frac"] - t0_frac) * DAY_S
           - before_binary)
    n, east, north = _sky_basis(case["raj"], case["decj"])
    geom = dict(ssb_obs_pos_ls=jnp.asarray(d["ssb_obs_pos_km"] * 1e3 / C),
                psr_dir=jnp.asarray(n), east=jnp.asarray(east), north=jnp.asarray(north))
    return dict(tt0=jnp.asarray(tt0), geom=geom, params=dict(case["params"]),
                pint=d["delay_PulsarBinary_binarymodel_delay_s"])


@pytest.fixture(scope="module", params=sorted(PINT_CASES))
def case(request):
    return _load_case(request.param) | {"name": request.param}


@pytest.fixture(scope="module")
def j0437():
    return _load_case("J0437")


# ---------------------------------------------------------------- against PINT
def test_ddk_matches_pint(case):
    ours = np.asarray(binary_delay(case["tt0"], case["params"], case["geom"], model="DDK"))
    dev = float(np.max(np.abs(ours - case["pint"])))
    print(f"\n{case['name']}: max |DDK − PINT| = {dev * 1e9:.4f} ns")
    assert dev <= PINT_TOL_S
    # the Kopeikin terms are resolved: plain DD with sin(KIN) is µs away from PINT
    p = dict(case["params"], SINI=math.sin(case["params"]["KIN"] * DEG_RAD))
    dd = np.asarray(binary_delay(case["tt0"], p, case["geom"], model="DD"))
    assert np.max(np.abs(dd - case["pint"])) > 1e3 * PINT_TOL_S


# ---------------------------------------------------------------- T2 <-> DDK
def test_t2_ddk_conversion_helpers():
    p = dict(KIN=137.58, KOM=207.8, A1=3.0)
    t2 = ddk_to_t2(p)
    assert t2["KIN"] == pytest.approx(180.0 - 137.58, abs=1e-12)
    assert t2["KOM"] == pytest.approx(90.0 - 207.8, abs=1e-12)
    assert t2["A1"] == 3.0 and p["KIN"] == 137.58           # copy, input untouched
    back = t2_to_ddk(t2)
    assert back["KIN"] == pytest.approx(p["KIN"], abs=1e-12)
    assert back["KOM"] == pytest.approx(p["KOM"], abs=1e-12)
    assert t2_to_ddk(dict(A1=1.0)) == dict(A1=1.0)
    # differentiable JAX map
    g = jax.jacfwd(lambda k: t2_to_ddk(dict(KIN=k, KOM=k))["KOM"])(10.0)
    assert float(g) == -1.0


def test_t2_equals_ddk(case):
    ddk = np.asarray(binary_delay(case["tt0"], case["params"], case["geom"], model="DDK"))
    t2_params = ddk_to_t2(case["params"])
    t2 = np.asarray(binary_delay(case["tt0"], t2_params, case["geom"], model="T2"))
    dev = np.max(np.abs(t2 - ddk))
    assert dev <= 1e-9
    # an exact re-parametrisation: only the rounding of 180 − (180 − KIN) is left
    assert dev <= 1e-14 * np.max(np.abs(ddk))


def test_t2_without_kin_is_dd(j0437):
    p = {k: v for k, v in j0437["params"].items() if k not in ("KIN", "KOM")}
    p["SINI"] = 0.7
    np.testing.assert_array_equal(binary_delay(j0437["tt0"], p, j0437["geom"], model="T2"),
                                  binary_delay(j0437["tt0"], p, model="DD"))


# ---------------------------------------------------------------- DD limit of DDK
def test_ddk_reduces_to_dd(case):
    p = dict(case["params"], PX=0.0, PMRA=0.0, PMDEC=0.0)
    ddk = np.asarray(binary_delay(case["tt0"], p, case["geom"], model="DDK"))
    p_dd = {k: v for k, v in p.items() if k not in ("KIN", "KOM", "PX", "PMRA", "PMDEC")}
    p_dd["SINI"] = math.sin(p["KIN"] * DEG_RAD)
    dd = np.asarray(binary_delay(case["tt0"], p_dd, model="DD"))
    assert np.max(np.abs(ddk - dd)) <= DD_LIMIT_TOL_S


def test_kopeikin_term_sizes(j0437):
    """Order-of-magnitude sanity: K96 δi = μ t, K95 δx/x = cot i Δ/d ~ 1e-8."""
    k = ddk_kopeikin_terms(j0437["tt0"], j0437["params"], j0437["geom"])
    mu = math.hypot(121.453, -71.457) * (math.pi / 180 / 3.6e6) / (365.25 * DAY_S)
    assert np.max(np.abs(k["d_kin_pm"])) <= mu * np.max(np.abs(j0437["tt0"])) * (1 + 1e-12)
    rel_px = np.max(np.abs(k["d_a1_px"])) / j0437["params"]["A1"]
    assert 1e-9 < rel_px < 1e-7


# ---------------------------------------------------------------- analytic limits
def test_circular_orbit_analytic():
    """e = 0, M2 = 0, PBDOT = OMDOT = XDOT = 0.

    Then E = ν = M = 2π tt0/PB (mod 2π), ω = OM, α = x sin ω, β = x cos ω, so DD eq. 48 gives
    the Roemer delay  D = α cos M + β sin M = x sin φ,  φ = 2π tt0/PB + OM,
    with D' = x cos φ, D'' = −x sin φ, n̂ = n = 2π/PB, and the inverse-timing formula (eq. 52)
    Δ = x sin φ [1 − n x cos φ + n²x² cos²φ − ½ n²x² sin²φ].
    """
    pb_d, x, om_deg = 5.74104646, 3.36669708, 1.2224
    p = dict(PB=pb_d, A1=x, OM=om_deg, ECC=0.0, M2=0.0)
    tt0 = np.linspace(-2 * 365.25 * DAY_S, 2 * 365.25 * DAY_S, 5001) + 0.123
    # reference phase with an extended-precision orbit count
    orbits = np.asarray(tt0, np.longdouble) / (np.longdouble(pb_d) * 86400)
    phi = np.asarray(2 * np.pi * (orbits - np.floor(orbits)), np.float64) + om_deg * DEG_RAD
    comps = dd_delay_components(jnp.asarray(tt0), p)
    np.testing.assert_allclose(comps["roemer"], x * np.sin(phi), rtol=0, atol=ANALYTIC_TOL_S)
    n = 2 * np.pi / (pb_d * DAY_S)
    expected = x * np.sin(phi) * (1 - n * x * np.cos(phi) + (n * x * np.cos(phi)) ** 2
                                  - 0.5 * (n * x * np.sin(phi)) ** 2)
    np.testing.assert_allclose(comps["total"], expected, rtol=0, atol=ANALYTIC_TOL_S)
    np.testing.assert_array_equal(comps["shapiro"], 0.0)


def test_true_anomaly_matches_dd_eq17():
    """ν from the branch-free form equals DD eq. 17 (2 atan(√((1+e)/(1−e)) tan(E/2)))."""
    p = dict(PB=0.322997448918, ECC=0.6171334)
    tt0 = jnp.linspace(-3e5, 3e5, 4001)
    an = orbit_anomalies(tt0, p)
    E, e = np.asarray(an["E"]), p["ECC"]
    nu = 2 * np.arctan(np.sqrt((1 + e) / (1 - e)) * np.tan(E / 2))
    nu = np.where(nu < 0, nu + 2 * np.pi, nu) + 2 * np.pi * np.floor(np.asarray(an["orbits"]))
    np.testing.assert_allclose(an["nu"], nu, rtol=0, atol=1e-12)
    assert np.all(np.diff(np.asarray(an["nu"])) > 0)        # continuous, monotonic


@pytest.mark.parametrize("orbit", ["B1913", "J1713"])
def test_inverse_timing_expansion(orbit):
    """DD eq. 52 expands the exact inversion Δ = D(t − Δ) (D = Roemer + Einstein at proper
    time t − Δ) to second order in n̂D'; the remainder is O(D (n̂D')³)."""
    if orbit == "B1913":
        p = dict(PB=0.322997448918, A1=2.341776, ECC=0.6171334, OM=292.54487, GAMMA=0.0042919)
    else:
        p = dict(PB=67.825130963, A1=32.3424236, ECC=7.494e-5, OM=176.19)
    tt0 = jnp.linspace(-1e7, 1e7, 20001)
    comps = dd_delay_components(tt0, p)

    def d_of(t):
        c = dd_delay_components(t, p)
        return c["roemer"] + c["einstein"]

    delta = d_of(tt0)
    for _ in range(30):                   # contraction factor n̂D' ≤ 1.5e-3
        delta = d_of(tt0 - delta)
    an = orbit_anomalies(tt0, p)
    nhat = 2 * np.pi / (p["PB"] * DAY_S) / (1 - p["ECC"] * np.cos(an["E"]))
    # remainder bound 2·max|D|·max(n̂·x)³ (|D'| ≤ x for these orbits); measured 3.0e-10 s vs
    # a 1.1e-9 s bound for B1913, 6.5e-13 s vs 2.7e-12 s for J1713
    x = p["A1"]
    bound = 2 * np.max(np.abs(comps["roemer"])) * np.max(nhat * x) ** 3
    dev = float(np.max(np.abs(comps["inverse"] - delta)))
    assert dev <= max(bound, 1e-13), (dev, bound)
    # ... against a correction (D(t) − Δ) of order 1e-3 s
    uncorrected = float(np.max(np.abs(d_of(tt0) - delta)))
    assert dev < 1e-5 * uncorrected


# ---------------------------------------------------------------- derivatives
JAC_PARAMS = ["PB", "PBDOT", "A1", "XDOT", "ECC", "EDOT", "OM", "OMDOT", "GAMMA", "M2",
              "KIN", "KOM", "A0", "B0", "PX", "PMRA", "PMDEC", "T0"]
# Finite-difference steps.  h_j = min(JAC_SHIFT_S / max|J_j|, cap_j): the largest delay change
# is 100 µs, so float64 rounding of the delay (≲ 1e-12 s, set by the orbital phase of a
# ~1.6e8-s tt0) is ≤ 1e-8 of it, while the phase moves by ≤ 100 µs / A1 ≈ 3e-5 rad, far inside
# the 1-rad curvature scale.  KIN/KOM are the exception: their columns are tiny (~1e-7 s/deg),
# so the 100-µs rule would step by tens of degrees, and near edge-on (J1713, i = 78.6°) the
# Shapiro term curves on ~0.1 rad; they are capped at 0.5°.  Richardson extrapolation of the
# central differences (h, h/2) removes the O(h²) truncation term.
JAC_SHIFT_S = 1e-4
JAC_CAP = {"KIN": 0.5, "KOM": 0.5}


def _richardson_central(f, x0, h):
    d1 = (f(x0 + h) - f(x0 - h)) / (2 * h)
    d2 = (f(x0 + h / 2) - f(x0 - h / 2)) / h
    return (4 * d2 - d1) / 3


def test_jacfwd_matches_finite_differences(case):
    """Every column of jacfwd equals a (Richardson-extrapolated) central difference of the
    delay to ≤ 1e-6 of the column's largest value; see JAC_SHIFT_S for the steps.  T0 [day]
    enters through tt0 = base − ΔT0·86400, as the caller builds it."""
    sl = slice(None, None, 10) if case["name"] == "J0437" else slice(None)
    base_tt0 = case["tt0"][sl]
    geom = dict(case["geom"], ssb_obs_pos_ls=case["geom"]["ssb_obs_pos_ls"][sl])
    p0 = dict(case["params"], EDOT=0.0, GAMMA=0.0, A0=0.0, B0=0.0, T0=0.0)
    p0.setdefault("OMDOT", 0.0)
    p0 = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in p0.items()}

    @jax.jit
    def delay(p):
        q = {k: v for k, v in p.items() if k != "T0"}
        return binary_delay(base_tt0 - p["T0"] * DAY_S, q, geom, model="DDK")

    J = jax.jacfwd(delay)(p0)
    worst = {}
    for name in JAC_PARAMS:
        col = np.asarray(J[name])
        scale = np.max(np.abs(col))
        assert scale > 0, name
        h = min(JAC_SHIFT_S / scale, JAC_CAP.get(name, np.inf))
        fd = _richardson_central(lambda x: np.asarray(delay(dict(p0, **{name: x}))),
                                 p0[name], h)
        worst[name] = float(np.max(np.abs(fd - col)) / scale)
    bad = {k: v for k, v in worst.items() if v > JAC_RTOL}
    assert not bad, bad


# ---------------------------------------------------------------- transforms
@pytest.mark.parametrize("model", ["DD", "DDK", "T2"])
def test_jit_equals_eager(j0437, model):
    p = dict(j0437["params"], SINI=0.6, GAMMA=1e-6, A0=1e-7, B0=-2e-7)
    eager = np.asarray(binary_delay(j0437["tt0"], p, j0437["geom"], model=model))
    jitted = jax.jit(binary_delay, static_argnames="model")
    out = np.asarray(jitted(j0437["tt0"], p, j0437["geom"], model=model))
    np.testing.assert_allclose(out, eager, rtol=0, atol=_phase_floor_s(j0437["tt0"], p))


def test_vmap_over_parameter_dicts_equals_loop(j0437):
    base = j0437["params"]
    rng = np.random.default_rng(1)
    batch = {k: v * (1 + 1e-6 * rng.standard_normal(4)) for k, v in base.items()}
    f = jax.jit(jax.vmap(lambda p: binary_delay(j0437["tt0"], p, j0437["geom"], model="DDK")))
    out = np.asarray(f(batch))
    for i in range(4):
        pi = {k: float(v[i]) for k, v in batch.items()}
        np.testing.assert_allclose(out[i],
                                   binary_delay(j0437["tt0"], pi, j0437["geom"], model="DDK"),
                                   rtol=0, atol=_phase_floor_s(j0437["tt0"], base))


def test_model_errors(j0437):
    with pytest.raises(ModelError, match="unknown binary model"):
        binary_delay(j0437["tt0"], j0437["params"], j0437["geom"], model="BT")
    p = {k: v for k, v in j0437["params"].items() if k != "KIN"}
    with pytest.raises(ModelError, match="KIN"):
        binary_delay(j0437["tt0"], p, j0437["geom"], model="DDK")
    with pytest.raises(ModelError, match="geom"):
        binary_delay(j0437["tt0"], j0437["params"], model="DDK")
