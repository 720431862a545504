"""One pulsar: par + tim → TOAs, timing model, design matrix and fit (host-side glue).

This is where files meet the pure functions: :func:`load_pulsar` parses, barycentres and
builds ``(params, data, spec)``; :class:`Pulsar` methods call the JAX functions of
:mod:`jaxtiming.model.timing`, :mod:`jaxtiming.design` and :mod:`jaxtiming.fit`.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field

import jax.numpy as jnp
import numpy as np

from jaxtiming.design import column_unit, design_matrix
from jaxtiming.errors import ModelError
from jaxtiming.fit import check_degeneracy, formal_errors, wls_apply, wls_factor
from jaxtiming.model.timing import build_model, residuals

__all__ = ["Pulsar", "FitResult", "load_pulsar", "toas_from_tim", "FITTABLE", "default_fit"]

#: Parameters the timing model implements and can fit, in design-matrix column order
#: (JUMPs follow them).
FITTABLE = ("RAJ", "DECJ", "PMRA", "PMDEC", "PX", "F0", "F1", "F2", "DM", "DM1", "DM2",
            "PB", "PBDOT", "T0", "A1", "XDOT", "OM", "OMDOT", "ECC", "EDOT", "M2", "SINI",
            "KIN", "KOM", "GAMMA")


def toas_from_tim(tim, *, ephem: str = "DE421", clock: str = "TT(TAI)", clock_dir=None):
    """Barycentre the TOAs of a :class:`~jaxtiming.io.tim.TimFile` → :class:`~jaxtiming.data.Toas`."""
    from jaxtiming.barycentre import build_toas
    from jaxtiming.observatory import get_site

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
    if par.binary and par.binary.upper() == "T2" and "KIN" in par.params:
        fitted = [k for k in fitted if k != "SINI"]
    unmodelled = sorted(k for k in par.fit if k not in FITTABLE and not k.startswith("JUMP"))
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


@dataclass
class Pulsar:
    """A pulsar ready to time: parsed files, barycentred TOAs and the model's pieces.

    Attributes
    ----------
    name, par, tim, toas
    params, data, spec : the inputs of the pure model functions
    fit_names : tuple, the design-matrix columns (``Offset`` first)
    """

    name: str
    par: object
    tim: object
    toas: object
    params: dict
    data: dict
    spec: object
    fit_names: tuple

    @property
    def sigma_s(self) -> jnp.ndarray:
        return jnp.asarray(self.toas.error_us * 1e-6)

    def residuals(self, params=None) -> np.ndarray:
        """Time residuals [s] (no mean removed)."""
        return np.asarray(residuals(self.params if params is None else params, self.data, spec=self.spec))

    def design_matrix(self, params=None, fit=None) -> np.ndarray:
        """Design matrix (N, nfit) [s per par-file unit], PINT's sign: M = −∂r/∂p."""
        fit = tuple(self.fit_names if fit is None else fit)
        return np.asarray(design_matrix(self.params if params is None else params, self.data,
                                        spec=self.spec, fit=fit))

    def column_units(self, fit=None) -> list:
        return [column_unit(k) for k in (self.fit_names if fit is None else fit)]

    def fit(self, *, fit=None, iterations: int = 1) -> FitResult:
        """Weighted least-squares fit, relinearised ``iterations`` times (1 = linearised fit)."""
        names = tuple(self.fit_names if fit is None else fit)
        sigma = self.sigma_s
        p = dict(self.params)
        r0 = self.residuals(p)
        prefit = weighted_rms(r0, sigma) * 1e6
        total = np.zeros(len(names))
        for _ in range(max(1, iterations)):
            r = jnp.asarray(self.residuals(p))
            M = design_matrix(p, self.data, spec=self.spec, fit=names)
            check_degeneracy(np.asarray(M), np.asarray(sigma), names)
            fac = wls_factor(M, sigma)
            dp, post, chi2 = wls_apply(fac, r)
            dp = np.asarray(dp)
            total += dp
            p = {**p, **{k: p[k] + dp[i] for i, k in enumerate(names)}}
        post = np.asarray(post)
        chi2 = float(chi2)
        un, sc = formal_errors(fac, chi2)
        return FitResult(names=names, values={k: p[k] for k in names}, offsets=total,
                         formal_error=np.asarray(un), formal_error_scaled=np.asarray(sc),
                         chi2=chi2, dof=len(r0) - len(names), wrms_us=weighted_rms(post, sigma) * 1e6,
                         prefit_wrms_us=prefit, postfit_residuals_s=post)


def _jump_masks(par, tim):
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
                mjd_range: tuple | None = None, tcb: str = "convert") -> Pulsar:
    """Read a par and a tim file (paths or parsed objects) and build the timing model.

    Parameters
    ----------
    par, tim : path or ParFile/TimFile
    clock_dir : path, optional
        tempo2 clock files (default ``$JAXTIMING_CLOCK_DIR``; none: no observatory clock correction).
    ephem : str, optional
        Override the par file's EPHEM (default: the par's, else DE421).
    fit : sequence of str, optional
        Parameters to fit (``Offset`` is always added first); default: the par file's fit flags.
    mjd_range : (lo, hi), optional
        Keep only TOAs with lo ≤ MJD ≤ hi.
    """
    from jaxtiming.io.par import ParFile, read_par
    from jaxtiming.io.tim import TimFile, read_tim

    if not isinstance(par, ParFile):
        par = read_par(os.fspath(par), tcb=tcb)
    if not isinstance(tim, TimFile):
        tim = read_tim(os.fspath(tim))
    if par.coords != "equatorial":
        raise ModelError(f"{par.path}: only equatorial coordinates (RAJ/DECJ) are supported, found {par.coords}")
    if mjd_range is not None:
        tim = _select_tim(tim, (tim.mjd >= mjd_range[0]) & (tim.mjd <= mjd_range[1]))
    clock = par.clock or "TT(TAI)"
    toas = toas_from_tim(tim, ephem=ephem or par.ephem or "DE421", clock=clock, clock_dir=clock_dir)
    masks, fitted_jumps = _jump_masks(par, tim)
    params = {k: v for k, v in par.params.items() if not k.startswith("JUMP") or k in masks}
    p, data, spec = build_model(params, par.epochs, toas, binary=par.binary, jumps=masks)
    if fit is None:
        names = default_fit(par, fitted_jumps)
    else:
        req = [k.strip() for k in fit if k.strip() and k.strip() != "Offset"]
        bad = [k for k in req if k not in FITTABLE and k not in masks]
        if bad:
            raise ModelError(f"cannot fit {', '.join(bad)}: not a parameter of this timing model "
                             f"(fittable: {', '.join(FITTABLE)}, JUMPn)")
        missing = [k for k in req if k not in p]
        for k in missing:
            p[k] = 0.0
        names = ("Offset", *req)
    return Pulsar(name=par.psr, par=par, tim=tim, toas=toas, params=p, data=data, spec=spec,
                  fit_names=tuple(names))


def _select_tim(tim, mask):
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
