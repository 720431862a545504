"""Draw noise realisations from a :class:`~jaxtiming.noise.NoiseModel`, exact in distribution.

white: σ_i z_i; ECORR: √J_e z_e shared by the TOAs of epoch e; each GP block: F (√φ ∘ z).
Each is a linear map of independent standard normals, so its covariance is exactly the
model's (N, U J Uᵀ, F_b Φ_b F_bᵀ) and the sum has C.  Component c draws from
``jax.random.fold_in(key, COMPONENT_IDS[c])``, so a component's realisation does not depend
on which other components are drawn.  Transforms: :func:`draw_noise` is pure JAX given the
model's arrays (jit over the arrays, vmap over keys).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.errors import NoiseError

__all__ = ["draw_noise", "inject_noise", "COMPONENT_IDS"]

#: The fold-in index of each component's random stream.
COMPONENT_IDS = {"white": 0, "ecorr": 1, "red": 2, "dm": 3, "gw": 4, "chrom": 5}


def draw_noise(key, model, components=None) -> dict:
    """One realisation [s] of each component (default: all the model has) and their ``total``.

    Returns ``{name: (N,) array, …, "total": (N,)}``.
    """
    have = model.components()
    comps = have if components is None else tuple(components)
    bad = [c for c in comps if c not in have]
    if bad:
        raise NoiseError(f"{model.psr}: noise model has no component(s) {', '.join(bad)} "
                         f"(it has {', '.join(have)})")
    out = {}
    n = model.ntoa
    for c in comps:
        k = jax.random.fold_in(key, COMPONENT_IDS[c])
        if c == "white":
            out[c] = jnp.asarray(model.sigma_s()) * jax.random.normal(k, (n,))
        elif c == "ecorr":
            ep, J = model.ecorr()
            z = jnp.concatenate([jnp.sqrt(jnp.asarray(J)) * jax.random.normal(k, (len(J),)), jnp.zeros(1)])
            out[c] = z[jnp.where(jnp.asarray(ep) < 0, len(J), jnp.asarray(ep))]
        else:
            F, phi = model.basis((c,))
            out[c] = jnp.asarray(F) @ (jnp.sqrt(jnp.asarray(phi)) * jax.random.normal(k, (len(phi),)))
    out["total"] = sum(out.values()) if out else jnp.zeros(n)
    return out


def inject_noise(key, model, realisations: int = 1, components=None) -> dict:
    """``realisations`` draws: {name: (realisations, N)}; realisation i uses
    ``jax.random.fold_in(key, i)`` (the sweep's convention)."""
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(np.arange(realisations))
    return jax.vmap(lambda k: draw_noise(k, model, components))(keys)
