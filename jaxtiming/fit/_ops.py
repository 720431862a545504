"""The few array operations of the fits, in JAX and on the host (one body per algorithm runs in both)."""

from __future__ import annotations

import types
from dataclasses import fields

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.sparse


def _host_segment_sum(x, ids, num_segments):
    """Σ of the rows of ``x`` (N,) or (N, m) per segment id (N,) in [0, num_segments) (numpy's
    counterpart of ``jax.ops.segment_sum``: one sparse product)."""
    x = np.asarray(x)
    if x.ndim == 1:
        return np.bincount(ids, weights=x, minlength=num_segments)
    U = scipy.sparse.csr_matrix((np.ones(len(ids)), (np.asarray(ids), np.arange(len(ids)))),
                                shape=(num_segments, len(ids)))
    return np.asarray(U @ x)


def _host_cholesky(a):
    """Lower Cholesky factor, NaN where ``a`` is not positive definite (as XLA's)."""
    try:
        return np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        return np.full_like(a, np.nan)


#: The few operations of the factors below, in JAX (jit/vmap, differentiable) and on the host
#: (numpy/LAPACK: no XLA program to compile for each new problem shape, which is what a loop over
#: the pulsars of a release, each its own (N, npar, k), wants).  One body per algorithm runs in both.
_JAX = types.SimpleNamespace(xp=jnp, cholesky=jnp.linalg.cholesky, cho_solve=jax.scipy.linalg.cho_solve,
                             segment_sum=lambda x, ids, n: jax.ops.segment_sum(x, ids, num_segments=n))


_HOST = types.SimpleNamespace(xp=np, cholesky=_host_cholesky, cho_solve=scipy.linalg.cho_solve,
                              segment_sum=_host_segment_sum)


class _Factor:
    """A factored fit (WLS or GLS): a pytree of its array fields (jit/vmap pass it through), with
    ``P`` (npar, N) mapping residuals to offsets, ``cov`` and the design matrix ``M``."""

    def tree_flatten(self):
        return tuple(getattr(self, f.name) for f in fields(self)), None

    @classmethod
    def tree_unflatten(cls, aux, children):
        return cls(*children)

    @property
    def npar(self) -> int:
        return self.M.shape[1]

    @property
    def ntoa(self) -> int:
        return self.M.shape[0]
