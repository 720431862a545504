"""ELL1 and ELL1H binaries: PINT 1.1.8 reference, the DD limit, autodiff, transforms, errors.

Reference cases (tests/data/pint_binary/, made by tools/make_pint_binary_reference.py): fake
barycentric TOAs over MJD 55000–56100 (≈ 720 orbits of PB = 1.53 d) at 800/1400/2000 MHz,
with EPS1DOT/EPS2DOT, PBDOT, A1DOT; ELL1 with PB and with FB0–FB2; ELL1H with H3 alone,
H3+H4 and H3+STIG.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxtiming.constants import DAY_S, DEG_RAD
from jaxtiming.errors import ModelError

from .pint_binary_cases import (
    FD_RTOL,
    PINT_TOL_S,
    load_case,
    load_case_pulsar,
    max_fd_error,
    residual_difference_s,
)

ELL1_CASES = ("ell1", "ell1_fb", "ell1h_h3", "ell1h_h4", "ell1h_stig")


def test_ell1h_forms_differ_as_expected():
    """The three ELL1H Shapiro forms are really different: H3 alone is −(4/3) h₃ sin 3Φ (FW10
    eq. 19 with ς = 0); the H4 and STIG forms differ from it by more than PINT_TOL_S."""
    from jaxtiming.model.binary_ell1h import ell1h_shapiro_delay

    phi = jnp.linspace(0.0, 2 * math.pi, 721)
    h3 = 2.7e-7
    only = np.asarray(ell1h_shapiro_delay(phi, {"H3": h3}))
    np.testing.assert_allclose(only, -4.0 / 3.0 * h3 * np.sin(3 * np.asarray(phi)), rtol=0, atol=1e-20)
    h4 = np.asarray(ell1h_shapiro_delay(phi, {"H3": h3, "H4": 2.0e-7}))
    st = np.asarray(ell1h_shapiro_delay(phi, {"H3": h3, "STIG": 0.9}))
    assert np.max(np.abs(h4 - only)) > 100 * PINT_TOL_S      # the k ≥ 4 terms, ~h₃ς
    assert np.max(np.abs(st - only)) > 100 * PINT_TOL_S      # harmonics 1, 2 and k ≥ 4


def test_ell1h_stig_exact_form_equals_ell1_shapiro():
    """FW10 eq. 29 with ς and h₃ = T☉M2 ς³ is the ELL1 Shapiro delay with s = 2ς/(1 + ς²), up
    to the constant −2T☉M2 ln(1 + ς²) (the log of (1 + ς²)(1 − s sin Φ)); checked to 1e-18 s."""
    from jaxtiming.constants import T_SUN_S
    from jaxtiming.model.binary_ell1 import ell1_shapiro_delay
    from jaxtiming.model.binary_ell1h import ell1h_shapiro_delay

    phi = jnp.linspace(0.0, 2 * math.pi, 361)
    m2, sig = 0.25, 0.8
    s = 2 * sig / (1 + sig**2)
    exact = np.asarray(ell1h_shapiro_delay(phi, {"H3": T_SUN_S * m2 * sig**3, "STIG": sig}))
    ell1 = np.asarray(ell1_shapiro_delay(phi, {"M2": m2, "SINI": s}))
    np.testing.assert_allclose(exact, ell1 - 2 * T_SUN_S * m2 * math.log(1 + sig**2), rtol=0, atol=1e-18)


# ------------------------------------------------------------------ ELL1 vs DD (small e)
X_LS, PB_D = 1.89799106, 1.53344945124


def _ell1_vs_dd(ecc):
    """max |ELL1 − DD| [s] over 3 orbits of the same orbit (no Shapiro, no time derivatives),
    with ELL1's dropped constant restored.

    The DD Roemer delay D = x[sin ω (cos E − e) + √(1 − e²) cos ω sin E] has the orbit average
    C = −(3/2) x e sin ω = −(3/2) x ε₁ exactly (⟨cos E⟩_M = −e/2, ⟨sin E⟩_M = 0), which ELL1's
    R(Φ) leaves out (Lange et al. 2001, eq. A6).  Writing D = C + P with P periodic, the DD
    inverse-timing solution Δ = D(t − Δ) is Δ(t) = C + Δ_P(t − C): ELL1 evaluated at t − C plus
    C.  Dropping C is thus a constant plus a shift of TASC by C, both absorbed in a fit.
    """
    from jaxtiming.model.binary_dd import dd_delay
    from jaxtiming.model.binary_ell1 import ell1_delay

    om = 0.7                                            # rad
    eps1, eps2 = ecc * math.sin(om), ecc * math.cos(om)
    t = jnp.linspace(0.0, 3 * PB_D * DAY_S, 3001)       # since TASC
    c = -1.5 * X_LS * eps1
    ell1 = ell1_delay(t - c, {"PB": PB_D, "A1": X_LS, "EPS1": eps1, "EPS2": eps2}) + c
    t0_minus_tasc = om / (2 * math.pi) * PB_D * DAY_S   # T0 = TASC + ω/n (PINT's ELL1_T0)
    dd = dd_delay(t - t0_minus_tasc, {"PB": PB_D, "A1": X_LS, "ECC": ecc, "OM": om / DEG_RAD})
    return float(np.max(np.abs(np.asarray(ell1) - np.asarray(dd))))


@pytest.mark.parametrize("ecc", [3e-3, 1e-2, 3e-2])
def test_ell1_agrees_with_dd_to_its_truncation(ecc):
    """ELL1 vs DD on the same small-e orbit (constant restored, see :func:`_ell1_vs_dd`).

    Bound: PINT's ELL1 Roemer factor R(Φ) is the Taylor expansion of the periodic part of the
    DD Roemer delay in (ε₁, ε₂) through third order (Zhu et al. 2019; Fiore et al. 2023), so the
    Roemer difference is O(x e⁴).  The inverse-timing corrections agree to the same order
    (n̂ ∂D/∂E = n ∂D/∂M since dE/dM = 1/(1 − e cos E), and DD's −½ e sin E/(1 − e cos E) n̂² D D'
    term is the d²E/dM² part of ELL1's n² ∂²D/∂Φ²), leaving O(x (n x) e⁴) ≪ x e⁴.  So
    |Δ| ≤ C x e⁴; the e⁴ terms of the Kepler series (E = M + e sin M + ½e² sin 2M + …) have
    rational coefficients ≤ 125/384 (k = 5) over harmonics k ≤ 5, and C = 2 bounds their sum.
    The float64 floor (~1e-15 s) is far below.  A wrong e² or e³ term would make |Δ|/(x e⁴)
    grow as 1/e² or 1/e across the three values of e.
    """
    d = _ell1_vs_dd(ecc)
    print(ecc, f"|Δ| = {d:.2e} s, |Δ|/(x e⁴) = {d / (X_LS * ecc**4):.3f}")
    assert d <= 2.0 * X_LS * ecc**4


def test_first_order_ell1_would_fail_the_dd_bound(monkeypatch):
    """The bound above can fail: with Lange et al.'s first-order Roemer factor
    sin Φ + ½(ε₂ sin 2Φ − ε₁ cos 2Φ) in place of PINT's third-order one, ELL1 − DD is O(x e²)
    and exceeds 2 x e⁴ by orders of magnitude at e = 1e-2."""
    import jaxtiming.model.binary_ell1 as ell1

    monkeypatch.setattr(ell1, "ell1_roemer_factor", lambda phi, e1, e2: (
        jnp.sin(phi) + 0.5 * (e2 * jnp.sin(2 * phi) - e1 * jnp.cos(2 * phi))))
    ecc = 1e-2
    assert _ell1_vs_dd(ecc) > 100 * 2.0 * X_LS * ecc**4


# ------------------------------------------------------------------ autodiff and transforms
FIT = {
    "ell1": ("PB", "PBDOT", "TASC", "A1", "XDOT", "EPS1", "EPS2", "EPS1DOT", "EPS2DOT", "M2", "SINI"),
    "ell1_fb": ("FB0", "FB1", "FB2", "TASC", "A1", "EPS1", "EPS2"),
    "ell1h_h4": ("PB", "TASC", "A1", "EPS1", "EPS2", "H3", "H4"),
    "ell1h_stig": ("PB", "TASC", "A1", "EPS1", "EPS2", "H3", "STIG"),
    "ell1h_h3": ("TASC", "H3"),
}


@pytest.mark.parametrize("name", list(FIT))
def test_design_matrix_matches_central_differences(name, tmp_path):
    psr = load_case_pulsar(load_case(name), tmp_path)
    err = max_fd_error(psr, FIT[name])
    print(name, {k: f"{v:.1e}" for k, v in err.items()})
    assert max(err.values()) < FD_RTOL, err


def test_jit_vmap_equal_eager():
    """jit = eager and vmap over parameter dicts = a loop, to a few float64 ulps of the delay."""
    from jaxtiming.model.binary_ell1h import ell1h_delay

    t = jnp.linspace(0.0, 50 * PB_D * DAY_S, 257)
    p = {"PB": PB_D, "A1": X_LS, "EPS1": 1e-5, "EPS2": -3e-5, "H3": 2.7e-7, "H4": 2e-7}
    eager = np.asarray(ell1h_delay(t, p))
    jitted = np.asarray(jax.jit(ell1h_delay)(t, p))
    np.testing.assert_allclose(jitted, eager, rtol=0, atol=1e-13)
    a1s = jnp.array([1.0, 1.9, 2.5])
    batched = jax.vmap(lambda a: ell1h_delay(t, {**p, "A1": a}))(a1s)
    for i, a in enumerate(a1s):
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(ell1h_delay(t, {**p, "A1": a})),
                                   rtol=0, atol=1e-13)


# ------------------------------------------------------------------ par keys and errors
def test_t2_with_eps_is_ell1(tmp_path):
    """Tempo2's BINARY T2 with EPS1/EPS2/TASC is evaluated in the ELL1 form."""
    case = load_case("ell1")
    t2 = dict(case, par=case["par"].replace("BINARY ELL1", "BINARY T2"))
    psr = load_case_pulsar(t2, tmp_path)
    assert psr.spec.binary == "ELL1"
    assert np.max(np.abs(residual_difference_s(case, psr))) < PINT_TOL_S


@pytest.mark.parametrize("drop, key", [("TASC", "TASC"), ("PB", "PB"), ("A1 ", "A1"), ("H3", "H3")])
def test_missing_key_is_one_line_error_before_barycentring(tmp_path, drop, key):
    """A missing key is a ModelError naming the par file and the key, raised before the TOAs
    are read (the tim file here does not exist)."""
    from jaxtiming.pulsar import load_pulsar

    case = load_case("ell1h_h3")
    lines = [ln for ln in case["par"].splitlines() if not ln.startswith(drop)]
    par = tmp_path / "bad.par"
    par.write_text("\n".join(lines) + "\n")
    with pytest.raises(ModelError) as err:
        load_pulsar(par, tmp_path / "missing.tim")
    msg = str(err.value)
    assert "\n" not in msg and str(par) in msg and key in msg


def test_unsupported_binary_and_conflicts(tmp_path):
    from jaxtiming.pulsar import load_pulsar

    case = load_case("ell1h_h4")
    for text, word in [(case["par"].replace("BINARY ELL1H", "BINARY MSS"), "MSS"),
                       (case["par"] + "STIG 0.5\n", "STIG"),
                       (case["par"].replace("BINARY ELL1H", "BINARY T2"), "H3")]:
        par = tmp_path / "bad.par"
        par.write_text(text)
        with pytest.raises(ModelError, match=word) as err:
            load_pulsar(par, tmp_path / "missing.tim")
        assert str(par) in str(err.value)


def test_par_units_and_aliases():
    """EPS1DOT/EPS2DOT follow tempo2's |v| > 1e-7 → ×1e-12 rule (PINT: always ×1e-12, the same
    for these values); STIGMA and VARSIGMA are STIG; FBn are numeric and fittable."""
    from jaxtiming.io.par import parse_par

    text = ("PSR X\nRAJ 1:00:00\nDECJ 1:00:00\nF0 100\nPEPOCH 55000\nBINARY ELL1H\nFB0 7.5e-6 1\n"
            "FB1 -2e-20 1\nA1 1.0\nTASC 55000.5 1\nEPS1DOT 0.02 1\nEPS2DOT 1e-15\nH3 1e-7 1\n"
            "STIGMA 0.5 1\n")
    pf = parse_par(text)
    assert pf.params["EPS1DOT"] == pytest.approx(2e-14, rel=1e-15)
    assert pf.params["EPS2DOT"] == 1e-15
    assert pf.params["STIG"] == 0.5 and "STIG" in pf.fit
    assert {"FB0", "FB1", "TASC", "H3", "EPS1DOT"} <= pf.fit
    assert parse_par(text.replace("STIGMA", "VARSIGMA")).params["STIG"] == 0.5
