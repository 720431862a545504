"""Noise injection: exact in distribution, reproducible, components separable.

For each component and for their sum, 4000 realisations on 40 TOAs (8 ECORR epochs of 4 TOAs
plus 8 single TOAs, three radio frequencies) are compared with the model covariance C
(:meth:`NoiseModel.covariance`, the dense formula, independent of the draw code):

* per element, z = (S_ij − C_ij) / sd with S = XᵀX/n (mean known: zero) and the exact
  Gaussian sd² = (C_ij² + C_ii C_jj)/n; all |z| < z* = Φ⁻¹(1 − α/(2m)) (Bonferroni over the m
  tested elements, family-wise α = 1e-3; at n = 4000 the Edgeworth correction at z* ≈ 4.9
  at most doubles the tail probability, so the false-alarm rate stays ≤ 2e-3).  Elements with
  sd = 0 (TOAs in no ECORR epoch) must be exactly 0.
* omnibus: in the r-dimensional range of C (eigenvectors with λ > 1e-12 λ_max), the whitened
  draws y = Λ^(-1/2) Vᵀ x should be N(0, I_r); T = n (tr S_y − log det S_y − r) is the
  likelihood-ratio statistic, asymptotically χ² with r(r+1)/2 degrees of freedom; reject above
  its 1 − 1e-3 quantile (the O(r/n) finite-sample bias of E[T] is < 0.1 of its sd here).
  The draws must have no component outside that range (≤ 1e-9 of the smallest kept sd).
"""


import jax
import numpy as np
import pytest
from scipy import stats

N_REAL = 4000
ALPHA = 1e-3


@pytest.fixture(scope="module")
def model():
    from jaxtiming.noise import NoiseSpec, PowerLaw, WhiteTerm, build_noise_model

    day = 86400.0
    t = np.concatenate([np.repeat(np.linspace(0, 1500, 8), 4) * day + np.tile([0.0, 0.2, 0.4, 0.6], 8),
                        np.linspace(100, 1600, 8) * day + 3000.0])
    n = len(t)
    flags = tuple({"f": "A" if i < 16 or i >= 32 else "B"} for i in range(n))
    freq = np.tile([800.0, 1400.0, 2000.0, 1400.0], n // 4)
    spec = NoiseSpec(white=(WhiteTerm("T2EFAC", "f", "A", 1.2, "t"), WhiteTerm("TNEQ", "f", "B", -6.3, "t"),
                            WhiteTerm("ECORR", "f", "A", 0.9, "t"), WhiteTerm("ECORR", "f", "B", 0.5, "t")),
                     red=PowerLaw(-13.3, 3.5, 5), dm=PowerLaw(-13.0, 2.5, 5), gw=PowerLaw(-14.0, 13 / 3, 3))
    sig = 0.5e-6 + 1e-6 * (np.arange(n) % 3)
    return build_noise_model(spec, t_s=t, sigma_s=sig, flags=flags, freq_mhz=freq, psr="TEST")


@pytest.fixture(scope="module")
def draws(model):
    from jaxtiming.noise import inject_noise

    out = inject_noise(jax.random.PRNGKey(20261220), model, N_REAL)
    return {k: np.asarray(v) for k, v in out.items()}


COMPONENTS = ["white", "ecorr", "red", "dm", "gw", "total"]


@pytest.mark.parametrize("comp", COMPONENTS)
def test_sample_covariance_elementwise(model, draws, comp):
    X = draws[comp]
    C = model.covariance(None if comp == "total" else [comp])
    S = X.T @ X / N_REAL
    iu = np.triu_indices(len(C))
    sd = np.sqrt((C**2 + np.outer(np.diag(C), np.diag(C))) / N_REAL)[iu]
    s, c = S[iu], C[iu]
    live = sd > 0
    assert np.all(s[~live] == 0.0)
    z = (s[live] - c[live]) / sd[live]
    zstar = stats.norm.isf(ALPHA / (2 * live.sum()))
    print(f"\n{comp}: {live.sum()} elements, max |z| = {np.abs(z).max():.2f} (z* = {zstar:.2f})")
    assert np.abs(z).max() < zstar


@pytest.mark.parametrize("comp", COMPONENTS)
def test_sample_covariance_omnibus(model, draws, comp):
    X = draws[comp]
    C = model.covariance(None if comp == "total" else [comp])
    w, V = np.linalg.eigh(C)
    keep = w > 1e-12 * w.max()
    r = int(keep.sum())
    Y = X @ V[:, keep] / np.sqrt(w[keep])
    off = X @ V[:, ~keep]
    if off.size:
        assert np.abs(off).max() <= 1e-9 * np.sqrt(w[keep].min())
    S = Y.T @ Y / N_REAL
    T = N_REAL * (np.trace(S) - np.linalg.slogdet(S)[1] - r)
    df = r * (r + 1) // 2
    crit = stats.chi2.isf(ALPHA, df)
    print(f"\n{comp}: rank {r}, T = {T:.1f}, df = {df}, reject above {crit:.1f}")
    assert T < crit


def test_draws_are_reproducible_and_separable(model):
    from jaxtiming.noise import draw_noise

    key = jax.random.PRNGKey(7)
    a = draw_noise(key, model)
    b = draw_noise(key, model)
    red_only = draw_noise(key, model, ("red",))
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k]))
    assert np.array_equal(np.asarray(red_only["red"]), np.asarray(a["red"]))
    assert np.array_equal(np.asarray(red_only["total"]), np.asarray(a["red"]))
    parts = sum(np.asarray(a[k]) for k in model.components())
    assert np.allclose(np.asarray(a["total"]), parts, rtol=0, atol=1e-20)
    c = draw_noise(jax.random.PRNGKey(8), model)
    assert not np.allclose(np.asarray(c["white"]), np.asarray(a["white"]))


def test_unknown_component_is_an_error(model):
    from dataclasses import replace

    from jaxtiming.errors import NoiseError
    from jaxtiming.noise import draw_noise

    bare = replace(model, F=model.F[:, :0], phi_s2=model.phi_s2[:0], blocks=())
    with pytest.raises(NoiseError, match="TEST: noise model has no component.*red"):
        draw_noise(jax.random.PRNGKey(0), bare, ("red",))


def test_batched_draws_equal_single_draws(model):
    """inject_noise (vmap over realisations) = draw_noise with fold_in(key, i), one by one."""
    from jaxtiming.noise import draw_noise, inject_noise

    key = jax.random.PRNGKey(11)
    batch = inject_noise(key, model, 3)
    for i in range(3):
        one = draw_noise(jax.random.fold_in(key, i), model)
        for k in one:
            assert np.allclose(np.asarray(batch[k][i]), np.asarray(one[k]), rtol=1e-13, atol=1e-22)
