"""Which timing-model parameters can be fitted, and in which design-matrix column order.

The timing model's own list (it implements these parameters' delays and derivatives): the
:class:`~jaxtiming.pulsar.Pulsar` and the fit (:mod:`jaxtiming.fit.fitter`) read it from here,
so that the fit does not import the pulsar layer (and its barycentring, astropy) to learn it.
"""

from __future__ import annotations

import re

__all__ = ["FITTABLE", "FITTABLE_PREFIXED", "is_fittable"]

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
#: only when asked for by name), wideband DMJUMPs (``DMJUMP1``…; a wideband pulsar's only).
FITTABLE_PREFIXED = re.compile(r"^(DMX_\d+|FD[1-9]|FB([4-9]|\d\d+)|DMOFF_\d+|DMJUMP\d+)$")


def is_fittable(name: str) -> bool:
    """True for parameters the model implements and can fit (JUMPn excepted)."""
    return name in FITTABLE or bool(FITTABLE_PREFIXED.match(name))
