"""The exact fast path of array mode: one Chebyshev expansion of the shared sources, one small
basis per pulsar.

Source k of a realisation contributes amp_pk cos(ω_k τ + ψ_pk) to pulsar p's residuals
(:func:`jaxtiming.gwb.planewave.source_bracket`; τ from the array's common origin): the frequency is
shared by the array, the amplitude and phase are the pulsar's (antenna pattern, pulsar term).
With u_k = (ω_k − ω_c)/ω_h over the band, the Jacobi–Anger expansion of
:mod:`jaxtiming.montecarlo._kernel` gives R_p = X_p x_p with per-pulsar coefficients

    x_p = (Re c_p, Im c_p),   c_pn = Σ_k amp_pk e^{iψ_pk} T_n(u_k),

so the Chebyshev values T_n(u_k) are computed once per realisation for the whole array and the
coefficients of all pulsars are one batched matrix product (P × K)·(K × N_c).  Everything the
linearised fit needs is linear in x_p: the offsets Q_p x_p and χ² = |Y_p x_p|² (``Q_p = P_p X_p``,
``Y_p`` the SVD compression of the whitened post-fit residual, :func:`compress_fit`).  One
N_c serves every pulsar (set by the largest |τ| of the array: ~ω_h max|τ| + 35 terms, every
neglected coefficient below 1e-12), so the expansion is exact to the same precision as the
single-pulsar fast path; the direct path (:func:`jaxtiming.montecarlo._array.array_batch`) is its reference
(tests/montecarlo/test_array.py).  Cost per realisation: P·K·N_c multiply-adds instead of P·K·N_toa sines.

Layout: ``Q`` (P, npar_max, 2 N_c) and ``Y`` (P, rank_max, 2 N_c), zero-padded (padded rows add
nothing).  Transforms: the batch function is pure and jit/vmap-safe; the basis is built on the
host once per band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.gwb.fourier import sincos
from jaxtiming.gwb.planewave import gwbkgrd_sources, reduced_amplitude, source_bracket
from jaxtiming.montecarlo._kernel import _jacobi_anger_basis, chebyshev_design, compress_fit, white_finish

__all__ = ["ArrayBasis", "build_array_basis", "array_fast_batch"]


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class ArrayBasis:
    """Fast-path arrays of an array kernel over one band (a pytree; ``band`` static)."""

    Q: jax.Array          # (P, npar_max, 2 N_c)
    Y: jax.Array          # (P, rank_max, 2 N_c)
    band: tuple

    def tree_flatten(self):
        return (self.Q, self.Y), (self.band,)

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch, *aux)

    @property
    def n_cheb(self) -> int:
        return self.Q.shape[-1] // 2


def _n_terms(tau_all, band) -> int:
    """The number of Chebyshev terms that converges for every TOA of the array.

    The coefficients are b_n(τ) = ε_n iⁿ J_n(ω_h τ) (Jacobi–Anger), and the truncation only
    looks at n > z = ω_h max|τ|; there |J_n(x)| grows with |x| (J_n rises on [0, n], its first
    maximum being beyond n), so the largest |b_n| over the TOAs is the TOA of largest |τ|'s.
    That one TOA therefore gives the count of all of them (the expansion at 144k TOAs of a
    release would cost seconds; ``tests/montecarlo/test_chebyshev.py`` compares the two)."""
    tau_all = np.asarray(tau_all, dtype=np.float64)
    edge = tau_all[[int(np.argmax(np.abs(tau_all)))]]
    return _jacobi_anger_basis(edge, math.pi * (band[1] - band[0])).shape[1]


def build_array_basis(kern, band, svd_rtol: float = 1e-15) -> ArrayBasis:
    """Host-side set-up of the fast path for an :class:`~jaxtiming.montecarlo._array.ArrayKernel` over
    ``band`` (flo, fhi) [Hz]."""
    d = kern.to_numpy()
    masks = d["mask"] > 0
    tau_all = d["tau"][masks]
    amax = float(np.max(np.abs(tau_all)))
    nc = _n_terms(tau_all, band)
    Qs, Ys = [], []
    for i in range(d["tau"].shape[0]):
        m = masks[i]
        k = int(np.count_nonzero(d["formal_error"][i] > 0.0))        # this pulsar's parameters
        X = chebyshev_design(d["tau"][i, m], band, max_abs_tau=amax, n_terms=nc)
        Q, Y = compress_fit(X, d["M"][i][m][:, :k], d["P"][i][:k][:, m], d["weights"][i, m], svd_rtol)
        Qs.append(Q)
        Ys.append(Y)
    npar = d["P"].shape[1]
    rmax = max(y.shape[0] for y in Ys)
    Qa = np.zeros((len(Qs), npar, 2 * nc))
    Ya = np.zeros((len(Ys), rmax, 2 * nc))
    for i, (q, y) in enumerate(zip(Qs, Ys)):
        Qa[i, :q.shape[0]] = q
        Ya[i, :y.shape[0]] = y
    return ArrayBasis(Q=jnp.asarray(Qa), Y=jnp.asarray(Ya), band=tuple(float(b) for b in band))


def _chebyshev_values(w, band, n):
    """T_n(u) (B, K, n) of u = (ω − ω_c)/ω_h on ``band`` [Hz].

    Built by doubling: from T_0..T_a, the addition formula T_{a+j} = 2 T_a T_j − T_{a−j}
    (j = 1..a) gives T_0..T_{2a} in one vectorised step, so ⌈log₂ n⌉ steps instead of the
    three-term recurrence's n − 2 dependent ones (and one array per step, not one per term):
    faster to run and to compile.  Rounding: each step adds ≤ 3ε to a term and propagates the
    error of its inputs at most 2 + 2 + 1 times, so |error of T_n| ≤ 3ε (5^L − 1)/4 after L
    steps; in practice it is that of the recurrence (~0.1 n² ε at u → ±1, both).
    """
    lo, hi = band
    u = jnp.clip((w - math.pi * (lo + hi)) / (math.pi * (hi - lo)), -1.0, 1.0)
    T = jnp.stack([jnp.ones_like(u), u])
    while T.shape[0] < n:
        a = T.shape[0] - 1
        T = jnp.concatenate([T, 2.0 * T[a] * T[1:a + 1] - T[a - 1::-1]])
    return jnp.moveaxis(T[:n], 0, -1)


def array_fast_batch(kern, basis: ArrayBasis, u, g, z_par, z_chi, amplitude, *, band, spectrum,
                     pulsar_term: bool, white: bool, n_sources: int):
    """Fast path with the inputs and outputs of :func:`jaxtiming.montecarlo._array.array_batch`."""
    src = gwbkgrd_sources(u, g, amplitude, band, spectrum, n_sources)
    T = _chebyshev_values(2.0 * math.pi * src.f, basis.band, basis.n_cheb)      # (B, K, N_c)

    def coefficients(d, dist):
        cmu, a = reduced_amplitude(src, d)
        amp, _, psi = source_bracket(cmu, a, src.f, src.phase, dist, pulsar_term)
        s, c = sincos(psi)
        return amp * c, amp * s

    ar, ai = jax.vmap(coefficients)(kern.dirs, kern.dists)                      # (P, B, K)
    x = jnp.concatenate([jnp.einsum("pbk,bkn->bpn", ar, T), jnp.einsum("pbk,bkn->bpn", ai, T)], -1)
    dp = jnp.einsum("bpn,pjn->bpj", x, basis.Q)
    y = jnp.einsum("bpn,prn->bpr", x, basis.Y)
    chi2 = jnp.sum(y * y, -1)
    return white_finish(dp, chi2, jnp.einsum("bpk,pjk->bpj", z_par, kern.L) if white else None, z_chi,
                        kern.formal_error[None], kern.dof, jnp.sum(kern.weights, -1), white)
