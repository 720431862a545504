"""The full timing model: components composed in a fixed order, each seeing the delay so far.

Order (PINT 1.1.8's ``DEFAULT_ORDER`` in ``pint/models/timing_model.py``, which we follow):
solar-system Roemer + parallax → solar Shapiro → dispersion (at the Doppler-shifted barycentric
frequency: DM polynomial or Tempo2 DMMODEL, DMX, solar wind) → **binary** → FD profile-
evolution delay → JUMPs → spin phase. The binary is evaluated at the barycentric time minus the
delays *before* it (astrometry, solar Shapiro, dispersion, solar wind) only: FD comes after the
binary in PINT (``frequency_dependent`` follows ``pulsar_system``), and JUMPs are phase offsets
(PINT ``PhaseJump``, ``phase_jump`` after ``spindown``; Tempo2's ``formResiduals`` likewise
evaluates the binary delay at the barycentric time and adds each JUMP as a phase JUMP·F0). A JUMP of J seconds enters
here as a −J delay after the binary: the spin phase moves by J·F(t), PINT's ``PhaseJump`` J·F0
up to J·F1·(t − PEPOCH) (< 1e-10 cycles for a 1 ms JUMP). Applying FD and JUMPs before
the binary instead would shift the binary's time by the FD/JUMP delay and so change its delay by
(that delay) × d(binary)/dt — up to 147 ns for J1640+2224 in the NANOGrav 9-year set.

Host side, :func:`build_model` turns parameters and :class:`~jaxtiming.toas.container.Toas` into
``(params, data, spec)``: ``params`` a dict of float64 scalars in par-file units (the only
thing that is differentiated), ``data`` a dict of arrays (traced, never differentiated),
``spec`` a frozen, hashable :class:`ModelSpec` (static under ``jit``).

Device side, :func:`delays` and :func:`residuals` are pure JAX functions of those.
Transforms: jit (``spec`` static), vmap over ``params`` or ``data``, jacfwd over ``params``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.constants import DAY_S, JULIAN_YEAR_D
from jaxtiming.errors import ModelError
from jaxtiming.model.astrometry import pulsar_direction, roemer_parallax_delay, tangent_basis
from jaxtiming.model.binary import SUPPORTED_BINARIES, binary_delay, binary_epoch_key, check_binary
from jaxtiming.model.dispersion import (
    DM_SERIES,
    barycentric_frequency,
    dispersion_delay,
    dm_value,
    fd_delay,
    solar_wind_dm,
)
from jaxtiming.model.shapiro import solar_shapiro_delay
from jaxtiming.model.spin import MAX_DAYS_FROM_PEPOCH, f0_split_scale, spin_phase

__all__ = ["ModelSpec", "build_model", "delays", "phase", "residuals", "residuals_jit", "EPOCH_KEYS",
           "SUPPORTED_BINARIES", "interstellar_dm", "dm_model", "dm_residuals", "dm_residuals_jit"]

#: Epoch-like parameters that may be fitted (their reference values are split exactly on the host).
EPOCH_KEYS = ("T0", "TASC")


@dataclass(frozen=True)
class ModelSpec:
    """Static description of a timing model (hashable; static under jit).

    Attributes
    ----------
    binary : None or a model of :data:`jaxtiming.model.binary.BINARY_MODELS`
        The resolved binary model (:func:`~jaxtiming.model.binary.resolve_binary`): "T2"
        means DDK with KIN/KOM in the IAU convention (Tempo2), "DDK" the DT92 convention
        (PINT, tempo); a par file's T2 without KIN is "DD", with EPS1/EPS2/TASC "ELL1".
    nharms : int or None
        NHARMS of an ELL1H model (static; used with H4).
    jumps : tuple of str
        Names of the JUMP parameters, in the order of ``data["jump_masks"]`` rows.
    f0_scale : float
        Power of two used to split F0 exactly (see :func:`~jaxtiming.model.spin.f0_split_scale`).
    dm_series : {"taylor", "tempo2"}
        Meaning of DM1, DM2, … (:data:`~jaxtiming.model.dispersion.DM_SERIES`).
    dmx : tuple of str
        DMX parameters (``DMX_0001``…), in the order of ``data["dmx_masks"]`` rows.  For
        ``jumps``, ``dmx`` and ``fd`` a single name ``NAME[]`` instead names one vector
        parameter holding every value (:func:`stacked`; the shared layout of
        :mod:`jaxtiming.model.layout`).
    dmoff : tuple of str
        Tempo2 DMMODEL node parameters (``DMOFF_0001``…), rows of ``data["dmoff_weights"]``;
        when non-empty the DMMODEL replaces the DM polynomial and DMX (as in Tempo2).
    fd : tuple of str
        FD parameters present (``FD1``…).
    solar_wind : bool
        Include the NE_SW solar-wind dispersion.
    off : tuple of str
        Delay components switched off (names of :func:`delays`' keys), for diagnostics.
    dmjumps : tuple of str
        Wideband ``DMJUMP`` parameters, in the order of ``data["dmjump_masks"]`` rows: offsets of
        the DM measurements only (:func:`dm_model`), not of the dispersion delay.
    """

    binary: str | None
    nharms: int | None = None
    jumps: tuple = ()
    f0_scale: float = 1.0
    dm_series: str = "taylor"
    dmx: tuple = ()
    dmoff: tuple = ()
    fd: tuple = ()
    solar_wind: bool = False
    off: tuple = ()
    dmjumps: tuple = ()


def _device(x):
    """A float64 device array holding a copy of ``x``.  ``jax.device_put``, not ``jnp.asarray``:
    the latter compiles a copy program for every new shape (every pulsar's TOA count)."""
    return jax.device_put(np.array(x, dtype=np.float64))


def _toa_arrays(toas, pep, pos, dm) -> dict:
    """The per-TOA arrays of ``data`` (times from the exact (int, frac) epochs ``pep``, ``pos``, ``dm``)."""
    (pep_i, pep_f), (pos_i, pos_f), (dm_i, dm_f) = pep, pos, dm
    tdb_i = np.asarray(toas.tdb_int, dtype=np.int64)
    tdb_f = np.asarray(toas.tdb_frac, dtype=np.float64)
    if np.any(np.abs(tdb_i - pep_i) >= MAX_DAYS_FROM_PEPOCH):
        raise ModelError("TOAs more than 2**16 days from PEPOCH are not supported")
    return {
        "dt_hi": _device((tdb_i - pep_i).astype(np.float64) * DAY_S),
        "dt_lo": _device((tdb_f - pep_f) * DAY_S),
        "dt_pos_yr": _device(((tdb_i - pos_i) + (tdb_f - pos_f)) / JULIAN_YEAR_D),
        "dt_dm_yr": _device(((tdb_i - dm_i) + (tdb_f - dm_f)) / JULIAN_YEAR_D),
        "freq_mhz": _device(toas.freq_mhz),
        "ssb_obs_pos_ls": _device(toas.ssb_obs_pos_ls),
        "ssb_obs_vel_c": _device(toas.ssb_obs_vel_c),
        "obs_sun_pos_ls": _device(toas.obs_sun_pos_ls),
    }


def _mask_arrays(toas, dmx, dmx_names, dmoff_mjd, dmoff_names) -> dict:
    """DMX masks (PINT's inclusive rule on the site MJD) and DMMODEL hat-function weights."""
    site_mjd = np.asarray(toas.mjd_int, dtype=np.float64) + np.asarray(toas.mjd_frac, dtype=np.float64)
    out = {}
    if dmx_names:
        out["dmx_masks"] = _device(np.stack([((site_mjd >= lo) & (site_mjd <= hi)).astype(np.float64)
                                             for lo, hi in (dmx[k] for k in dmx_names)]))
    if dmoff_names:
        nodes = np.array([dmoff_mjd[k] for k in dmoff_names], dtype=np.float64)
        eye = np.eye(len(nodes))
        # hat functions, constant outside the nodes
        out["dmoff_weights"] = _device(np.stack([np.interp(site_mjd, nodes, eye[i]) for i in range(len(nodes))]))
    return out


def _split_epoch(value) -> tuple[int, float]:
    if isinstance(value, tuple):
        i, f = value
        return int(i), float(f)
    v = float(value)
    i = int(np.floor(v))
    return i, v - i


def build_model(params: dict, epochs: dict, toas, *, binary: str | None = None,
                jumps: dict | None = None, pulse_numbers: np.ndarray | None = None,
                dmx: dict | None = None, dmoff_mjd: dict | None = None,
                dm_series: str = "taylor", f0_lo: float = 0.0, tzr=None, dm_data=None,
                dmjumps: dict | None = None):
    """Host-side set-up of a timing model for one pulsar.

    Parameters
    ----------
    params : dict
        Values in par-file units (RAJ hours, DECJ degrees, PBDOT s/s, ...).
    epochs : dict
        PEPOCH (required), POSEPOCH, DMEPOCH, T0, TASC as exact (int, frac) MJD pairs or floats.
    toas : jaxtiming.toas.container.Toas
    binary : str or None
        BINARY of the par file.
    jumps : dict name -> boolean mask over the TOAs, optional.
    pulse_numbers : (N,) float array of integers, optional
        Absolute pulse numbers to phase-connect to; default: the nearest integer.
    dmx : dict name -> (MJD lo, MJD hi), optional
        DMX ranges (``DMX_0001`` → its ``DMXR1_``/``DMXR2_``): the DMX value is added to the DM
        of the TOAs with lo ≤ site MJD ≤ hi (PINT's inclusive rule).
    dmoff_mjd : dict name -> MJD, optional
        Tempo2 DMMODEL nodes (values ``params[name]``): DM = DM + the piecewise-linear
        interpolation of the nodes in site MJD, held constant outside them.
    dm_series : {"taylor", "tempo2"}
        Meaning of DM1, DM2, … (see :data:`~jaxtiming.model.dispersion.DM_SERIES`).
    f0_lo : float
        Exact F0 minus ``params["F0"]`` [Hz] (the par file's decimal beyond float64; see
        :func:`~jaxtiming.model.spin.spin_phase`); 0 when F0 is a float64.
    tzr : jaxtiming.toas.container.Toas of one TOA, optional
        The TZR TOA (``TZRMJD`` at ``TZRSITE``, ``TZRFRQ``; barycentred with the pulsar's TOAs):
        :func:`phase` is then the absolute phase, φ(TOA) − φ(TZR), stored as ``data["tzr"]``
        (the per-TOA arrays of that one TOA).  None: the phase is relative to PEPOCH.
    dm_data : (N,) array, optional
        Wideband DM measurements [pc cm⁻³] (the tim file's ``-pp_dm``), ``data["dm_data"]``:
        :func:`dm_residuals` is then defined.
    dmjumps : dict name -> boolean mask over the TOAs, optional (wideband only)
        ``DMJUMP`` offsets of the DM measurements (values ``params[name]``; :func:`dm_model`).

    Returns
    -------
    params, data, spec
    """
    if "F0" not in params or not params["F0"] > 0:
        raise ModelError("F0 is missing or not positive")
    for key in ("RAJ", "DECJ"):
        if key not in params:
            raise ModelError(f"{key} is missing: equatorial coordinates are required")
    if "PEPOCH" not in epochs:
        raise ModelError("PEPOCH is missing")
    binary = check_binary(binary, set(params) | set(epochs))
    nharms = params.get("NHARMS")
    nharms = None if nharms is None else int(nharms)
    params = {k: v for k, v in params.items() if k != "NHARMS"}
    p = {k: float(v) for k, v in params.items()}
    pep_i, pep_f = _split_epoch(epochs["PEPOCH"])
    pos_i, pos_f = _split_epoch(epochs.get("POSEPOCH", epochs["PEPOCH"]))
    dm_i, dm_f = _split_epoch(epochs.get("DMEPOCH", epochs["PEPOCH"]))
    data = _toa_arrays(toas, (pep_i, pep_f), (pos_i, pos_f), (dm_i, dm_f))
    for key in EPOCH_KEYS:
        if key in epochs or key in p:
            ei, ef = _split_epoch(epochs.get(key, p.get(key)))
            p.setdefault(key, ei + ef)
            # exact (epoch − PEPOCH) of the reference value, and that value as a float: the
            # model uses ref_s + (p[key] − ref_float)·86400 so that the gradient flows.
            data[f"{key}_ref_s"] = jnp.asarray((ei - pep_i) * DAY_S + (ef - pep_f) * DAY_S)
            data[f"{key}_ref"] = jnp.asarray(float(ei + ef))
    jump_names = ()
    if jumps:
        jump_names = tuple(jumps)
        data["jump_masks"] = _device(np.stack([np.asarray(jumps[k], dtype=np.float64) for k in jump_names]))
        for k in jump_names:
            p.setdefault(k, 0.0)
    if pulse_numbers is not None:
        data["pulse_number"] = _device(pulse_numbers)
    if dm_series not in DM_SERIES:
        raise ModelError(f"dm_series must be one of {', '.join(DM_SERIES)}, not {dm_series!r}")
    dmx_names = tuple(dmx) if dmx else ()
    for k in dmx_names:
        p.setdefault(k, 0.0)
    dmoff_names = ()
    if dmoff_mjd:
        dmoff_names = tuple(sorted(dmoff_mjd, key=lambda k: dmoff_mjd[k]))
        nodes = np.array([dmoff_mjd[k] for k in dmoff_names], dtype=np.float64)
        if np.any(np.diff(nodes) <= 0):
            raise ModelError("DMMODEL: two DMOFF nodes at the same MJD")
    data.update(_mask_arrays(toas, dmx, dmx_names, dmoff_mjd, dmoff_names))
    if tzr is not None:
        # the TZR TOA (absolute phase): the same per-TOA arrays, one row; no flags, so no JUMP
        if len(tzr) != 1:
            raise ModelError(f"the TZR TOA must be one TOA, not {len(tzr)}")
        tz = _toa_arrays(tzr, (pep_i, pep_f), (pos_i, pos_f), (dm_i, dm_f))
        tz.update(_mask_arrays(tzr, dmx, dmx_names, dmoff_mjd, dmoff_names))
        if jump_names:
            tz["jump_masks"] = _device(np.zeros((len(jump_names), 1)))
        data["tzr"] = tz
    dmjump_names = ()
    if dm_data is not None:
        dm_data = np.asarray(dm_data, dtype=np.float64)
        if dm_data.shape != (len(toas),):
            raise ModelError(f"dm_data has shape {dm_data.shape}, expected ({len(toas)},)")
        data["dm_data"] = _device(dm_data)
    if dmjumps:
        if dm_data is None:
            raise ModelError("DMJUMPs need wideband DM data (dm_data)")
        dmjump_names = tuple(dmjumps)
        data["dmjump_masks"] = _device(np.stack([np.asarray(dmjumps[k], dtype=np.float64) for k in dmjump_names]))
        for k in dmjump_names:
            p.setdefault(k, 0.0)
    fd_names = tuple(sorted((k for k in p if len(k) == 3 and k.startswith("FD") and k[2].isdigit()),
                            key=lambda k: int(k[2:])))
    solar_wind = float(p.get("NE_SW", 0.0)) != 0.0
    p.setdefault("Offset", 0.0)
    if f0_lo:
        data["f0_lo"] = jnp.asarray(float(f0_lo))
    spec = ModelSpec(binary=binary, nharms=nharms, jumps=jump_names, f0_scale=f0_split_scale(p["F0"]),
                     dm_series=dm_series, dmx=dmx_names, dmoff=dmoff_names, fd=fd_names,
                     solar_wind=solar_wind, dmjumps=dmjump_names)
    return p, data, spec


#: A name ending in ``[]`` in ``ModelSpec.dmx``/``jumps``/``fd`` (alone) names one vector
#: parameter holding all the values (:mod:`jaxtiming.model.layout`'s shared layout).
VECTOR_SUFFIX = "[]"


#: The parameter that stands for every DMX column of the shared layout's design matrix: a
#: (2,) zero added to the DMX of the TOAs (entry 0) and of the TZR TOA (entry 1).
DMX_PROBE = "DMX[]~"


def stacked(params, names):
    """The values of ``names`` as one vector: ``params[names[0]]`` when that one name is a
    vector parameter (``NAME[]``), else the scalars stacked."""
    if len(names) == 1 and names[0].endswith(VECTOR_SUFFIX):
        return jnp.asarray(params[names[0]])
    return jnp.stack([params[k] for k in names])


def _epoch_seconds(params, data, key):
    """(params[key] − PEPOCH) [s], exact at the reference value, differentiable in params[key]."""
    return data[f"{key}_ref_s"] + (params[key] - data[f"{key}_ref"]) * DAY_S


def interstellar_dm(params, data, *, spec: ModelSpec):
    """The interstellar DM [pc cm⁻³] at each TOA: the DM polynomial plus DMX, or the Tempo2
    DMMODEL (which replaces both); what the dispersion delay is made of, without the solar wind."""
    if spec.dmoff:
        return params.get("DM", 0.0) + jnp.stack([params[k] for k in spec.dmoff]) @ data["dmoff_weights"]
    dm = dm_value(params, data["dt_dm_yr"], series=spec.dm_series)
    if spec.dmx:
        if "dmx_index" in data:
            # the shared layout's form (:func:`jaxtiming.model.layout.pack`): each TOA's one DMX
            # entry, or an index past the end (no range: 0); its JVP is a gather, not a product
            # with the (ranges, N) masks
            dmx = jnp.take(stacked(params, spec.dmx), data["dmx_index"], mode="fill", fill_value=0.0)
            if DMX_PROBE in params:
                # the design matrix's probe (:func:`jaxtiming.model.design.residuals_and_design`):
                # 0, its entry 0 on the TOAs' rows and 1 on the TZR's
                dmx = dmx + params[DMX_PROBE][data["dmx_probe"]]
        else:
            dmx = stacked(params, spec.dmx) @ data["dmx_masks"]
        if "dmx" in spec.off:
            dmx = jnp.zeros_like(dmx)
        dm = dm + dmx
    return dm


def dm_model(params, data, *, spec: ModelSpec):
    """The model's DM [pc cm⁻³] at each TOA, what a wideband DM measurement measures: the
    interstellar DM (:func:`interstellar_dm`) plus the solar wind's, minus the DMJUMP of the TOA's
    receiver (PINT 1.1.8's ``TimingModel.total_dm``: ``base_dm`` + ``dmx_dm`` + ``solar_wind_dm`` +
    ``jump_dm``, whose ``DispersionJump.jump_dm`` is −DMJUMP on the selected TOAs)."""
    dm = interstellar_dm(params, data, spec=spec)
    if spec.solar_wind:
        n_t = pulsar_direction(params, data["dt_pos_yr"])
        dm = dm + solar_wind_dm(data["obs_sun_pos_ls"], n_t, params["NE_SW"])
    if spec.dmjumps:
        dm = dm - stacked(params, spec.dmjumps) @ data["dmjump_masks"]
    return dm


def dm_residuals(params, data, *, spec: ModelSpec):
    """Wideband DM residuals [pc cm⁻³]: measured DM (``data["dm_data"]``) minus :func:`dm_model`
    (PINT's ``WidebandDMResiduals``, no mean removed)."""
    return data["dm_data"] - dm_model(params, data, spec=spec)


def delays(params, data, *, spec: ModelSpec):
    """Every delay component [s], in the order they are applied (dict, insertion-ordered)."""
    n_t = pulsar_direction(params, data["dt_pos_yr"])
    out = {}
    out["astrometry"] = roemer_parallax_delay(data["ssb_obs_pos_ls"], n_t, params.get("PX", 0.0))
    out["solar_shapiro"] = solar_shapiro_delay(data["obs_sun_pos_ls"], n_t)
    # infinite frequency (a TZRFRQ left out, a barycentric TOA): no dispersion and no FD delay, as
    # in PINT (FD's log-frequency set to 0); the frequency is replaced by 1 MHz under the mask so
    # that no inf·0 reaches a derivative
    finite = jnp.isfinite(data["freq_mhz"])
    f_bary = barycentric_frequency(jnp.where(finite, data["freq_mhz"], 1.0), data["ssb_obs_vel_c"], n_t)
    dm = interstellar_dm(params, data, spec=spec)
    out["dispersion"] = jnp.where(finite, dispersion_delay(params, data["dt_dm_yr"], f_bary, dm=dm), 0.0)
    if spec.solar_wind:
        out["solar_wind"] = jnp.where(finite, dispersion_delay(
            params, data["dt_dm_yr"], f_bary, dm=solar_wind_dm(data["obs_sun_pos_ls"], n_t, params["NE_SW"])), 0.0)
    for k in spec.off:
        if k in out:
            out[k] = jnp.zeros_like(out[k])
    if spec.binary is not None:
        # the binary sees the barycentric time minus the delays so far (PINT's order)
        acc = sum(out.values())
        tt = data["dt_hi"] + data["dt_lo"] - acc - _epoch_seconds(params, data, binary_epoch_key(spec.binary))
        n0, east, north = tangent_basis(params)
        geom = {"ssb_obs_pos_ls": data["ssb_obs_pos_ls"], "psr_dir": n0, "east": east, "north": north}
        out["binary"] = binary_delay(tt, params, geom, model=spec.binary, nharms=spec.nharms)
    if spec.fd:
        out["fd"] = jnp.where(finite, fd_delay(params, f_bary, spec.fd), 0.0)
    if spec.jumps:
        # Tempo2/PINT sign: a positive JUMP moves the selected TOAs later (adds to their
        # residuals before the fit), i.e. it is a negative delay; a phase offset (after the
        # binary), as PINT's PhaseJump.
        jv = stacked(params, spec.jumps)
        out["jump"] = -(jv @ data["jump_masks"])
    for k in spec.off:
        if k in out:
            out[k] = jnp.zeros_like(out[k])
    return out


def phase(params, data, *, spec: ModelSpec):
    """Model pulse phase at the TOAs as (big, small) [cycles]; φ = big + small, see spin_phase.

    With a TZR TOA (``data["tzr"]``, :func:`build_model`'s ``tzr``) it is the absolute phase
    φ(TOA) − φ(TZR) of Tempo2 and PINT (``AbsPhase``): the TZR's phase is evaluated by the same
    model, so its dependence on the parameters is part of every derivative (a constant row
    subtracted from the design matrix; PINT 1.1.8's analytic ``designmatrix`` leaves it out,
    which only moves the fitted Offset).
    """
    big, small = _phase_rel(params, data, spec)
    if "tzr" in data:
        tz = {k: v for k, v in data.items() if k not in ("tzr", "pulse_number")}
        tz.update(data["tzr"])
        tbig, tsmall = _phase_rel(params, tz, spec)
        # big − tbig is exact (both are the 20-bit F0 times whole days)
        big, small = big - tbig, small - tsmall
    return big, small


def _phase_rel(params, data, spec):
    """φ relative to PEPOCH (no TZR) as (big, small)."""
    total = sum(delays(params, data, spec=spec).values())
    # the F0 split scale is static (spec) unless the data carry it (a power of two either way:
    # the same exact split; :mod:`jaxtiming.model.layout` moves it to the data so that pulsars
    # with different F0 share one compiled program)
    scale = data.get("f0_scale", spec.f0_scale)
    return spin_phase(params, data["dt_hi"], data["dt_lo"] - total, scale, data.get("f0_lo", 0.0))


def residuals(params, data, *, spec: ModelSpec):
    """Time residuals [s]: (φ − N − Offset)/F0, N the pulse number of each TOA.

    N is ``data["pulse_number"]`` when given, else the nearest integer; φ is the absolute
    phase (relative to the TZR TOA) when the data carry one, so N is PINT's pulse number.  The sign follows
    Tempo2/PINT: a TOA arriving late has a positive residual.  The 1/F0 factor is held
    constant under differentiation, so −∂r/∂p is PINT's design matrix −(∂φ/∂p)/F0.
    """
    big, small = phase(params, data, spec=spec)
    if "pulse_number" in data:
        cyc = (big - data["pulse_number"]) + small
    else:
        cyc = (big - jnp.round(big)) + small
        cyc = cyc - jax.lax.stop_gradient(jnp.round(cyc))
    cyc = cyc - params["Offset"]
    return cyc / jax.lax.stop_gradient(params["F0"])


#: :func:`residuals` compiled as one XLA program per (spec, array shapes, parameter names).
#: Called eagerly, :func:`residuals` dispatches (and, for every new TOA count, compiles) each of
#: its few hundred operations on its own; the host-side :class:`~jaxtiming.pulsar.Pulsar` uses
#: this instead.  Same operations, same values (``tests/model/test_speed.py`` compares them).
residuals_jit = jax.jit(residuals, static_argnames=("spec",))

#: :func:`dm_residuals` as one XLA program (``spec`` static).
dm_residuals_jit = jax.jit(dm_residuals, static_argnames=("spec",))
