"""Converged GLS on the J1713+0747 NANOGrav 11-year excerpt (2000 TOAs, DDK, par-file noise)
beside PINT 1.1.8's ``DownhillGLSFitter``.

Reference: ``tests/data/pint_gls/J1713+0747.npz`` from ``tools/make_pint_gls_reference.py``
(``python tools/make_pint_gls_reference.py /work/shared/data tests/data/pint_gls J1713+0747``):
PINT reads the par file's T2EFAC/T2EQUAD/ECORR/RNAMP/RNIDX itself; its model is moved to ICRS
(``as_ICRS``, which turns KOM as ours does) and fitted from the par values: ``default``
(``DownhillGLSFitter.fit_toas()`` as shipped: maxiter 10, stop at Δχ² < 1e-2), ``tight`` (stop at
Δχ² < 1e-6), and plain Gauss–Newton continuations of ``tight`` with PINT's ``GLSState`` steps,
stopped by our rule (every step < 1e-3 σ): ``gn_analytic`` (PINT's design matrix) and ``gn_fd``
(its PX/PMRA/PMDEC columns replaced by PINT's own central finite differences at every step).

Why ``gn_fd``: PINT's analytic DDK columns for PX, PMRA and PMDEC leave out the Kopeikin (1995,
1996) terms (measured below: 6.7 %, 2.5 %, 16 % of the column's largest value), so PINT's
Gauss–Newton converges elsewhere (0.018 σ in PX); with the columns corrected it converges to
ours.  The independent check is the objective: the offset-marginalised GLS χ² of our model at
PINT's values and at ours (docs/pint.md has the table).
"""

import dataclasses
import functools
import pathlib
import warnings
from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import TEST_DATA

REF = TEST_DATA / "pint_gls" / "J1713+0747.npz"
STEM = "J1713+0747_NANOGrav_11yv0_short"

#: Noise model against PINT's: per-TOA σ and ECORR weights are the same arithmetic on the same
#: numbers (1e-12 relative); the red-noise weights use T_span from TDB seconds (ours vs PINT's
#: TDB agree to ~1e-9 s over 3.5 yr: 1e-10 relative is ample).
TOL_NOISE = 1e-12
TOL_RN = 1e-10
#: Converged values against PINT's ``gn_fd`` run, in PINT's σ: both are converged to ~1e-3 σ
#: (ours by the rule, PINT's to Δχ² < 1e-6), their residuals differ by 0.09 ns rms
#: (docs/pint.md), and PINT's finite-difference columns carry ~1e-5 relative truncation error.
TOL_DP_SIGMA = 0.01
#: Formal errors and χ² against PINT's ``gn_fd`` run (the task's GLS levels of tests/fit/test_gls.py).
TOL_ERR = 0.01
TOL_CHI2 = 1e-3
#: Our FD-check bounds per column (see the test): FD truncation + rounding of PINT's phase.
TOL_FD = {"PX": 1e-4, "PMRA": 1e-4, "PMDEC": 1e-4, "KIN": 1e-3, "KOM": 1e-3}
#: The numerical scatter of the χ² objective: our model's χ² scatters with standard deviation
#: 1.4e-3–1.9e-3 when the parameters move by 1e-9 σ (measured, 24 draws each at our solution
#: and PINT's gn_fd; the spin phase's ~1e-9-cycle rounding per TOA), PINT's by up to 4e-3 (its
#: stored downhill path).  So a single evaluation resolves a χ² excess of ~6e-3, i.e. ~0.08 σ.
CHI2_NOISE = 2e-3
#: PINT fits in the reference (module docstring).
RUNS = ("default", "tight", "gn_analytic", "gn_fd")


@pytest.fixture(scope="module")
def ref():
    if not REF.is_file():
        pytest.skip(f"{REF} missing (tools/make_pint_gls_reference.py makes it)")
    return dict(np.load(REF))


@functools.lru_cache(maxsize=1)
def _load(data):
    from jaxtiming.noise import noise_from_par, noise_model_for
    from jaxtiming.pulsar import load_pulsar

    d = pathlib.Path(data) / STEM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = load_pulsar(d / f"{STEM}.gls.par", d / f"{STEM}.tim", clock_dir=pathlib.Path(data) / "clock",
                        ephem="DE421")
    return p, noise_model_for(p, noise_from_par(p.par))


@pytest.fixture(scope="module")
def psr(shared_data, ref):
    p, nm = _load(str(shared_data))
    assert sorted(str(n) for n in ref["names"]) == sorted(k for k in p.fit_names if k != "Offset")
    assert np.array_equal(ref["toa_index"], np.arange(len(p.toas)))            # same TOA order
    return p, nm


def _at(p, names, offsets):
    """Pulsar ``p`` with the parameters ``names`` moved by ``offsets`` (and Offset 0); F0's
    sub-ulp part goes to the spin phase's f0_lo, so the offset is applied exactly."""
    names = [str(k) for k in names]
    par = {**p.params, **{k: p.params[k] + float(o) for k, o in zip(names, offsets)}, "Offset": 0.0}
    j = names.index("F0")
    lost = (p.params["F0"] - par["F0"]) + float(offsets[j])
    data = {**p.data, "f0_lo": jnp.asarray(float(p.data.get("f0_lo", 0.0)) + lost)}
    return replace(p, params=par, data=data)


def objective(p, nm, names, offsets):
    """The GLS χ² both fitters minimise, at the parameters ``p`` + ``offsets``: rᵀC⁻¹r of our
    model's residuals with the phase offset marginalised (PINT's ``calc_chi2`` does the same
    with a 1e40 prior on a constant column)."""
    from jaxtiming.fit import gls_fit

    return gls_fit(_at(p, names, offsets), nm, fit=("Offset",)).chi2


def test_noise_model_is_pints(psr, ref):
    """PINT and we read every noise key of the par file the same way: T2EFAC/T2EQUAD
    (σ' = EFAC·√(σ² + EQUAD²)), ECORR -f (same epochs, same weights), RNAMP/RNIDX → PINT's
    PLRedNoise A = RNAMP/(86400·365.24·1e6/(2π√3)), γ = −RNIDX, 30 modes on T_span."""
    from jaxtiming.noise import RNAMP_FACTOR, noise_from_par

    p, nm = psr
    red = noise_from_par(p.par).red
    assert sorted(str(c) for c in ref["noise_components"]) == ["EcorrNoise", "PLRedNoise", "ScaleToaError"]
    assert np.allclose(nm.sigma_s(), ref["sigma_s"], rtol=TOL_NOISE, atol=0)
    ep, J = nm.ecorr()
    assert np.array_equal(ep, ref["ecorr_epoch"])
    assert np.allclose(J, ref["ecorr_weight_s2"], rtol=TOL_NOISE, atol=0)
    A, gamma, nmodes = ref["rn_plc"]
    assert abs(10.0 ** red.log10_A / A - 1) < 1e-14 and abs(red.gamma - gamma) < 1e-14
    assert nmodes == red.nmodes == 30
    assert abs(RNAMP_FACTOR - 86400.0 * 365.24 * 1e6 / (2 * np.pi * np.sqrt(3.0))) < 1e-6
    F, phi = nm.basis(("red",))
    assert np.allclose(phi, ref["rn_weight_s2"], rtol=TOL_RN, atol=0)
    # basis: each sin/cos pair spans the same plane whatever the time origin; compare the
    # origin-free pair products F_s F_sᵀ + F_c F_cᵀ = cos 2πf(t_i − t_j) for modes 1 and 30
    cols = [int(c) for c in ref["rn_basis_cols"]]
    for a, b in ((0, 1), (2, 3)):
        ours = F[:, [cols[a], cols[b]]]
        theirs = ref["rn_basis"][:, [a, b]]
        assert np.abs(ours @ ours.T - theirs @ theirs.T).max() < 1e-6


def test_pint_ddk_columns_are_incomplete_and_ours_match_its_finite_differences(psr, ref):
    """At the par values: our autodiff PX/PMRA/PMDEC/KIN/KOM columns against PINT's central finite
    differences, within TOL_FD of the column's largest value (the FD steps' truncation and
    rounding, ~1e-5 for PX/PMRA/PMDEC and ~2e-4 for KIN/KOM: tools/make_pint_gls_reference.py
    FD_SHIFT_S); PINT's analytic PX/PMRA/PMDEC columns are off by the Kopeikin terms (percent),
    its KIN/KOM columns are complete (equal to ours to 1e-8)."""
    p, _ = psr
    names = [str(n) for n in ref["fd_names"]]
    # the references leave out the TZR TOA's own derivative (PINT's designmatrix; FD with
    # abs_phase=False): compare our relative-phase matrix (the absolute-phase one differs by one
    # constant row per column, which the Offset absorbs; tests/release/test_release_pint.py)
    rel = dataclasses.replace(p, data={k: v for k, v in p.data.items() if k != "tzr"})
    M = rel.design_matrix(fit=tuple(names))
    fd, an = ref["design_fd"], ref["design_analytic"]
    scale = np.abs(fd).max(axis=0)
    ours = np.abs(M - fd).max(axis=0) / scale
    pint = np.abs(an - fd).max(axis=0) / scale
    print("\n" + "\n".join(f"{k}: ours−FD {o:.1e}, PINT analytic−FD {q:.1e}" for k, o, q in zip(names, ours, pint)))
    for k, o, q in zip(names, ours, pint):
        assert o < TOL_FD[k], k
        if k in ("PX", "PMRA", "PMDEC"):
            assert q > 0.01, k                      # the Kopeikin terms: percent of the column
        else:
            assert np.abs(M[:, names.index(k)] - an[:, names.index(k)]).max() / scale[names.index(k)] < 1e-8, k


@pytest.fixture(scope="module")
def converged_from_pint_fd(psr, ref):
    """Our Gauss–Newton GLS started at PINT's corrected-column solution ``gn_fd`` (a few steps)."""
    from jaxtiming.fit import gls_fit

    p, nm = psr
    return gls_fit(_at(p, ref["names"], ref["gn_fd_dp"]), nm, maxiter=10)


def _ours(res, ref):
    """Our converged offsets from the par values in PINT's order (started at PINT's gn_fd)."""
    names = [str(n) for n in ref["names"]]
    return ref["gn_fd_dp"] + res.offsets[[res.names.index(k) for k in names]]


def test_converged_gls_matches_pint_with_corrected_ddk_columns(psr, ref, converged_from_pint_fd):
    """PINT's converged fit with finite-difference PX/PMRA/PMDEC columns sits at our optimum: our
    fit started there converges (every step < 1e-3 σ) within TOL_DP_SIGMA of it, and its formal
    errors and χ² are PINT's."""
    res = converged_from_pint_fd
    assert res.converged and bool(ref["gn_fd_converged"])
    names = [str(n) for n in ref["names"]]
    j = np.array([res.names.index(k) for k in names])
    moved = res.offsets[j] / ref["gn_fd_err"]
    de = res.formal_error[j] / ref["gn_fd_err"] - 1
    print(f"\nfrom PINT gn_fd: {res.iterations} steps, moved max {np.abs(moved).max():.2e} σ "
          f"({names[int(np.argmax(np.abs(moved)))]}); errors max {np.abs(de).max():.1e}; "
          f"χ² ours {res.chi2:.4f}, PINT {float(ref['gn_fd_chi2']):.4f}")
    assert np.abs(moved).max() < TOL_DP_SIGMA
    assert np.abs(de).max() < TOL_ERR
    assert abs(res.chi2 / float(ref["gn_fd_chi2"]) - 1) < TOL_CHI2


def test_pint_analytic_columns_move_the_optimum(psr, ref, converged_from_pint_fd):
    """PINT with its own analytic columns, converged by the same rule (``gn_analytic``), differs
    from ours, and the difference is the columns': the same fit with PX/PMRA/PMDEC replaced by
    finite differences (``gn_fd``) agrees with ours to TOL_DP_SIGMA (test above)."""
    res = converged_from_pint_fd
    names = [str(n) for n in ref["names"]]
    ours = _ours(res, ref)
    for lab in RUNS:
        dz = (ours - ref[f"{lab}_dp"]) / ref[f"{lab}_err"]
        de = np.array([res.formal_error[res.names.index(k)] for k in names]) / ref[f"{lab}_err"] - 1
        w = np.argsort(-np.abs(dz))[:4]
        top = ", ".join(f"{names[i]} {dz[i]:+.4f}" for i in w)
        print(f"\n{lab}: max |ours − PINT| {np.abs(dz).max():.4f} σ ({top}); "
              f"errors max {np.abs(de).max():.1e} ({names[int(np.argmax(np.abs(de)))]})")
    dz_an = (ours - ref["gn_analytic_dp"]) / ref["gn_analytic_err"]
    dz_fd = (ours - ref["gn_fd_dp"]) / ref["gn_fd_err"]
    assert np.abs(dz_an).max() > 3 * np.abs(dz_fd).max()


def test_objective_is_lowest_at_our_values(psr, ref, converged_from_pint_fd):
    """The GLS χ² (offset marginalised) of our model at our converged values is ≤ its value at
    each of PINT's converged values, to 3σ of the difference of two evaluations (3√2 ×
    CHI2_NOISE: where δᵀΣ⁻¹δ ~ 1e-5, as for gn_fd, the two χ² differ by their scatter alone), and below the value at PINT's default
    stopping point (measured +7.5e-3, 0.14 σ away); the quadratic excess δᵀ Σ⁻¹ δ (δ = PINT −
    ours, Σ our covariance, offset marginalised) is largest for that default run."""
    p, nm = psr
    res = converged_from_pint_fd
    names = [str(n) for n in ref["names"]]
    ours = _ours(res, ref)
    chi2 = {lab: objective(p, nm, names, ref[f"{lab}_dp"]) for lab in RUNS}
    chi2["ours"] = objective(p, nm, names, ours)
    j = np.array([res.names.index(k) for k in names])
    cinv = np.linalg.inv(np.asarray(res.factor.cov)[np.ix_(j, j)])
    excess = {lab: float((ref[f"{lab}_dp"] - ours) @ cinv @ (ref[f"{lab}_dp"] - ours)) for lab in RUNS}
    print("\nχ²: " + ", ".join(f"{k} {v:.5f}" for k, v in chi2.items()))
    print("excess δᵀΣ⁻¹δ: " + ", ".join(f"{k} {v:.2e}" for k, v in excess.items()))
    for lab in RUNS:
        # two evaluations, each scattering by CHI2_NOISE: their difference by √2 of it
        assert chi2["ours"] <= chi2[lab] + 3 * np.sqrt(2) * CHI2_NOISE, lab
    assert chi2["ours"] < chi2["default"]
    assert excess["default"] == max(excess.values())


@pytest.mark.slow
def test_converged_gls_from_par_values(shared_data, psr, ref, capsys):
    """The full fit from the par file's values (15 Gauss–Newton steps, ~25 s) reaches PINT's
    ``gn_fd`` optimum (the same tolerances); ``fit --fitter gls --iterations 40 --json`` too."""
    import json

    from jaxtiming.cli import main
    from jaxtiming.fit import gls_fit

    p, nm = psr
    res = gls_fit(p, nm, maxiter=40)
    assert res.converged
    names = [str(n) for n in ref["names"]]
    j = np.array([res.names.index(k) for k in names])
    dz = (res.offsets[j] - ref["gn_fd_dp"]) / ref["gn_fd_err"]
    print(f"\nfrom par: {res.iterations} steps, max |ours − PINT gn_fd| {np.abs(dz).max():.2e} σ "
          f"({names[int(np.argmax(np.abs(dz)))]})")
    assert np.abs(dz).max() < TOL_DP_SIGMA
    assert np.abs(res.formal_error[j] / ref["gn_fd_err"] - 1).max() < TOL_ERR
    d = shared_data / STEM
    capsys.readouterr()
    argv = ["fit", "--par", str(d / f"{STEM}.gls.par"), "--tim", str(d / f"{STEM}.tim"), "--ephem", "DE421",
            "--clock-dir", str(shared_data / "clock"), "--fitter", "gls", "--iterations", "40", "--json"]
    assert main(argv) in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] and out["iterations"] == res.iterations
    assert abs(out["chi2"] / res.chi2 - 1) < 1e-9


class _Sine:
    """A nonlinear toy pulsar (no shared data): r = y − A sin(ωt + φ), M = −∂r/∂p (PINT's sign)."""

    name = "J0000+0000"
    fit_names = ("A", "phi")

    def __init__(self, n, y, t, params):
        self.toas, self.y, self.t, self.params = np.zeros(n), y, t, params

    def residuals(self, params=None):
        q = self.params if params is None else params
        return self.y - q["A"] * np.sin(self.t + q["phi"])

    def design_matrix(self, params=None, fit=None):
        q = self.params if params is None else params
        return np.stack([np.sin(self.t + q["phi"]), q["A"] * np.cos(self.t + q["phi"])], axis=1)


def test_iterated_gls_reaches_the_dense_stationary_point():
    """On a nonlinear toy with white + ECORR + red + DM noise: gls_fit(maxiter=20) converges in
    more than one step, and at its values the dense GLS normal equations are satisfied:
    the dense step (MᵀC⁻¹M)⁻¹MᵀC⁻¹r is below 1e-3 σ (the convergence rule's level)."""
    from jaxtiming.errors import JaxtimingError
    from jaxtiming.fit import gls_fit

    from .test_gls import _toy

    nm, _, rng = _toy()
    t = np.linspace(0.0, 12.0, nm.ntoa)
    y = 3e-6 * np.sin(t + 0.9) + rng.multivariate_normal(np.zeros(nm.ntoa), nm.covariance())
    psr = _Sine(nm.ntoa, y, t, {"A": 1e-6, "phi": 0.0})
    one = gls_fit(psr, nm)
    res = gls_fit(psr, nm, maxiter=20)
    assert one.iterations == 1 and not one.converged
    assert res.converged and res.iterations > 2
    Ci = np.linalg.inv(nm.covariance())
    M, r = psr.design_matrix(res.values), psr.residuals(res.values)
    cov = np.linalg.inv(M.T @ Ci @ M)
    step = cov @ M.T @ Ci @ r
    assert np.all(np.abs(step) < 1e-3 * np.sqrt(np.diag(cov)))
    assert np.allclose(res.formal_error, np.sqrt(np.diag(cov)), rtol=1e-3)
    with pytest.raises(JaxtimingError, match="maxiter"):
        gls_fit(psr, nm, maxiter=0)
    with pytest.warns(UserWarning, match="not converged after 2 steps"):
        assert not gls_fit(psr, nm, maxiter=2).converged
