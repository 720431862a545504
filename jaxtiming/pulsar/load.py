"""Loading one pulsar: par + tim → barycentred TOAs and the timing model's (params, data, spec).

Host-side glue: files are parsed, clock-corrected and barycentred here, once, and only arrays
reach the pure model functions of :mod:`jaxtiming.model`.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import replace
from fractions import Fraction

import numpy as np

from jaxtiming.errors import ModelError
from jaxtiming.io.observatory import get_site
from jaxtiming.io.par import ParFile, canonical_key, read_par
from jaxtiming.io.tim import TimFile, read_tim
from jaxtiming.model.binary import check_binary
from jaxtiming.model.timing import build_model
from jaxtiming.model.validate import check_fit_size, validate_inputs
from jaxtiming.noise import apply_par_white_noise
from jaxtiming.pulsar.core import FITTABLE, FITTABLE_PREFIXED, Pulsar, is_fittable
from jaxtiming.pulsar.jumps import jump_masks, select_tim
from jaxtiming.pulsar.wideband import wideband_inputs
from jaxtiming.toas.barycentre import build_toas
from jaxtiming.toas.ephemeris import EphemerisError, resolve_ephemeris_name

#: Obliquity of the ecliptic for ``ECL`` (arcsec; PINT's table, IERS2003 is tempo2's default).
ECL_OBLIQUITY_ARCSEC = {"IERS2003": 84381.4059, "IERS2010": 84381.406}


def toas_from_tim(tim, *, ephem: str = "DE421", clock: str = "TT(TAI)", clock_dir=None):
    """Barycentre the TOAs of a :class:`~jaxtiming.io.tim.TimFile` → :class:`~jaxtiming.toas.container.Toas`."""
    codes = np.asarray(tim.site)
    uniq = {c: get_site(c) for c in np.unique(codes)}
    xyz = np.stack([uniq[c].itrf_m if uniq[c].itrf_m is not None else np.zeros(3) for c in codes])
    kind = np.array([uniq[c].kind for c in codes])
    return build_toas(mjd_int=tim.mjd_int, mjd_frac=tim.mjd_frac, freq_mhz=tim.freq_mhz,
                      error_us=tim.error_us, site_codes=codes, site_itrf_m=xyz, site_kind=kind,
                      flags=tim.flags, names=tim.names, ephem=ephem, clock=clock,
                      clock_dir=clock_dir, source=str(tim.path))


def tzr_timfile(par) -> TimFile | None:
    """The par file's TZR TOA as a one-row :class:`~jaxtiming.io.tim.TimFile`, or None without
    ``TZRMJD``.  PINT's ``AbsPhase`` defaults: ``TZRSITE`` absent → the barycentre ``@`` (the
    MJD is then TDB), ``TZRFRQ`` absent or 0 → infinite frequency.  The TOA has no flags."""
    if "TZRMJD" not in par.epochs:
        return None
    mi, mf = par.epochs["TZRMJD"]
    site = (par.settings.get("TZRSITE") or "@").split()[0]
    freq = float(par.params.get("TZRFRQ", 0.0) or 0.0)
    if freq == 0.0:
        freq = math.inf
    one = np.ones(1)
    return TimFile(path=f"{par.path} (TZR)", names=np.array(["TZR"]), freq_mhz=freq * one,
                   mjd_int=np.array([int(mi)], dtype=np.int64), mjd_frac=np.array([float(mf)]),
                   error_us=one, error_us_raw=one, site=np.array([get_site(site).code]), flags=({},),
                   lineno=np.zeros(1, dtype=np.int64), file=np.array([str(par.path)]),
                   time_offset_s=np.zeros(1))


def tzr_toas(par, *, ephem: str = "DE421", clock: str = "TT(TAI)", clock_dir=None):
    """The par file's TZR TOA barycentred like the pulsar's TOAs (same clock chain and
    ephemeris; :func:`toas_from_tim` of :func:`tzr_timfile`), or None without ``TZRMJD``."""
    tim = tzr_timfile(par)
    return None if tim is None else toas_from_tim(tim, ephem=ephem, clock=clock, clock_dir=clock_dir)


def default_fit(par, jump_names=(), *, wideband: bool = False) -> tuple:
    """``Offset`` plus the par file's fitted parameters the model implements, in column order
    (fitted DMJUMPs only for a ``wideband`` fit: they move the DM measurements alone)."""
    fitted = [k for k in FITTABLE if k in par.fit and k in par.params]
    fitted += [k for k in par.params if FITTABLE_PREFIXED.match(k) and k in par.fit
               and not k.startswith("DMOFF") and (wideband or not k.startswith("DMJUMP"))]
    if par.binary and par.binary.upper() == "T2" and "KIN" in par.params:
        fitted = [k for k in fitted if k != "SINI"]
    if par.dmmodel is not None:     # Tempo2: DMX and the DM derivatives are unused under DMMODEL
        fitted = [k for k in fitted if not (k.startswith("DMX_") or re.match(r"^DM\d$", k))]
    unmodelled = sorted(k for k in par.fit if not is_fittable(k) and not k.startswith("JUMP"))
    if unmodelled:
        warnings.warn(f"{par.path}: fit flags set for parameters the model does not implement, "
                      f"not fitted: {', '.join(unmodelled)}", stacklevel=3)
    return ("Offset", *fitted, *jump_names)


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
        Apply the par file's white-noise terms to the TOA uncertainties (:func:`apply_par_white_noise`);
        the tim file's own EFAC/EQUAD/T2EFAC/T2EQUAD commands are always applied, and so are a
        wideband par file's DMEFAC/DMEQUAD to the DM measurements (no other source carries them).
    dm_series : {"taylor", "tempo2"}, optional
        Meaning of DM1, DM2, …; default :func:`dm_series_of` (Tempo2's power series for Tempo2
        par files, PINT's Taylor series otherwise).

    Notes
    -----
    With ``TZRMJD`` the phase is absolute (:func:`tzr_toas`: φ(TOA) − φ(TZR), Tempo2/PINT), so
    residuals and pulse numbers are PINT's; without it, relative to PEPOCH (PINT would put a TZR
    at the first TOA after PEPOCH, at the barycentre: a constant, absorbed by the Offset).
    Ecliptic par files (ELONG/ELAT, LAMBDA/BETA) are converted to equatorial RAJ/DECJ/PMRA/PMDEC
    on reading (:func:`ecliptic_to_equatorial`, with a warning); the fit is then equatorial.
    """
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
        tim_noised, noise_report = apply_par_white_noise(par, tim)
    wb = wideband_inputs(par, tim)          # its bad input is an error before barycentring
    clock = par.clock or "TT(TAI)"
    ephem_used = _resolve_ephem(par, ephem)
    toas = toas_from_tim(tim_noised, ephem=ephem_used["used"], clock=clock, clock_dir=clock_dir)
    masks, fitted_jumps = jump_masks(par, tim)
    dmjumps = {} if wb is None else wb["dmjumps"]
    params = {k: v for k, v in par.params.items() if not k.startswith(("JUMP", "DMJUMP")) or k in masks
              or k in dmjumps}
    dmx, dmoff = _dmx_ranges(par), None
    if par.dmmodel is not None:
        dmx = None
        if par.dmmodel[0] is not None:
            params["DM"] = par.dmmodel[0]
        dmoff = {f"DMOFF_{i + 1:04d}": d.mjd for i, d in enumerate(par.dmoff)}
        params.update({f"DMOFF_{i + 1:04d}": d.value for i, d in enumerate(par.dmoff)})
    validate_inputs(par, tim, params)
    tzr = tzr_toas(par, ephem=ephem_used["used"], clock=clock, clock_dir=clock_dir)
    p, data, spec = build_model(params, par.epochs, toas, binary=par.binary, jumps=masks, dmx=dmx,
                                dmoff_mjd=dmoff, dm_series=dm_series or dm_series_of(par),
                                f0_lo=f0_remainder(par), tzr=tzr, dm_data=None if wb is None else wb["dm"],
                                dmjumps=dmjumps or None)
    if fit is None:
        names = default_fit(par, fitted_jumps, wideband=wb is not None)
    else:
        # par-file aliases name the model's parameter (A1DOT → XDOT, E → ECC, ...)
        req = [canonical_key(k) if canonical_key(k) != k.upper() else k
               for k in (k.strip() for k in fit) if k and k != "Offset"]
        dup = sorted({k for k in req if req.count(k) > 1})
        if dup:
            raise ModelError(f"{par.path}: fit list names {', '.join(dup)} more than once")
        bad = [k for k in req if (not is_fittable(k) and k not in masks) or (k.startswith("DMJUMP") and k not in p)]
        if bad:
            raise ModelError(f"cannot fit {', '.join(bad)}: not a parameter of this timing model "
                             f"(fittable: {', '.join(FITTABLE)}, DMX_nnnn, FDn, DMOFF_nnnn, JUMPn, and a wideband "
                             "pulsar's DMJUMPn)")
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
                  fit_names=tuple(names), noise={**noise_report, **({"dm": wb["report"]} if wb else {})},
                  ephemeris=ephem_used, dm_sigma=None if wb is None else wb["dm_sigma"])


def _resolve_ephem(par, ephem) -> dict:
    """Which ephemeris :func:`load_pulsar` uses (checked before any barycentring): the explicit
    ``ephem`` (a substitution of the par's EPHEM is warned), else the par's EPHEM, else DE421."""
    if ephem is None:
        try:
            used = resolve_ephemeris_name(par.ephem or "DE421")
        except EphemerisError as e:
            line = next((ln.lineno for ln in par.lines if ln.key.upper() == "EPHEM"), None)
            where = f"{par.path}:{line}" if line is not None else f"{par.path}"
            raise EphemerisError(f"{where}: EPHEM {par.ephem}: {e}") from None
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
