"""GLS: against a dense solve (analytic), batching/jit invariance, and PINT 1.1.8's GLSFitter.

PINT reference: ``tests/data/pint_gls/<PSR>.npz`` made by ``tools/make_pint_gls_reference.py``
(one linearised ``GLSFitter`` step, NANOGrav 9-year par + ``PSR_noise.txt``, 30 red modes).
Tolerances (the task's acceptance levels): fitted offsets within ``TOL_DP_SIGMA`` = 0.01 of
PINT's formal error, formal errors within ``TOL_ERR`` = 1 %, χ² within ``TOL_CHI2`` = 0.1 %.
The dense comparison is exact algebra, held to ``TOL_DENSE`` = 1e-8 relative (double precision
times the condition number of the small test problem, ~1e6).
"""

import functools
import json
import pathlib
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import TEST_DATA

TOL_DP_SIGMA = 0.01
TOL_ERR = 0.01
TOL_CHI2 = 1e-3
TOL_DENSE = 1e-8
REF = TEST_DATA / "pint_gls"


def _toy(n=120, seed=3):
    """A small pulsar-like problem: 2 backends, 20 epochs of 3 TOAs, red + DM noise."""
    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm, build_noise_model

    rng = np.random.default_rng(seed)
    day = 86400.0
    t = np.repeat(np.sort(rng.uniform(0, 2000, n // 3)), 3) * day + np.tile([0.0, 0.3, 0.6], n // 3)
    flags = tuple({"f": "A" if i % 2 else "B"} for i in range(n))
    freq = np.tile([800.0, 1400.0, 2000.0], n // 3)
    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "f", "A", 1.3, "t"), WhiteTerm("T2EQUAD", "f", "B", 0.5, "t"),
                            WhiteTerm("ECORR", "f", "A", 0.8, "t"), WhiteTerm("ECORR", "f", "B", 0.4, "t")),
                     red=PowerLaw(-13.5, 4.0, 8), dm=PowerLaw(-13.0, 2.5, 6))
    nm = build_noise_model(spec, t_s=t, sigma_s=np.full(n, 1e-6), flags=flags, freq_mhz=freq)
    tt = (t - t.mean()) / (t.max() - t.min())
    M = np.stack([np.ones(n), tt, tt**2, np.sin(2 * np.pi * t / (365.25 * day)), (1400 / freq) ** 2], axis=1)
    M = M * np.array([1.0, 1e-3, 1e-4, 1e-6, 1e-5])
    return nm, M, rng


def _factor(nm, M):
    from jaxtiming.fit import gls_factor

    ep, J = nm.ecorr()
    F, phi = nm.basis()
    return gls_factor(jnp.asarray(M), jnp.asarray(nm.sigma_s()), jnp.asarray(ep), jnp.asarray(J),
                      jnp.asarray(F), jnp.asarray(phi))


def test_gls_equals_dense_solve():
    from jaxtiming.fit import gls_apply, gls_cinv, gls_formal_errors

    nm, M, rng = _toy()
    C = nm.covariance()
    r = rng.multivariate_normal(np.zeros(len(C)), C)
    Ci = np.linalg.inv(C)
    cov = np.linalg.inv(M.T @ Ci @ M)
    dp_ref = cov @ M.T @ Ci @ r
    post = r - M @ dp_ref
    fac = _factor(nm, M)
    dp, post_j, chi2 = gls_apply(fac, jnp.asarray(r))
    assert np.allclose(np.asarray(gls_cinv(fac, r)), Ci @ r, rtol=TOL_DENSE, atol=0)
    from jaxtiming.fit import gls_cinv_host

    assert np.allclose(gls_cinv_host(fac, r), Ci @ r, rtol=TOL_DENSE, atol=0)
    assert np.allclose(np.asarray(fac.cov), cov, rtol=TOL_DENSE, atol=TOL_DENSE * np.abs(cov).max())
    assert np.all(np.abs(np.asarray(dp) - dp_ref) < TOL_DENSE * np.sqrt(np.diag(cov)))
    assert abs(float(chi2) / (post @ Ci @ post) - 1) < TOL_DENSE
    assert np.allclose(np.asarray(gls_formal_errors(fac)), np.sqrt(np.diag(cov)), rtol=TOL_DENSE)


def test_gls_batch_equals_loop_and_jit_equals_eager():
    from jaxtiming.fit import gls_apply

    nm, M, rng = _toy()
    fac = _factor(nm, M)
    R = rng.normal(size=(5, len(M))) * 1e-6
    dpb, postb, chib = gls_apply(fac, jnp.asarray(R))
    for i in range(5):
        dp, post, chi = gls_apply(fac, jnp.asarray(R[i]))
        assert np.allclose(np.asarray(dpb[i]), np.asarray(dp), rtol=1e-12, atol=0)
        assert abs(float(chib[i]) / float(chi) - 1) < 1e-12
    dpj, _, _ = jax.jit(gls_apply)(fac, jnp.asarray(R))
    assert np.allclose(np.asarray(dpj), np.asarray(dpb), rtol=1e-12, atol=0)


def test_fit_covariance_is_p_c_pt():
    """The exact prediction Cov(Δp) = P C Pᵀ from the structured pieces equals the dense product,
    for the GLS map and for a WLS map (any fixed linear fit)."""
    from jaxtiming.fit import fit_covariance, wls_factor

    nm, M, _ = _toy()
    C = nm.covariance()
    for P in (np.asarray(_factor(nm, M).P), np.asarray(wls_factor(jnp.asarray(M), jnp.asarray(nm.sigma_s())).P)):
        got = fit_covariance(P, white_var=nm.sigma_s() ** 2, ecorr=nm.ecorr(), bases=[nm.basis()])
        ref = P @ C @ P.T
        assert np.allclose(np.asarray(got), ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    # for the GLS map with C_true = C, P C Pᵀ is the formal covariance (MᵀC⁻¹M)⁻¹
    fac = _factor(nm, M)
    got = fit_covariance(fac.P, white_var=nm.sigma_s() ** 2, ecorr=nm.ecorr(), bases=[nm.basis()])
    assert np.allclose(np.asarray(got), np.asarray(fac.cov), rtol=1e-8, atol=1e-8 * np.abs(fac.cov).max())


def test_non_positive_definite_covariance_is_an_error():
    from dataclasses import replace

    from jaxtiming.errors import NoiseError
    from jaxtiming.fit import gls_fit

    nm, M, _ = _toy()

    class _Psr:                                  # the attributes gls_fit reads
        name = "J0000+0000"
        fit_names = ("Offset",)
        params = {"Offset": 0.0}
        toas = np.zeros(len(M))

        def residuals(self):
            return np.zeros(len(M))

        def design_matrix(self, fit):
            return M[:, :1]

    bad = replace(nm, phi_s2=-nm.phi_s2)
    with pytest.raises(NoiseError, match=r"J0000\+0000: noise covariance is not positive definite"):
        gls_fit(_Psr(), bad)


#: the DM-GP test inputs of tools/make_pint_gls_reference.py (CASES), not a noise estimate
DMGP = {"B1937+21_dmgp": (-13.5, 2.5, 30)}


def _pint_case(case, shared_data):
    from jaxtiming.noise import PowerLaw, noise_from_nanograv, noise_model_for

    psr = case.split("_")[0]
    d = shared_data / "NANOGrav_9yv1"
    p = _load_nanograv(psr, str(shared_data))
    ref = dict(np.load(REF / f"{case}.npz"))
    assert np.array_equal(ref["toa_index"], np.arange(len(p.toas)))     # same TOA order
    spec = noise_from_nanograv(d / f"{psr}_noise.txt")
    if case in DMGP:
        spec = spec.replace(dm=PowerLaw(*DMGP[case]))
    return p, noise_model_for(p, spec), ref


@functools.lru_cache(maxsize=2)
def _load_nanograv(psr, data):
    """Each pulsar read and barycentred once per test session (the Pulsar is immutable)."""
    from jaxtiming.pulsar import load_pulsar

    d = pathlib.Path(data) / "NANOGrav_9yv1"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_pulsar(d / f"{psr}_NANOGrav_9yv1.gls.par", d / f"{psr}_NANOGrav_9yv1.tim",
                           clock_dir=pathlib.Path(data) / "clock", ephem="DE421", noise=False)


def _compare(res, ref, dp_ours, label):
    names = [str(x) for x in ref["names"]]
    idx = {k: i for i, k in enumerate(res.names)}
    assert sorted(names) == sorted(k for k in res.names if k != "Offset")
    j = np.array([idx[k] for k in names])
    dz = (np.asarray(dp_ours)[j] - ref["dp"]) / ref["err"]
    de = res.formal_error[j] / ref["err"] - 1
    w = np.argsort(-np.abs(dz))[:3]
    print(f"\n{label}: max |Δp − PINT|/σ = {np.abs(dz).max():.4f} ({', '.join(names[i] for i in w)}); "
          f"max |σ/σ_PINT − 1| = {np.abs(de).max():.1e}")
    return dz, de


@pytest.mark.parametrize("psr", ["B1855+09", "B1937+21", "B1937+21_dmgp"])
def test_gls_matches_pint(psr, shared_data):
    """Noise model = PINT's (σ, ECORR epochs and weights, red-noise weights), then the GLS step
    on PINT's own pre-fit residuals (isolates the GLS algebra and our design matrix) and, for
    B1937+21, on ours (end to end; our residuals agree with PINT's to 0.2 ns there).

    Measured: B1937+21 Δp within 1e-5 σ (PINT residuals) / 0.001 σ (ours), errors 1e-7, χ² 1e-6.
    B1855+09: Δp within 0.0073 σ and errors within 1.7e-4, all in the DMX values; the cause is
    the design matrix, not the GLS: our autodiff JUMP and FD columns carry the factor
    1 + 5.4e-5 (B1855+09's orbital v/c = 2π a₁/P_b: shifting an arrival time moves the binary
    delay), PINT's analytic columns do not (its JUMP column is exactly ±1).  A dense Cholesky
    GLS with PINT's design matrix (checked outside the suite) matches PINT to 2e-5 in the errors.
    """
    from jaxtiming.fit import gls_apply, gls_fit

    p, nm, ref = _pint_case(psr, shared_data)
    assert np.allclose(nm.sigma_s(), ref["sigma_s"], rtol=1e-12, atol=0)
    ep, J = nm.ecorr()
    assert np.array_equal(ep, ref["ecorr_epoch"])                       # PINT's ECORR groups
    assert np.allclose(J, ref["ecorr_weight_s2"], rtol=1e-12, atol=0)
    assert np.allclose(nm.basis(("red",))[1], ref["rn_weight_s2"], rtol=1e-10, atol=0)
    if "dm_weight_s2" in ref:
        # PINT's PLDMNoise: same power law, basis scaled by (1400 MHz / ν_bary)²; ν_bary agrees
        # with PINT's to the Doppler factor's precision (~1e-9 relative here)
        assert np.allclose(nm.basis(("dm",))[1], ref["dm_weight_s2"], rtol=1e-10, atol=0)
        Fd, Fr = nm.basis(("dm",))[0], nm.basis(("red",))[0]
        assert np.allclose(np.sum(Fd * Fr, axis=1) / np.sum(Fr * Fr, axis=1), ref["dm_scale"], rtol=1e-8, atol=0)
    res = gls_fit(p, nm)
    dp_pr, _, chi2_pr = gls_apply(res.factor, jnp.asarray(ref["prefit_resid_s"]))
    dz, de = _compare(res, ref, dp_pr, f"{psr} (PINT residuals)")
    print(f"  χ²: ours {float(chi2_pr):.4f}, PINT {float(ref['chi2']):.4f}")
    assert np.abs(dz).max() < TOL_DP_SIGMA
    assert np.abs(de).max() < TOL_ERR
    assert abs(float(chi2_pr) / float(ref["chi2"]) - 1) < TOL_CHI2
    if psr.startswith("B1937+21"):
        dz, _ = _compare(res, ref, res.offsets, f"{psr} (our residuals)")
        assert np.abs(dz).max() < TOL_DP_SIGMA
        assert abs(res.chi2 / float(ref["chi2"]) - 1) < TOL_CHI2


# measured: max |Δp − PINT| = 0.0001 σ (FD3, DMX), errors within 3.1e-5, χ² within 4.4e-6 (was 0.016 σ
# before the DD delay-order fix: the JUMPs and FD entered the binary's time)
def test_gls_matches_pint_own_residuals_b1855(shared_data):
    from jaxtiming.fit import gls_fit

    p, nm, ref = _pint_case("B1855+09", shared_data)
    res = gls_fit(p, nm)
    dz, de = _compare(res, ref, res.offsets, "B1855+09 (our residuals)")
    print(f"  χ²: ours {res.chi2:.4f}, PINT {float(ref['chi2']):.4f}")
    assert abs(res.chi2 / float(ref["chi2"]) - 1) < TOL_CHI2
    assert np.abs(de).max() < TOL_ERR
    assert np.abs(dz).max() < TOL_DP_SIGMA


@pytest.mark.parametrize("drop", ["gp", "ecorr", "both"])
def test_gls_without_gp_or_ecorr_equals_dense(drop):
    """The k = 0 (no Fourier GP) and n_epoch = 0 (no ECORR) branches; with neither, GLS = WLS."""
    from dataclasses import replace

    from jaxtiming.fit import gls_apply, wls_apply, wls_factor

    nm, M, rng = _toy()
    if drop in ("gp", "both"):
        nm = replace(nm, F=nm.F[:, :0], phi_s2=nm.phi_s2[:0], blocks=())
    if drop in ("ecorr", "both"):
        nm = replace(nm, ecorr_epoch=np.full(nm.ntoa, -1), ecorr_s=np.zeros(0))
    C = nm.covariance()
    r = rng.normal(size=len(C)) * 1e-6
    Ci = np.linalg.inv(C)
    cov = np.linalg.inv(M.T @ Ci @ M)
    dp_ref = cov @ M.T @ Ci @ r
    fac = _factor(nm, M)
    dp, post, chi2 = gls_apply(fac, jnp.asarray(r))
    assert np.all(np.abs(np.asarray(dp) - dp_ref) < TOL_DENSE * np.sqrt(np.diag(cov)))
    assert abs(float(chi2) / (np.asarray(post) @ Ci @ np.asarray(post)) - 1) < TOL_DENSE
    if drop == "both":
        dpw, _, chiw = wls_apply(wls_factor(jnp.asarray(M), jnp.asarray(nm.sigma_s())), jnp.asarray(r))
        assert np.all(np.abs(np.asarray(dp) - np.asarray(dpw)) < TOL_DENSE * np.sqrt(np.diag(cov)))
        assert abs(float(chi2) / float(chiw) - 1) < TOL_DENSE


def test_gls_chi2_is_differentiable_in_the_noise_parameters():
    """jax.grad of the post-fit χ² through powerlaw_prior → gls_factor → gls_apply equals a central
    finite difference (step 1e-4 in log10 A, γ: truncation error ~1e-8 relative; tolerance 1e-5)."""
    from jaxtiming.fit import gls_apply, gls_factor
    from jaxtiming.noise import powerlaw_prior, red_noise_basis

    nm, M, rng = _toy()
    r = jnp.asarray(rng.normal(size=nm.ntoa) * 2e-6)
    ep, J = nm.ecorr()
    F, f = red_noise_basis(nm.t_s - nm.t_s.mean(), 8, nm.tspan_s)

    def chi2(x):
        phi = powerlaw_prior(f, 1.0 / nm.tspan_s, x[0], x[1])
        fac = gls_factor(jnp.asarray(M), jnp.asarray(nm.sigma_s()), jnp.asarray(ep), jnp.asarray(J), F, phi)
        return gls_apply(fac, r)[2]

    x0 = jnp.array([-13.5, 4.0])
    g = np.asarray(jax.grad(chi2)(x0))
    h = 1e-4
    fd = [(float(chi2(x0.at[i].add(h))) - float(chi2(x0.at[i].add(-h)))) / (2 * h) for i in range(2)]
    assert np.allclose(g, fd, rtol=1e-5)


def test_cli_fit_gls_json_matches_pint(shared_data, capsys):
    """``jaxtiming fit --fitter gls --noise PSR_noise.txt --json`` on B1937+21: the WLS command's
    JSON layout, χ² within 0.1% of PINT 1.1.8's GLSFitter (stored reference) and every formal
    error within 1% (the tolerances of the library comparison above)."""
    from jaxtiming.cli import main

    ref = dict(np.load(REF / "B1937+21.npz"))
    d = shared_data / "NANOGrav_9yv1"
    # the par file names DE430, which is not installed: DE421 explicitly, as the PINT reference
    files = ["--par", str(d / "B1937+21_NANOGrav_9yv1.gls.par"), "--tim", str(d / "B1937+21_NANOGrav_9yv1.tim"),
             "--ephem", "DE421"]
    assert main(["fit", *files, "--fitter", "gls", "--noise", str(d / "B1937+21_noise.txt"),
                 "--clock-dir", str(shared_data / "clock"),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fitter"] == "gls" and set(out) >= {"parameters", "chi2", "dof", "chi2_reduced"}
    assert abs(out["chi2"] / float(ref["chi2"]) - 1) < 1e-3
    names = [str(n) for n in ref["names"]]
    for n, e in zip(names, ref["err"]):
        if n in out["parameters"]:
            assert abs(out["parameters"][n]["formal_error"] / float(e) - 1) < 1e-2, n
    assert main(["fit", *files, "--noise", str(d / "B1937+21_noise.txt")]) == 2
