"""Host-side containers: arrays only, numpy, built once per data set.

Batching axes used throughout the package: (amplitude, realisation, pulsar, toa).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Toas"]


@dataclass(frozen=True, eq=False)
class Toas:
    """Times of arrival with everything the timing model needs, as numpy arrays.

    Attributes
    ----------
    mjd_int, mjd_frac : (N,) int64, float64
        Site arrival time as written in the tim file (UTC for real data), MJD = int + frac.
    tdb_int, tdb_frac : (N,) int64, float64
        The same instant in TDB (geocentric/topocentric TDB as Tempo2 and PINT use it),
        MJD = int + frac, 0 <= frac < 1.
    freq_mhz : (N,) float64
        Observing frequency at the observatory [MHz] (``inf`` for infinite frequency).
    error_us : (N,) float64
        TOA uncertainty [µs], after any EFAC/EQUAD in the tim file has been applied.
    ssb_obs_pos_ls : (N, 3) float64
        Solar-system barycentre → observatory, ICRS axes [light-seconds].
    ssb_obs_vel_c : (N, 3) float64
        Observatory velocity w.r.t. the SSB, ICRS axes, in units of c.
    obs_sun_pos_ls : (N, 3) float64
        Observatory → Sun, ICRS axes [light-seconds].
    site : (N,) str
        Canonical tempo2 observatory code of every TOA.
    flags : tuple of dict
        The ``-flag value`` pairs of every TOA, values kept as strings.
    names : (N,) str
        The first column of the tim file (file name / TOA label).
    source : str
        Where the TOAs came from (path or "fake"), for provenance.
    """

    mjd_int: np.ndarray
    mjd_frac: np.ndarray
    tdb_int: np.ndarray
    tdb_frac: np.ndarray
    freq_mhz: np.ndarray
    error_us: np.ndarray
    ssb_obs_pos_ls: np.ndarray
    ssb_obs_vel_c: np.ndarray
    obs_sun_pos_ls: np.ndarray
    site: np.ndarray
    flags: tuple = field(default=())
    names: np.ndarray | None = None
    source: str = ""

    def __len__(self) -> int:
        return int(self.mjd_int.shape[0])

    @property
    def ntoa(self) -> int:
        return len(self)

    @property
    def tdb_mjd(self) -> np.ndarray:
        """TDB MJD as one float64 (for plots and coarse use only; ~0.5 µs resolution)."""
        return self.tdb_int.astype(np.float64) + self.tdb_frac

    def select(self, mask: np.ndarray) -> Toas:
        """The TOAs where ``mask`` is true (a boolean or index array)."""
        idx = np.arange(len(self))[mask]
        return Toas(
            mjd_int=self.mjd_int[idx], mjd_frac=self.mjd_frac[idx],
            tdb_int=self.tdb_int[idx], tdb_frac=self.tdb_frac[idx],
            freq_mhz=self.freq_mhz[idx], error_us=self.error_us[idx],
            ssb_obs_pos_ls=self.ssb_obs_pos_ls[idx], ssb_obs_vel_c=self.ssb_obs_vel_c[idx],
            obs_sun_pos_ls=self.obs_sun_pos_ls[idx], site=self.site[idx],
            flags=tuple(self.flags[i] for i in idx) if self.flags else (),
            names=None if self.names is None else self.names[idx], source=self.source,
        )
