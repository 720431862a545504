"""Per-pulsar kernels of the Monte-Carlo sweep: the exact fast path and the direct path.

Single-pulsar GWbkgrd sources in the reduced form (see :mod:`jaxtiming.gwb.planewave`): source
k contributes amp_k cos(ω_k τ + ψ_k) to the residuals, τ = t − t_c measured from the centre of
the TOAs, with

    cos μ = 2 u₁ − 1,  f = flo (fhi/flo)^u₂,  ψ = 2π u₃,  a = ½(1 − cos μ) σ(f) g,
    amp = 2 a sin(Δ/2)/ω  (pulsar term, Δ = ω D (1 + cos μ)/c)  or  a/ω  (earth term only),

u₁,u₂,u₃ ~ U(0,1), g ~ N(0,1), σ(f) = h_c(f) sqrt(ln(fhi/flo)/K).  This is GWbkgrd's law for one
pulsar: the source phase φ is uniform and independent of everything else, so ψ = φ − Δ/2 +
ω t_c − π/2·[no pulsar term] (mod 2π) is too (proof of the rest in ``draw_reduced_sources``).

**Fast path (exact).**  With u = (ω − ω_c)/ω_h ∈ [−1, 1] over the band, the Jacobi–Anger
expansion e^{iωτ} = e^{iω_cτ} Σ_n ε_n iⁿ J_n(ω_h τ) T_n(u) converges to machine precision after
N_c ≈ ω_h max|τ| + 35 terms (every neglected coefficient below 1e-12), so R(τ) = Re Σ_n c_n B_n(τ)
with source coefficients
c_n = Σ_k amp_k e^{iψ_k} T_n(u_k) and a basis B_n fixed per pulsar.  Everything the linearised
fit needs is linear in x = (Re c, Im c): the fitted offsets δp = P R = Q x, and the whitened
post-fit residual, whose squared norm is χ² = |Y x|² with Y an SVD compression of
W^½(I − MP)B (its rank is the time–bandwidth product, ~120).  A source costs O(N_c), not O(N_toa).

**White noise** is drawn where it is exact in distribution: its fitted part is
N(0, (MᵀWM)⁻¹) = L z (z ~ N(0, I)), and its whitened post-fit residual is isotropic in the
(N − n_par)-dimensional complement, so with the GWB's post-fit residual u:
χ² = (|u| + z₁)² + χ²_{N−n_par−1}.  The direct path uses the same construction.

**Direct path.**  The residuals are evaluated explicitly at every TOA, mean removed, and fitted
with P; it is the reference for the fast path.
Transforms: all kernels are pure and jit/vmap-safe; the basis is built on the host once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from jaxtiming.caches import BoundedCache, fingerprint
from jaxtiming.constants import C
from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import gls_apply, gls_factor, gls_whiten, wls_factor
from jaxtiming.gwb.fourier import batched_sinusoid_sum, fourier_basis, fourier_grid, sincos
from jaxtiming.noise import draw_noise

__all__ = ["PulsarKernel", "build_kernel", "pad_kernel", "source_sinusoids", "fast_batch", "direct_batch",
           "direct_residuals", "N_UNIFORM", "GLSKernel", "NoiseArrays", "Whitener", "build_gls_kernel",
           "gls_fast_batch", "gls_direct_batch", "noise_draws", "NOISE_DRAWS"]

TWO_PI = 2.0 * math.pi
#: random inputs per source: u₁, u₂, u₃ uniform and g normal
N_UNIFORM = 3


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class PulsarKernel:
    """Arrays of one pulsar's fit and fast-path basis (a pytree: pass it as an argument).

    ``Q`` and ``Y`` map the sources' Chebyshev coefficients over ``band`` to the fitted offsets
    and to the compressed whitened post-fit residual.  (Splitting the band into sub-bands, each
    with a multinomial share of the sources, cuts the flops by ~1.9x but runs slower under
    XLA:CPU's per-loop overheads, so one expansion covers the whole band.)
    """

    P: jax.Array          # (npar, N) residual → fitted offsets
    M: jax.Array          # (N, npar)
    weights: jax.Array    # (N,) 1/σ²
    L: jax.Array          # (npar, npar) Cholesky factor of (MᵀWM)⁻¹
    formal_error: jax.Array  # (npar,)
    Q: jax.Array          # (npar, 2 N_c)
    Y: jax.Array          # (rank, 2 N_c), zero rows past the rank
    tau: jax.Array        # (N,) times from the centre of the TOAs [s]
    band: jax.Array       # (2,) (flo, fhi) [Hz] of the expansion (and of the sources)
    dist_m: jax.Array     # () pulsar distance [m], 0: no pulsar term
    dof: jax.Array        # () degrees of freedom of the fit, N − npar (npar before any padding)

    def tree_flatten(self):          # all arrays: kernels of one shape share a compiled program
        return (self.P, self.M, self.weights, self.L, self.formal_error, self.Q, self.Y,
                self.tau, self.band, self.dist_m, self.dof), None

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch)

    @property
    def n_cheb(self) -> int:
        return self.Q.shape[1] // 2

    @property
    def rank(self) -> int:
        """Rank of the compressed post-fit residual (rows of Y that are not padding)."""
        return int(np.count_nonzero(np.any(np.asarray(self.Y) != 0, axis=1)))

    @property
    def poly_sine(self) -> bool:
        """Whether the pulsar term's half-phase ω D (1 + cos μ)/2c stays inside the polynomial
        sine's exact range (|x| < 3e6) over the band (host-side: a static choice)."""
        return bool(TWO_PI * float(self.band[1]) * float(self.dist_m) / C < 3e6)



def _jacobi_anger_basis(tau, omega_h, tol=1e-12, *, max_abs_tau=None, n_terms=None):
    """Chebyshev coefficients b_n(τ) of u ↦ e^{i ω_h τ u} on [−1, 1] (DCT at Chebyshev nodes),
    truncated where every |b_n| < tol beyond n > ω_h max|τ| — or at ``n_terms`` when given
    (several pulsars sharing one expansion: ``max_abs_tau`` and ``n_terms`` from all of them)."""
    z = omega_h * (np.max(np.abs(tau)) if max_abs_tau is None else max_abs_tau)
    nodes = int(2 * z + 160)          # > 2 N_c: the aliasing of the truncated terms is < tol
    if n_terms is not None and n_terms > nodes // 2:
        raise ValueError(f"{n_terms} Chebyshev terms need more than {nodes} nodes")
    th = np.pi * (np.arange(nodes) + 0.5) / nodes
    E = np.exp(1j * omega_h * tau[:, None] * np.cos(th)[None, :])
    # only the coefficients that can be kept (at most half the nodes), as two real products
    n = np.arange(nodes // 2 + 1 if n_terms is None else n_terms)
    Ct = np.cos(n[:, None] * th[None, :]) * (2.0 / nodes)
    Ct[0] *= 0.5
    coef = E.real @ Ct.T + 1j * (E.imag @ Ct.T)
    if n_terms is not None:
        return coef
    mx = np.abs(coef).max(axis=0)
    small = (mx < tol) & (n > z)
    nc = int(np.argmax(small)) + 4
    if not small.any() or nc > nodes // 2:
        raise ValueError(f"Chebyshev expansion did not converge (z = {z:.1f})")
    return coef[:, :nc]


def chebyshev_design(tau, band, *, max_abs_tau=None, n_terms=None):
    """X (N, 2 N_c) with R(τ) = X @ (Re c, Im c) for sources in ``band`` [Hz] (module notes;
    the mean over the TOAs removed, as the generator does)."""
    carrier = np.exp(1j * math.pi * (band[0] + band[1]) * tau)[:, None]      # e^{i ω_c τ}
    B = _jacobi_anger_basis(tau, math.pi * (band[1] - band[0]), max_abs_tau=max_abs_tau,
                            n_terms=n_terms) * carrier
    B = B - B.mean(axis=0)
    return np.concatenate([B.real, -B.imag], axis=1)


def compress_fit(X, M, P, w, svd_rtol=1e-15):
    """(Q, Y) of a linear residual basis X: fitted offsets P X and the SVD-compressed whitened
    post-fit residual (|Y x|² = χ² of the residual X x)."""
    Q = P @ X
    _, S, Vt = np.linalg.svd(np.sqrt(w)[:, None] * (X - M @ Q), full_matrices=False)
    rank = int(np.sum(S > S[0] * svd_rtol))
    return Q, S[:rank, None] * Vt[:rank]


_DESIGNS = BoundedCache("montecarlo.chebyshev_design", max_items=16)


def _cached_chebyshev_design(tau, band):
    """:func:`chebyshev_design` of recent (TOA times, band) pairs: a pulsar's sweeps with and
    without XDOT, and over the same band, share it (most of a kernel's set-up)."""
    key = (fingerprint(np.asarray(tau)), band)
    if key not in _DESIGNS:
        _DESIGNS.put(key, chebyshev_design(tau, band))
    return _DESIGNS[key]


def _bucket(n, step=8, least=64):
    """Sizes of the fast-path arrays rounded up (at least ``least``, then multiples of ``step``)
    so that sweeps over narrow or low bands (a few dozen Chebyshev terms) share a compiled
    program, while a normal band's ~200 terms grow by < 5%; the padding is zeros, which add
    nothing to the offsets or to χ² (exactly)."""
    return max(least, step * math.ceil(n / step))


def _pad_terms(A, nc, n):
    """A (rows, 2nc) with zero Chebyshev terms after each of its real and imaginary halves: (rows, 2n)."""
    z = np.zeros((A.shape[0], n - nc))
    return np.concatenate([A[:, :nc], z, A[:, nc:], z], axis=1)


def _padded_expansion(Q, Y, nc):
    """Q (npar, 2nc) and Y (rank, 2nc) padded to the bucket sizes: zero Chebyshev terms after
    each of the real and imaginary halves, zero rows after the rank."""
    n = _bucket(nc)
    Y = _pad_terms(Y, nc, n)
    return _pad_terms(Q, nc, n), np.concatenate([Y, np.zeros((_bucket(Y.shape[0]) - Y.shape[0], Y.shape[1]))])


def pad_kernel(kern: PulsarKernel, n_par: int, n_cheb: int, rank: int) -> PulsarKernel:
    """``kern`` grown to ``n_par`` parameters (zero rows of P, Q and L, zero columns of M and L,
    zero formal errors), ``n_cheb`` Chebyshev terms and ``rank`` rows of Y (zeros), so that
    kernels of other fits and bands run one compiled program.  Exact: the zeros add nothing to
    the real parameters' offsets, to χ² or to the white noise (given zero-padded ``z_par``); the
    padded parameters' offsets are 0.  ``dof`` stays the real fit's."""
    P, M, L, fe, Q, Y = (np.asarray(x) for x in (kern.P, kern.M, kern.L, kern.formal_error, kern.Q, kern.Y))
    npar, nc, rk = P.shape[0], Q.shape[1] // 2, Y.shape[0]
    if n_par < npar or n_cheb < nc or rank < rk:
        raise ValueError(f"pad_kernel: ({n_par}, {n_cheb}, {rank}) is smaller than the kernel's ({npar}, {nc}, {rk})")
    d = n_par - npar
    return dataclasses.replace(
        kern, P=jnp.asarray(np.pad(P, ((0, d), (0, 0)))), M=jnp.asarray(np.pad(M, ((0, 0), (0, d)))),
        L=jnp.asarray(np.pad(L, ((0, d), (0, d)))), formal_error=jnp.asarray(np.pad(fe, (0, d))),
        Q=jnp.asarray(np.pad(_pad_terms(Q, nc, n_cheb), ((0, d), (0, 0)))),
        Y=jnp.asarray(np.pad(_pad_terms(Y, nc, n_cheb), ((0, rank - rk), (0, 0)))))


def build_kernel(M, sigma_s, t_s, band, *, dist_m, svd_rtol=1e-15) -> PulsarKernel:
    """Host-side set-up for one pulsar: WLS factors and the fast-path bases over ``band``.

    ``M`` (N, npar) design matrix, ``sigma_s`` (N,) TOA errors [s], ``t_s`` (N,) TOA times [s]
    (any origin), ``band`` (flo, fhi) [Hz], ``dist_m`` pulsar distance [m] (0: no pulsar term).
    The Chebyshev terms and the rank are padded with zeros to bucket sizes (:func:`_bucket`).
    """
    M = np.asarray(M, dtype=np.float64)
    sigma = np.asarray(sigma_s, dtype=np.float64)
    t = np.asarray(t_s, dtype=np.float64)
    fac = wls_factor(jnp.asarray(M), jnp.asarray(sigma))
    P, cov, w = (np.asarray(x) for x in (fac.P, fac.cov, fac.weights))
    L = np.linalg.cholesky(cov)
    tau = t - 0.5 * (t.max() + t.min())
    X = _cached_chebyshev_design(tau, tuple(float(b) for b in band))
    Q, Y = _padded_expansion(*compress_fit(X, M, P, w, svd_rtol), X.shape[1] // 2)
    return PulsarKernel(P=jnp.asarray(P), M=jnp.asarray(M), weights=jnp.asarray(w),
                        L=jnp.asarray(L), formal_error=jnp.asarray(np.sqrt(np.diag(cov))),
                        Q=jnp.asarray(Q), Y=jnp.asarray(Y), tau=jnp.asarray(tau),
                        band=jnp.asarray([float(b) for b in band]), dist_m=jnp.asarray(float(dist_m)),
                        dof=jnp.asarray(float(M.shape[0] - M.shape[1])))


def source_sinusoids(u, g, amplitude, *, band, spectrum, dist_m, pulsar_term: bool, n_sources: int,
                     poly_sine: bool | None = None):
    """(amp, ω, ψ) of reduced single-pulsar sources from their random inputs.

    ``u`` (..., 3, K) uniforms: cos μ = 2u₀ − 1, log-fraction v = u₁ of the band
    (f = flo (fhi/flo)^v), phase ψ = 2π u₂; ``g`` (..., K) standard normals (0 for empty
    slots); ``amplitude`` A; ``n_sources`` the number of sources of a realisation (it sets the
    per-source variance h_c² ln(fhi/flo)/n_sources, GWbkgrd's normalisation).  ``band``,
    ``dist_m`` and the spectrum's numbers (a :class:`~jaxtiming.gwb.spectra.SpectrumShape`) may be
    traced; ``pulsar_term`` (with a positive distance) and ``poly_sine`` (see
    :attr:`PulsarKernel.poly_sine`; default: decided from a concrete band and distance) are static.
    """
    flo, fhi = band[0], band[1]
    lnr = jnp.log(fhi / flo)
    cmu = 2.0 * u[..., 0, :] - 1.0
    f = flo * jnp.exp(lnr * u[..., 1, :])
    psi = TWO_PI * u[..., 2, :]
    std = spectrum.hc(f, amplitude) * jnp.sqrt(lnr / n_sources)
    a = 0.5 * (1.0 - cmu) * std * g
    w = TWO_PI * f
    if pulsar_term:
        if poly_sine is None:
            poly_sine = TWO_PI * float(fhi) * float(dist_m) / C < 3e6
        half = 0.5 * w * dist_m * (1.0 + cmu) / C
        # polynomial sine (exact argument reduction for |x| < 3e6, ~10x faster than XLA's)
        s_half = sincos(half)[0] if poly_sine else jnp.sin(half)
        amp = 2.0 * a * s_half / w
    else:
        amp = a / w
    return amp, w, psi


#: Below this many sources per realisation the Chebyshev recurrence runs as a ``lax.scan`` (16
#: steps per iteration) instead of unrolled.  Both evaluate the same recurrence and products: from
#: ~40 sources on the coefficients are equal bit for bit, and with fewer XLA sums the unrolled
#: form's short rows in another order, ≤ 1.3 ε Σ|a_k| apart (``tests/montecarlo/test_chebyshev.py``,
#: which also bounds both against a long-double reference).  They differ in what XLA:CPU makes
#: of them.  With few sources XLA fuses each short row reduction with the recurrence that feeds it,
#: so the unrolled form's program grows as n_cheb²: 4–10 s to compile at K ≤ 200 (n_cheb ~ 100)
#: and slower to run; the scan compiles in under 1 s.  With many sources (the paper's 1000) the
#: unrolled form compiles in ~1 s and runs faster.  ``benchmarks/bench_chebyshev.py`` measures both.
SCAN_BELOW_SOURCES = 256


def _chebyshev_coefficients(amp, w, psi, lo, hi, n_cheb):
    """x = (Re c, Im c), c_n = Σ_k amp_k e^{iψ_k} T_n(u_k), u = (ω − ω_c)/ω_h on [lo, hi] [Hz];
    arrays (B, K) → (B, 2 n_cheb)."""
    s_psi, c_psi = sincos(psi)
    ar, ai = amp * c_psi, amp * s_psi
    wc, wh = jnp.pi * (lo + hi), jnp.pi * (hi - lo)
    u = jnp.clip((w - wc) / wh, -1.0, 1.0)

    def step(carry, _):                              # emit c_n at T_n, then T_{n+1} = 2u T_n − T_{n−1}
        tp, tc = carry
        return (tc, 2.0 * u * tc - tp), (jnp.sum(ar * tc, -1), jnp.sum(ai * tc, -1))

    carry = (jnp.ones_like(u), u)
    cr, ci = [jnp.sum(ar, -1)], [jnp.sum(ai, -1)]
    if u.shape[-1] < SCAN_BELOW_SOURCES:
        _, (r, i) = jax.lax.scan(step, carry, None, length=n_cheb - 1, unroll=16)
        return jnp.concatenate([cr[0][..., None], jnp.moveaxis(r, 0, -1), ci[0][..., None], jnp.moveaxis(i, 0, -1)],
                               axis=-1)
    for _ in range(1, n_cheb):                       # unrolled: XLA fuses each step
        carry, (r, i) = step(carry, None)
        cr.append(r)
        ci.append(i)
    return jnp.stack(cr + ci, axis=-1)


def white_finish(dp_gw, chi2_gw, dp_white, z_chi, formal_error, dof, weight_sum, white: bool, xp=jnp):
    """Add white noise in parameter space and return (offsets, scaled formal errors, χ², wrms [µs]).

    The fit of white noise at the TOA uncertainties is exactly Gaussian in parameter space:
    ``dp_white`` = z·Lᵀ with L the Cholesky factor of the formal covariance, and the post-fit χ²
    becomes (√χ²_gw + z₁)² + χ²(dof − 1) with z₁ ~ N(0, 1) (``z_chi[..., 0]``, ``z_chi[..., 1]``),
    the white residual's component along the GWB's post-fit residual and the rest.  One function
    for the single-pulsar and array kernels (``formal_error``, ``dof``, ``weight_sum`` broadcast
    against χ²'s batch shape), in JAX or, with ``xp=numpy``, on the host."""
    if white:
        dp = dp_gw + dp_white
        chi2 = (xp.sqrt(chi2_gw) + z_chi[..., 0]) ** 2 + z_chi[..., 1]
    else:
        dp, chi2 = dp_gw, chi2_gw
    scaled = formal_error * xp.sqrt(chi2 / dof)[..., None]
    return dp, scaled, chi2, xp.sqrt(chi2 / weight_sum) * 1e6


def finish_amplitudes(amplitudes, dp_unit, chi2_unit, dp_white, z_chi, formal_error, dof, weight_sum,
                      white: bool):
    """:func:`white_finish` on the host for each amplitude A of a background computed at A = 1
    with common random numbers: its offsets scale as A and its post-fit χ² as A²; the
    white-noise draws are the same at every amplitude.  Yields one output tuple per amplitude."""
    for a in amplitudes:
        yield white_finish(a * dp_unit, a * a * chi2_unit, dp_white, z_chi, formal_error, dof, weight_sum, white,
                           xp=np)


def _finish(kern, dp_gw, chi2_gw, z_par, z_chi, white: bool):
    return white_finish(dp_gw, chi2_gw, z_par @ kern.L.T if white else None, z_chi, kern.formal_error,
                        kern.dof, jnp.sum(kern.weights), white)


def _sinusoids(kern, u, g, amplitude, spectrum, pulsar_term, n_sources, poly_sine):
    return source_sinusoids(u, g, amplitude, band=kern.band, spectrum=spectrum, dist_m=kern.dist_m,
                            pulsar_term=pulsar_term, n_sources=n_sources, poly_sine=poly_sine)


def fast_batch(kern: PulsarKernel, spectrum, u, g, z_par, z_chi, amplitude, *, pulsar_term: bool,
               white: bool, n_sources: int, poly_sine: bool):
    """Fast path for a batch of sources over the kernel's band: ``spectrum`` a
    :class:`~jaxtiming.gwb.spectra.SpectrumShape` (or Spectrum), ``u`` (B, 3, K), ``g`` (B, K),
    ``z_par`` (B, npar), ``z_chi`` (B, 2) → (offsets (B, npar), scaled formal errors (B, npar),
    χ² (B,), wrms [µs] (B,))."""
    amp, w, psi = _sinusoids(kern, u, g, amplitude, spectrum, pulsar_term, n_sources, poly_sine)
    x = _chebyshev_coefficients(amp, w, psi, *kern.band, kern.n_cheb)
    y = x @ kern.Y.T
    return _finish(kern, x @ kern.Q.T, jnp.sum(y * y, -1), z_par, z_chi, white)


def direct_residuals(kern: PulsarKernel, amp, w, psi, block: int = 128):
    """R(τ) = Σ_k amp_k cos(ω_k τ + ψ_k) at every TOA, mean removed; (B, K) → (B, N).  A kernel
    with a ``gw_mask`` (wideband) has R zero on its DM rows (the constant left on the TOA rows is
    the fitted Offset's)."""
    R = batched_sinusoid_sum(amp, w, psi, kern.tau, block)
    R = R - jnp.mean(R, -1, keepdims=True)
    mask = getattr(kern, "gw_mask", None)
    return R if mask is None else R * mask


def direct_batch(kern: PulsarKernel, spectrum, u, g, z_par, z_chi, amplitude, *, pulsar_term: bool,
                 white: bool, n_sources: int, poly_sine: bool):
    """Direct path (explicit residuals at every TOA and an explicit fit) with the same inputs
    and outputs as :func:`fast_batch`."""
    amp, w, psi = _sinusoids(kern, u, g, amplitude, spectrum, pulsar_term, n_sources, poly_sine)
    R = direct_residuals(kern, amp, w, psi)
    dp_gw = R @ kern.P.T
    post = R - dp_gw @ kern.M.T
    chi2_gw = jnp.sum(post * post * kern.weights, -1)
    return _finish(kern, dp_gw, chi2_gw, z_par, z_chi, white)


# ---------------------------------------------------------------------------------------------
# The Gaussian (Fourier-basis) generator: the residuals are F (A s ⊙ ξ) with a fixed basis F of
# sinusoid pairs on band-edge-exact log-spaced bins (jaxtiming.gwb.fourier.fourier_grid), s the
# per-bin standard deviations at A = 1 and ξ ~ N(0, I).  Both paths are then exactly linear:
# fast = precomputed P F and the compressed post-fit residual of F; direct = explicit residuals.
# ---------------------------------------------------------------------------------------------

@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class FourierKernel:
    """One pulsar's fit and Fourier-basis arrays (a pytree)."""

    P: jax.Array
    M: jax.Array
    weights: jax.Array
    L: jax.Array
    formal_error: jax.Array
    F: jax.Array          # (N, 2J) demeaned basis [sin, cos per bin]
    sd: jax.Array         # (2J,) per-coefficient standard deviation at A = 1 [s]
    Q: jax.Array          # (npar, 2J) = P F
    Y: jax.Array          # (rank, 2J) compressed whitened post-fit residual

    def tree_flatten(self):
        return (self.P, self.M, self.weights, self.L, self.formal_error, self.F, self.sd, self.Q, self.Y), None

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch)

    @property
    def dof(self) -> int:
        return self.M.shape[0] - self.M.shape[1]

    @property
    def n_coef(self) -> int:
        return int(self.F.shape[1])

    @property
    def rank(self) -> int:
        return int(self.Y.shape[0])


def build_fourier_kernel(M, sigma_s, t_s, band, spectrum, *, pulsar_term: bool, n_freqs: int = 200,
                         svd_rtol=1e-15) -> FourierKernel:
    """Host-side set-up of the Gaussian generator for one pulsar (autocorrelation 1 with the pulsar
    term, ½ without, as :func:`jaxtiming.gwb.orf.orf_matrix`)."""
    M = np.asarray(M, dtype=np.float64)
    fac = wls_factor(jnp.asarray(M), jnp.asarray(np.asarray(sigma_s, dtype=np.float64)))
    P, cov, w = (np.asarray(x) for x in (fac.P, fac.cov, fac.weights))
    t = np.asarray(t_s, dtype=np.float64)
    tau = t - 0.5 * (t.max() + t.min())
    grid = fourier_grid(band, spectrum, n_freqs)
    F = np.asarray(fourier_basis(tau, grid.f_fixed))
    F = F - F.mean(axis=0)
    sd = np.repeat(np.sqrt(grid.var_fixed), 2) * (1.0 if pulsar_term else math.sqrt(0.5))
    Q, Y = compress_fit(F, M, P, w, svd_rtol)
    return FourierKernel(P=jnp.asarray(P), M=jnp.asarray(M), weights=jnp.asarray(w),
                         L=jnp.asarray(np.linalg.cholesky(cov)), formal_error=jnp.asarray(np.sqrt(np.diag(cov))),
                         F=jnp.asarray(F), sd=jnp.asarray(sd), Q=jnp.asarray(Q), Y=jnp.asarray(Y))


def fourier_fast_batch(kern: FourierKernel, xi, z_par, z_chi, amplitude, *, white: bool):
    """Gaussian generator, fast path: ``xi`` (B, 2J) standard normals → as :func:`fast_batch`."""
    x = amplitude * kern.sd * xi
    y = x @ kern.Y.T
    return _finish(kern, x @ kern.Q.T, jnp.sum(y * y, -1), z_par, z_chi, white)


def fourier_direct_batch(kern: FourierKernel, xi, z_par, z_chi, amplitude, *, white: bool):
    """Gaussian generator, direct path: explicit residuals at every TOA and an explicit fit."""
    R = (amplitude * kern.sd * xi) @ kern.F.T
    dp = R @ kern.P.T
    post = R - dp @ kern.M.T
    return _finish(kern, dp, jnp.sum(post * post * kern.weights, -1), z_par, z_chi, white)


# ---------------------------------------------------------------------------------------------
# GLS: the fit with a noise model's covariance C = N + U J Uᵀ + F Φ Fᵀ (jaxtiming.fit.gls_factor).
# The fit is still a fixed linear map P = (MᵀC⁻¹M)⁻¹MᵀC⁻¹ of the residuals, so the fast path is
# the plane-wave one with P the GLS map, and the whitened post-fit basis w((I − MP) X) (w the
# whitening map of fit.gls_whiten, |w(r)|² = rᵀC⁻¹r) SVD-compressed: W = U_w S Vᵀ, Y = S Vᵀ.
# Noise: noise_draw "toas" draws the whole noise model at every TOA (jaxtiming.noise.draw_noise,
# key per realisation) and both paths fit it: fast, δp_n = P n and, with post_n = (I − MP) n,
# χ² = |Y x|² + 2 (Y x)·(U_wᵀ w(post_n)) + |w(post_n)|²   (= |W x + w(post_n)|²);
# direct, gls_apply of the explicit GWB + n.  noise_draw "parameter" draws the noise where it
# is exact in distribution, as the WLS white noise: for noise of covariance C fitted by GLS with
# the same C, δp_n ~ N(0, (MᵀC⁻¹M)⁻¹) and the whitened post-fit residual is isotropic in the
# N − npar dimensional complement, so white_finish applies with L = chol((MᵀC⁻¹M)⁻¹).
# ---------------------------------------------------------------------------------------------

NOISE_DRAWS = ("toas", "parameter")


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class NoiseArrays:
    """A noise model's arrays as a pytree, with the methods :func:`jaxtiming.noise.draw_noise`
    reads (``sigma_s``, ``ecorr``, ``basis``, ``components``, ``ntoa``, ``psr``), so that the
    noise package's draw runs inside the jitted sweep kernels on traced arrays."""

    sigma: jax.Array      # (N,) white σ [s] (EFAC/EQUAD applied)
    epoch: jax.Array      # (N,) int ECORR epoch, −1 none
    J: jax.Array          # (n_epoch,) ECORR² [s²]
    F: jax.Array          # (N, k) Fourier basis of all GP blocks
    phi: jax.Array        # (k,) prior variances [s²]
    blocks: tuple = ()    # ((name, start, stop), …) static

    psr = "sweep"

    def tree_flatten(self):
        return (self.sigma, self.epoch, self.J, self.F, self.phi), self.blocks

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch, blocks=aux)

    @classmethod
    def from_model(cls, nm):
        ep, J = nm.ecorr()
        F, phi = nm.basis()
        return cls(sigma=jnp.asarray(nm.sigma_s()), epoch=jnp.asarray(ep), J=jnp.asarray(J), F=jnp.asarray(F),
                   phi=jnp.asarray(phi), blocks=tuple((str(n), int(a), int(b)) for n, a, b in nm.blocks))

    @property
    def ntoa(self) -> int:
        return self.sigma.shape[0]

    def sigma_s(self):
        return self.sigma

    def ecorr(self):
        return self.epoch, self.J

    def basis(self, components=None):
        if components is None:
            return self.F, self.phi
        cols = [i for n, a, b in self.blocks if n in components for i in range(a, b)]
        return self.F[:, cols], self.phi[jnp.asarray(cols, dtype=int)]

    def components(self) -> tuple:
        return ("white",) + (("ecorr",) if self.J.shape[0] else ()) + tuple(b[0] for b in self.blocks)


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class Whitener:
    """:func:`jaxtiming.fit.gls_whiten` with its solves precomputed for batches of residuals:
    a* = r Awᵀ (Aw = Σ⁻¹Gᵀ, (k, N), one product instead of a triangular solve per batch), the
    epoch sums as gathers over ``members`` (n_epoch, most TOAs of an epoch; index N: none)
    instead of a scatter-add.  Same algebra, so equal to gls_whiten to rounding."""

    Aw: jax.Array         # (k, N)
    F: jax.Array          # (N, k)
    inv_sqrt_phi: jax.Array   # (k,)
    inv_d: jax.Array      # (N,)
    inv_sqrt_d: jax.Array     # (N,)
    epoch: jax.Array      # (N,) epoch, n_epoch for none
    members: jax.Array    # (n_epoch, m) TOA indices, N for padding
    c: jax.Array          # (n_epoch + 1,) Sherman–Morrison coefficients (0 for none)
    we: jax.Array         # (n_epoch,) √J / (1 + J s)

    def tree_flatten(self):
        return (self.Aw, self.F, self.inv_sqrt_phi, self.inv_d, self.inv_sqrt_d, self.epoch, self.members,
                self.c, self.we), None

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch)

    @classmethod
    def build(cls, fac, F, phi, J):
        d, epoch, c = (np.asarray(x) for x in (fac.d, fac.epoch, fac.c))
        N, ne = len(d), len(c) - 1
        if F.shape[1]:
            G, ssc = np.asarray(fac.G), np.asarray(fac.ssc)
            Aw = scipy.linalg.cho_solve((np.asarray(fac.Lsig), True), G.T / ssc[:, None]) / ssc[:, None]
        else:
            Aw = np.zeros((0, N))
        counts = np.bincount(epoch, minlength=ne + 1)[:ne]
        members = np.full((ne, int(counts.max()) if ne else 0), N, dtype=np.int64)
        for e in range(ne):
            idx = np.flatnonzero(epoch == e)
            members[e, :len(idx)] = idx
        J = np.asarray(J, dtype=np.float64)
        s_e = np.bincount(epoch, weights=1.0 / d, minlength=ne + 1)[:ne]
        return cls(Aw=jnp.asarray(Aw), F=jnp.asarray(F), inv_sqrt_phi=jnp.asarray(1.0 / np.sqrt(phi)),
                   inv_d=jnp.asarray(1.0 / d), inv_sqrt_d=jnp.asarray(1.0 / np.sqrt(d)), epoch=jnp.asarray(epoch),
                   members=jnp.asarray(members), c=jnp.asarray(c), we=jnp.asarray(np.sqrt(J) / (1.0 + J * s_e)))

    def __call__(self, r):
        """w(r) for r (B, N) → (B, N + k + n_epoch), |w(r)|² = rᵀC⁻¹r."""
        if self.Aw.shape[0]:
            a = r @ self.Aw.T
            q = r - a @ self.F.T
            wf = a * self.inv_sqrt_phi
        else:
            q, wf = r, r[:, :0]
        ne = self.we.shape[0]
        if ne == 0:
            return jnp.concatenate([q * self.inv_sqrt_d, wf], axis=-1)
        qd = jnp.concatenate([q * self.inv_d, jnp.zeros_like(q[:, :1])], axis=-1)      # index N: 0
        z = jnp.sum(qd[:, self.members], axis=-1)                                       # (B, ne)
        bstar = jnp.concatenate([self.c[:ne] * z, jnp.zeros_like(z[:, :1])], axis=-1)
        ww = (q - bstar[:, self.epoch]) * self.inv_sqrt_d
        return jnp.concatenate([ww, wf, self.we * z], axis=-1)


@jax.tree_util.register_pytree_node_class
@dataclass(frozen=True)
class GLSKernel:
    """One pulsar's GLS fit and plane-wave fast-path basis (a pytree; see the section notes).

    As :class:`PulsarKernel` with P, L, formal_error of the GLS fit, ``weights`` the white 1/σ²
    (for the wrms; zero on DM rows), ``gw_mask`` (a wideband pulsar's stacked [time; DM] rows: 1
    where the background enters, 0 on the DM measurements; None: every row), and ``Uw``
    (rank, N + k + n_epoch) the left singular vectors of the whitened
    post-fit basis (rows past the rank zero), ``fac`` the GLS factor and ``noise`` its arrays.
    """

    P: jax.Array
    M: jax.Array
    weights: jax.Array
    L: jax.Array
    formal_error: jax.Array
    Q: jax.Array
    Y: jax.Array
    Uw: jax.Array
    tau: jax.Array
    band: jax.Array
    dist_m: jax.Array
    dof: jax.Array
    fac: object
    noise: NoiseArrays
    whiten: Whitener
    gw_mask: jax.Array | None = None      # (N,) 1 on rows the background moves (TOAs), 0 on DM rows

    def tree_flatten(self):
        return (self.P, self.M, self.weights, self.L, self.formal_error, self.Q, self.Y, self.Uw, self.tau,
                self.band, self.dist_m, self.dof, self.fac, self.noise, self.whiten, self.gw_mask), None

    @classmethod
    def tree_unflatten(cls, aux, ch):
        return cls(*ch)

    n_cheb = PulsarKernel.n_cheb
    rank = PulsarKernel.rank
    poly_sine = PulsarKernel.poly_sine


def build_gls_kernel(M, noise_model, t_s, band, *, dist_m, svd_rtol=1e-15, gw_rows=None) -> GLSKernel:
    """Host-side set-up of the GLS sweep for one pulsar: ``noise_model`` a
    :class:`~jaxtiming.noise.NoiseModel` bound to its TOAs (its covariance is the fit's);
    the rest as :func:`build_kernel`.  ``gw_rows`` (N,) bool: the rows the background moves (a
    wideband pulsar's stack [time; DM] of :func:`jaxtiming.noise.stack_dm_rows`: its TOA rows),
    the background basis being zero on the others; None: every row."""
    M = np.asarray(M, dtype=np.float64)
    na = NoiseArrays.from_model(noise_model)
    mask = None if gw_rows is None else np.asarray(gw_rows, dtype=np.float64)
    fac = gls_factor(jnp.asarray(M), na.sigma, na.epoch, na.J, na.F, na.phi)
    cov = np.asarray(fac.cov)
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(np.asarray(fac.Lsig)))):
        raise JaxtimingError(f"{noise_model.psr}: GLS factor failed (noise covariance or MᵀC⁻¹M not positive definite)")
    P = np.asarray(fac.P)
    L = np.linalg.cholesky(0.5 * (cov + cov.T))
    t = np.asarray(t_s, dtype=np.float64)
    tau = t - 0.5 * (t.max() + t.min())
    X = _cached_chebyshev_design(tau, tuple(float(b) for b in band))
    if mask is not None:
        X = X * mask[:, None]
    Q = P @ X
    W = np.asarray(gls_whiten(fac, na.F, na.phi, na.J, jnp.asarray((X - M @ Q).T))).T     # (N + k + ne, 2nc)
    U, S, Vt = np.linalg.svd(W, full_matrices=False)
    rank = int(np.sum(S > S[0] * svd_rtol))
    nc = X.shape[1] // 2
    Qp, Yp = _padded_expansion(Q, S[:rank, None] * Vt[:rank], nc)
    Uw = np.zeros((Yp.shape[0], W.shape[0]))
    Uw[:rank] = U[:, :rank].T
    sig = np.asarray(na.sigma)
    weights = 1.0 / sig**2 if mask is None else mask / sig**2
    return GLSKernel(P=jnp.asarray(P), M=jnp.asarray(M), weights=jnp.asarray(weights), L=jnp.asarray(L),
                     formal_error=jnp.asarray(np.sqrt(np.diag(cov))), Q=jnp.asarray(Qp), Y=jnp.asarray(Yp),
                     Uw=jnp.asarray(Uw), tau=jnp.asarray(tau), band=jnp.asarray([float(b) for b in band]),
                     dist_m=jnp.asarray(float(dist_m)), dof=jnp.asarray(float(M.shape[0] - M.shape[1])),
                     fac=fac, noise=na, whiten=Whitener.build(fac, np.asarray(na.F), np.asarray(na.phi),
                                                              np.asarray(na.J)),
                     gw_mask=None if mask is None else jnp.asarray(mask))


def noise_draws(kern: GLSKernel, keys):
    """The noise model's realisations at the TOAs (B, N) [s]: ``keys`` (B, 3) uint32 rows
    (the block's key data, the realisation's index in its block), realisation key
    ``fold_in(block key, index)``, then :func:`jaxtiming.noise.draw_noise` (its component streams)."""
    def one(row):
        k = jax.random.fold_in(row[:2], row[2])
        return draw_noise(k, kern.noise)["total"]

    return jax.vmap(one)(keys)


def _gls_noise_finish(kern, dp_gw, y, n, white: bool):
    """Fast path: the drawn noise ``n`` (B, N) fitted by P and its χ² terms (section notes)."""
    if not white:
        return dp_gw, jnp.sum(y * y, -1)
    dpn = n @ kern.P.T
    post = n - dpn @ kern.M.T
    wn = kern.whiten(post)
    t = wn @ kern.Uw.T
    return dp_gw + dpn, jnp.sum(y * y, -1) + 2.0 * jnp.sum(y * t, -1) + jnp.sum(wn * wn, -1)


def _gls_out(kern, dp, chi2):
    scaled = kern.formal_error * jnp.sqrt(chi2 / kern.dof)[..., None]
    return dp, scaled, chi2, jnp.sqrt(chi2 / jnp.sum(kern.weights)) * 1e6


def gls_fast_batch(kern: GLSKernel, spectrum, u, g, z_par, z_chi, keys, amplitude, *, pulsar_term: bool,
                   white: bool, n_sources: int, poly_sine: bool, noise_draw: str):
    """GLS fast path: as :func:`fast_batch`, plus ``keys`` (B, 3) for the noise draws
    (``noise_draw="toas"``; ``"parameter"`` uses ``z_par``, ``z_chi`` instead).  ``white``: inject
    the noise model's noise (False: the background alone, fitted by GLS)."""
    amp, w, psi = _sinusoids(kern, u, g, amplitude, spectrum, pulsar_term, n_sources, poly_sine)
    x = _chebyshev_coefficients(amp, w, psi, *kern.band, kern.n_cheb)
    y = x @ kern.Y.T
    dp_gw = x @ kern.Q.T
    if noise_draw == "parameter":
        return _finish(kern, dp_gw, jnp.sum(y * y, -1), z_par, z_chi, white)
    n = noise_draws(kern, keys) if white else None
    return _gls_out(kern, *_gls_noise_finish(kern, dp_gw, y, n, white))


def gls_direct_batch(kern: GLSKernel, spectrum, u, g, z_par, z_chi, keys, amplitude, *, pulsar_term: bool,
                     white: bool, n_sources: int, poly_sine: bool, noise_draw: str):
    """GLS direct path: explicit residuals (background + the drawn noise) at every TOA fitted by
    :func:`jaxtiming.fit.gls_apply`; same inputs and outputs as :func:`gls_fast_batch`."""
    amp, w, psi = _sinusoids(kern, u, g, amplitude, spectrum, pulsar_term, n_sources, poly_sine)
    R = direct_residuals(kern, amp, w, psi)
    if noise_draw == "parameter":
        dp, _, chi2 = gls_apply(kern.fac, R)
        return _finish(kern, dp, chi2, z_par, z_chi, white)
    if white:
        R = R + noise_draws(kern, keys)
    dp, _, chi2 = gls_apply(kern.fac, R)
    return _gls_out(kern, dp, chi2)
