"""A synthetic pulsar timing array for tests and benchmarks (host-side, deterministic).

``synthetic_array(n)`` places ``n`` pulsars isotropically on the sky (fixed seed), gives each a
spin + astrometry + DM timing model (par text built in memory: F0, F1, RAJ, DECJ, PMRA, PMDEC,
PX, DM, DM1, all fitted) and a regular schedule: one observing epoch every ``cadence_days``
(±20 % jitter by default) over ``span_yr`` ending at a common ``end_mjd``, each epoch with one TOA at
1400 MHz and one at ``dm_freq_mhz`` (so DM is measurable), TOA errors ``error_us``.

The TOAs are used as they are (not moved onto the model with :func:`jaxtiming.simulate.fake.fake_toas`):
the Monte-Carlo sweeps use only the design matrix, which is evaluated at the par file's
parameters and does not depend on the pre-fit residuals.  Pass ``consistent=True`` to move them
onto the model anyway (slower: a few timing-model evaluations per pulsar).

Spans, cadences and errors may be scalars or sequences of length ``n`` (or shorter sequences,
cycled).  Few distinct (span, cadence) values mean few distinct TOA counts, hence few
compilations of the design matrix.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.par import parse_par
from jaxtiming.pulsar import load_pulsar
from jaxtiming.simulate.fake import fake_toas, make_timfile
from jaxtiming.toas.mjd import normalise_mjd

__all__ = ["synthetic_array", "synthetic_par_text", "synthetic_tim", "isotropic_directions"]

#: default seed of the sky positions and pulsar parameters
SKY_SEED = 2024


def isotropic_directions(n: int, seed: int = SKY_SEED):
    """(ra [rad], dec [rad]) of ``n`` points uniform on the sphere (cos(90° − dec) ~ U(−1, 1))."""
    rng = np.random.default_rng(seed)
    ra = rng.uniform(0.0, 2.0 * math.pi, n)
    dec = np.arcsin(rng.uniform(-1.0, 1.0, n))
    return ra, dec


def _sexagesimal(x: float, decimals: int) -> str:
    sign = "-" if x < 0 else ""
    x = abs(x)
    d = int(x)
    m = int((x - d) * 60)
    s = (x - d - m / 60) * 3600
    if round(s, decimals) >= 60:
        s, m = 0.0, m + 1
    if m >= 60:
        m, d = 0, d + 1
    return f"{sign}{d:02d}:{m:02d}:{s:0{3 + decimals}.{decimals}f}"


def _name(ra, dec):
    h = ra * 12 / math.pi
    dd = math.degrees(dec)
    hh, mm = int(h), int((h - int(h)) * 60)
    sg = "+" if dd >= 0 else "-"
    return f"J{hh:02d}{mm:02d}{sg}{int(abs(dd)):02d}{int((abs(dd) - int(abs(dd))) * 60):02d}"


def synthetic_par_text(name, ra, dec, *, f0, f1, pm_mas_yr, px_mas, dm, epoch_mjd) -> str:
    """Par-file text of one synthetic pulsar (everything fitted)."""
    return "\n".join([
        f"PSRJ      {name}",
        f"RAJ       {_sexagesimal(math.degrees(ra) / 15.0, 8)} 1",
        f"DECJ      {_sexagesimal(math.degrees(dec), 7)} 1",
        f"PMRA      {pm_mas_yr[0]:.4f} 1",
        f"PMDEC     {pm_mas_yr[1]:.4f} 1",
        f"PX        {px_mas:.4f} 1",
        f"POSEPOCH  {epoch_mjd}",
        f"F0        {f0:.15f} 1",
        f"F1        {f1:.6e} 1",
        f"PEPOCH    {epoch_mjd}",
        f"DM        {dm:.5f} 1",
        "DM1       0.0 1",
        f"DMEPOCH   {epoch_mjd}",
        "EPHEM     DE421",
        "CLK       TT(TAI)",
        "UNITS     TDB",
        "",
    ])


def synthetic_tim(span_yr, cadence_days, error_us, *, end_mjd, dm_freq_mhz=820.0, rng, name="synthetic",
                  site="pks", jitter=0.2):
    """TimFile: epochs every ``cadence_days`` (± ``jitter`` × cadence) over the last ``span_yr`` years
    before ``end_mjd``, two TOAs each (1400 MHz and ``dm_freq_mhz``, 10 minutes apart)."""
    start = end_mjd - span_yr * 365.25
    n_ep = max(2, int(round(span_yr * 365.25 / cadence_days)) + 1)
    ep = np.linspace(start, end_mjd, n_ep)
    ep[1:-1] += rng.uniform(-jitter, jitter, n_ep - 2) * cadence_days
    ep = np.sort(ep)
    t = np.repeat(ep, 2) + np.tile([0.0, 10.0 / 1440.0], n_ep)
    freq = np.tile([1400.0, float(dm_freq_mhz)], n_ep)
    mi = np.floor(t).astype(np.int64)
    mi, mf = normalise_mjd(mi, t - mi)
    return make_timfile(mi, mf, freq_mhz=freq, error_us=error_us, site=site, names=[f"{name}_sim"] * t.size,
                        path=f"synthetic:{name}")


def _per_pulsar(x, n, what):
    a = np.atleast_1d(np.asarray(x, dtype=float))
    if a.ndim != 1 or a.size == 0 or not np.all(a > 0):
        raise JaxtimingError(f"synthetic_array: {what} must be positive numbers, got {x!r}")
    return np.resize(a, n)


def synthetic_array(n: int = 65, *, span_yr=(5.0, 10.0, 15.0), cadence_days=(14.0, 28.0), error_us=(0.2, 0.5, 1.0),
                    end_mjd: float = 58000.0, dm_freq_mhz: float = 820.0, seed: int = SKY_SEED,
                    jitter: float = 0.2, consistent: bool = False):
    """``n`` synthetic pulsars (list of :class:`~jaxtiming.pulsar.Pulsar`), isotropic on the sky.

    Parameters
    ----------
    n : number of pulsars; span_yr, cadence_days, error_us : per pulsar (scalars or sequences,
        cycled); end_mjd : last TOA of every pulsar; dm_freq_mhz : the second frequency;
    seed : sky positions, spin and astrometric parameters, schedule jitter (deterministic);
    jitter : epoch jitter as a fraction of the cadence (0: every pulsar of one span and cadence
        is observed at the same times);
    consistent : move the TOAs onto the model (noise-free residuals < 1 ns) first.
    """
    if n < 1:
        raise JaxtimingError(f"synthetic_array: need at least one pulsar, got n = {n}")
    spans = _per_pulsar(span_yr, n, "span_yr")
    cads = _per_pulsar(cadence_days, n, "cadence_days")
    errs = _per_pulsar(error_us, n, "error_us")
    ra, dec = isotropic_directions(n, seed)
    rng = np.random.default_rng(seed + 1)
    out, names = [], set()
    for i in range(n):
        name = _name(ra[i], dec[i])
        while name in names:                       # two pulsars in one arcminute box
            name += "x"
        names.add(name)
        epoch = int(end_mjd - spans[i] * 365.25 / 2)
        text = synthetic_par_text(name, ra[i], dec[i], f0=float(rng.uniform(100.0, 600.0)),
                                  f1=-float(10 ** rng.uniform(-16.5, -15.0)),
                                  pm_mas_yr=rng.normal(0.0, 5.0, 2), px_mas=float(rng.uniform(0.3, 2.0)),
                                  dm=float(rng.uniform(3.0, 80.0)), epoch_mjd=epoch)
        par = parse_par(text, path=f"synthetic:{name}.par")
        tim = synthetic_tim(spans[i], cads[i], errs[i], end_mjd=end_mjd, dm_freq_mhz=dm_freq_mhz, rng=rng,
                            name=name, jitter=jitter)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)     # no clock directory: none wanted
            if consistent:
                tim, _ = fake_toas(par, tim, noise=False)
            out.append(load_pulsar(par, tim))
    return out
