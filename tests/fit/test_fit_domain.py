"""Fits that cannot go wrong silently: the domain guards, the one-line FitError of a failed
solve, the downhill step halving, and χ²/wrms of the re-evaluated model (issue 25)."""

import importlib
import warnings

import numpy as np
import pytest

from jaxtiming.errors import FitError
from jaxtiming.fit import fit, gls_fit, wls_fit
from jaxtiming.noise import noise_model_for, resolve_noise
from jaxtiming.pulsar import load_pulsar

F = importlib.import_module("jaxtiming.fit.fitter")

PAR = """PSRJ J0000+0000
RAJ 05:00:00.0
DECJ 10:00:00.0
F0 100.0 1
F1 -1e-15 1
PEPOCH 55000
DM 10.0
BINARY ELL1
PB 1.5 1
A1 2.0 1
TASC 55000.1 1
EPS1 1e-5 1
EPS2 2e-5 1
SINI 0.9 1
M2 0.3 1
EPHEM DE421
CLK TT(TAI)
UNITS TDB
"""


@pytest.fixture(scope="module")
def psr(tmp_path_factory):
    d = tmp_path_factory.mktemp("domain")
    (d / "p.par").write_text(PAR)
    rng = np.random.default_rng(1)
    day = np.sort(rng.uniform(-600, 600, 80)).astype(int)
    frac = rng.uniform(0, 1, 80)
    noise = 0.3e-6 * rng.standard_normal(80)           # 0.3 µs: a fit that is well inside the domain
    for _ in range(3):                                 # TOAs on the model (as jaxtiming fake does)
        (d / "p.tim").write_text("FORMAT 1\n" + "".join(f"t{i} 1400.0 {55000 + a}{f'{b:.15f}'[1:]} 1.0 @\n"
                                                         for i, (a, b) in enumerate(zip(day, frac))))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            psr = load_pulsar(d / "p.par", d / "p.tim")
        frac = frac - (np.asarray(psr.residuals()) - noise) / 86400.0
    return psr


def _push(monkeypatch, names, key, to, psr):
    """Make every WLS step move ``key`` to ``to`` (the rest of the step as solved)."""
    real = F.wls_solve_host
    i = names.index(key)

    def solve(M, sigma, r):
        out = real(M, sigma, r)
        out["dp"] = out["dp"].copy()
        out["dp"][i] = to - psr.params[key]
        return out

    monkeypatch.setattr(F, "wls_solve_host", solve)


@pytest.mark.parametrize(("key", "to"), [("SINI", 1.5), ("SINI", -1.2), ("M2", -33.0)])
def test_step_out_of_domain_is_one_line_fit_error(psr, monkeypatch, key, to):
    names = psr.fit_names
    _push(monkeypatch, names, key, to, psr)
    with pytest.raises(FitError) as exc:
        wls_fit(psr, iterations=2)
    msg = str(exc.value)
    assert "\n" not in msg
    assert all(s in msg for s in ("J0000+0000", key, "iteration 1", f"{to:.6g}")), msg


@pytest.mark.parametrize(("key", "value", "ok"), [("ECC", 1.0, False), ("ECC", -1e-3, False), ("ECC", 0.5, True),
                                                  ("KIN", 181.0, False), ("KIN", -0.1, False), ("KIN", 71.0, True),
                                                  ("SINI", 1.0, True), ("M2", 0.0, True), ("M2", np.nan, False)])
def test_domain_rules(key, value, ok):
    if ok:
        F.check_domain("PSR", {key: value}, (key,), 3)
    else:
        with pytest.raises(FitError, match=rf"PSR: fit iteration 3 left .*{key} = "):
            F.check_domain("PSR", {key: value}, (key,), 3)
    F.check_domain("PSR", {key: value}, (), 3)          # an unfitted value is not the fit's doing


def test_nonfinite_model_at_fitted_values_is_fit_error(psr, monkeypatch):
    """The model re-evaluated at p + Δp (the shared layout's design program called a second
    time, its residuals the primal) NaN at three TOAs."""
    real = F.residuals_and_design_jit
    calls = []

    def nan_at_three_when_reevaluated(*a, **k):
        r, M = real(*a, **k)
        calls.append(1)
        if len(calls) == 2:
            r = np.array(r)
            r[:3] = np.nan
        return r, M

    monkeypatch.setattr(F, "residuals_and_design_jit", nan_at_three_when_reevaluated)
    with pytest.raises(FitError, match=r"J0000\+0000: fit iteration 1: the model at the fitted values is not "
                                       r"finite at 3 of 80 TOAs"):
        wls_fit(psr)


def test_singular_solve_is_fit_error(psr, monkeypatch):
    def fail(M, sigma, r):
        raise np.linalg.LinAlgError("SVD did not converge")

    monkeypatch.setattr(F, "wls_solve_host", fail)
    msg = r"^J0000\+0000: fit iteration 1: the WLS solve failed \(SVD did not converge\)$"
    with pytest.raises(FitError, match=msg):
        wls_fit(psr)


def test_nonfinite_step_is_fit_error(psr, monkeypatch):
    real = F.wls_solve_host

    def solve(M, sigma, r):
        out = real(M, sigma, r)
        out["dp"] = np.full_like(out["dp"], np.nan)
        return out

    monkeypatch.setattr(F, "wls_solve_host", solve)
    with pytest.raises(FitError, match="step is not finite"):
        wls_fit(psr)


def test_downhill_halves_a_step_out_of_domain_and_says_so(psr, monkeypatch):
    _push(monkeypatch, psr.fit_names, "SINI", 1.5, psr)
    with pytest.warns(UserWarning, match=r"step of iteration 1 halved to λ = .* \(SINI = 1.5 outside"):
        res = fit(psr, iterations=1, downhill=True)
    assert abs(res.values["SINI"]) <= 1.0 and np.all(np.isfinite(res.refit_residuals_s))


def test_downhill_equals_plain_fit_when_steps_go_downhill(psr):
    names = ("Offset", "F0", "F1")
    a = wls_fit(psr, fit=names, iterations=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = wls_fit(psr, fit=names, iterations=2, downhill=True)
    assert a.values == b.values and a.chi2 == b.chi2 and a.converged and b.converged


def test_chi2_and_wrms_are_of_the_reevaluated_model(psr):
    res = wls_fit(psr, fit=("Offset", "F0", "F1"), iterations=2)
    w = 1.0 / np.asarray(psr.sigma_s) ** 2
    r = res.refit_residuals_s
    mean = np.sum(w * r) / np.sum(w)
    assert res.chi2 == pytest.approx(float(np.sum((r - mean) ** 2 * w)), rel=1e-12)
    assert res.chi2_linearised == pytest.approx(float(np.sum(res.postfit_residuals_s ** 2 * w)), rel=1e-12)
    mean = np.sum(w * r) / np.sum(w)
    assert res.wrms_us == pytest.approx(1e6 * np.sqrt(np.sum(w * (r - mean) ** 2) / np.sum(w)), rel=1e-12)


def test_gls_step_out_of_domain_is_fit_error(psr, monkeypatch):
    nm = noise_model_for(psr, resolve_noise("white", psr))
    real = F._gls_step

    def step(p, params, names, arrays, iteration=1):
        dp, post, chi2, err, fac = real(p, params, names, arrays, iteration)
        dp = dp.copy()
        dp[names.index("M2")] = -1.0 - psr.params["M2"]
        return dp, post, chi2, err, fac

    monkeypatch.setattr(F, "_gls_step", step)
    with pytest.raises(FitError, match=r"J0000\+0000: fit iteration 1 left .*M2 = -1 "):
        gls_fit(psr, nm)
