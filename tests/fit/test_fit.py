"""WLS fit: against numpy's lstsq, transform invariance, batched = single, degeneracy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxtiming  # noqa: F401
from jaxtiming.errors import DegenerateFitError
from jaxtiming.fit import check_degeneracy, formal_errors, wls_apply, wls_factor


def _problem(n=400, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(-1.0, 1.0, n))
    # columns of very different scale, as a real timing design matrix has
    M = np.stack([np.ones(n), 1e3 * t, 1e-4 * t**2, np.sin(7 * t), 1e6 * np.cos(3 * t)], axis=1)
    sigma = rng.uniform(0.5, 2.0, n) * 1e-7
    return M, sigma, rng


def test_wls_matches_numpy_lstsq():
    M, sigma, rng = _problem()
    r = rng.normal(size=M.shape[0]) * sigma
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    dp, post, chi2 = wls_apply(fac, jnp.asarray(r))
    ref, *_ = np.linalg.lstsq(M / sigma[:, None], r / sigma, rcond=None)
    # relative to each parameter's formal error: both solve the same well-conditioned problem
    err = np.sqrt(np.diag(np.linalg.inv((M / sigma[:, None]).T @ (M / sigma[:, None]))))
    assert np.max(np.abs(np.asarray(dp) - ref) / err) < 1e-8
    assert np.allclose(np.asarray(formal_errors(fac)), err, rtol=1e-9)
    assert np.isclose(float(chi2), np.sum(((r - M @ ref) / sigma) ** 2), rtol=1e-10)


def test_scaled_errors_follow_reduced_chi2():
    M, sigma, rng = _problem()
    r = rng.normal(size=M.shape[0]) * sigma * 3.0
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    _, _, chi2 = wls_apply(fac, jnp.asarray(r))
    un, sc = formal_errors(fac, chi2)
    dof = M.shape[0] - M.shape[1]
    assert np.allclose(np.asarray(sc), np.asarray(un) * np.sqrt(float(chi2) / dof), rtol=1e-12)


def test_jit_equals_eager_and_vmap_equals_loop():
    M, sigma, rng = _problem()
    R = rng.normal(size=(1000, M.shape[0])) * sigma
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    eager = [wls_apply(fac, jnp.asarray(r))[0] for r in R[:20]]
    jitted = jax.jit(wls_apply)(fac, jnp.asarray(R[:20]))[0]
    vm = jax.vmap(lambda r: wls_apply(fac, r)[0])(jnp.asarray(R))
    batched = wls_apply(fac, jnp.asarray(R))[0]
    loop = np.stack([np.asarray(wls_apply(fac, jnp.asarray(r))[0]) for r in R])
    # same operations in another order: agreement to float64 rounding of the largest term
    scale = np.max(np.abs(loop), axis=0)
    assert np.max(np.abs(np.stack(eager) - np.asarray(jitted)[:20]) / scale) < 1e-12
    assert np.max(np.abs(np.asarray(vm) - loop) / scale) < 1e-12
    assert np.max(np.abs(np.asarray(batched) - loop) / scale) < 1e-12


def test_factor_is_jittable_and_vmappable_over_errors():
    M, sigma, _ = _problem()
    f = jax.jit(lambda s: formal_errors(wls_factor(jnp.asarray(M), s)))
    e1 = f(jnp.asarray(sigma))
    e2 = jax.vmap(lambda s: formal_errors(wls_factor(jnp.asarray(M), s)))(jnp.stack([jnp.asarray(sigma)] * 3))
    assert np.allclose(np.asarray(e2), np.asarray(e1)[None], rtol=1e-12)


def test_degenerate_fit_names_the_null_direction():
    M, sigma, _ = _problem()
    bad = np.concatenate([M, 2.0 * M[:, [0]]], axis=1)
    names = ["Offset", "F0", "F1", "A", "B", "JUMP1"]
    with pytest.raises(DegenerateFitError) as e:
        check_degeneracy(bad, sigma, names)
    msg = str(e.value)
    assert "Offset" in msg and "JUMP1" in msg and "F0" not in msg


def test_near_degenerate_fit_passes():
    # two columns correlated at 1 - 1e-12 (ratio ~1e-6, like T0/OM of a circular orbit) must pass
    M, sigma, _ = _problem()
    t = np.linspace(-1, 1, M.shape[0])
    near = np.concatenate([M, (M[:, [3]] + 1e-6 * t[:, None] ** 3)], axis=1)
    ratio = check_degeneracy(near, sigma, ["a", "b", "c", "d", "e", "f"])
    assert 1e-12 < ratio < 1e-4


def test_zero_column_is_degenerate():
    M, sigma, _ = _problem()
    M = M.copy()
    M[:, 2] = 0.0
    with pytest.raises(DegenerateFitError, match="c"):
        check_degeneracy(M, sigma, ["a", "b", "c", "d", "e"])


def test_stepped_parameters_keep_their_type_and_exact_sum():
    """fit.fitter.stepped: a Python float stays a Python float (weakly typed in JAX: the next
    iteration hits the compiled program), other types are left to numpy; the values are the
    float64 sums."""
    from jaxtiming.fit.fitter import stepped

    p = {"F0": 218.8118437960826, "PX": np.float64(0.5), "DM": 15.99, "X": 1.0}
    dp = np.array([1e-13, 0.25, -1e-4])
    q = stepped(p, ("F0", "PX", "DM"), dp)
    assert type(q["F0"]) is float and type(q["DM"]) is float and type(q["PX"]) is np.float64
    assert q["F0"] == np.float64(p["F0"]) + dp[0] and q["PX"] == 0.75 and q["DM"] == np.float64(15.99) + dp[2]
    assert q["X"] is p["X"] and p["PX"] == 0.5                      # the rest untouched, the input too
    f = jax.jit(lambda d: d["F0"] * d["DM"] + d["PX"])
    f(p)
    f(q)
    assert f._cache_size() == 1                                     # the same types: one program
    f({**q, "DM": np.float64(q["DM"])})
    assert f._cache_size() == 2                                     # what a np.float64 step did
