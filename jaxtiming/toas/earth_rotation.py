"""The observatory's GCRS position and velocity, with the celestial-intermediate matrix
interpolated from a grid.

astropy's ``EarthLocation.get_gcrs_posvel`` evaluates, for every TOA, ERFA ``c2i06a`` — the
IAU 2006/2000A precession-nutation series (~1400 terms) behind the GCRS → CIRS matrix — which
is most of the cost of barycentring a release (~36 µs a TOA on a 2-core machine).  The CIP
coordinates X, Y and the CIO locator s that the matrix is made of (``c2i06a`` =
``c2ixys(xys06a)``, IERS Conventions 2010 ch. 5) vary on days (the shortest nutation terms of
any size have periods of 5–14 d), so here they are computed by ``xys06a`` on a grid of TT
every :data:`STEP_D` days, each node once (kept until :func:`jaxtiming.clear_caches`; TOAs of
many pulsars share observing days), and interpolated to each TOA by a :data:`POINTS`-point
Lagrange polynomial.  The error of the matrix is ≲ 1e-13 rad over 1980–2035
(``tests/toas/test_earth_rotation.py``: ≤ 4.7e-11 rad, 1 ps at an Earth radius, is the bound
tested).

The rest is astropy's own construction (``EarthLocation._get_gcrs_posvel``): the CIRS → ITRS
matrix of astropy (polar motion and UT1 from the bundled IERS tables, with its warnings for
TOAs outside them), the position rotated to GCRS and the velocity ω × r about the CIP axis.
Host-side numpy.
"""

from __future__ import annotations

import astropy.units as u
import erfa
import numpy as np

# astropy's own pieces, the ones ``EarthLocation.get_gcrs_posvel`` calls (the CIRS → ITRS matrix
# with astropy's IERS handling, and the Earth's rotation rate); ``tests/toas/test_earth_rotation.py``
# compares the result with that public method
from astropy.coordinates.builtin_frames.intermediate_rotation_transforms import cirs_to_itrs_mat
from astropy.coordinates.earth import OMEGA_EARTH

from jaxtiming.caches import register

__all__ = ["gcrs_posvel_m", "celestial_to_intermediate", "STEP_D", "POINTS"]

#: Grid step of X, Y, s [days of TT] and the number of Lagrange points (centred on the TOA's
#: interval): 0.5 d and 8 give ≲ 1e-13 rad (``tests/toas/test_earth_rotation.py``).
STEP_D, POINTS = 0.5, 8
_MJD0 = 2400000.5


class _NodeCache:
    """The computed nodes: sorted node indices (TT MJD / STEP_D) and their (X, Y, s).  Bounded by
    the span of the TOAs seen: 730 nodes (18 kB) a year.  Registered in :mod:`jaxtiming.caches`."""

    def __init__(self):
        self.clear()

    def clear(self) -> None:
        self.nodes, self.xys = np.zeros(0, dtype=np.int64), np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self.nodes)


_cache = register("toas.earth_rotation.xys_nodes", _NodeCache())


def _lagrange_weights(u_frac):
    """Weights (n, POINTS) of the nodes at offsets −POINTS/2 + 1 … POINTS/2 for u in [0, 1)."""
    offs = np.arange(-POINTS // 2 + 1, POINTS // 2 + 1)
    w = np.ones(u_frac.shape + (POINTS,))
    for j, oj in enumerate(offs):
        for m, om in enumerate(offs):
            if m != j:
                w[:, j] *= (u_frac - om) / (oj - om)
    return offs, w


def _xys(nodes):
    """(X, Y, s) at the node indices (n,), computing those not yet cached."""
    have = _cache.nodes
    new = np.setdiff1d(nodes, have, assume_unique=False)
    if new.size:
        x, y, s = erfa.xys06a(_MJD0, new * STEP_D)
        merged = np.concatenate([have, new])
        order = np.argsort(merged, kind="stable")
        _cache.nodes = merged[order]
        _cache.xys = np.concatenate([_cache.xys, np.stack([x, y, s], axis=1)])[order]
    return _cache.xys[np.searchsorted(_cache.nodes, nodes)]


def celestial_to_intermediate(mjd_tt) -> np.ndarray:
    """The GCRS → CIRS matrices (n, 3, 3) at TT MJDs (n,): ERFA ``c2i06a`` with X, Y, s
    interpolated from the grid (see the module docstring)."""
    mjd_tt = np.atleast_1d(np.asarray(mjd_tt, dtype=np.float64))
    x = mjd_tt / STEP_D
    i0 = np.floor(x).astype(np.int64)
    offs, w = _lagrange_weights(x - i0)
    idx = i0[:, None] + offs[None, :]
    nodes, inv = np.unique(idx, return_inverse=True)
    v = _xys(nodes)[inv.reshape(idx.shape)]                 # (n, POINTS, 3)
    xi, yi, si = np.einsum("np,npk->kn", w, v)
    return erfa.c2ixys(xi, yi, si)


def gcrs_posvel_m(loc, t_utc):
    """GCRS position [m] and velocity [m/s], (n, 3) each, of the sites ``loc``
    (``EarthLocation``, n of them) at the times ``t_utc`` (astropy ``Time``, n): astropy's
    ``loc.get_gcrs_posvel(t_utc)`` with the interpolated celestial-intermediate matrix."""
    tt = t_utc.tt
    gcrs_to_cirs = celestial_to_intermediate((tt.jd1 - _MJD0) + tt.jd2)
    cirs_to_gcrs = np.swapaxes(gcrs_to_cirs, -1, -2)
    itrs_to_gcrs = cirs_to_gcrs @ np.swapaxes(cirs_to_itrs_mat(t_utc), -1, -2)
    itrs = np.stack([loc.x.to_value(u.m), loc.y.to_value(u.m), loc.z.to_value(u.m)], axis=-1)
    pos = np.einsum("nij,nj->ni", itrs_to_gcrs, np.broadcast_to(itrs, (len(gcrs_to_cirs), 3)))
    axis = cirs_to_gcrs[..., 2] * OMEGA_EARTH.to_value(1 / u.s)
    return pos, np.cross(axis, pos)
