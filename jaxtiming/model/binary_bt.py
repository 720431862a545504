"""Blandford & Teukolsky (1976) binary delay, as PINT 1.1.8's ``BTmodel``.

Parameters (par-file units): PB [day] (or FB0 [Hz], FB1, …), PBDOT [s/s], A1 [lt-s],
XDOT [lt-s/s], ECC [1], EDOT [1/s], OM [deg], OMDOT [deg/yr, yr = 365.25 d], GAMMA [s].
T0 is not read here: the caller passes ``tt0_s`` = (binary-model time − T0) [s].  Absent
optional keys mean 0.  Valid at any eccentricity 0 ≤ e < 1 (the Kepler solve is exact).

The delay returned is the amount *subtracted* from the barycentric time.  Transforms: pure;
jit, vmap and jacfwd safe; the set of keys in ``params`` is static.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from jaxtiming.constants import DEG_RAD, YEAR_S
from jaxtiming.model.binary_orbit import orbit_count
from jaxtiming.model.kepler import eccentric_anomaly

__all__ = ["bt_delay"]

_TWO_PI = 2.0 * math.pi


def bt_delay(tt0_s, params):
    """BT binary delay [s].

    Parameters
    ----------
    tt0_s : (N,) array
        (barycentric time − the delays applied before the binary) − T0 [s].
    params : dict
        See the module docstring.

    Returns
    -------
    (N,) array [s]

    Notes
    -----
    With t = tt0, x = A1 + XDOT t, e = ECC + EDOT t, ω = OM + OMDOT t (linear in time, not in
    the true anomaly: the BT model), P_b(t) the instantaneous period and E the eccentric anomaly
    of M = 2π frac(orbits) (:func:`~jaxtiming.model.binary_orbit.orbit_count`):

        Δ = [x sin ω (cos E − e) + (x cos ω √(1 − e²) + γ) sin E]
            × [1 − 2π (x cos ω √(1 − e²) cos E − x sin ω sin E) / (P_b (1 − e cos E))]

    (BT76 eq. 2.33 with the first-order inverse-timing factor; PINT's ``delayL1``, ``delayL2``,
    ``delayR``).

    References
    ----------
    Blandford & Teukolsky (1976), ApJ 205, 580, eq. 2.33; PINT ``BT_model.BTdelay``.

    Transforms: jit, vmap, jacfwd safe.
    """
    orbits, pb_s, _ = orbit_count(tt0_s, params)
    M = _TWO_PI * (orbits - jnp.floor(orbits))
    ecc = params.get("ECC", 0.0) + params.get("EDOT", 0.0) * tt0_s
    E = eccentric_anomaly(M, ecc)
    sE, cE = jnp.sin(E), jnp.cos(E)
    omega = (params.get("OM", 0.0) + params.get("OMDOT", 0.0) * tt0_s / YEAR_S) * DEG_RAD
    sw, cw = jnp.sin(omega), jnp.cos(omega)
    a1 = params["A1"] + params.get("XDOT", 0.0) * tt0_s
    beta = a1 * cw * jnp.sqrt(1.0 - ecc * ecc)
    first = a1 * sw * (cE - ecc) + (beta + params.get("GAMMA", 0.0)) * sE
    factor = 1.0 - _TWO_PI * (beta * cE - a1 * sw * sE) / ((1.0 - ecc * cE) * pb_s)
    return first * factor
