"""Feather files of a simulated release (``inject … --format feather``): discovery's layout
(:mod:`jaxtiming.io.feather`), one file per pulsar and realisation, which
:func:`jaxtiming.io.feather.read_feather` and discovery's ``Pulsar.read_feather`` read.

The injection lives in the ``residuals`` column: ``residuals`` = the pulsar's own residuals + the
injected residuals [s], everything else as the member has it.  The arrival times do not move:
``toas`` are float64 seconds since MJD 0 (~5e9 s), whose spacing is 9.5e-7 s, so an injection of
~100 ns could not be written into them (the par/tim writer moves the tim file's (int, frac) MJDs
instead); the GW likelihood reads the residuals and ``Mmat``.

* A Feather member (:class:`~jaxtiming.release.feather_members.FeatherMember`): its file as read,
  ``residuals`` = the file's residuals + the injection (:func:`injected_feather`).
* A par/tim member (:class:`~jaxtiming.release.load.ArrayMember`): a file built from its jaxtiming
  :class:`~jaxtiming.pulsar.Pulsar` (:func:`pulsar_feather`):

  - ``toas``: TDB at the site + the Roemer delay r·n̂(t) [s] — barycentric, as the shared files
    (their binary columns fit the orbit in ``toas`` best as they are, ``feather_orbit``);
    ``stoas``: the tim file's arrival times [s] (its own time scale); ``toaerrs``: the raw σ;
  - ``residuals``: the pulsar's residuals under its par file [s] (no mean removed, as
    :meth:`~jaxtiming.pulsar.Pulsar.residuals`) + the injection; ``freqs``: the barycentric
    (Doppler-shifted) radio frequency f (1 − v·n̂/c) [MHz], enterprise's ``psr.freqs``
    (``model.barycentric_radio_freq``) and so the shared files' — the frequency the DM and DMX
    columns of the design matrix scale as f⁻², and the DM noise's basis;
  - ``backend_flags``: the value of the flag that names the noise dictionary's backends;
    ``flags_<name>``: every tim flag ("" where a TOA has none);
  - ``Mmat``: the design matrix of the fitted parameters (Offset first, PINT's sign and units)
    in PINT's relative-phase form, without the TZR TOA, as the shared files have it;
  - ``sunssb``: the Sun's SSB position [lt-s] and zero velocity (as the shared files);
    ``pos_t``: n̂(t) (proper motion); ``planetssb``: NaN, except ``[:, 2, :3]`` the observatory's
    SSB position [lt-s] (the shared files have the Earth's there: 0.02 lt-s apart);
  - metadata: ``name``, ``pos`` (n̂ at POSEPOCH), ``phi`` = RA, ``theta`` = π/2 − DEC [rad]
    (enterprise's), ``pdist`` = [1/PX, σ_PX/PX²] kpc (discovery's default [1, 0.2] without a
    positive PX), ``dm``, ``dmx`` ({``DMX_xxxx``: {DMX, DMXerr, DMXR1, DMXR2, fit}}), ``noisedict``
    (the pulsar's entries of the simulated release's noise dictionary).

Host-side numpy.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxtiming.constants import DAY_S
from jaxtiming.errors import JaxtimingError
from jaxtiming.io.feather import FeatherPulsar
from jaxtiming.model.astrometry import pulsar_direction
from jaxtiming.model.dispersion import barycentric_frequency

__all__ = ["injected_feather", "pulsar_feather", "DEFAULT_PDIST"]

#: discovery's ``pdist`` [kpc, σ] of a pulsar without a parallax (the shared NANOGrav files' value)
DEFAULT_PDIST = (1.0, 0.2)


def injected_feather(fp: FeatherPulsar, injected_s) -> FeatherPulsar:
    """``fp`` with ``residuals`` = its residuals + ``injected_s`` [s] (module notes)."""
    inj = np.asarray(injected_s, dtype=np.float64)
    if inj.shape != fp.residuals_s.shape:
        raise JaxtimingError(f"{fp.name}: {inj.shape} injected residuals for {fp.residuals_s.shape} TOAs")
    return dataclasses.replace(fp, residuals_s=np.asarray(fp.residuals_s, dtype=np.float64) + inj, path="")


def _flag_columns(flags) -> dict:
    names = list(dict.fromkeys(k for f in flags for k in f))
    return {k: np.array([str(f.get(k, "")) for f in flags]) for k in names}


def _dmx(par) -> dict | None:
    out = {}
    for k, v in par.params.items():
        if k.startswith("DMX_"):
            idx = k[4:]
            out[k] = {"DMX": float(v), "DMXerr": float(par.uncertainties.get(k, 0.0)),
                      "DMXR1": float(par.params.get(f"DMXR1_{idx}", math.nan)),
                      "DMXR2": float(par.params.get(f"DMXR2_{idx}", math.nan)), "fit": k in par.fit}
    out = {k: w for k, w in out.items() if math.isfinite(w["DMXR1"]) and math.isfinite(w["DMXR2"])}
    return out or None


def _pdist(par) -> list:
    px = par.params.get("PX", 0.0)
    if not px > 0:
        return list(DEFAULT_PDIST)
    return [1.0 / px, float(par.uncertainties.get("PX", 0.0)) / px**2]


def pulsar_feather(psr, residuals_s, *, noisedict: dict, backend_flag: str) -> FeatherPulsar:
    """The Feather file of a jaxtiming :class:`~jaxtiming.pulsar.Pulsar` whose ``residuals`` column
    is ``residuals_s`` [s] (module notes: the caller adds the injection to ``psr.residuals()``);
    ``backend_flag`` the tim flag of the noise dictionary's backends."""
    t = psr.toas
    n = len(t)
    res = np.asarray(residuals_s, dtype=np.float64)
    if res.shape != (n,):
        raise JaxtimingError(f"{psr.name}: {res.shape} residuals for {n} TOAs")
    n_t = np.asarray(pulsar_direction(psr.params, np.asarray(psr.data["dt_pos_yr"]), xp=np), dtype=np.float64)
    n_t = np.broadcast_to(n_t, (n, 3)).copy()
    pos = np.asarray(pulsar_direction(psr.params, 0.0, xp=np), dtype=np.float64).reshape(3)
    r_obs = np.asarray(t.ssb_obs_pos_ls, dtype=np.float64)
    tdb_s = (np.asarray(t.tdb_int, dtype=np.float64) + np.asarray(t.tdb_frac, dtype=np.float64)) * DAY_S
    toas = tdb_s + np.sum(r_obs * n_t, axis=1)
    stoas = (np.asarray(t.mjd_int, dtype=np.float64) + np.asarray(t.mjd_frac, dtype=np.float64)) * DAY_S
    flags = tuple(psr.tim.flags)
    freqs = np.asarray(barycentric_frequency(np.asarray(t.freq_mhz, dtype=np.float64),
                                             np.asarray(t.ssb_obs_vel_c, dtype=np.float64), n_t, xp=np))
    # PINT's relative-phase design matrix (the files'): the TZR TOA's own row left out
    rel = dataclasses.replace(psr, data={k: v for k, v in psr.data.items() if k != "tzr"})
    M = np.asarray(rel.design_matrix(), dtype=np.float64)
    planets = np.full((n, 9, 6), np.nan)
    planets[:, 2, :3] = r_obs
    sun = np.zeros((n, 6))
    sun[:, :3] = r_obs + np.asarray(t.obs_sun_pos_ls, dtype=np.float64)
    ra, dec = psr.params["RAJ"] * math.pi / 12.0, psr.params["DECJ"] * math.pi / 180.0
    return FeatherPulsar(
        name=psr.name, toas_s=toas, stoas_s=stoas, toaerrs_s=np.asarray(t.error_us, dtype=np.float64) * 1e-6,
        residuals_s=res, freqs_mhz=freqs,
        backend_flags=np.array([str(f.get(backend_flag, "")) for f in flags]), flags=_flag_columns(flags),
        Mmat=M, sunssb=sun, pos_t=n_t, planetssb=planets, pos=pos, phi=float(ra % (2 * math.pi)),
        theta=float(math.pi / 2 - dec), pdist=_pdist(psr.par), dm=float(psr.params.get("DM", 0.0)),
        dmx=_dmx(psr.par), noisedict=dict(noisedict))
