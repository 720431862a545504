"""Kepler's equation E − e sin E = M, solved by a fixed number of Newton steps.

The solver is a pure JAX function with no data-dependent loop, so it can be jitted,
vmapped and differentiated.  Derivatives come from a ``jax.custom_jvp`` (implicit
differentiation of Kepler's equation), not from differentiating through the Newton
iterations.

Transforms: ``jit``, ``vmap``, ``jacfwd``/``jvp`` safe (reverse mode works through the
linear JVP rule as well).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["eccentric_anomaly", "N_NEWTON"]

#: Number of Newton steps.  From Danby's starting guess E0 = M + 0.85 e sign(sin M) the
#: error (against an 80-bit reference) falls below 1e-15 rad after 6 steps for e ≤ 0.9 and
#: after 7 steps for e ≤ 0.95 (measured on a 2e5-point grid of M in [−π, π]); 8 leaves a
#: margin.  Each step costs one sin/cos pair.
N_NEWTON = 8

# Danby (1987) starting guess constant: E0 = M + k e sign(sin M), k = 0.85, for which Newton's
# method converges for every M and every 0 ≤ e < 1.
_DANBY_K = 0.85


def _newton(mean_anomaly, ecc):
    """Fixed-count Newton iteration (no gradient rule of its own)."""
    E = mean_anomaly + _DANBY_K * ecc * jnp.sign(jnp.sin(mean_anomaly))
    for _ in range(N_NEWTON):
        E = E - (E - ecc * jnp.sin(E) - mean_anomaly) / (1.0 - ecc * jnp.cos(E))
    return E


@jax.custom_jvp
def _kepler(mean_anomaly, ecc):
    return _newton(mean_anomaly, ecc)


@_kepler.defjvp
def _kepler_jvp(primals, tangents):
    M, e = primals
    dM, de = tangents
    E = _kepler(M, e)
    # Implicit differentiation of E − e sin E − M = 0:
    #   dE (1 − e cos E) − sin E de − dM = 0.
    dE = (dM + jnp.sin(E) * de) / (1.0 - e * jnp.cos(E))
    return E, dE


def eccentric_anomaly(mean_anomaly, ecc):
    """Eccentric anomaly E [rad] solving Kepler's equation E − e sin E = M.

    Parameters
    ----------
    mean_anomaly : array_like
        Mean anomaly M [rad], any real value (no reduction to [0, 2π) is needed; the
        solution is continuous in M and satisfies E(M + 2π) = E(M) + 2π).
    ecc : array_like
        Eccentricity e, 0 ≤ e < 1 (broadcast against ``mean_anomaly``).

    Returns
    -------
    E : jax.Array
        Eccentric anomaly [rad], shape ``broadcast(mean_anomaly, ecc)``.

    Notes
    -----
    ``N_NEWTON`` (= 8) Newton steps E ← E − (E − e sin E − M)/(1 − e cos E) from Danby's
    start E0 = M + 0.85 e sign(sin M).  Accuracy: < 1e-15 rad for e ≤ 0.9 (see tests).
    Derivatives (custom JVP): ∂E/∂M = 1/(1 − e cos E), ∂E/∂e = sin E/(1 − e cos E).

    References
    ----------
    Danby, J. M. A. (1987), Celest. Mech. 40, 303 (starting value).

    Transforms: jit, vmap, jacfwd, grad safe.
    """
    M = jnp.asarray(mean_anomaly, dtype=jnp.result_type(float))
    e = jnp.asarray(ecc, dtype=M.dtype)
    M, e = jnp.broadcast_arrays(M, e)
    return _kepler(M, e)
