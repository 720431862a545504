"""The immutable :class:`Pulsar`: parsed files, barycentred TOAs and the timing model's pieces.

Its methods call the pure JAX functions of :mod:`jaxtiming.model.timing` and
:mod:`jaxtiming.model.design` (residuals, design matrix); fits are :func:`jaxtiming.fit.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxtiming.caches import fingerprint
from jaxtiming.errors import ModelError
from jaxtiming.model.design import (
    column_unit,
    design_matrix,
    residuals_and_design_jit,
    wideband_residuals_and_design_jit,
)
from jaxtiming.model.fittable import FITTABLE, FITTABLE_PREFIXED, is_fittable
from jaxtiming.model.layout import in_chunks, pack
from jaxtiming.model.timing import ModelSpec, dm_residuals_jit, residuals_jit

if TYPE_CHECKING:
    from jaxtiming.io.par import ParFile
    from jaxtiming.io.tim import TimFile
    from jaxtiming.toas import Toas

__all__ = ["Pulsar", "FITTABLE", "FITTABLE_PREFIXED", "is_fittable"]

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
    noise : dict, what :func:`apply_par_white_noise` applied
    dm_sigma : (N,) array or None
        Wideband pulsars (``DMDATA 1``, :mod:`jaxtiming.pulsar.wideband`): the uncertainties
        [pc cm⁻³] of the DM measurements ``data["dm_data"]`` after ``DMEQUAD``/``DMEFAC``; None for
        narrowband data.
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
    dm_sigma: np.ndarray | None = field(default=None, repr=False)

    @property
    def ephemeris_label(self) -> str:
        """The ephemeris used, for every output: ``"DE421"``, or ``"DE440 (replaces DE436)"`` (the par
        file's EPHEM) after an explicit substitution; ``""`` when not recorded."""
        e = self.ephemeris or {}
        used = e.get("used")
        if not used:
            return ""
        return f"{used} (replaces {e.get('par')})" if e.get("substituted") else str(used)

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

    @property
    def is_wideband(self) -> bool:
        """True when the DM measurements of wideband TOAs are data of the fit (``DMDATA 1``)."""
        return self.dm_sigma is not None

    def dm_residuals(self, params=None) -> np.ndarray:
        """Wideband DM residuals [pc cm⁻³], measured − model, in TOA order (no mean removed);
        PINT's ``WidebandTOAResiduals(...).dm.resids``.  Narrowband pulsars have none (an error)."""
        if not self.is_wideband:
            raise ModelError(f"{self.name}: no wideband DM measurements (narrowband TOAs, or no DMDATA 1)")
        return np.asarray(dm_residuals_jit(self.params if params is None else params, self.data, spec=self.spec))

    def wideband_blocks(self, params=None, fit=None):
        """``(r, dm_r, M, M_dm)`` of a wideband pulsar: both residual blocks and their design
        matrices (:func:`~jaxtiming.model.design.wideband_residuals_and_design`), one pass."""
        if not self.is_wideband:
            raise ModelError(f"{self.name}: no wideband DM measurements (narrowband TOAs, or no DMDATA 1)")
        fit = tuple(self.fit_names if fit is None else fit)
        out = wideband_residuals_and_design_jit(self.params if params is None else params, self.data,
                                                spec=self.spec, fit=fit)
        return tuple(np.asarray(x) for x in out)

    def design_matrix(self, params=None, fit=None, *, shared: bool = False) -> np.ndarray:
        """Design matrix (N, nfit) [s per par-file unit], PINT's sign: M = −∂r/∂p.

        ``shared=True`` evaluates it in the layout :meth:`fit` uses
        (:func:`jaxtiming.model.layout.pack`: one compiled program for every pulsar of a binary
        model, run on blocks of TOAs, equal to the pulsar's own to round-off,
        ``tests/model/test_speed.py``),
        which is what a loop over a release's pulsars wants."""
        fit = tuple(self.fit_names if fit is None else fit)
        params = self.params if params is None else params
        if shared:
            ntoa = len(self.toas)
            packed = pack(params, self.data, self.spec, fit, ntoa, fittable=is_fittable, order=FITTABLE)
            if packed is not None:
                pp, pd, ps, cols, index, _ = packed
                _, M = in_chunks(residuals_and_design_jit, pp, pd, ntoa, spec=ps, fit=cols)
                return M[:, index]
        return np.asarray(design_matrix(params, self.data, spec=self.spec, fit=fit))

    def column_units(self, fit=None) -> list:
        return [column_unit(k) for k in (self.fit_names if fit is None else fit)]

    def with_fit(self, fit) -> Pulsar:
        """The same pulsar fitting ``fit`` instead (``Offset`` is always first), without reading
        or barycentring the TOAs again; every name must be a parameter of this model."""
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
        if "tzr" in data and old + new:         # the TZR TOA has no flags: no JUMP selects it
            data["tzr"] = {**data["tzr"], "jump_masks": jnp.zeros((len(old + new), 1))}
        fit = [k for k in self.fit_names if k != "Offset" and k not in old] + list(new)
        return replace(self, params={**self.params, **dict.fromkeys(new, 0.0)}, data=data,
                       spec=replace(self.spec, jumps=old + new), fit_names=("Offset", *fit))
