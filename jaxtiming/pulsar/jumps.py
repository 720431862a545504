"""JUMPs and TOA subsets: the par file's JUMP masks, flag-defined JUMPs and selecting TOAs.

Host-side numpy only.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from jaxtiming.errors import ModelError
from jaxtiming.io.par import Jump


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


def select_tim(tim, mask):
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
