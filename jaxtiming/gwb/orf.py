"""Overlap reduction functions (inter-pulsar correlation of a GW background).

Normalisation (gwb.md Sect. 2, 4): the cross-spectrum of pulsars a != b is Gamma(zeta_ab) P(f)
with the Hellings-Downs Gamma -> 1/2 as zeta -> 0; the auto-spectrum is P(f) when both the
earth and the pulsar term are simulated (diagonal 1) and P(f)/2 with the earth term alone
(diagonal 1/2).  This is the convention of the plane-wave generator, whose un-fitted mean-square
residual is the integral of P(f) with the pulsar term (``planewave.py``).

All functions are pure JAX: jit/vmap-safe; ``hd`` is grad-safe including cos zeta = 1.

References
----------
Hellings & Downs 1983, ApJ 265, L39; enterprise ``utils.hd_orf``.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxtiming.errors import JaxtimingError

__all__ = ["hd", "monopole", "dipole", "orf_matrix", "orf_cholesky", "unit_vector", "ORFS"]

ORFS = ("hd", "monopole", "dipole", "none")


def hd(cos_zeta):
    """Hellings-Downs curve for two distinct pulsars separated by zeta:
    Gamma = 1/2 - x/4 + (3/2) x ln x,  x = (1 - cos zeta)/2  (Hellings & Downs 1983, eq. 5).

    Gamma(0) = 1/2 (limit), Gamma(180 deg) = 1/4; zero at 49.3 deg, minimum -0.1519 at 82.5 deg.
    Safe under jit, vmap and grad (the x ln x term uses a double-where at x = 0).
    """
    x = 0.5 * (1.0 - jnp.asarray(cos_zeta, dtype=float))
    pos = x > 0
    xs = jnp.where(pos, x, 1.0)
    return 0.5 - 0.25 * x + 1.5 * jnp.where(pos, xs * jnp.log(xs), 0.0)


def monopole(cos_zeta):
    """Monopole (clock-error-like) correlation, 1 for every pair."""
    return jnp.ones_like(jnp.asarray(cos_zeta, dtype=float))


def dipole(cos_zeta):
    """Dipole (ephemeris-error-like) correlation, cos zeta."""
    return jnp.asarray(cos_zeta, dtype=float)


def unit_vector(ra_rad, dec_rad):
    """Equatorial unit vector (cos d cos a, cos d sin a, sin d) (Tempo2 ``setupPulsar_GWsim``)."""
    return jnp.stack([jnp.cos(dec_rad) * jnp.cos(ra_rad), jnp.cos(dec_rad) * jnp.sin(ra_rad),
                      jnp.sin(dec_rad)], axis=-1)


def orf_matrix(psr_dirs, kind="hd", *, pulsar_term=True):
    """Correlation matrix Gamma_ab of P pulsars, shape (P, P).

    Parameters
    ----------
    psr_dirs : (P, 3) unit vectors (normalised here).
    kind : 'hd' | 'monopole' | 'dipole' | 'none'
        'hd': off-diagonal ``hd(cos zeta_ab)``, diagonal 1 with the pulsar term (1/2 without).
        'none': uncorrelated, same diagonal as 'hd'.  'monopole' / 'dipole': diagonal 1.
    pulsar_term : bool
        Whether the simulated signal contains the pulsar term (sets the HD / none diagonal).

    Safe under jit and vmap (``kind`` and ``pulsar_term`` static).
    """
    n = jnp.asarray(psr_dirs, dtype=float)
    n = n / jnp.linalg.norm(n, axis=-1, keepdims=True)
    cz = jnp.clip(n @ n.T, -1.0, 1.0)
    eye = jnp.eye(n.shape[0])
    diag = 1.0 if pulsar_term else 0.5
    if kind == "hd":
        return jnp.where(eye > 0, diag, hd(cz))
    if kind == "none":
        return diag * eye
    if kind == "monopole":
        return monopole(cz)
    if kind == "dipole":
        return jnp.where(eye > 0, 1.0, dipole(cz))
    raise JaxtimingError(f"unknown overlap reduction function {kind!r}; known: {list(ORFS)}")


def orf_cholesky(psr_dirs, kind="hd", *, pulsar_term=True, jitter=1e-12):
    """Lower Cholesky factor L of ``orf_matrix`` (+ ``jitter`` x I, which keeps the rank-one
    monopole and rank-three dipole matrices factorable), so that L @ xi with xi ~ N(0, I) has
    covariance Gamma.  Safe under jit/vmap."""
    g = orf_matrix(psr_dirs, kind, pulsar_term=pulsar_term)
    return jnp.linalg.cholesky(g + jitter * jnp.eye(g.shape[0]))
