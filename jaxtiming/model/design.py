"""Design matrix by automatic differentiation.

Convention (PINT's): M = −∂r/∂p, r the time residual [s]; columns in seconds per par-file
unit; the first column ``Offset`` (a phase offset in cycles) equals +1/F0.  The fit then solves
r ≈ M Δp and updates p ← p + Δp (Tempo2/PINT).
Transforms: pure; jit with ``spec`` and ``fit`` static; vmap over ``params``.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from jaxtiming.model.timing import DMX_PROBE, dm_residuals, residuals

__all__ = ["design_matrix", "residuals_and_design", "residuals_and_design_jit", "COLUMN_UNITS", "column_unit",
           "wideband_residuals_and_design", "wideband_residuals_and_design_jit"]

#: Units of the parameter of every column (the column itself is seconds per this unit).
COLUMN_UNITS = {
    "Offset": "cycle", "RAJ": "hourangle", "DECJ": "deg", "PMRA": "mas/yr", "PMDEC": "mas/yr",
    "PX": "mas", "F0": "Hz", "F1": "Hz/s", "F2": "Hz/s^2", "DM": "pc/cm^3", "DM1": "pc/cm^3/yr",
    "DM2": "pc/cm^3/yr^2", "PB": "d", "PBDOT": "s/s", "A1": "lt-s", "XDOT": "lt-s/s",
    "ECC": "1", "EDOT": "1/s", "T0": "d", "OM": "deg", "OMDOT": "deg/yr", "M2": "Msun", "SINI": "1",
    "KIN": "deg", "KOM": "deg", "GAMMA": "s", "TASC": "d", "EPS1": "1", "EPS2": "1",
    "EPS1DOT": "1/s", "EPS2DOT": "1/s", "H3": "s", "H4": "s", "STIG": "1",
    **{f"FB{k}": "Hz" if k == 0 else f"Hz/s^{k}" if k > 1 else "Hz/s" for k in range(20)},
}


def column_unit(name: str) -> str:
    """Unit of the parameter behind a design-matrix column (JUMPs are seconds)."""
    if name.startswith("JUMP"):
        return "s"
    if name.startswith("DMJUMP"):
        return "pc/cm^3"
    return COLUMN_UNITS.get(name, "")


@partial(jax.jit, static_argnames=("spec", "fit"))
def design_matrix(params, data, *, spec, fit: tuple):
    """Design matrix M (N, len(fit)) [s per par-file unit] = −∂(time residual)/∂p.

    Parameters
    ----------
    params : dict of float64 scalars (par-file units)
    data : dict of arrays, from :func:`jaxtiming.model.timing.build_model`
    spec : ModelSpec (static)
    fit : tuple of str (static): the columns, e.g. ``("Offset", "F0", "F1", ...)``.
    """
    sub = {k: params[k] for k in fit}

    def r_of(q):
        return residuals({**params, **q}, data, spec=spec)

    jac = jax.jacfwd(r_of)(sub)
    return -jnp.stack([jac[k] for k in fit], axis=1)


def residuals_and_design(params, data, *, spec, fit: tuple):
    """``(residuals, design_matrix)`` of one forward-mode pass: the residuals [s] are the primal
    of the Jacobian's JVPs (the same operations as :func:`~jaxtiming.model.timing.residuals`).
    A vector parameter of ``fit`` gives one column per entry, in order.
    Pure; call it inside ``jit`` (``spec`` and ``fit`` static).

    In the shared layout (:func:`jaxtiming.model.layout.pack`: a DMX index per TOA) the DMX
    columns come from two JVPs instead of one per range: every operation of the model is
    row-wise, so the derivative of TOA i's residual with respect to a DM added at every TOA
    is ∂rᵢ/∂DMᵢ, and with respect to one added at the TZR TOA, ∂rᵢ/∂DM_TZR; the column of range
    k is the first where TOA i is in k plus the second where the TZR TOA is.  The same
    products as the per-range JVPs (a 0/1 tangent) but for the sum of the two terms, done
    last; the JVPs then propagate ~40 tangents through the model instead of ~300."""
    probe = "DMX[]" in fit and "dmx_index" in data
    sub = {k: params[k] for k in fit if not (probe and k == "DMX[]")}
    if probe:
        sub[DMX_PROBE] = jnp.zeros(2)

    def r_of(q):
        r = residuals({**params, **q}, data, spec=spec)
        return r, r

    jac, r = jax.jacfwd(r_of, has_aux=True)(sub)
    n = r.shape[0]
    if probe:
        size = jnp.shape(params["DMX[]"])[0]
        s = jac[DMX_PROBE]
        dmx = s[:, :1] * jax.nn.one_hot(data["dmx_index"], size, dtype=s.dtype)
        if "tzr" in data:
            dmx = dmx + s[:, 1:] * jax.nn.one_hot(data["tzr"]["dmx_index"], size, dtype=s.dtype)
        jac = {**jac, "DMX[]": dmx}
    # a vector parameter (the shared layout's DMX[], JUMP[], FD[]) gives one column per entry
    return r, -jnp.concatenate([jac[k].reshape(n, -1) for k in fit], axis=1)


@partial(jax.jit, static_argnames=("spec", "fit"))
def residuals_and_design_jit(params, data, *, spec, fit: tuple):
    """:func:`residuals_and_design` as one XLA program (``spec`` and ``fit`` static)."""
    return residuals_and_design(params, data, spec=spec, fit=fit)


def wideband_residuals_and_design(params, data, *, spec, fit: tuple):
    """The two blocks of a wideband pulsar, from one forward-mode pass: ``(r, dm_r, M, M_dm)`` —
    time residuals [s] and DM residuals [pc cm⁻³] (:func:`~jaxtiming.model.timing.dm_residuals`),
    and their design matrices −∂r/∂p [s per unit] and −∂(dm_r)/∂p = ∂DM_model/∂p [pc cm⁻³ per
    unit] (PINT's ``TimingModel.dm_designmatrix``: zero for the Offset, the spin, astrometric
    and binary columns and the JUMPs; 1 for DM and the DMX in range; −1 for a DMJUMP on its TOAs).
    Stacked, [[M], [M_dm]] is the design matrix of PINT's ``WidebandTOAFitter``.
    Pure; call it inside ``jit`` (``spec`` and ``fit`` static)."""
    sub = {k: params[k] for k in fit}

    def both(q):
        full = {**params, **q}
        r = residuals(full, data, spec=spec)
        d = dm_residuals(full, data, spec=spec)
        out = jnp.concatenate([r, d])
        return out, out

    jac, out = jax.jacfwd(both, has_aux=True)(sub)
    n = out.shape[0] // 2
    M = -jnp.concatenate([jac[k].reshape(out.shape[0], -1) for k in fit], axis=1)
    return out[:n], out[n:], M[:n], M[n:]


@partial(jax.jit, static_argnames=("spec", "fit"))
def wideband_residuals_and_design_jit(params, data, *, spec, fit: tuple):
    """:func:`wideband_residuals_and_design` as one XLA program (``spec`` and ``fit`` static)."""
    return wideband_residuals_and_design(params, data, spec=spec, fit=fit)
