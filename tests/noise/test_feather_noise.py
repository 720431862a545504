"""Feather noise dictionaries onto jaxtiming's noise model (jaxtiming issue 28), checked against
computations written here in numpy from the noise dictionary alone: white σ, ECORR epochs, the
chromatic basis, and one GLS formal-error computation against a dense N×N GLS."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from conftest import DATA  # noqa: E402
from jaxtiming.errors import ParseError  # noqa: E402
from jaxtiming.io.feather import FeatherPulsar, read_feather  # noqa: E402
from jaxtiming.noise import NoiseWarning  # noqa: E402
from jaxtiming.noise.feather import feather_noise_model, gls_inputs, noise_from_feather  # noqa: E402

NG = DATA / "NANOGrav_15yv1_feather" / "v1p1_de440_pint_bipm2019-{}.feather"
EPTA = DATA / "EPTA_DR2_feather" / "{}.feather"


def _read(tmpl, name):
    path = tmpl.parent / tmpl.name.format(name)
    if not path.is_file():
        pytest.skip(f"shared data not found at {path}")
    return read_feather(path)


def numpy_white_sigma(fp):
    """efac·√(σ² + 10^(2·log10_t2equad)) per TOA from the dictionary's keys (efac 1, equad 0 where absent)."""
    nd = fp.noisedict
    sig = fp.toaerrs_s.copy()
    for be in set(fp.backend_flags.tolist()):
        m = fp.backend_flags == be
        efac = nd.get(f"{fp.name}_{be}_efac", 1.0)
        q = 10.0 ** nd[f"{fp.name}_{be}_log10_t2equad"] if f"{fp.name}_{be}_log10_t2equad" in nd else 0.0
        sig[m] = efac * np.sqrt(fp.toaerrs_s[m] ** 2 + q**2)
    return sig


def numpy_ecorr_epochs(fp):
    """Plain grouping: per backend with a log10_ecorr key, TOAs in time order; a TOA less than 1 s
    after its epoch's first TOA joins it; epochs of ≥ 2 TOAs count.  Returns {backend: [index arrays]}."""
    out = {}
    for be in sorted(set(fp.backend_flags.tolist())):
        if f"{fp.name}_{be}_log10_ecorr" not in fp.noisedict:
            continue
        idx = np.flatnonzero(fp.backend_flags == be)
        idx = idx[np.argsort(fp.toas_s[idx], kind="stable")]
        groups, cur = [], [idx[0]]
        for i in idx[1:]:
            if fp.toas_s[i] - fp.toas_s[cur[0]] < 1.0:
                cur.append(i)
            else:
                groups.append(cur)
                cur = [i]
        groups.append(cur)
        out[be] = [np.array(g) for g in groups if len(g) >= 2]
    return out


@pytest.mark.parametrize("tmpl,name", [(NG, "B1855+09"), (EPTA, "J1713+0747")])
def test_white_sigma_and_ecorr_epochs_match_numpy(tmpl, name):
    fp = _read(tmpl, name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoiseWarning)
        nm = feather_noise_model(fp)
    np.testing.assert_allclose(nm.sigma_s(), numpy_white_sigma(fp), rtol=1e-14, atol=0)
    groups = numpy_ecorr_epochs(fp)
    ep, J = nm.ecorr()
    assert len(J) == sum(len(g) for g in groups.values())
    for be, gs in groups.items():
        w = 10.0 ** (2 * fp.noisedict[f"{fp.name}_{be}_log10_ecorr"])
        for g in gs:
            assert len(set(ep[g].tolist())) == 1 and ep[g[0]] >= 0 and J[ep[g[0]]] == pytest.approx(w, rel=1e-14)
    grouped = np.concatenate([np.concatenate(g) for g in groups.values()]) if groups else np.zeros(0, int)
    assert np.all(ep[np.setdiff1d(np.arange(fp.ntoa), grouped)] == -1)
    if name == "B1855+09":
        assert len(J) == 360                                     # as counted when the reader was written


def test_red_noise_modes_and_prior():
    fp = _read(NG, "B1855+09")
    with pytest.warns(NoiseWarning) as rec:             # its red_noise_gamma is −3.684 (module docstring)
        nm = feather_noise_model(fp)
    (msg,) = [str(w.message) for w in rec]
    assert "B1855+09_red_noise_gamma = -3.684" in msg and "rises with frequency" in msg
    F, phi = nm.basis(("red",))
    T = fp.toas_s.max() - fp.toas_s.min()
    assert F.shape == (fp.ntoa, 60)                              # 30 modes at k/T (no *_components key)
    A, g = 10.0 ** fp.noisedict["B1855+09_red_noise_log10_A"], fp.noisedict["B1855+09_red_noise_gamma"]
    f = np.arange(1, 31) / T
    fyr = 1 / (365.25 * 86400)
    np.testing.assert_allclose(phi[::2], A**2 / (12 * np.pi**2) * fyr ** (g - 3) * f ** (-g) / T, rtol=1e-12)
    np.testing.assert_allclose(F[:, 0], np.sin(2 * np.pi * fp.toas_s / T), atol=1e-9)


def test_epta_terms_components_and_one_warning():
    fp = _read(EPTA, "J1713+0747")
    with pytest.warns(NoiseWarning) as rec:
        spec = noise_from_feather(fp)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert msg.count("exponential dip") == 3 and "J1713+0747_expd-1.0_57490_57530_t0" in msg
    assert spec.red.nmodes == 73 and spec.dm.nmodes == 72 and spec.chrom is None
    assert spec.red.log10_A == fp.noisedict["J1713+0747_rn_log10_A"]
    assert spec.red.gamma == fp.noisedict["J1713+0747_rn_gamma"]
    assert sorted({w.kind for w in spec.white}) == ["T2EFAC", "T2EQUAD"]


def test_epta_chromatic_basis_is_nu_minus_4():
    fp = _read(EPTA, "J0613-0200")
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoiseWarning)                 # every key of this file is modelled
        spec = noise_from_feather(fp)
    assert spec.chrom.nmodes == 57 and spec.chrom.index == 4.0 and spec.dm.nmodes == 90 and spec.red is None
    nm = feather_noise_model(fp, spec)
    Fc, _ = nm.basis(("chrom",))
    Fd, _ = nm.basis(("dm",))
    T = fp.toas_s.max() - fp.toas_s.min()
    nu = fp.freqs_mhz
    np.testing.assert_allclose(Fc[:, 0], np.sin(2 * np.pi * fp.toas_s / T) * (1400.0 / nu) ** 4, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Fd[:, 0], np.sin(2 * np.pi * fp.toas_s / T) * (1400.0 / nu) ** 2, rtol=0, atol=1e-9)


def _with(fp, **nd):
    return FeatherPulsar(**{**fp.__dict__, "noisedict": {**fp.noisedict, **nd}})


def test_bad_dictionaries_are_parse_errors():
    fp = _read(NG, "J0557+1551")
    cases = {"J0557+1551_NOPE_efac": 1.0, "J0557+1551_red_noise_log10_A": -14.0,
             "J0557+1551_red_components": 2.5, "J0557+1551_Rcvr1_2_GUPPI_log10_ecorr": float("inf")}
    be = sorted(set(fp.backend_flags.tolist()))[0]
    cases[f"J0557+1551_{be}_efac"] = -1.0
    for key, v in cases.items():
        with pytest.raises(ParseError) as e:
            noise_from_feather(_with(fp, **{key: v}))
        assert str(e.value).startswith(fp.path + ": ") and key in str(e.value) and "\n" not in str(e.value)


def test_nmodes_override_and_components_none():
    fp = _read(EPTA, "J0030+0451")
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoiseWarning)
        assert noise_from_feather(fp).red.nmodes == 10
        assert noise_from_feather(fp, nmodes=7).red.nmodes == 7
        assert noise_from_feather(fp).dm is None                  # dm_gp_components: null, no dm_gp keys


def test_gls_formal_errors_match_dense_numpy():
    """One 15-year pulsar (J0557+1551: 525 TOAs, 55 columns, 50 ECORR epochs; a small one, so that the
    dense reference is quick — with J2234+0611's red noise the same check took 29 s on 2 cores):
    jaxtiming.fit.gls_factor's (MᵀC⁻¹M)⁻¹ against a dense C = N + U J Uᵀ + F Φ Fᵀ in numpy."""
    from jaxtiming.fit import gls_factor

    fp = _read(NG, "J0557+1551")
    args = gls_inputs(fp)
    fac = gls_factor(*args)
    M, sigma, ep, J, F, phi = (np.asarray(a) for a in args)
    C = np.diag(sigma**2) + (F * phi) @ F.T
    same = (ep[:, None] == ep[None, :]) & (ep[:, None] >= 0)
    C += np.where(same, J[np.maximum(ep, 0)][:, None], 0.0)
    L = np.linalg.cholesky(C)
    s = np.sqrt((M**2).sum(axis=0))
    W = np.linalg.solve(L, M / s)                                # L⁻¹ M (columns normalised)
    cov = np.linalg.inv(W.T @ W) / np.outer(s, s)
    err_ref = np.sqrt(np.diag(cov))
    err = np.sqrt(np.diag(np.asarray(fac.cov)))
    np.testing.assert_allclose(err, err_ref, rtol=1e-6)
