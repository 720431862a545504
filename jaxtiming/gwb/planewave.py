"""Plane-wave GW-background generator, faithful to Tempo2's GWbkgrd plugin.

The background is N plane waves (Hobbs et al. 2009, Sect. 3; gwb.md Sect. 1).  Source k has a
propagation direction k_g (cos theta ~ U(-1, 1), phi ~ U(0, 2 pi)), a log-uniform (or uniform)
frequency f_k, a phase phi_k ~ U(0, 2 pi) and Gaussian amplitudes A+, Ax of standard deviation
h_c(f) sqrt(ln(fhi/flo)/N).  With H = A+ (th th^T - ph ph^T) + Ax (th ph^T + ph th^T) and
cos mu = k_p . k_g, its residual at time t (from ONE epoch common to all pulsars) is

    R_k(t) = F_k [sin(phi_k + w_k t) - sin(phi_k + w_k t - Delta_k)] / w_k,
    F_k = k_p^T H k_p / (2 (1 + cos mu)),   Delta_k = w_k D (1 + cos mu) / c,

and the residuals are the sum over k minus its mean over the TOAs.

Reduced form (exact rewrite, used by every ``method`` except 'direct'): the bracket equals
2 sin(Delta/2) cos(w t + phi - Delta/2), and in the pulsar frame F = (1 - cos mu)/2 (A+ cos 2b
+ Ax sin 2b) with b the polarisation angle seen from the pulsar (F+^2 + Fx^2 = (1-cos mu)^2/4).
So R(t) = sum_k amp_k cos(w_k t + psi_k): one cosine per source and TOA instead of two sines.
``fourier.sum_sinusoids`` evaluates that sum by 'bracket' (XLA cos, the float64 reference of
the fast paths), 'polycos' (float64 polynomial cosine, same accuracy, ~10x faster), 'chebyshev'
(blocked Chebyshev interpolation in time turned into matrix products, error <= ``tol`` x
sum|amp|) or 'auto' (the cheaper of the last two for these TOAs and band; ``fast=True``).

Transforms: every function is a pure function of arrays.  ``draw_sources`` / ``simulate_*`` are
jit- and vmap-safe in ``key`` and ``amplitude`` (band, spectrum, sizes static).  'chebyshev' and
'auto' build a host-side plan from the TOAs, so ``t_s`` must be concrete (close over it, or pass
it with ``in_axes=None`` under vmap); the other methods also accept traced t_s.
Memory is bounded by a ``lax.scan`` over blocks of ``block`` sources.  Batching axes:
(amplitude, realisation, pulsar, toa).

References
----------
Hobbs, Jenet, Verbiest et al. 2009, MNRAS 394, 1945, eqs. 8-11; Tempo2 ``GWsim.C``
(``GWbackground``, ``setupGW``, ``calculateResidualGW``); Ellis, McLaughlin & Verbiest 2012,
Sect. 2.2-2.3.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.constants import C
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.fourier import concrete_times, demean, scan_blocks, sincos, sum_kernel, sum_plan
from jaxtiming.gwb.spectra import as_spectrum, band_from

__all__ = [
    "Sources", "ReducedSources", "draw_sources", "draw_reduced_sources", "antenna_patterns",
    "planewave_residuals", "planewave_residuals_reduced", "planewave_residuals_array",
    "simulate_planewave", "METHODS", "reduced_amplitude", "source_bracket", "gwbkgrd_sources",
]

METHODS = ("direct", "bracket", "polycos", "chebyshev", "auto")
TWO_PI = 2.0 * math.pi


class Sources(NamedTuple):
    """One GWbkgrd source set, arrays of shape (..., K): cos theta, phi [rad] of the propagation
    direction, frequency f [Hz], phase [rad], amplitudes a_plus, a_cross (strain)."""
    cos_theta: jax.Array
    phi: jax.Array
    f: jax.Array
    phase: jax.Array
    a_plus: jax.Array
    a_cross: jax.Array


class ReducedSources(NamedTuple):
    """Single-pulsar equivalent draw: cos mu, f [Hz], phase [rad] and the effective amplitude
    a = A+ F+ + Ax Fx (see ``draw_reduced_sources``)."""
    cos_mu: jax.Array
    f: jax.Array
    phase: jax.Array
    a: jax.Array


def _check_spacing(spacing):
    if spacing not in ("log", "linear"):
        raise JaxtimingError(f"spacing must be 'log' or 'linear', got {spacing!r}")


def _draw_f_std(key, n, band, spectrum, amplitude, spacing):
    """Frequencies and per-source amplitude std (Tempo2 ``GWbackground``)."""
    flo, fhi = band
    u = jax.random.uniform(key, (n,))
    if spacing == "log":
        f = flo * (fhi / flo) ** u
        return f, spectrum.hc(f, amplitude) * math.sqrt(math.log(fhi / flo) / n)
    f = flo + u * (fhi - flo)
    return f, spectrum.hc(f, amplitude) * jnp.sqrt((fhi - flo) / (n * f))


def draw_sources(key, n_sources, band, spectrum, amplitude, *, spacing="log"):
    """Draw a GWbkgrd source set (gwb.md Sect. 1; Tempo2 ``GWbackground``).

    Parameters
    ----------
    key : PRNG key; n_sources : int (static); band : (flo, fhi) [Hz] or a ``BANDS`` name;
    spectrum : ``Spectrum`` or string; amplitude : A of h_c at 1/yr (may be traced).
    spacing : 'log' (f = flo (fhi/flo)^U, std = h_c sqrt(ln(fhi/flo)/N)) or 'linear'
        (f ~ U(flo, fhi), std = h_c sqrt((fhi - flo)/(N f))).

    Returns ``Sources`` of shape (n_sources,).  Safe under jit and vmap (key, amplitude).
    """
    _check_spacing(spacing)
    band, spectrum = band_from(band), as_spectrum(spectrum)
    k = jax.random.split(key, 6)
    f, std = _draw_f_std(k[2], n_sources, band, spectrum, amplitude, spacing)
    return Sources(
        cos_theta=jax.random.uniform(k[0], (n_sources,), minval=-1.0, maxval=1.0),
        phi=TWO_PI * jax.random.uniform(k[1], (n_sources,)), f=f,
        phase=TWO_PI * jax.random.uniform(k[3], (n_sources,)),
        a_plus=std * jax.random.normal(k[4], (n_sources,)),
        a_cross=std * jax.random.normal(k[5], (n_sources,)))


def draw_reduced_sources(key, n_sources, band, spectrum, amplitude, *, spacing="log"):
    """Draw the single-pulsar reduced source set directly: cos mu ~ U(-1, 1), f and phase as in
    ``draw_sources``, a = (1 - cos mu)/2 * N(0, std(f)^2).

    Proof that this is the distribution of (cos mu, f, phase, A+ F+ + Ax Fx) under
    ``draw_sources`` for ANY fixed pulsar: k_g is isotropic, so cos mu = k_p . k_g ~ U(-1, 1)
    (Archimedes).  Writing k_p = p th + q ph + cos mu k_g gives p^2 + q^2 = sin^2 mu, hence
    F+ = (1 - cos mu) cos 2b / 2, Fx = (1 - cos mu) sin 2b / 2 with b = atan2(q, p), a function of
    the direction only.  Given the direction and f, (A+, Ax) are iid N(0, std^2) independent of
    it, so A+ cos 2b + Ax sin 2b ~ N(0, std^2) whatever b, and is independent of the direction
    given f.  f and the phase are independent of everything else.  The residual of one pulsar
    depends on a source only through (cos mu, f, phase, a), and sources are iid, so the residual
    series has the same law.  Safe under jit and vmap.
    """
    _check_spacing(spacing)
    band, spectrum = band_from(band), as_spectrum(spectrum)
    k = jax.random.split(key, 4)
    f, std = _draw_f_std(k[1], n_sources, band, spectrum, amplitude, spacing)
    cmu = jax.random.uniform(k[0], (n_sources,), minval=-1.0, maxval=1.0)
    return ReducedSources(cos_mu=cmu, f=f, phase=TWO_PI * jax.random.uniform(k[2], (n_sources,)),
                          a=0.5 * (1.0 - cmu) * std * jax.random.normal(k[3], (n_sources,)))


def _dots(cos_theta, phi, psr_dir):
    """p = k_p . theta_hat, q = k_p . phi_hat, cos mu = k_p . k_g (Tempo2 ``setupGW``)."""
    kp = jnp.asarray(psr_dir, dtype=float)
    kp = kp / jnp.linalg.norm(kp)
    st = jnp.sqrt(jnp.clip(1.0 - cos_theta**2, 0.0))
    sp, cp = sincos(phi)
    p = kp[0] * cos_theta * cp + kp[1] * cos_theta * sp - kp[2] * st
    q = -kp[0] * sp + kp[1] * cp
    cmu = kp[0] * st * cp + kp[1] * st * sp + kp[2] * cos_theta
    return p, q, cmu


def antenna_patterns(cos_theta, phi, psr_dir):
    """Unit-amplitude responses (F+, Fx, cos mu), F = k_p^T e k_p / (2 (1 + cos mu)) with
    e+ = th th^T - ph ph^T, ex = th ph^T + ph th^T; 0 where 1 + cos mu = 0 (Tempo2).  jit/vmap-safe."""
    p, q, cmu = _dots(cos_theta, phi, psr_dir)
    ok = (1.0 + cmu) != 0.0
    den = jnp.where(ok, 2.0 * (1.0 + cmu), 1.0)
    return jnp.where(ok, (p * p - q * q) / den, 0.0), jnp.where(ok, 2.0 * p * q / den, 0.0), cmu


def reduced_amplitude(src, psr_dir):
    """(cos mu, a) with a = (1 - cos mu)/2 (A+ cos 2b + Ax sin 2b): the pulsar-frame identity."""
    p, q, cmu = _dots(src.cos_theta, src.phi, psr_dir)
    s2 = p * p + q * q
    ok = (s2 > 0.0) & ((1.0 + cmu) != 0.0)
    s2 = jnp.where(ok, s2, 1.0)
    pol = jnp.where(ok, (src.a_plus * (p * p - q * q) + src.a_cross * 2.0 * p * q) / s2, 0.0)
    return cmu, 0.5 * (1.0 - cmu) * pol


def source_bracket(cmu, a, f, phase, dist, pulsar_term):
    """amp, omega, psi with R(t) = sum amp cos(omega t + psi) (earth - pulsar bracket identity)."""
    w = TWO_PI * f
    if pulsar_term:
        delta = w * dist * (1.0 + cmu) / C
        on = jnp.asarray(dist) > 0          # D = 0 switches the pulsar term off (Tempo2)
        amp = jnp.where(on, 2.0 * a * sincos(0.5 * delta)[0] / w, a / w)
        psi = jnp.where(on, phase - 0.5 * delta, phase - 0.5 * math.pi)
    else:
        amp, psi = a / w, phase - 0.5 * math.pi
    return amp, w, psi - TWO_PI * jnp.round(psi / TWO_PI)


def _direct(src, t, psr_dir, dist, pulsar_term, block):
    """Tempo2 ``calculateResidualGW`` verbatim (float64 instead of long double)."""
    fp, fx, cmu = antenna_patterns(src.cos_theta, src.phi, psr_dir)
    amp = src.a_plus * fp + src.a_cross * fx
    w = TWO_PI * src.f
    pt = 0.0 if not pulsar_term else jnp.where(jnp.asarray(dist) > 0, 1.0, 0.0)
    lag = w * dist * (1.0 + cmu) / C

    def fn(a, wk, ph, dl):                  # (N, block) layout: XLA's fast matrix-vector order
        earth = jnp.sin(ph[None, :] + wk[None, :] * t[:, None])
        psr = jnp.sin(ph[None, :] - dl[None, :] + wk[None, :] * t[:, None])
        return (earth - pt * psr) @ (a / wk)
    return scan_blocks(fn, jnp.zeros(t.shape), (amp, w, src.phase, lag), (0.0, 1.0, 0.0, 0.0),
                       64 if block is None else block)


def _resolve(method, fast):
    method = "auto" if fast else method
    if method not in METHODS:
        raise JaxtimingError(f"unknown method {method!r}; known: {list(METHODS)}")
    return method


def _fmax_of(fmax, f):
    if fmax is not None:
        return fmax
    try:
        return float(np.max(np.asarray(f)))
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        raise JaxtimingError("sources are traced: pass fmax= (e.g. the band's fhi) for "
                             "method='chebyshev' or 'auto'") from None


def planewave_residuals_reduced(sources, t_s, psr_dir, psr_dist_m, *, pulsar_term=True, block=None,
                                method="bracket", fast=False, fmax=None, tol=1e-13, subtract_mean=True):
    """Residuals [s] of one pulsar from the reduced single-pulsar form.

    ``sources`` is a ``Sources`` set (then the SAME sum as ``planewave_residuals`` is evaluated,
    via F = (1 - cos mu)/2 (A+ cos 2b + Ax sin 2b) and the bracket identity) or a
    ``ReducedSources`` draw (``psr_dir`` ignored).  Arguments as ``planewave_residuals``.
    """
    method = _resolve(method, fast)
    method = "bracket" if method == "direct" else method
    if isinstance(sources, ReducedSources):
        cmu, a = sources.cos_mu, sources.a
    else:
        cmu, a = reduced_amplitude(sources, psr_dir)
    amp, w, psi = source_bracket(cmu, a, sources.f, sources.phase, psr_dist_m, pulsar_term)
    f_max = _fmax_of(fmax, sources.f) if method in ("chebyshev", "auto") else None
    method, plan, st = sum_plan(method, t_s, f_max, tol, amp.shape[-1])
    t = jnp.asarray(t_s, dtype=float) if plan is None else None
    r = sum_kernel(method, amp, w, psi, t, None if plan is None else tuple(x[0] for x in plan), st, block)
    return demean(r) if subtract_mean else r


def planewave_residuals(sources, t_s, psr_dir, psr_dist_m, *, pulsar_term=True, block=None,
                        method="direct", fast=False, fmax=None, tol=1e-13, subtract_mean=True):
    """GW-background residuals [s] of one pulsar (gwb.md Sect. 1), mean over the TOAs removed.

    Parameters
    ----------
    sources : ``Sources`` (K,); t_s : (N,) times [s] from one epoch common to the array;
    psr_dir : (3,) unit vector to the pulsar; psr_dist_m : distance [m] (0 switches the pulsar
    term off, as in Tempo2).
    pulsar_term : include the pulsar term; block : sources per ``lax.scan`` step (None: 64,
        256 for 'chebyshev').
    method : 'direct' (Tempo2 formula, two sines, float64 reference) or, via the reduced form,
        'bracket', 'polycos', 'chebyshev', 'auto' (module notes); ``fast=True`` means 'auto'.
    fmax : upper bound of the source frequencies [Hz] ('chebyshev'/'auto'; default
        max(sources.f) when concrete); tol : 'chebyshev' error bound relative to sum|amp|;
    subtract_mean : remove the mean over the TOAs.

    Returns (N,) residuals [s].  Safe under jit/vmap over sources (see module notes for t_s).
    """
    method = _resolve(method, fast)
    if method != "direct":
        return planewave_residuals_reduced(sources, t_s, psr_dir, psr_dist_m, pulsar_term=pulsar_term,
                                           block=block, method=method, fmax=fmax, tol=tol,
                                           subtract_mean=subtract_mean)
    r = _direct(sources, jnp.asarray(t_s, dtype=float), psr_dir, psr_dist_m, pulsar_term, block)
    return demean(r) if subtract_mean else r


def planewave_residuals_array(sources, t_s, psr_dirs, psr_dists_m, *, pulsar_term=True, block=None,
                              method="direct", fast=False, fmax=None, tol=1e-13, mask=None,
                              subtract_mean=True):
    """Residuals (P, N) [s] of P pulsars sharing ONE source set (coherent across the array).

    ``t_s`` (P, N) from a common epoch; ``psr_dirs`` (P, 3); ``psr_dists_m`` (P,); ``mask`` (P, N)
    marks real TOAs of padded rows (the mean is over those; padded entries return 0).
    Other arguments as ``planewave_residuals``.
    """
    method = _resolve(method, fast)
    dirs, dists = jnp.asarray(psr_dirs, dtype=float), jnp.asarray(psr_dists_m, dtype=float)
    if method == "direct":
        t = jnp.asarray(t_s, dtype=float)
        r = jax.vmap(lambda tt, d, dd: _direct(sources, tt, d, dd, pulsar_term, block))(t, dirs, dists)
        return demean(r, mask) if subtract_mean else r
    cmu, a = jax.vmap(lambda d: reduced_amplitude(sources, d))(dirs)
    amp, w, psi = jax.vmap(lambda c, aa, dd: source_bracket(c, aa, sources.f, sources.phase, dd, pulsar_term))(
        cmu, a, dists)
    f_max = _fmax_of(fmax, sources.f) if method in ("chebyshev", "auto") else None
    method, plan, st = sum_plan(method, t_s, f_max, tol, amp.shape[-1])
    if plan is None:
        r = jax.vmap(lambda am, ps, tt: sum_kernel(method, am, w[0], ps, tt, None, None, block))(
            amp, psi, jnp.asarray(t_s, dtype=float))
    else:
        r = jax.vmap(lambda am, ps, pl: sum_kernel(method, am, w[0], ps, None, pl, st, block))(amp, psi, plan)
    return demean(r, mask) if subtract_mean else r


def simulate_planewave(key, t_s, psr_dir, psr_dist_m, spectrum, amplitude, *, band=None,
                       n_sources=1000, pulsar_term=True, spacing="log", method="direct", fast=False,
                       block=None, reduced=False, tol=1e-13, subtract_mean=True):
    """Draw sources and return one pulsar's residuals [s] (GWbkgrd in one call).

    ``band`` (flo, fhi) [Hz], a ``BANDS`` name, or None for the Tempo2 default (0.01/span, 1/day).
    ``reduced=True`` draws ``draw_reduced_sources`` (same law, ``psr_dir`` unused).  jit- and
    vmap-safe in ``key`` and ``amplitude`` (close over t_s for 'chebyshev'/'auto').
    """
    spectrum = as_spectrum(spectrum)
    if band is None and spectrum.band is not None:
        band = spectrum.band
    band = band_from(band, None if band is not None else float(np.ptp(concrete_times(t_s, "band=None"))))
    kw = dict(pulsar_term=pulsar_term, block=block, method=method, fast=fast, fmax=band[1], tol=tol,
              subtract_mean=subtract_mean)
    if reduced:
        src = draw_reduced_sources(key, n_sources, band, spectrum, amplitude, spacing=spacing)
        kw["method"] = "bracket" if _resolve(method, fast) == "direct" else method
        return planewave_residuals_reduced(src, t_s, psr_dir, psr_dist_m, **kw)
    src = draw_sources(key, n_sources, band, spectrum, amplitude, spacing=spacing)
    return planewave_residuals(src, t_s, psr_dir, psr_dist_m, **kw)


def gwbkgrd_sources(u, g, amplitude, band, spectrum, n_sources):
    """GWbkgrd sources (B, K) from their inputs (Tempo2 ``GWbackground``, log spacing).

    ``u`` (..., 4, K) uniforms on [0, 1) (cos θ, φ, log f, phase), ``g`` (..., 2, K) standard normals
    (the + and × amplitudes); ``band`` (flo, fhi) [Hz]; each source's amplitude has standard
    deviation h_c(f)·√(ln(fhi/flo)/n_sources) (GWbkgrd's normalisation).  JAX; jit/vmap-safe."""
    flo, fhi = band
    lnr = math.log(fhi / flo)
    f = flo * jnp.exp(lnr * u[..., 2, :])
    std = spectrum.hc(f, amplitude) * math.sqrt(lnr / n_sources)
    return Sources(cos_theta=2.0 * u[..., 0, :] - 1.0, phi=TWO_PI * u[..., 1, :], f=f,
                   phase=TWO_PI * u[..., 3, :], a_plus=std * g[..., 0, :], a_cross=std * g[..., 1, :])
