"""White noise: EFAC and EQUAD in the Tempo2 and TempoNest conventions.

Per TOA with raw uncertainty σ [s]:

* Tempo2 ``T2EFAC`` f, ``T2EQUAD`` q [s]:  σ'² = f² (σ² + q²)   (EQUAD added before EFAC);
* TempoNest ``TNEF`` f, ``TNEQ`` e [s]:     σ'² = f² σ² + e²     (EQUAD added after EFAC).

Both combine into σ'² = f² (σ² + q²) + e² with f the product of the TOA's EFACs
(:func:`white_sigma`).  Note PINT 1.1.8 reads ``TNEQ`` as an EQUAD added *before* EFAC
(``ScaleToaError.setup`` turns it into an ``EQUAD``); enterprise's ``MeasurementNoise`` with
``tnequad=True`` and TempoNest add it after, as here.
Transforms: :func:`white_sigma` is pure JAX (jit, vmap, grad safe).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["white_sigma", "white_arrays"]


def white_sigma(sigma_s, efac, t2equad_s, tnequad_s):
    """White-noise σ [s] per TOA: sqrt(efac² (σ² + t2equad²) + tnequad²); arrays (N,) [s]."""
    return jnp.sqrt(efac**2 * (sigma_s**2 + t2equad_s**2) + tnequad_s**2)


def white_arrays(terms, masks):
    """Host side: per-TOA efac, T2EQUAD [s] and TNEQ [s] from white terms and their TOA masks.

    Several terms of one kind on one TOA combine as Tempo2 applies them in turn: EFACs
    multiply, EQUADs add in quadrature.
    """
    n = len(masks[0]) if masks else 0
    efac, q2, e2 = np.ones(n), np.zeros(n), np.zeros(n)
    for t, m in zip(terms, masks):
        if t.kind in ("T2EFAC", "TNEF"):
            efac[m] *= t.x
        elif t.kind == "T2EQUAD":
            q2[m] += (t.x * 1e-6) ** 2                       # µs → s
        elif t.kind == "TNEQ":
            e2[m] += (10.0 ** t.x) ** 2                      # log10 s → s
    return efac, np.sqrt(q2), np.sqrt(e2)
