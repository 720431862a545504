"""impact --feather: the ratios of the three fits against a dense reference written here (numpy and
scipy.linalg, full N × N covariances from the noise dictionary and the ng15 power law; no jaxtiming
code in the reference), for three pulsars of each shared Feather release: the two smallest of each,
and one with red noise (NANOGrav J2234+0611, the smallest of its seven with red noise; EPTA
J1455-3330, red noise in the EPTA spelling ``rn`` with its own mode count and no DM noise).

Conditioning.  The fits' correlation-scaled normal matrices MᵀC⁻¹M reach κ = 3.6e10 (J0605+3757,
a DD orbit of small eccentricity: the whitened design's smallest singular vector is (T0 + OM)/√2,
the two nearly degenerate), so inverting them costs
~κ ε = 8e-6 (ε = 2.2e-16) of relative round-off — a reference that did so differed from jaxtiming
by 1.7e-6 in the WLS fit (T0).  The reference here never forms MᵀC⁻¹M: it whitens M with the
Cholesky factor of C and takes the SVD of the result, whose round-off is ~√κ ε (4e-11 at κ =
3.6e10).  :func:`test_reference_against_long_double` checks this on J0605+3757 against the
normal equations solved in 80-bit long double (ε = 1.1e-19).  What stays between jaxtiming and
the reference is jaxtiming's own round-off: its WLS is an SVD (≤ 2e-11 here), its GLS and GLS+GWB
invert the normal matrix (eigh of MᵀC⁻¹M in correlation form, first-order bound κ ε; measured
4.7e-7 and 1.9e-7 at J0605+3757, κ = 1.4e10 and 1.3e10; ≤ 4.2e-8 for the five others)."""

import math
import os
import pathlib

import numpy as np
import pytest
import scipy.linalg

from jaxtiming.impact.predict import FITS, predict_array
from jaxtiming.impact.run import ImpactConfig, run_impact
from jaxtiming.release.feather_members import feather_member

DATA = pathlib.Path(os.environ.get("JAXTIMING_SHARED", "/work/shared")) / "data"
NG15 = DATA / "NANOGrav_15yv1_feather"
EPTA = DATA / "EPTA_DR2_feather"
FILES = [NG15 / f"v1p1_de440_pint_bipm2019-{p}.feather" for p in ("J0605+3757", "J0557+1551")]
FILES += [EPTA / f"{p}.feather" for p in ("J1801-1417", "J1910+1256")]
FILES += [NG15 / "v1p1_de440_pint_bipm2019-J2234+0611.feather", EPTA / "J1455-3330.feather"]
pytestmark = pytest.mark.skipif(not all(f.exists() for f in FILES), reason="shared Feather files not present")

A, GAMMA, FYR = 2.4e-15, 13.0 / 3.0, 1.0 / (365.25 * 86400.0)
BAND = (1e-9, 1e-7)
#: largest |z| of a Monte-Carlo comparison in the run test: a normal z exceeds 5 with probability
#: 5.7e-7, so ~1e-4 over its ~200 comparisons; with 200 realisations the standard error is itself
#: estimated (from the sample kurtosis) and the tails are somewhat heavier, and the seed is fixed
#: (measured: 3.0)
Z_MC = 5.0
#: the issue's bound on jaxtiming's ratios against the dense reference (module notes: the
#: reference's own round-off is ≲ 1e-9, jaxtiming's measured ≤ 4.7e-7)
RTOL = 1e-6
#: the float64 SVD reference against the long-double normal equations on J0605+3757: the latter's
#: first-order round-off κ ε_ld = 3.6e10 · 1.1e-19 = 4e-9, the former's √κ ε = 4e-11; 1e-8
#: bounds their sum (measured 7.6e-10, the GLS fit)
LD_RTOL = 1e-8


def _powerlaw(f, log10_a, gamma):
    """One-sided residual PSD [s²/Hz] of a power law of strain amplitude 10^log10_a."""
    return (10.0**log10_a) ** 2 / (12 * math.pi**2) * FYR ** (gamma - 3) * f ** (-gamma)


def _dense_noise(fp):
    """C_n (N, N) from the noise dictionary: enterprise's white terms (σ² = efac²(σ² + t2equad²)),
    ECORR blocks (1 s epochs per backend, ≥ 2 TOAs), DM and red power laws in k/T (k ≤ n)."""
    nd, name = fp.noisedict, fp.name
    t, nu, be = fp.toas_s, fp.freqs_mhz, fp.backend_flags
    var = fp.toaerrs_s**2
    C = np.zeros((len(t), len(t)))
    for b in np.unique(be):
        sel = be == b
        efac = nd.get(f"{name}_{b}_efac", 1.0)
        eq = 10.0 ** (2 * nd[f"{name}_{b}_log10_t2equad"]) if f"{name}_{b}_log10_t2equad" in nd else 0.0
        var[sel] = efac**2 * (var[sel] + eq)
        key = f"{name}_{b}_log10_ecorr"
        if key in nd:
            idx = np.flatnonzero(sel)
            idx = idx[np.argsort(t[idx], kind="stable")]
            groups, cur = [], [idx[0]]
            for i in idx[1:]:
                if t[i] - t[cur[0]] < 1.0:
                    cur.append(i)
                else:
                    groups.append(cur)
                    cur = [i]
            groups.append(cur)
            for g in groups:
                if len(g) >= 2:
                    C[np.ix_(g, g)] += 10.0 ** (2 * nd[key])
    C[np.diag_indices_from(C)] += var
    T = t.max() - t.min()
    for pre, comp, chrom in (("red_noise", "red_components", 0.0), ("rn", "red_components", 0.0),
                             ("dm_gp", "dm_gp_components", 2.0)):
        ka = f"{name}_{pre}_log10_A"
        if ka not in nd:
            continue
        n = nd.get(f"{name}_{comp}") or 30
        f = np.arange(1, n + 1) / T
        phi = _powerlaw(f, nd[ka], nd[f"{name}_{pre}_gamma"]) / T
        # Σ_k φ_k cos 2πf_k(t − t') = Σ_k φ_k (cos·cos + sin·sin): the same N × N matrix, without
        # an (n, N, N) array; phases from the first TOA
        s = (1400.0 / nu) ** chrom
        ph = 2 * math.pi * np.outer(t - t.min(), f)
        Fc, Fs = s[:, None] * np.cos(ph), s[:, None] * np.sin(ph)
        C += (Fc * phi) @ Fc.T + (Fs * phi) @ Fs.T
    return C, var


def _dense_gwb(t):
    """C_gw (N, N) of the ng15 power law over the band, pulsar term on (auto-correlation 1): Gauss–Legendre
    on 40 geometric panels × 16 nodes of ∫ S(f) cos 2πf(t − t') df (for each pulsar here within 3.1e-15
    of its largest element of the same on 320 × 64)."""
    edges = np.geomspace(*BAND, 41)
    x, w = np.polynomial.legendre.leggauss(16)
    f = (0.5 * (edges[1:] - edges[:-1])[:, None] * x + 0.5 * (edges[1:] + edges[:-1])[:, None]).ravel()
    wf = (0.5 * (edges[1:] - edges[:-1])[:, None] * w).ravel() * _powerlaw(f, math.log10(A), GAMMA)
    tc = t - t.mean()
    c, s = np.cos(2 * math.pi * np.outer(tc, f)), np.sin(2 * math.pi * np.outer(tc, f))
    # the background's mean over the TOAs is no timing signal (every fit has an offset): demeaned,
    # as jaxtiming's basis is; it changes only the Offset row (P·1 = e_Offset), by ~2e-3 here
    c, s = c - c.mean(axis=0), s - s.mean(axis=0)
    return (c * wf) @ c.T + (s * wf) @ s.T


def _dense(fp):
    """(M column-normalised, σ² of the WLS fit, C_n, C_n + C_gw)."""
    Cn, var = _dense_noise(fp)
    return fp.Mmat / np.linalg.norm(fp.Mmat, axis=0), var, Cn, Cn + _dense_gwb(fp.toas_s)


def _reference(M, var, Cn, Ct):
    """({fit: ratio (k,)}, {fit: κ}).  Each fit as the least-squares problem it is, without normal
    equations: A = L⁻¹M (C = LLᵀ; L = diag σ for the WLS fit), columns normalised, A = U S Vᵀ,
    cov = V S⁻² Vᵀ, P = V S⁻¹ Uᵀ L⁻¹, the truth P C_t Pᵀ.  κ = (S_max/S_min)², the condition number
    of the correlation-scaled normal matrix (module notes)."""
    out, kappa = {}, {}
    for fit, C in (("wls", None), ("gls", Cn), ("gls_gwb", Ct)):
        L = np.diag(np.sqrt(var)) if C is None else scipy.linalg.cholesky(C, lower=True)
        A = scipy.linalg.solve_triangular(L, M, lower=True)
        a = np.linalg.norm(A, axis=0)
        U, S, Vt = np.linalg.svd(A / a, full_matrices=False)
        kappa[fit] = float((S[0] / S[-1]) ** 2)
        VS = Vt.T / S
        P = VS @ scipy.linalg.solve_triangular(L, U, lower=True, trans="T").T / a[:, None]     # (k, N)
        true = np.einsum("ij,ij->i", P @ Ct, P)
        out[fit] = np.sqrt(true / (np.sum(VS**2, axis=1) / a**2))
    return out, kappa


def _reference_long_double(M, var, Cn, Ct):
    """{fit: ratio (k,)} from the normal equations, every step in numpy's long double: Cholesky
    C = LLᵀ, A = L⁻¹M, cov = (AᵀA)⁻¹ (Cholesky again), Pᵀ = L⁻ᵀ A cov, the truth P C_t Pᵀ."""
    ld = np.longdouble

    def chol(C):
        C, L = np.array(C, dtype=ld), np.zeros(np.shape(C), dtype=ld)
        for j in range(len(C)):
            L[j:, j] = C[j:, j] / np.sqrt(C[j, j])
            C[j + 1:, j + 1:] -= np.outer(L[j + 1:, j], L[j + 1:, j])
        return L

    def lower_solve(L, B):                       # L X = B
        X = np.zeros(B.shape, dtype=ld)
        for i in range(len(L)):
            X[i] = (B[i] - L[i, :i] @ X[:i]) / L[i, i]
        return X

    def upper_solve(L, B):                       # Lᵀ X = B
        X = np.zeros(B.shape, dtype=ld)
        for i in range(len(L) - 1, -1, -1):
            X[i] = (B[i] - L[i + 1:, i] @ X[i + 1:]) / L[i, i]
        return X

    M, Ctl = np.asarray(M, dtype=ld), np.asarray(Ct, dtype=ld)
    out = {}
    for fit, C in (("wls", None), ("gls", Cn), ("gls_gwb", Ct)):
        L = np.diag(np.sqrt(np.asarray(var, dtype=ld))) if C is None else chol(C)
        A = lower_solve(L, M)
        G = chol(A.T @ A)
        cov = upper_solve(G, lower_solve(G, np.eye(len(G), dtype=ld)))
        Pt = upper_solve(L, A @ cov)
        out[fit] = np.sqrt(np.einsum("ik,ik->k", Pt, Ctl @ Pt) / np.diag(cov))
    return out


@pytest.mark.parametrize("path", FILES, ids=[f.stem.split("-", 1)[-1] if "v1p1" in f.stem else f.stem for f in FILES])
def test_ratios_equal_dense_reference(path):
    m = feather_member(path)
    (imp,), _ = predict_array([m], spectrum="ng15", amplitude=A, band=BAND, n_bins=100)
    ref, kappa = _reference(*_dense(m.fp))
    for fit in FITS:
        np.testing.assert_allclose(imp.ratio(fit), ref[fit], rtol=RTOL, atol=0, err_msg=f"{fit}, κ = {kappa[fit]:.2g}")
    # the published error is the GLS formal error: understated = ratio_gls; no published values
    np.testing.assert_array_equal(imp.published_error, imp.formal_error["gls"])
    assert np.isnan(imp.published_value).all()


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason="numpy's long double is no wider than double here")
def test_reference_against_long_double():
    """The reference's method on the worst-conditioned pulsar: the float64 SVD against the normal
    equations in long double, from the same dense matrices (LD_RTOL).  Also the fits' κ that the
    module notes quote, and GLS + GWB's ratio of 1 (the fit's covariance is the truth's)."""
    dense = _dense(feather_member(FILES[0]).fp)
    ref, kappa = _reference(*dense)
    ld = _reference_long_double(*dense)
    for fit in FITS:
        np.testing.assert_allclose(ref[fit], ld[fit].astype(np.float64), rtol=LD_RTOL, atol=0, err_msg=fit)
    assert 1e10 < min(kappa.values()) and max(kappa.values()) < 1e11, kappa
    np.testing.assert_allclose(ld["gls_gwb"].astype(np.float64), 1.0, rtol=LD_RTOL, atol=0)


def test_run_impact_feather(tmp_path):
    cfg = ImpactConfig(feather=[str(FILES[0]), str(FILES[2])], realisations=200, n_bins=25)
    s = run_impact(cfg, tmp_path / "out", log=lambda m: None)
    f0 = s["pulsars"]["J0605+3757"]["F0"]
    assert f0["column"] == [lab.label for lab in feather_member(FILES[0]).labels].index("F0")
    assert {"ratio_wls", "ratio_gls", "ratio_gls_gwb"} <= set(f0)
    # the Monte Carlo runs on the files' own maps: every checked row of both pulsars, three fits and
    # three amplitudes, within Z_MC of the prediction
    mc = s["monte_carlo"]
    n_rows = sum(1 for p in s["pulsars"].values() for r in p.values())
    assert mc["comparisons"] == 3 * 3 * n_rows and mc["max_abs_z"] < Z_MC
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "no parameter values and no uncertainties" in readme and "Monte-Carlo check (200 realisations" in readme
    assert (tmp_path / "out" / "mc_vs_prediction.png").stat().st_size > 0
    assert (tmp_path / "out" / "parameters.csv").read_text().splitlines()[0].endswith("column")
    assert s["feather"]["counts"]["offset"] == 2


def test_config_needs_one_source():
    from jaxtiming.errors import JaxtimingError

    with pytest.raises(JaxtimingError, match="one of array"):
        ImpactConfig()
    with pytest.raises(JaxtimingError, match="one of array"):
        ImpactConfig(array="x", feather="y")
