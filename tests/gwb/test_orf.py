"""Overlap reduction functions: Hellings-Downs values, the sky integral behind them, matrices."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import optimize

import jaxtiming  # noqa: F401
from jaxtiming.gwb.orf import dipole, hd, monopole, orf_cholesky, orf_matrix, unit_vector
from jaxtiming.gwb.planewave import antenna_patterns

DEG = np.pi / 180


@pytest.mark.parametrize("zeta, value", [(30, 0.2116), (60, -0.0824), (90, -0.1449),
                                         (120, -0.0111), (150, 0.1697), (180, 0.2500)])
def test_hd_values(zeta, value):
    # gwb.md Sect. 4 quotes 4 decimals: tolerance half a unit of the last digit
    assert float(hd(np.cos(zeta * DEG))) == pytest.approx(value, abs=5e-5)


def test_hd_zero_minimum_and_limits():
    g = lambda z: float(hd(np.cos(z * DEG)))  # noqa: E731
    zero = optimize.brentq(g, 30, 70)
    assert zero == pytest.approx(49.3, abs=0.05)
    res = optimize.minimize_scalar(g, bounds=(60, 100), method="bounded", options={"xatol": 1e-6})
    assert res.x == pytest.approx(82.5, abs=0.05) and res.fun == pytest.approx(-0.1519, abs=5e-5)
    assert float(hd(1.0)) == 0.5
    d = jax.grad(hd)(1.0)                     # grad-safe at zero separation
    assert np.isfinite(float(d))
    assert float(jax.grad(hd)(0.3)) == pytest.approx(
        (float(hd(0.3 + 1e-6)) - float(hd(0.3 - 1e-6))) / 2e-6, rel=1e-6)


@pytest.mark.parametrize("zeta", [20.0, 60.0, 100.0, 160.0])
def test_hd_is_the_sky_average_of_the_planewave_responses(zeta):
    """Gamma(zeta) = (3/2) <F+_a F+_b + Fx_a Fx_b>_sky with the generator's own F (Tempo2
    normalisation, <F+^2 + Fx^2> = 1/3): ties ``hd`` to ``planewave.antenna_patterns``.
    Deterministic product Gauss-Legendre (cos theta) x trapezoid (phi) rule; the integrand has
    a 1/(1 + cos mu) removable singularity, so 1e-4 is the quadrature tolerance."""
    xg, wg = np.polynomial.legendre.leggauss(400)
    phi = np.linspace(0, 2 * np.pi, 800, endpoint=False)
    ct, ph = np.meshgrid(xg, phi, indexing="ij")
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([np.sin(zeta * DEG), 0.0, np.cos(zeta * DEG)])
    fpa, fxa, _ = antenna_patterns(ct, ph, a)
    fpb, fxb, _ = antenna_patterns(ct, ph, b)
    avg = np.sum(wg[:, None] * np.asarray(fpa * fpb + fxa * fxb)) / (2 * len(phi))
    assert 1.5 * avg == pytest.approx(float(hd(np.cos(zeta * DEG))), abs=1e-4)


def _dirs(n, seed=3):
    v = np.random.default_rng(seed).standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_orf_matrices():
    d = _dirs(8)
    cz = np.clip(d @ d.T, -1, 1)
    g = np.asarray(orf_matrix(d))
    np.testing.assert_allclose(np.diag(g), 1.0)
    off = ~np.eye(8, dtype=bool)
    np.testing.assert_allclose(g[off], np.asarray(hd(cz))[off], rtol=1e-14)
    np.testing.assert_allclose(g, g.T)
    assert np.linalg.eigvalsh(g).min() > 0
    np.testing.assert_allclose(np.diag(np.asarray(orf_matrix(d, pulsar_term=False))), 0.5)
    np.testing.assert_allclose(orf_matrix(d, "none"), np.eye(8))
    np.testing.assert_allclose(orf_matrix(d, "monopole"), np.ones((8, 8)))
    np.testing.assert_allclose(np.asarray(orf_matrix(d, "dipole"))[off], cz[off], rtol=1e-14)
    for kind in ("hd", "monopole", "dipole", "none"):
        for pt in (True, False):
            L = np.asarray(orf_cholesky(d, kind, pulsar_term=pt))
            np.testing.assert_allclose(L @ L.T, np.asarray(orf_matrix(d, kind, pulsar_term=pt)),
                                       atol=1e-11)
    with pytest.raises(ValueError, match="known"):
        orf_matrix(d, "quadrupole")
    assert jax.jit(orf_matrix, static_argnums=1)(jnp.asarray(d), "hd").shape == (8, 8)
    np.testing.assert_allclose(monopole(cz), 1.0)
    np.testing.assert_allclose(dipole(cz), cz)


def test_unit_vector():
    v = np.asarray(unit_vector(np.array([0.0, np.pi / 2]), np.array([0.0, np.pi / 4])))
    np.testing.assert_allclose(v, [[1, 0, 0], [0, np.sqrt(0.5), np.sqrt(0.5)]], atol=1e-15)
