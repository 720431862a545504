"""Gaussian (Fourier-basis) GW-background generator.

A stationary Gaussian process with one-sided PSD P(f) = h_c(f)^2 / (12 pi^2 f^3) [s^2/Hz] over the
band [flo, fhi], written as R_a(t) = sum_i [x_ai sin(2 pi f_i t) + y_ai cos(2 pi f_i t)] with
(x_ai), (y_ai) ~ N(0, s_i^2 Gamma) across pulsars a (Gamma = ``orf_matrix``: diagonal 1 with the
pulsar term, HD off the diagonal), then the mean over each pulsar's TOAs removed.  A sinusoid
pair of variance s^2 has mean square s^2, so E[R(t)^2] = sum_i s_i^2 and the auto/cross spectra
are P(f) and Gamma_HD(zeta) P(f): the normalisation of the plane-wave generator (``planewave``),
whose un-fitted mean square with the pulsar term is also the integral of P over the band.

Frequency grid (``fourier_grid``): n_freqs bins with log-spaced edges from flo to fhi exactly.

- ``sampling='fixed'`` (default): exactly Gaussian; f_i = P-weighted mean frequency of the bin
  and s_i^2 = integral_bin P df (24-point Gauss-Legendre in ln f).  The variance of a fitted
  parameter p is then a one-point quadrature per bin of integral P |G_p(f)|^2 df (G_p: the fit's
  response to a unit sinusoid), exact for G_p linear across the bin, so its error is
  O((Delta ln f)^2) where |G_p|^2 is smooth; features of width 1/T at frequency f (a yearly
  astrometric term) need Delta ln f << 1/(f T).  Measured against a 20000-bin grid, T = 10 yr,
  band (0.01/T, 1e-7 Hz): with n_freqs = 200 the post-fit mean square and the variance of every
  parameter of a quadratic (offset, F0, F1) and of a quadratic + annual sin/cos design are low
  by <= 0.05 % (n = 100: <= 0.2 %; n = 50: the annual cosine is 23 % low), see
  tests/gwb/test_gwb_fourier.py.
- ``sampling='random'``: one frequency per bin and realisation, drawn from the bin's local power
  law P_loc (exact for power laws) with variance s^2(f) = S_loc P(f)/P_loc(f), S_loc = integral
  of P_loc over the bin.  Averaged over the frequency draw the covariance is EXACTLY
  sum_i integral_bin P(f) cos(2 pi f tau) df, so every fitted parameter's variance is unbiased
  whatever n_freqs and design matrix.  The price: Gaussian given the frequencies, a scale
  mixture marginally (slightly heavier tails, like the plane-wave generator).

Transforms: ``simulate_fourier`` is jit- and vmap-safe in ``key`` and ``amplitude`` (band,
spectrum, n_freqs, orf, sampling static; t_s and psr_dirs may be traced when ``band`` is given).
Batching axes: (amplitude, realisation, pulsar, toa).

The second half of this module holds the kernels shared with ``planewave``: fast, float64
evaluation of sums of sinusoids at arbitrary frequencies (``sum_sinusoids``, ``sincos``).

References
----------
Jenet et al. 2006, ApJ 653, 1571 (residual PSD); Chamberlin et al. 2014 and libstempo
``createGWB`` (frequency-domain GWB); van Haasteren et al. 2009; enterprise
``createfourierdesignmatrix_red`` (sin/cos column order).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.orf import orf_cholesky
from jaxtiming.gwb.spectra import as_spectrum, band_from

__all__ = [
    "FourierGrid", "fourier_grid", "fourier_basis", "draw_frequencies", "simulate_fourier",
    "sum_sinusoids", "sum_plan", "sum_kernel", "scan_blocks", "chebyshev_order", "demean",
    "concrete_times", "sincos", "SUM_METHODS",
]

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


class FourierGrid(NamedTuple):
    """Host-side (numpy) grid for unit amplitude A = 1.

    edges (n+1,) [Hz]; f_fixed (n,) P-weighted mean frequency [Hz]; var_fixed (n,) integral of
    P over each bin [s^2]; g (n,) local power-law index of P; s_loc (n,) integral of the local
    power law over each bin [s^2].
    """
    edges: np.ndarray
    f_fixed: np.ndarray
    var_fixed: np.ndarray
    g: np.ndarray
    s_loc: np.ndarray


def _psd_np(spectrum, f):
    """P(f) at A = 1 as numpy, evaluated eagerly even while a jit/vmap trace is active."""
    with jax.ensure_compile_time_eval():
        return np.asarray(spectrum.psd(np.asarray(f, dtype=float), 1.0), dtype=float)


def fourier_grid(band, spectrum, n_freqs):
    """Band-edge-exact log-spaced bins and their PSD integrals (see module notes). Host-side."""
    band, spectrum = band_from(band), as_spectrum(spectrum)
    n = int(n_freqs)
    if n < 1:
        raise JaxtimingError(f"n_freqs must be >= 1, got {n_freqs}")
    edges = np.exp(np.linspace(math.log(band[0]), math.log(band[1]), n + 1))
    edges[0], edges[-1] = band
    lo, hi = edges[:-1], edges[1:]
    u = 0.5 * (np.log(lo) + np.log(hi))[:, None] + 0.5 * np.log(hi / lo)[:, None] * _GL_X[None, :]
    fn = np.exp(u)
    w = 0.5 * np.log(hi / lo)[:, None] * _GL_W[None, :] * fn        # d f = f d ln f
    pn = _psd_np(spectrum, fn)
    var = np.sum(w * pn, axis=1)
    fmean = np.sum(w * pn * fn, axis=1) / var
    plo, phi_ = _psd_np(spectrum, lo), _psd_np(spectrum, hi)
    g = -np.log(phi_ / plo) / np.log(hi / lo)
    s_loc = plo * lo * _int_pow(hi / lo, 1.0 - g)
    return FourierGrid(edges, fmean, var, g, s_loc)


def _int_pow(ratio, e):
    """integral_1^ratio x^(e-1) dx = (ratio^e - 1)/e (ln ratio at e = 0)."""
    small = np.abs(e) < 1e-9
    es = np.where(small, 1.0, e)
    return np.where(small, np.log(ratio), (ratio**es - 1.0) / es)


def draw_frequencies(key, grid, spectrum):
    """One frequency per bin from the local power law P_loc, and its variance s^2(f) [s^2] at
    A = 1 (module notes, ``sampling='random'``).  jit/vmap-safe in ``key``."""
    spectrum = as_spectrum(spectrum)
    lo, hi = grid.edges[:-1], grid.edges[1:]
    e = 1.0 - grid.g
    small = np.abs(e) < 1e-9
    es = np.where(small, 1.0, e)
    uu = jax.random.uniform(key, lo.shape)
    f_pow = lo * (1.0 + uu * ((hi / lo) ** es - 1.0)) ** (1.0 / es)
    f = jnp.where(small, lo * (hi / lo) ** uu, f_pow)
    p_loc = _psd_np(spectrum, lo) * (f / lo) ** (-grid.g)
    return f, grid.s_loc * spectrum.psd(f, 1.0) / p_loc


def fourier_basis(t_s, freqs):
    """Fourier design matrix (..., N, 2n): columns [sin(2 pi f_1 t), cos(2 pi f_1 t), sin(2 pi f_2 t),
    ...] (enterprise order), t_s [s], freqs [Hz].  Safe under jit, vmap, grad."""
    arg = 2.0 * jnp.pi * jnp.asarray(t_s, dtype=float)[..., :, None] * jnp.asarray(freqs)[..., None, :]
    return jnp.stack(sincos(arg), axis=-1).reshape(arg.shape[:-1] + (-1,))


def simulate_fourier(key, t_s, psr_dirs, spectrum, amplitude, *, band=None, n_freqs=200, orf="hd",
                     pulsar_term=True, sampling="fixed", mask=None, subtract_mean=True):
    """Gaussian GWB residuals [s] with PSD h_c^2/(12 pi^2 f^3) over ``band``.

    Parameters
    ----------
    key : PRNG key.  t_s : (N,) or (P, N) times [s] from one common epoch.
    psr_dirs : (3,) / (P, 3) unit vectors, or None for one pulsar.
    spectrum : ``Spectrum`` or string; amplitude : A (h_c at 1/yr; may be traced).
    band : (flo, fhi) [Hz], a ``BANDS`` name, or None (the spectrum's band, else Tempo2's default
        (0.01/span, 1/day) from the concrete t_s).
    n_freqs : number of log-spaced bins.  orf : 'hd' | 'none' | 'monopole' | 'dipole'.
    pulsar_term : auto-correlation 1 (True) or 1/2 (earth term only) for 'hd'/'none'.
    sampling : 'fixed' (exactly Gaussian) or 'random' (unbiased covariance), see module notes.
    mask : (P, N) real-TOA mask for padded rows; subtract_mean : remove the mean over TOAs.

    Returns (N,) or (P, N) residuals [s], exactly linear in ``amplitude`` for a fixed key.
    """
    spectrum = as_spectrum(spectrum)
    if band is None:
        band = spectrum.band if spectrum.band is not None else band_from(None, float(np.ptp(np.asarray(t_s))))
    if sampling not in ("random", "fixed"):
        raise JaxtimingError(f"sampling must be 'random' or 'fixed', got {sampling!r}")
    grid = fourier_grid(band, spectrum, n_freqs)
    t = jnp.asarray(t_s, dtype=float)
    single = t.ndim == 1
    t2 = t[None] if single else t
    npsr = t2.shape[0]
    if psr_dirs is None:
        if npsr != 1:
            raise JaxtimingError("psr_dirs is required for more than one pulsar")
        dirs = jnp.array([[0.0, 0.0, 1.0]])
    else:
        dirs = jnp.atleast_2d(jnp.asarray(psr_dirs, dtype=float))
    chol = orf_cholesky(dirs, orf, pulsar_term=pulsar_term)
    kf, kc = jax.random.split(key)
    if sampling == "random":
        f, var = draw_frequencies(kf, grid, spectrum)
    else:
        f, var = jnp.asarray(grid.f_fixed), jnp.asarray(grid.var_fixed)
    xi = jax.random.normal(kc, (npsr, 2 * f.shape[0]))
    coef = amplitude * jnp.repeat(jnp.sqrt(var), 2)[None, :] * (chol @ xi)     # (P, 2n)
    r = jnp.einsum("pnk,pk->pn", fourier_basis(t2, f), coef)
    if subtract_mean:
        r = demean(r, None if mask is None else jnp.atleast_2d(jnp.asarray(mask)))
    return r[0] if single else r

# ---------------------------------------------------------------------------------------------
# Sums of sinusoids at arbitrary frequencies, R(t) = sum_k amp_k cos(w_k t + psi_k).  The
# plane-wave generator reduces to this sum (planewave.py), and so would a random-frequency
# Fourier basis.  Methods (all float64):
#   'bracket'   broadcast over (TOA, source block) with XLA's cos: the reference.
#   'polycos'   the same broadcast with ``sincos`` below (Cody-Waite + Taylor, ~10x faster than
#               XLA's CPU cos at the same 1e-16 accuracy).
#   'chebyshev' time cut into B equal blocks of half-width h; per source, e^{i w h x} (|x| <= 1)
#               is replaced by its M-point Chebyshev interpolant, so the sum becomes real matrix
#               products (B x K)(K x M) plus an M-term Chebyshev sum per TOA.  Per term the error
#               is <= 4 sum_{m>=M} (z/2)^m/m!, z = 2 pi fmax h (interpolation error <= 2 x the
#               neglected Chebyshev coefficients 2|J_m(z)| <= 2 (z/2)^m/m!; Trefethen, ATAP,
#               Thm 4.2), kept below ``tol``.  (h, M) minimise a cost model (ns on a 2-core x86).
#   'auto'      'chebyshev' or 'polycos', whichever the cost model says is cheaper (chebyshev
#               wins when a block of width 2h holds many more TOAs than M, e.g. fhi = 1e-7 Hz).
# A float32 variant (float64 phase per block of TOAs, float32 offsets and polynomial cosine) was
# measured at the speed of 'polycos' on this CPU (0.4-0.7 G evals/s) with errors ~1e-7 of the
# pre-fit rms (0.6 ns at 8 us rms), so it is not provided.
# Memory is bounded by a lax.scan over blocks of ``block`` sources: (N x block) per step times
# the vmapped batch.  block=None picks 64 for the broadcasts (near the optimum alone and under a
# vmap of 8) and 256 for 'chebyshev' (larger matrix products).
# ---------------------------------------------------------------------------------------------

SUM_METHODS = ("bracket", "polycos", "chebyshev", "auto")
TWO_PI = 2.0 * math.pi
_P1, _P1T = 3.14159265346825122834e+00, 1.21542010130123844986e-10   # pi = _P1 + _P1T (fdlibm)
_CK = [(-1) ** k / math.factorial(2 * k) for k in range(11)]
_SK = [(-1) ** k / math.factorial(2 * k + 1) for k in range(11)]
_NS_POLYCOS = 1.6                # cost model: ns per (source, TOA) of 'polycos'


def sincos(x):
    """float64 (sin x, cos x): Cody-Waite reduction r = x - n pi (|r| <= pi/2; n pi exact for
    |x| < 3e6) and Taylor polynomials of degree 21/20 (truncation < 3e-17).  Error <= 3e-16 plus
    ~eps |x| (the argument's own rounding).  jit/vmap/grad-safe."""
    n = jnp.round(x * (1.0 / math.pi))
    r = (x - n * _P1) - n * _P1T
    y = r * r
    c, s = _CK[-1], _SK[-1]
    for k in range(9, -1, -1):
        c, s = c * y + _CK[k], s * y + _SK[k]
    sign = 1.0 - 2.0 * (n - 2.0 * jnp.floor(0.5 * n))
    return sign * s * r, sign * c


def scan_blocks(fn, init, arrays, fills, block):
    """init + sum_b fn(*block_b) over blocks of the last axis (padded with ``fills``)."""
    k = arrays[0].shape[-1]
    block = max(1, min(block, k))
    nb = -(-k // block)
    pad = nb * block - k
    xs = tuple(jnp.concatenate([x, jnp.full((pad,), v, x.dtype)]).reshape(nb, block)
               for x, v in zip(arrays, fills))
    out, _ = lax.scan(lambda c, b: (c + fn(*b), None), init, xs)
    return out


def batched_sinusoid_sum(amp, w, psi, tau, block: int = 128):
    """R[..., n] = Σ_k amp[..., k] cos(w[..., k] τ_n + ψ[..., k]) for batches of source sets.

    ``amp``, ``w`` [rad/s], ``psi`` (..., K); ``tau`` (N,) [s].  The sources are summed in
    ``lax.scan`` blocks of ``block`` (padded with zero amplitudes, which add exact zeros), so memory
    is O(batch · N · block).  The one direct sinusoid sum of the sweep kernels (single pulsar and
    array).  JAX; jit/vmap-safe.
    """
    K = amp.shape[-1]
    nb = -(-K // block)
    pad = nb * block - K
    amp, w, psi = (jnp.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, pad)]) for x in (amp, w, psi))

    def body(acc, blk):
        a, ww, ps = blk
        ph = ww[..., None, :] * tau[:, None] + ps[..., None, :]
        return acc + jnp.sum(a[..., None, :] * sincos(ph)[1], -1), None

    split = [jnp.moveaxis(x.reshape(*x.shape[:-1], nb, block), -2, 0) for x in (amp, w, psi)]
    R, _ = lax.scan(body, jnp.zeros(amp.shape[:-1] + tau.shape), split)
    return R


def chebyshev_order(z, tol):
    """Smallest M with 4 sum_{m>=M} (z/2)^m / m! <= tol: the M-point Chebyshev interpolant of
    e^{i z x} on [-1, 1] then errs by at most ``tol`` (|a_m| = 2|J_m(z)| <= 2 (z/2)^m/m!)."""
    def tail(m):
        return 4.0 * sum(math.exp(j * math.log(z / 2.0) - math.lgamma(j + 1.0)) for j in range(m, m + 400))
    m = 1
    while tail(m) > tol and m < 1024:
        m += 1
    return m


def _cheb_statics(tmin, tmax, fmax, tol, n_toa, n_src):
    """((t0, h, B, M, Q), cost [ns]) minimising the cost model over z = w_max h."""
    span, wmax = max(tmax - tmin, 0.0), TWO_PI * fmax
    best = None
    for z in (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0):
        m = chebyshev_order(z, tol)
        b = max(1, math.ceil(span * wmax / (2.0 * z)))
        q = max(1, math.isqrt(b - 1) + 1)
        cost = n_src * (4 * m + 4 * (b / q + q) + 0.1 * b * m + 0.2 * m * m + 2 * b) + n_toa * m
        if best is None or cost < best[0]:
            best = (cost, b, m, q)
    cost, b, m, q = best
    h = span / (2.0 * b) if span > 0 else 1.0
    return (float(tmin), float(h), int(b), int(m), int(q)), cost


def _cheb_arrays(t, statics):
    """Block index of every TOA and T_m(x) at its position x in the block, m < M."""
    t0, h, b, m, _ = statics
    blk = np.clip(np.floor((t - t0) / (2.0 * h)).astype(np.int64), 0, b - 1)
    x = np.clip((t - (t0 + h + 2.0 * h * blk)) / h, -1.0, 1.0)
    tm = np.empty(t.shape + (m,))
    tm[..., 0] = 1.0
    if m > 1:
        tm[..., 1] = x
    for j in range(2, m):
        tm[..., j] = 2.0 * x * tm[..., j - 1] - tm[..., j - 2]
    return jnp.asarray(blk.astype(np.int32)), jnp.asarray(tm)


def concrete_times(t_s, method):
    """The TOAs as a numpy array; a clear error when they are traced."""
    try:
        return np.asarray(t_s, dtype=float)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        raise JaxtimingError(f"method {method!r} builds a host-side plan from the TOAs: pass t_s as a "
                             "concrete array (close over it under jit), or use 'polycos'") from None


def sum_plan(method, t_s, fmax, tol, n_src):
    """Host-side plan ``(method, arrays, statics)`` for (N,) or (P, N) TOAs; 'auto' resolves to
    'chebyshev' or 'polycos'.  ``arrays`` (chebyshev only) have a leading pulsar axis."""
    if method not in SUM_METHODS:
        raise JaxtimingError(f"unknown method {method!r}; known: {list(SUM_METHODS)}")
    if method in ("bracket", "polycos"):
        return method, None, None
    t_np = concrete_times(t_s, method)
    if fmax is None:
        raise JaxtimingError(f"method {method!r} needs fmax (the band's fhi) when sources are traced")
    st, cost = _cheb_statics(float(t_np.min()), float(t_np.max()), float(fmax), tol, t_np.shape[-1], n_src)
    if method == "auto" and cost >= _NS_POLYCOS * n_src * t_np.shape[-1]:
        return "polycos", None, None
    return "chebyshev", _cheb_arrays(np.atleast_2d(t_np), st), st


def sum_kernel(method, amp, w, psi, t, plan, statics, block):
    """sum_k amp_k cos(w_k t + psi_k) (K,) -> (N,) for one pulsar: 'bracket'/'polycos' use ``t``,
    'chebyshev' the host-built ``plan`` arrays of this pulsar and ``statics``."""
    fills = (0.0, 1.0, 0.0)
    if block is None:
        block = 256 if method == "chebyshev" else 64
    if method in ("bracket", "polycos"):
        cos = jnp.cos if method == "bracket" else (lambda x: sincos(x)[1])
        fn = lambda a, wk, p: cos(t[:, None] * wk[None, :] + p[None, :]) @ a  # noqa: E731  (N, b)(b,)
        return scan_blocks(fn, jnp.zeros(t.shape), (amp, w, psi), fills, block)
    blk, tm = plan
    t0, h, nb, m, q = statics
    nq = -(-nb // q)
    theta = math.pi * (np.arange(m) + 0.5) / m
    nodes = jnp.asarray(np.cos(theta))
    dct = (2.0 / m) * np.cos(np.outer(theta, np.arange(m)))
    dct[:, 0] *= 0.5
    dct = jnp.asarray(dct)

    def fn(a, wk, p):
        sn, cs = sincos((wk * h)[:, None] * nodes[None, :])  # e^{i z x_n}, z = w h
        cr, ci = cs @ dct, sn @ dct                            # Chebyshev coefficients (K, M)
        # block centre t0 + h + 2h (j Q + r): e^{i w c} = e^{i aq_j} e^{i ar_r}, O(K (B/Q + Q)) trig
        aq = (p + wk * (t0 + h))[None, :] + (wk * (2.0 * h * q))[None, :] * jnp.arange(nq)[:, None]
        sq, cq = sincos(aq)
        sr, cr_ = sincos((2.0 * h * wk)[None, :] * jnp.arange(q)[:, None])

        def one(rot):                                          # a loop, so that XLA cannot fuse
            c1, s1 = rot                                       # the trig into every (block, source)
            return (a * (cq * c1 - sq * s1)) @ cr - (a * (sq * c1 + cq * s1)) @ ci
        out = lax.map(one, (cr_, sr))                          # (Q, nq, M) Re coefficients
        return jnp.swapaxes(out, 0, 1).reshape(nq * q, m)[:nb]
    coef = scan_blocks(fn, jnp.zeros((nb, m)), (amp, w, psi), fills, block)
    return jnp.sum(tm * coef[blk], axis=-1)


def sum_sinusoids(amp, omega, psi, t_s, *, method="polycos", fmax=None, tol=1e-13, block=None):
    """R(t) = sum_k amp_k cos(omega_k t + psi_k) [amp units] at the TOAs ``t_s`` (N,) [s].

    ``method``: 'bracket', 'polycos', 'chebyshev' or 'auto' (notes above; 'chebyshev' needs
    ``fmax`` >= max omega / 2 pi [Hz], default from a concrete omega, and errs by at most
    tol * sum|amp|).  jit/vmap-safe in amp, omega, psi; 'chebyshev'/'auto' need concrete t_s.
    """
    if method in ("chebyshev", "auto") and fmax is None:
        try:
            fmax = float(np.max(np.asarray(omega))) / TWO_PI
        except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
            raise JaxtimingError(f"omega is traced: pass fmax= for method {method!r}") from None
    method, plan, st = sum_plan(method, t_s, fmax, tol, amp.shape[-1])
    plan = None if plan is None else tuple(x[0] for x in plan)
    t = None if plan is not None else jnp.asarray(t_s, dtype=float)
    return sum_kernel(method, amp, omega, psi, t, plan, st, block)


def demean(r, mask=None):
    """r minus its mean over the last (TOA) axis; with ``mask`` the mean is over the real TOAs
    and padded entries are returned as 0."""
    if mask is None:
        return r - jnp.mean(r, axis=-1, keepdims=True)
    m = jnp.asarray(mask, dtype=r.dtype)
    return (r - jnp.sum(r * m, -1, keepdims=True) / jnp.sum(m, -1, keepdims=True)) * m
