"""One pulsar: par + tim → TOAs, timing model, design matrix and fit (host-side glue).

This is where files meet the pure functions: :func:`load_pulsar` parses, barycentres and
builds ``(params, data, spec)``; :class:`Pulsar` methods call the JAX functions of
:mod:`jaxtiming.model.timing`, :mod:`jaxtiming.model.design` and :mod:`jaxtiming.fit`.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from functools import cached_property, partial
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.caches import fingerprint
from jaxtiming.errors import ModelError
from jaxtiming.fit import degeneracy_from_svd, wls_solve_host
from jaxtiming.model.binary import check_binary
from jaxtiming.model.design import column_unit, design_matrix, residuals_and_design
from jaxtiming.model.timing import ModelSpec, build_model, residuals_jit

if TYPE_CHECKING:
    from jaxtiming.io.par import ParFile
    from jaxtiming.io.tim import TimFile
    from jaxtiming.toas import Toas

__all__ = ["Pulsar", "FitResult", "load_pulsar", "toas_from_tim", "FITTABLE", "default_fit", "select_tim", "jump_masks",
           "with_flag_jumps", "apply_noise"]

#: Parameters the timing model implements and can fit, in design-matrix column order
#: (JUMPs follow them).
#: Binary columns: the orbit (PB or FB0, FB1…; PBDOT), its epoch (T0 or TASC), the projected
#: axis (A1, XDOT = the par file's A1DOT), the eccentricity in DD/BT form (OM, OMDOT, ECC, EDOT)
#: or ELL1 form (EPS1, EPS2, EPS1DOT, EPS2DOT), then the Shapiro (M2, SINI; H3, H4, STIG) and
#: Kopeikin (KIN, KOM) parameters and GAMMA.
FITTABLE = ("RAJ", "DECJ", "PMRA", "PMDEC", "PX", "F0", "F1", "F2", "DM", "DM1", "DM2",
            "PB", "FB0", "FB1", "FB2", "FB3", "PBDOT", "T0", "TASC", "A1", "XDOT", "OM", "OMDOT",
            "ECC", "EDOT", "EPS1", "EPS2", "EPS1DOT", "EPS2DOT", "M2", "SINI", "H3", "H4", "STIG",
            "KIN", "KOM", "GAMMA")
#: Prefixed fittable parameters (after the fixed ones, in par-file order): DMX values, FD terms,
#: higher orbital-frequency derivatives (FB4…), Tempo2 DMMODEL nodes (``DMOFF_0001``…; fitted
#: only when asked for by name).
FITTABLE_PREFIXED = re.compile(r"^(DMX_\d+|FD[1-9]|FB([4-9]|\d\d+)|DMOFF_\d+)$")
#: Obliquity of the ecliptic for ``ECL`` (arcsec; PINT's table, IERS2003 is tempo2's default).
ECL_OBLIQUITY_ARCSEC = {"IERS2003": 84381.4059, "IERS2010": 84381.406}


def is_fittable(name: str) -> bool:
    """True for parameters the model implements and can fit (JUMPn excepted)."""
    return name in FITTABLE or bool(FITTABLE_PREFIXED.match(name))


def toas_from_tim(tim, *, ephem: str = "DE421", clock: str = "TT(TAI)", clock_dir=None):
    """Barycentre the TOAs of a :class:`~jaxtiming.io.tim.TimFile` → :class:`~jaxtiming.toas.container.Toas`."""
    from jaxtiming.toas.barycentre import build_toas
    from jaxtiming.toas.observatory import get_site

    codes = np.asarray(tim.site)
    uniq = {c: get_site(c) for c in np.unique(codes)}
    xyz = np.stack([uniq[c].itrf_m if uniq[c].itrf_m is not None else np.zeros(3) for c in codes])
    kind = np.array([uniq[c].kind for c in codes])
    return build_toas(mjd_int=tim.mjd_int, mjd_frac=tim.mjd_frac, freq_mhz=tim.freq_mhz,
                      error_us=tim.error_us, site_codes=codes, site_itrf_m=xyz, site_kind=kind,
                      flags=tim.flags, names=tim.names, ephem=ephem, clock=clock,
                      clock_dir=clock_dir, source=str(tim.path))


def default_fit(par, jump_names=()) -> tuple:
    """``Offset`` plus the par file's fitted parameters the model implements, in column order."""
    fitted = [k for k in FITTABLE if k in par.fit and k in par.params]
    fitted += [k for k in par.params if FITTABLE_PREFIXED.match(k) and k in par.fit
               and not k.startswith("DMOFF")]
    if par.binary and par.binary.upper() == "T2" and "KIN" in par.params:
        fitted = [k for k in fitted if k != "SINI"]
    if par.dmmodel is not None:     # Tempo2: DMX and the DM derivatives are unused under DMMODEL
        fitted = [k for k in fitted if not (k.startswith("DMX_") or re.match(r"^DM\d$", k))]
    unmodelled = sorted(k for k in par.fit if not is_fittable(k) and not k.startswith("JUMP"))
    if unmodelled:
        warnings.warn(f"{par.path}: fit flags set for parameters the model does not implement, "
                      f"not fitted: {', '.join(unmodelled)}", stacklevel=3)
    return ("Offset", *fitted, *jump_names)


@dataclass
class FitResult:
    """Result of a weighted least-squares fit (values in par-file units)."""

    names: tuple
    values: dict
    offsets: np.ndarray
    formal_error: np.ndarray
    formal_error_scaled: np.ndarray
    chi2: float
    dof: int
    wrms_us: float
    prefit_wrms_us: float
    postfit_residuals_s: np.ndarray = field(repr=False)
    prefit_residuals_s: np.ndarray | None = field(default=None, repr=False)
    #: The model re-evaluated at the fitted values [s] (``Pulsar.residuals(params + offsets)``:
    #: what PINT's ``WLSFitter`` and Tempo2 report after a fit; equal to the linearised
    #: ``postfit_residuals_s`` unless the step is nonlinear).
    refit_residuals_s: np.ndarray | None = field(default=None, repr=False)

    @property
    def chi2_reduced(self) -> float:
        return self.chi2 / self.dof

    def to_dict(self) -> dict:
        """The ``jaxtiming fit --json`` layout."""
        return {
            "parameters": {k: {"value": float(self.values[k]), "formal_error": float(e),
                               "formal_error_scaled": float(s)}
                           for k, e, s in zip(self.names, self.formal_error, self.formal_error_scaled)},
            "wrms_us": float(self.wrms_us), "chi2_reduced": float(self.chi2_reduced),
            "chi2": float(self.chi2), "dof": int(self.dof),
        }


def weighted_rms(r, sigma):
    """Weighted rms [same unit as r] about the weighted mean, weights 1/σ²."""
    w = 1.0 / np.asarray(sigma) ** 2
    r = np.asarray(r)
    mean = np.sum(w * r) / np.sum(w)
    return float(np.sqrt(np.sum(w * (r - mean) ** 2) / np.sum(w)))


@dataclass(frozen=True, eq=False)
class Pulsar:
    """A pulsar ready to time: parsed files, barycentred TOAs and the model's pieces.

    Immutable: ``with_fit``/``with_jumps`` and :func:`dataclasses.replace` return new pulsars.
    Compared and hashed by identity; :attr:`model_key` and :attr:`toa_key` are content
    fingerprints for caches (equal inputs, equal keys).

    Attributes
    ----------
    name : str
    par : ParFile
    tim : TimFile
        The tim file as read (σ before the par file's white-noise terms, so writing it back or
        loading it again does not apply them twice).
    toas : Toas
        Barycentred TOAs; ``toas.error_us`` (and :attr:`sigma_s`) carry σ after the noise terms.
    params, data, spec : the inputs of the pure model functions
    fit_names : tuple, the design-matrix columns (``Offset`` first)
    noise : dict, what :func:`apply_noise` applied
    """

    name: str
    par: ParFile
    tim: TimFile
    toas: Toas
    params: dict
    data: dict
    spec: ModelSpec
    fit_names: tuple
    noise: dict = field(default_factory=dict)
    #: The ephemeris used: ``{"par": the par's EPHEM or None, "used": name or kernel path,
    #: "substituted": True when an explicit ``ephem=`` replaced the par file's}``.
    ephemeris: dict = field(default_factory=dict)

    @cached_property
    def toa_key(self) -> str:
        """Fingerprint of the TOAs (barycentric times, frequencies, uncertainties, sites, flags)."""
        t = self.toas
        return fingerprint(t.tdb_int, t.tdb_frac, t.freq_mhz, t.error_us, np.asarray(self.tim.site, dtype=object),
                           np.asarray(self.tim.flags, dtype=object))

    @cached_property
    def model_key(self) -> str:
        """Fingerprint of the model evaluated at the TOAs: :attr:`toa_key`, parameters, the model's
        data arrays and spec (not the fitted set).  Equal keys: equal residuals and design-matrix rows."""
        return fingerprint(self.toa_key, self.params, self.data, repr(self.spec))

    @property
    def sigma_s(self) -> jnp.ndarray:
        return jax.device_put(np.asarray(self.toas.error_us * 1e-6, dtype=np.float64))   # no copy program

    def residuals(self, params=None) -> np.ndarray:
        """Time residuals [s] (no mean removed)."""
        return np.asarray(residuals_jit(self.params if params is None else params, self.data, spec=self.spec))

    def design_matrix(self, params=None, fit=None, *, shared: bool = False) -> np.ndarray:
        """Design matrix (N, nfit) [s per par-file unit], PINT's sign: M = −∂r/∂p.

        ``shared=True`` evaluates it in the layout :meth:`fit` uses
        (:func:`jaxtiming.model.layout.pack`: one compiled program for every pulsar of a binary
        model and TOA bucket, equal to the pulsar's own to round-off, ``tests/test_speed.py``),
        which is what a loop over a release's pulsars wants."""
        fit = tuple(self.fit_names if fit is None else fit)
        params = self.params if params is None else params
        if shared:
            from jaxtiming.model.layout import pack

            ntoa = len(self.toas)
            packed = pack(params, self.data, self.spec, fit, ntoa, fittable=is_fittable, order=FITTABLE)
            if packed is not None:
                pp, pd, ps, cols, index, _ = packed
                _, M = _design_step(pp, pd, spec=ps, fit=cols)
                return np.asarray(M)[:ntoa][:, index]
        return np.asarray(design_matrix(params, self.data, spec=self.spec, fit=fit))

    def column_units(self, fit=None) -> list:
        return [column_unit(k) for k in (self.fit_names if fit is None else fit)]

    def with_fit(self, fit) -> Pulsar:
        """The same pulsar fitting ``fit`` instead (``Offset`` is always first), without reading
        or barycentring the TOAs again; every name must be a parameter of this model."""
        from dataclasses import replace

        req = [k for k in fit if k != "Offset"]
        bad = [k for k in req if k not in self.params]
        if bad:
            raise ModelError(f"cannot fit {', '.join(bad)}: not a parameter of the {self.name} model")
        return replace(self, fit_names=("Offset", *req))

    def with_jumps(self, masks) -> Pulsar:
        """The same pulsar fitting one new JUMP per TOA mask of ``masks`` ({label: bool (N,)})
        instead of its own JUMPs, which stay in the model at their values, held fixed (so the
        residuals do not change); nothing is read or barycentred again.

        Masks selecting no TOA are dropped; when the masks cover every TOA the largest gets no
        JUMP (with the offset it would be degenerate), the rule of :func:`with_flag_jumps`.  The
        new JUMPs are named ``JUMPn`` after the existing ones, in the order of ``masks``.
        """
        from dataclasses import replace

        n = len(self.toas)
        ms = {}
        for k, m in masks.items():
            m = np.asarray(m, dtype=bool)
            if m.shape != (n,):
                raise ModelError(f"{self.name}: JUMP mask {k!r} has shape {m.shape}, expected ({n},)")
            if m.any():
                ms[k] = m
        if ms and np.logical_or.reduce(list(ms.values())).all():
            ms.pop(max(ms, key=lambda k: int(ms[k].sum())))
        old = tuple(self.spec.jumps)
        start = 1 + max((int(k[4:]) for k in old if k[4:].isdigit()), default=0)
        new = tuple(f"JUMP{start + i}" for i in range(len(ms)))
        data = dict(self.data)
        rows = ([np.asarray(data["jump_masks"])] if old else []) + [m.astype(np.float64)[None] for m in ms.values()]
        if rows:
            data["jump_masks"] = jnp.asarray(np.vstack(rows))
        fit = [k for k in self.fit_names if k != "Offset" and k not in old] + list(new)
        return replace(self, params={**self.params, **dict.fromkeys(new, 0.0)}, data=data,
                       spec=replace(self.spec, jumps=old + new), fit_names=("Offset", *fit))

    def fit(self, *, fit=None, iterations: int = 1) -> FitResult:
        """Weighted least-squares fit, relinearised ``iterations`` times (1 = linearised fit)."""
        from jaxtiming.model.validate import check_fit_size

        names = tuple(self.fit_names if fit is None else fit)
        check_fit_size(len(self.tim.names), names, str(self.tim.path))
        sigma = self.sigma_s
        p = dict(self.params)
        total = np.zeros(len(names))
        r0 = None
        for _ in range(max(1, iterations)):
            out = _fit_step(p, self.data, np.asarray(sigma), spec=self.spec, fit=names, ntoa=len(self.toas))
            if r0 is None:
                r0 = out["r"]
            total += out["dp"]
            p = out["params"]
        prefit = weighted_rms(r0, sigma) * 1e6
        post = out["post"]
        chi2 = float(out["chi2"])
        return FitResult(names=names, values={k: p[k] for k in names}, offsets=total,
                         formal_error=out["err"], formal_error_scaled=out["err_scaled"],
                         chi2=chi2, dof=len(r0) - len(names), wrms_us=weighted_rms(post, sigma) * 1e6,
                         prefit_wrms_us=prefit, postfit_residuals_s=post, prefit_residuals_s=r0,
                         refit_residuals_s=out["refit"])


@partial(jax.jit, static_argnames=("spec", "fit"))
def _design_step(params, data, *, spec, fit):
    """Residuals and design matrix as one XLA program (:func:`residuals_and_design`)."""
    return residuals_and_design(params, data, spec=spec, fit=fit)


def _fit_step(params, data, sigma_s, *, spec, fit, ntoa):
    """One linearised WLS step of :meth:`Pulsar.fit`: pre-fit residuals, design matrix, the fit
    (host numpy, :func:`~jaxtiming.fit.wls_solve_host`) and the residuals of the model
    re-evaluated at p + Δp.  The model runs in the shared layout of
    :func:`jaxtiming.model.layout.pack` (one compiled program for every pulsar of a binary model
    and TOA bucket) when it covers the model, else in the pulsar's own."""
    from jaxtiming.model.layout import pack

    packed = pack(params, data, spec, fit, ntoa, fittable=is_fittable, order=FITTABLE)
    if packed is None:
        r, M = _design_step(params, data, spec=spec, fit=fit)
        r, M = np.asarray(r), np.asarray(M)
    else:
        pp, pd, ps, cols, index, rename = packed
        r, M = _design_step(pp, pd, spec=ps, fit=cols)
        r, M = np.asarray(r)[:ntoa], np.asarray(M)[:ntoa][:, index]
    out = wls_solve_host(M, sigma_s, r)
    degeneracy_from_svd(out["norms"], out["S"], out["v_last"], fit)
    dp = out["dp"]
    new = {**params, **{k: params[k] + dp[i] for i, k in enumerate(fit)}}
    if packed is None:
        refit = np.asarray(residuals_jit(new, data, spec=spec))
    else:
        pnew = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in pp.items()}
        for k in fit:
            if k in rename:
                vec, i = rename[k]
                pnew[vec][i] = new[k]
            else:
                pnew[k] = float(new[k])     # a Python float, as in the layout: one weak type
        refit = np.asarray(residuals_jit(pnew, pd, spec=ps))[:ntoa]
    return {"r": r, "M": M, **out, "refit": refit, "params": new}


def jump_masks(par, tim):
    """Masks of the par file's JUMPs; JUMPs selecting no TOA are dropped with a warning, and when
    the fitted JUMPs cover every TOA the JUMP of the largest group is held fixed (warned)."""
    masks, fitted = {}, []
    for j in par.jumps:
        m = np.asarray(j.selects(tim), dtype=bool)
        if not m.any():
            warnings.warn(f"{par.path}: {j.name} ({' '.join(j.selector)}) selects no TOA; dropped", stacklevel=3)
            continue
        masks[j.name] = m
        if j.fit:
            fitted.append(j.name)
    if fitted:
        cover = np.zeros(len(tim.names), dtype=bool)
        for k in fitted:
            cover |= masks[k]
        if cover.all():
            largest = max(fitted, key=lambda k: int(masks[k].sum()))
            warnings.warn(f"{par.path}: the fitted JUMPs cover every TOA (degenerate with the offset); "
                          f"holding {largest} ({int(masks[largest].sum())} TOAs, the largest group) fixed",
                          stacklevel=3)
            fitted.remove(largest)
    return masks, tuple(fitted)


def load_pulsar(par, tim, *, clock_dir=None, ephem: str | None = None, fit=None,
                mjd_range: tuple | None = None, tcb: str = "convert", noise: bool = True,
                dm_series: str | None = None) -> Pulsar:
    """Read a par and a tim file (paths or parsed objects) and build the timing model.

    Parameters
    ----------
    par, tim : path or ParFile/TimFile
    clock_dir : path, optional
        tempo2 clock files (default ``$JAXTIMING_CLOCK_DIR``; none: no observatory clock correction).
    ephem : str or path, optional
        Override the par file's EPHEM: an installed ``DEnnn`` or the path of a JPL SPK kernel
        (``.bsp``).  Default: the par's EPHEM, else DE421.  A par-file EPHEM that is not
        installed is an error (:class:`~jaxtiming.toas.ephemeris.EphemerisError`) unless ``ephem``
        is given; a substitution is warned and recorded in ``Pulsar.ephemeris``.
    fit : sequence of str, optional
        Parameters to fit (``Offset`` is always added first); default: the par file's fit flags.
    mjd_range : (lo, hi), optional
        Keep only TOAs with lo ≤ MJD ≤ hi.
    noise : bool
        Apply the par file's white-noise terms to the TOA uncertainties (:func:`apply_noise`);
        the tim file's own EFAC/EQUAD/T2EFAC/T2EQUAD commands are always applied.
    dm_series : {"taylor", "tempo2"}, optional
        Meaning of DM1, DM2, …; default :func:`dm_series_of` (Tempo2's power series for Tempo2
        par files, PINT's Taylor series otherwise).

    Notes
    -----
    Ecliptic par files (ELONG/ELAT, LAMBDA/BETA) are converted to equatorial RAJ/DECJ/PMRA/PMDEC
    on reading (:func:`ecliptic_to_equatorial`, with a warning); the fit is then equatorial.
    """
    from jaxtiming.io.par import ParFile, read_par
    from jaxtiming.io.tim import TimFile, read_tim
    from jaxtiming.model.validate import check_fit_size, validate_inputs

    if not isinstance(par, ParFile):
        par = read_par(os.fspath(par), tcb=tcb)
    check_binary(par.binary, set(par.params) | set(par.epochs), source=par.path)
    if not isinstance(tim, TimFile):
        tim = read_tim(os.fspath(tim))
    if par.coords != "equatorial":
        par = ecliptic_to_equatorial(par)
        warnings.warn(f"{par.path}: ecliptic coordinates (ECL {par.settings.get('ECL', 'IERS2003')}) "
                      "converted to RAJ/DECJ/PMRA/PMDEC; the fit is equatorial", stacklevel=2)
    if mjd_range is not None:
        tim = select_tim(tim, (tim.mjd >= mjd_range[0]) & (tim.mjd <= mjd_range[1]))
    noise_report = {}
    tim_noised = tim                       # psr.tim keeps the tim file's σ; psr.toas the par's
    if noise and par.noise:
        tim_noised, noise_report = apply_noise(par, tim)
    clock = par.clock or "TT(TAI)"
    ephem_used = _resolve_ephem(par, ephem)
    toas = toas_from_tim(tim_noised, ephem=ephem_used["used"], clock=clock, clock_dir=clock_dir)
    masks, fitted_jumps = jump_masks(par, tim)
    params = {k: v for k, v in par.params.items() if not k.startswith("JUMP") or k in masks}
    dmx, dmoff = _dmx_ranges(par), None
    if par.dmmodel is not None:
        dmx = None
        if par.dmmodel[0] is not None:
            params["DM"] = par.dmmodel[0]
        dmoff = {f"DMOFF_{i + 1:04d}": d.mjd for i, d in enumerate(par.dmoff)}
        params.update({f"DMOFF_{i + 1:04d}": d.value for i, d in enumerate(par.dmoff)})
    validate_inputs(par, tim, params)
    p, data, spec = build_model(params, par.epochs, toas, binary=par.binary, jumps=masks, dmx=dmx,
                                dmoff_mjd=dmoff, dm_series=dm_series or dm_series_of(par),
                                f0_lo=f0_remainder(par))
    if fit is None:
        names = default_fit(par, fitted_jumps)
    else:
        from jaxtiming.io.par import canonical_key

        # par-file aliases name the model's parameter (A1DOT → XDOT, E → ECC, ...)
        req = [canonical_key(k) if canonical_key(k) != k.upper() else k
               for k in (k.strip() for k in fit) if k and k != "Offset"]
        dup = sorted({k for k in req if req.count(k) > 1})
        if dup:
            raise ModelError(f"{par.path}: fit list names {', '.join(dup)} more than once")
        bad = [k for k in req if not is_fittable(k) and k not in masks]
        if bad:
            raise ModelError(f"cannot fit {', '.join(bad)}: not a parameter of this timing model "
                             f"(fittable: {', '.join(FITTABLE)}, DMX_nnnn, FDn, DMOFF_nnnn, JUMPn)")
        if spec.binary is None:
            orbital = [k for k in req if k in FITTABLE[FITTABLE.index("PB"):]]
            if orbital:
                raise ModelError(f"{par.path}: cannot fit {', '.join(orbital)}: the par file has no BINARY model")
        missing = [k for k in req if k not in p]
        for k in missing:
            p[k] = 0.0
        names = ("Offset", *req)
    check_fit_size(len(tim.names), names, str(tim.path))
    return Pulsar(name=par.psr, par=par, tim=tim, toas=toas, params=p, data=data, spec=spec,
                  fit_names=tuple(names), noise=noise_report, ephemeris=ephem_used)


def _resolve_ephem(par, ephem) -> dict:
    """Which ephemeris :func:`load_pulsar` uses (checked before any barycentring): the explicit
    ``ephem`` (a substitution of the par's EPHEM is warned), else the par's EPHEM, else DE421."""
    from jaxtiming.toas.ephemeris import EphemerisError, resolve_ephemeris_name

    if ephem is None:
        try:
            used = resolve_ephemeris_name(par.ephem or "DE421")
        except EphemerisError as e:
            raise EphemerisError(f"{par.path}: EPHEM {par.ephem}: {e}") from None
        return {"par": par.ephem, "used": used, "substituted": False}
    used = resolve_ephemeris_name(ephem)
    name = os.path.basename(used).split(".")[0].upper()      # "DE421", or "DE440" of .../de440.bsp
    same = par.ephem is None or name == str(par.ephem).strip().upper()
    if not same:
        warnings.warn(f"{par.path}: EPHEM {par.ephem} replaced by {used} (explicit ephem)", stacklevel=3)
    return {"par": par.ephem, "used": used, "substituted": not same}


def f0_remainder(par) -> float:
    """The par file's decimal F0 minus its float64 value [Hz] (0 when F0 was converted or is
    exactly a float64): what the float64 ``params["F0"]`` drops, kept by the spin phase."""
    from fractions import Fraction

    text = par.value_text.get("F0")
    if text is None or "F0" not in par.params:
        return 0.0
    try:
        exact = Fraction(text.replace("D", "e").replace("d", "e"))
    except (ValueError, ZeroDivisionError):
        return 0.0
    return float(exact - Fraction(par.params["F0"]))


def dm_series_of(par) -> str:
    """``"tempo2"`` (DM1, DM2 as a power series) for a Tempo2 par file — ``EPHVER 5``, ``UNITS
    TCB``, ``BINARY T2`` or a ``T2CMETHOD`` line — else ``"taylor"`` (PINT's convention)."""
    st = par.settings
    t2 = (st.get("EPHVER", "").split()[:1] == ["5"] or par.tcb_converted or par.units == "TCB"
          or (par.binary or "").upper() == "T2" or "T2CMETHOD" in st)
    return "tempo2" if t2 else "taylor"


def _dmx_ranges(par):
    out = {}
    for k in par.params:
        if k.startswith("DMX_"):
            idx = k[4:]
            lo, hi = par.params.get(f"DMXR1_{idx}"), par.params.get(f"DMXR2_{idx}")
            if lo is None or hi is None:
                raise ModelError(f"{par.path}: {k} has no DMXR1_{idx}/DMXR2_{idx} range")
            out[k] = (lo, hi)
    return out or None


def apply_noise(par, tim):
    """The tim file with the par file's white-noise terms applied to its uncertainties.

    Per TOA, in this order (each term applies where the TOA's flag matches):
    ``T2EQUAD``/``EQUAD`` q [µs]: σ → √(σ² + q²); ``T2EFAC``/``EFAC`` f: σ → f σ (Tempo2:
    σ' = f √(σ² + q²)); then TempoNest ``TNEF`` f and ``TNEQ`` e [log10 s]:
    σ'² = (f σ)² + 10^(2e) s².  ``ECORR`` (epoch-correlated jitter) is not a white term: it is
    counted in the report but left out of the weighted least squares.

    Returns
    -------
    tim : TimFile with ``error_us`` replaced; report : dict (counts per kind, ECORR terms)
    """
    from dataclasses import replace

    sig = np.asarray(tim.error_us, dtype=np.float64).copy()
    n = len(sig)
    terms = {k: [t for t in par.noise if t.kind == k] for k in ("T2EQUAD", "T2EFAC", "TNEF", "TNEQ", "ECORR")}
    report = {"applied": {}, "unmatched": [], "ecorr": [(t.flag, t.value, t.x) for t in terms["ECORR"]]}

    def masks(kind):
        out = []
        for t in terms[kind]:
            m = t.selects(tim)
            if not m.any():
                report["unmatched"].append(f"{t.kind} -{t.flag} {t.value}")
            out.append((t, m))
        report["applied"][kind] = int(sum(int(m.sum()) for _, m in out))
        return out

    for t, m in masks("T2EQUAD"):
        sig[m] = np.sqrt(sig[m] ** 2 + t.x**2)
    for t, m in masks("T2EFAC"):
        sig[m] = sig[m] * t.x
    ef, eq = np.ones(n), np.zeros(n)
    for t, m in masks("TNEF"):
        ef[m] = t.x
    for t, m in masks("TNEQ"):
        eq[m] = 10.0 ** t.x * 1e6                       # log10 s → µs
    sig = np.sqrt((ef * sig) ** 2 + eq**2)
    masks("ECORR")
    if report["unmatched"]:
        warnings.warn(f"{par.path}: {len(report['unmatched'])} noise term(s) select no TOA: "
                      + ", ".join(report["unmatched"][:5]) + (" ..." if len(report["unmatched"]) > 5 else ""),
                      stacklevel=3)
    return replace(tim, error_us=sig), report


def ecliptic_to_equatorial(par):
    """A copy of an ecliptic par file (ELONG/ELAT/PMELONG/PMELAT) in equatorial coordinates.

    The ecliptic frame is ICRS rotated about x by the obliquity of ``ECL`` (IERS2003 default;
    PINT's ``PulsarEcliptic``).  Position and proper motion are rotated exactly; fit flags and
    uncertainties (scaled by the local Jacobian's diagonal, approximate) move with them.

    For ``BINARY DDK`` the node KOM is turned so that the orbit's orientation on the sky is
    unchanged.  Let ψ be the position angle (north through east) of ecliptic north at the pulsar,
    seen in the equatorial frame: n_ecl = cos ψ n_eq + sin ψ e_eq, e_ecl = −sin ψ n_eq + cos ψ e_eq
    (both frames right-handed about the line of sight), so any position angle θ goes to θ + ψ.
    DDK's KOM (DT92 convention, PINT) enters the Kopeikin terms through the sky vector
    cos KOM·e + sin KOM·n (measured from east toward north, KOM = 90° − θ), hence
    KOM_eq = 90° − (θ_ecl + ψ) = KOM_ecl − ψ.  Host-side numpy.
    """
    from dataclasses import replace

    ecl = par.settings.get("ECL", "IERS2003").split()[0].upper()
    if ecl not in ECL_OBLIQUITY_ARCSEC:
        raise ModelError(f"{par.path}: ECL {ecl} is not supported (use {', '.join(ECL_OBLIQUITY_ARCSEC)})")
    eps = math.radians(ECL_OBLIQUITY_ARCSEC[ecl] / 3600.0)
    rot = np.array([[1, 0, 0], [0, math.cos(eps), -math.sin(eps)], [0, math.sin(eps), math.cos(eps)]])
    p = dict(par.params)
    lam, bet = math.radians(p.pop("ELONG")), math.radians(p.pop("ELAT"))

    def basis(a, d):
        n = np.array([math.cos(d) * math.cos(a), math.cos(d) * math.sin(a), math.sin(d)])
        e = np.array([-math.sin(a), math.cos(a), 0.0])
        no = np.array([-math.sin(d) * math.cos(a), -math.sin(d) * math.sin(a), math.cos(d)])
        return n, e, no

    n_ecl, e_ecl, no_ecl = basis(lam, bet)
    n_eq = rot @ n_ecl
    ra = math.atan2(n_eq[1], n_eq[0]) % (2 * math.pi)
    dec = math.asin(max(-1.0, min(1.0, n_eq[2])))
    _, e_eq, no_eq = basis(ra, dec)
    pm = p.pop("PMELONG", 0.0) * (rot @ e_ecl) + p.pop("PMELAT", 0.0) * (rot @ no_ecl)
    p["RAJ"], p["DECJ"] = math.degrees(ra) / 15.0, math.degrees(dec)
    p["PMRA"], p["PMDEC"] = float(pm @ e_eq), float(pm @ no_eq)
    # position angle (north through east) of ecliptic north, seen in the equatorial frame
    north_ecl = rot @ no_ecl
    psi = math.degrees(math.atan2(north_ecl @ e_eq, north_ecl @ no_eq))
    if (par.binary or "").upper() == "DDK" and "KOM" in p:
        # DDK's KOM is measured from east toward north (the node direction is
        # cos KOM·east + sin KOM·north, see model.binary_ddk), i.e. KOM = 90° − PA; a position
        # angle turns by +ψ between the frames, so KOM turns by −ψ.
        p["KOM"] = p["KOM"] - psi
    ren = {"ELONG": "RAJ", "ELAT": "DECJ", "PMELONG": "PMRA", "PMELAT": "PMDEC"}
    fit = frozenset(ren.get(k, k) for k in par.fit)
    unc = {ren.get(k, k): v for k, v in par.uncertainties.items()}
    if "ELONG" in par.uncertainties:
        unc["RAJ"] = par.uncertainties["ELONG"] / 15.0 / max(math.cos(dec), 1e-12)
    flags = {ren.get(k, k): v for k, v in par.flags.items()}
    return replace(par, params=p, fit=fit, uncertainties=unc, flags=flags, coords="equatorial",
                   value_text={})


def select_tim(tim, mask):
    from dataclasses import replace

    idx = np.flatnonzero(mask)
    kw = {}
    for f in ("names", "freq_mhz", "mjd_int", "mjd_frac", "error_us", "error_us_raw", "site",
              "lineno", "file", "time_offset_s"):
        kw[f] = np.asarray(getattr(tim, f))[idx]
    kw["flags"] = tuple(tim.flags[i] for i in idx)
    return replace(tim, **kw)


def with_flag_jumps(par, tim, flag: str, *, fit: bool = True):
    """A copy of ``par`` with one JUMP per distinct value of tim flag ``-flag`` (the value held by
    most TOAs gets none: it is the reference group), replacing no existing JUMP.

    This is how a multi-backend data set is modelled when its par file lacks the JUMPs (e.g. the
    paper's Tables 1 and 2 list none, but the real data have 13 ``-f`` groups for J0437-4715).
    """
    from dataclasses import replace

    from jaxtiming.io.par import Jump

    values = [f.get(flag) for f in tim.flags]
    if any(v is None for v in values):
        raise ModelError(f"{tim.path}: not every TOA has the flag -{flag}")
    uniq, counts = np.unique(values, return_counts=True)
    ref = uniq[np.argmax(counts)]
    jumps = list(par.jumps)
    params = dict(par.params)
    fitset = set(par.fit)
    n0 = len(jumps)
    for i, v in enumerate(u for u in uniq if u != ref):
        name = f"JUMP{n0 + i + 1}"
        jumps.append(Jump(name=name, kind="flag", selector=(f"-{flag}", str(v)), offset_s=0.0,
                          fit=fit, unc=None, lineno=0))
        params[name] = 0.0
        if fit:
            fitset.add(name)
    return replace(par, jumps=tuple(jumps), params=params, fit=frozenset(fitset))
