"""White noise: EFAC and EQUAD in the Tempo2 and TempoNest conventions.

Per TOA with raw uncertainty σ [s]:

* Tempo2 ``T2EFAC`` f, ``T2EQUAD`` q [s]:  σ'² = f² (σ² + q²)   (EQUAD added before EFAC);
* TempoNest ``TNEF`` f, ``TNEQ`` e [s]:     σ'² = f² σ² + e²     (EQUAD added after EFAC).

Both combine into σ'² = f² (σ² + q²) + e², f = (Π T2EFAC)·TNEF (see :func:`white_arrays`)
(:func:`white_sigma`).  Note PINT 1.1.8 reads ``TNEQ`` as an EQUAD added *before* EFAC
(``ScaleToaError.setup`` turns it into an ``EQUAD``); TempoNest and enterprise's separate
``TNEquadNoise`` signal (``log10_tnequad``, beside ``MeasurementNoise``'s EFAC) add it after,
as here; enterprise's ``log10_t2equad`` is the Tempo2 form.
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

    Several terms on one TOA combine as :func:`jaxtiming.pulsar.apply_noise` (and Tempo2)
    applies them: T2EFACs multiply, T2EQUADs add in quadrature, and for TNEF and TNEQ the last
    matching line wins; then efac = (Π T2EFAC) · TNEF.
    """
    n = len(masks[0]) if masks else 0
    t2f, tnf, q2, e = np.ones(n), np.ones(n), np.zeros(n), np.zeros(n)
    for t, m in zip(terms, masks):
        if t.kind == "T2EFAC":
            t2f[m] *= t.x
        elif t.kind == "TNEF":
            tnf[m] = t.x
        elif t.kind == "T2EQUAD":
            q2[m] += (t.x * 1e-6) ** 2                       # µs → s
        elif t.kind == "TNEQ":
            e[m] = 10.0 ** t.x                               # log10 s → s
    return t2f * tnf, np.sqrt(q2), e
