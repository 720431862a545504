"""Orbital phase of a binary pulsar from PB/PBDOT or from the orbital frequencies FB0, FB1, ….

Shared by every binary model (DD, DDK, DDH, BT, ELL1, ELL1H).  Pure JAX; jit, vmap and jacfwd
safe; which form is used is decided by the *keys* of ``params`` (static under jit).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxtiming.constants import DAY_S

__all__ = ["orbital_frequency_keys", "orbit_count"]

_TWO_PI = 2.0 * math.pi


def orbital_frequency_keys(params) -> tuple:
    """``("FB0", "FB1", …)`` present in ``params`` without gaps (empty when FB0 is absent)."""
    keys = []
    while f"FB{len(keys)}" in params:
        keys.append(f"FB{len(keys)}")
    return tuple(keys)


def orbit_count(tt_s, params):
    """Number of orbits since the reference epoch, instantaneous period and its derivative.

    Parameters
    ----------
    tt_s : (N,) array
        Binary-model time minus the orbit's reference epoch (T0 or TASC) [s].
    params : dict
        Either PB [day] and optional PBDOT [s/s], or FB0 [Hz] and optional FB1 [Hz/s],
        FB2 [Hz/s²], … (FB0 takes precedence, as in PINT's ``OrbitFBX``).

    Returns
    -------
    orbits : (N,) array
        Orbits since the epoch [1].
    pb_s : (N,) array
        Instantaneous period P_b(t) [s].
    pbdot : (N,) array or float
        Ṗ_b(t) [s/s].

    Notes
    -----
    PB form (PINT ``OrbitPB``): orbits = t/P_b − ½ Ṗ_b (t/P_b)², P_b(t) = P_b + Ṗ_b t.
    FB form (PINT ``OrbitFBX``, tempo2): orbits = Σ_k FB_k t^(k+1)/(k+1)!,
    f(t) = Σ_k FB_k t^k/k!, P_b(t) = 1/f(t), Ṗ_b(t) = −P_b² ḟ(t).

    Transforms: jit, vmap, jacfwd safe.
    """
    fb = orbital_frequency_keys(params)
    if fb:
        orbits = jnp.zeros_like(tt_s)
        freq = jnp.zeros_like(tt_s)
        fdot = jnp.zeros_like(tt_s)
        fact = 1.0
        for k, key in enumerate(fb):          # t^(k+1)/(k+1)!, t^k/k!, t^(k-1)/(k-1)!
            fk = params[key]
            orbits = orbits + fk * tt_s ** (k + 1) / (fact * (k + 1))
            freq = freq + fk * tt_s**k / fact
            if k >= 1:
                fdot = fdot + fk * tt_s ** (k - 1) / (fact / k)
            fact *= k + 1
        pb_s = 1.0 / freq
        return orbits, pb_s, -pb_s * pb_s * fdot
    pb0 = params["PB"] * DAY_S
    pbdot = params.get("PBDOT", 0.0)
    x = tt_s / pb0
    return x - 0.5 * pbdot * x * x, pb0 + pbdot * tt_s, pbdot
