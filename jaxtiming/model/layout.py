"""A pulsar's model in a shared layout, so that many pulsars run one compiled program.

Under ``jit`` everything static — the :class:`~jaxtiming.model.timing.ModelSpec`, the parameter
names, the array shapes — selects a compiled XLA program, and a pulsar's layout is all its own
(its DMX ranges, JUMP and FD names, TOA count, F0 split scale, which optional parameters its par
file names).  A release of 30 pulsars then compiles 30 design-matrix programs, each costing
seconds, for a few seconds of arithmetic.  :func:`pack` rewrites ``(params, data, spec)`` into a
layout that depends only on the binary model and a few size buckets:

* TOAs padded to :func:`toa_bucket`, a multiple of :data:`TOA_CHUNK` (copies of the last TOA),
  and the program run on each chunk of that many rows (:func:`in_chunks`, which cuts the first
  N rows back out): every model operation is row-wise, so the real rows are untouched;
* DMX, JUMP and FD values gathered into one vector parameter each (``DMX[]``, ``JUMP[]``,
  ``FD[]``: :func:`~jaxtiming.model.timing.stacked`), padded to a bucket with zeros (zero mask
  rows for JUMP, a zero coefficient for FD): an added 0·x;
* the DMX masks replaced by each TOA's DMX index (``data["dmx_index"]``; past the end where a
  TOA is in no range, read as 0): the same value (one term of the mask product is nonzero),
  and a gather instead of a (columns × ranges × TOAs) product in the design matrix's JVPs.
  Overlapping ranges keep the pulsar's own layout;
* the F0 split scale moved from the spec into the data (the same power of two);
* the TZR TOA (``data["tzr"]``, one row, in every chunk) kept unpadded, its JUMP mask rows
  padded with zeros, its DMX entry an index;
* parameters the model never reads (DMX ranges and epochs, START, FINISH, TZR*) dropped, and
  the optional parameters of :data:`NEUTRAL` (absent means 0 in the model code) added as 0;
* the design-matrix columns: every fittable parameter of the layout; :func:`pack` returns the
  indices of the requested ones.

The values are those of the pulsar's own layout: each change adds exact zeros (x + 0·y = x in
IEEE arithmetic for finite y) or renames.  ``tests/model/test_speed.py`` compares residuals and
design matrices with the unpacked model.  Host-side numpy; the packed arrays are traced.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

__all__ = ["pack", "toa_bucket", "chunks", "in_chunks", "NEUTRAL", "UNUSED", "TOA_CHUNK"]

#: Rows of the shared layout's programs.  A pulsar's TOAs are padded to a multiple of it and its
#: program is run on each block of rows (:func:`in_chunks`), so that each binary model compiles
#: one program (~2–3 s on a 2-core machine; 3 for the NANOGrav 9-year release's 30 pulsars, 5
#: for the 22 12.5-year narrowband ones) for any TOA count, and a pulsar's padding is less than
#: one chunk: evaluating the design program costs ~5 µs per padded TOA (B1855+09, 287 columns).
#: 2048 pads the 9-year release's 143,914 TOAs to 174,080 rows (one program of 12288 rows for
#: every pulsar would evaluate 368,640), in 85 runs of ~1 ms of dispatch each.
TOA_CHUNK = 2048
#: DMX, JUMP and FD counts are padded to multiples of these.
DMX_STEP, JUMP_STEP, FD_MIN = 256, 4, 5

#: Parameters whose absence the model code reads as 0 (``params.get(k, 0.0)``, or a term that is
#: only added when present), per resolved binary model: adding them as 0 adds 0·(finite) terms.
#: Only binary models listed here get them (others keep their own optional parameters).
NEUTRAL = {
    None: ("PMRA", "PMDEC", "PX", "F1", "F2", "NE_SW"),
    "ELL1": ("PMRA", "PMDEC", "PX", "F1", "F2", "NE_SW", "XDOT", "PBDOT", "EPS1DOT", "EPS2DOT",
             "M2", "SINI"),
    "DD": ("PMRA", "PMDEC", "PX", "F1", "F2", "NE_SW", "XDOT", "PBDOT", "OMDOT", "EDOT", "GAMMA",
           "M2", "SINI"),
}
#: Parameters no model function reads (``grep`` of :mod:`jaxtiming.model` finds none; the
#: epochs are used by :func:`~jaxtiming.model.timing.build_model` only, through the data).
UNUSED = re.compile(r"^(DMXR[12]_\d+|DMXEP_\d+|DMXF[12]_\d+|START|FINISH|TZRMJD|TZRFRQ|TZRSITE"
                    r"|PEPOCH|POSEPOCH|DMEPOCH)$")
#: Per-TOA arrays of ``data`` (first axis N) and the (rows, N) mask arrays.
_MASKS = ("jump_masks", "dmx_masks")


def toa_bucket(n: int) -> int:
    """The padded TOA count: the smallest multiple of :data:`TOA_CHUNK` that is ≥ n."""
    return max(1, -(-n // TOA_CHUNK)) * TOA_CHUNK


def _row_axis(key: str, a) -> int | None:
    """The TOA axis of a packed data entry (None: not per TOA, the same for every chunk)."""
    if key == "tzr" or np.ndim(a) == 0:
        return None
    return 1 if key in _MASKS else 0


def chunks(data: dict) -> list[dict]:
    """The packed ``data`` (:func:`pack`) as blocks of :data:`TOA_CHUNK` rows: the per-TOA
    arrays sliced, the TZR TOA and the scalars the same in each."""
    rows = next(np.shape(v)[_row_axis(k, v)] for k, v in data.items() if _row_axis(k, v) is not None)
    out = []
    for start in range(0, rows, TOA_CHUNK):
        sl = slice(start, start + TOA_CHUNK)
        out.append({k: v if (ax := _row_axis(k, v)) is None else (v[sl] if ax == 0 else v[:, sl])
                    for k, v in data.items()})
    return out


def in_chunks(program, params: dict, data: dict, ntoa: int, **static):
    """``program(params, chunk, **static)`` on each chunk of the packed ``data`` (one compiled
    program for all), its outputs (an array or a tuple of them, TOAs first) joined as host
    numpy arrays and cut to the first ``ntoa`` rows.  Every model operation is row-wise (the
    TZR TOA is in each chunk), so the rows are those of one run on all of them,
    bit for bit (``tests/model/test_speed.py``).  All chunks are dispatched before any is read,
    so XLA runs them back to back."""
    outs = [program(params, c, **static) for c in chunks(data)]
    if isinstance(outs[0], tuple):
        return tuple(np.concatenate([np.asarray(o[i]) for o in outs])[:ntoa] for i in range(len(outs[0])))
    return np.concatenate([np.asarray(o) for o in outs])[:ntoa]


def _step(k: int, step: int) -> int:
    return -(-k // step) * step


def _one_range_each(masks) -> bool:
    """True when the DMX masks are 0/1 with at most one range per TOA (an index can stand for them)."""
    m = np.asarray(masks)
    return bool(np.all((m == 0) | (m == 1)) and np.all(m.sum(axis=0) <= 1))


def _dmx_index(masks: np.ndarray, size: int, npad: int) -> np.ndarray:
    """The DMX entry of each TOA (``size`` where none: the model reads 0 there), padded to
    ``npad`` with the last TOA's; the caller has checked that no TOA is in two ranges."""
    n = masks.shape[1]
    idx = np.where(masks.any(axis=0), np.argmax(masks != 0, axis=0), size).astype(np.int32)
    return np.concatenate([idx, np.repeat(idx[-1:], npad - n)])


def pack(params: dict, data: dict, spec, fit: tuple, ntoa: int, *, fittable, order=()):
    """The shared layout of one pulsar's model (see the module docstring).

    ``fittable(name)`` says which parameters are design-matrix columns of the layout (with
    ``Offset`` and the JUMPs); ``order`` the column order (others follow, sorted).

    Returns
    -------
    (params, data, spec, columns, index, rename) or None
        ``columns`` the parameters of the layout's design matrix (static; the vector ones,
        ``DMX[]``, ``JUMP[]``, ``FD[]``, give one column per entry), ``index`` (len(fit),) the
        column of each name of ``fit``, ``rename`` {pulsar's name: (vector, entry)} for its
        DMX, JUMP and FD parameters.  None when the model has a part this layout does not
        cover (a Tempo2 DMMODEL, components switched off, wideband DM data, overlapping DMX
        ranges) or a name of ``fit`` is not a parameter: the caller uses the pulsar's own layout.
    """
    if spec.dmoff or spec.off or spec.dmjumps or "dm_data" in data or any(k not in params for k in fit):
        return None
    if spec.dmx and not all(_one_range_each(m) for m in (data["dmx_masks"], data.get("tzr", {}).get("dmx_masks"))
                            if m is not None):
        return None         # overlapping DMX ranges (PINT adds both): the pulsar's own masks
    p = {k: float(v) for k, v in params.items()
         if not UNUSED.match(k) and k not in spec.dmx and k not in spec.jumps and k not in spec.fd}
    for k in NEUTRAL.get(spec.binary, ()):
        p.setdefault(k, 0.0)
    n = ntoa
    npad = toa_bucket(n)
    d = {}
    for key, v in data.items():
        a = np.asarray(v)
        if key in _MASKS or key == "tzr":
            continue
        if a.ndim == 0:
            a = np.asarray(float(a))        # one (strong) float64 type for every pulsar's scalars
        elif a.shape[0] == n:
            a = np.concatenate([a, np.repeat(a[-1:], npad - n, axis=0)])
        d[key] = a
    d.setdefault("f0_lo", np.asarray(0.0))
    d["f0_scale"] = np.asarray(float(spec.f0_scale))
    # vector parameters: (name in the layout, the pulsar's names, padded length); the JUMP and
    # DMX mask rows are padded with zeros, the FD coefficients with zeros (FDk is entry k − 1)
    powers = {int(k[2:]): k for k in spec.fd}
    fd_names = tuple(powers.get(i) for i in range(1, max([FD_MIN, *powers]) + 1))
    blocks = []
    if spec.dmx:
        blocks.append(("DMX[]", spec.dmx, _step(len(spec.dmx), DMX_STEP), "dmx_masks"))
    if spec.jumps:
        blocks.append(("JUMP[]", spec.jumps, _step(len(spec.jumps), JUMP_STEP), "jump_masks"))
    blocks.append(("FD[]", fd_names, len(fd_names), None))
    where = {}
    for vec, names, size, mask in blocks:
        vals = np.zeros(size)
        for i, k in enumerate(names):
            if k is not None:
                vals[i] = float(params[k])
                where[k] = (vec, i)
        p[vec] = vals
        if mask == "dmx_masks":
            d["dmx_index"] = _dmx_index(np.asarray(data[mask]), size, npad)
            d["dmx_probe"] = np.zeros(npad, dtype=np.int32)
        elif mask is not None:
            m = np.asarray(data[mask])
            out = np.zeros((size, npad))
            out[: m.shape[0], :n] = m
            d[mask] = out
    if "tzr" in data:
        # the TZR TOA: one row, not padded; its JUMP mask rows padded like the TOAs', its DMX
        # entry an index like theirs
        tz = {k: np.asarray(v) for k, v in data["tzr"].items() if k not in _MASKS}
        for _, _, size, mask in blocks:
            if mask == "dmx_masks":
                tz["dmx_index"] = _dmx_index(np.asarray(data["tzr"][mask]), size, 1)
                tz["dmx_probe"] = np.ones(1, dtype=np.int32)
            elif mask is not None:
                out = np.zeros((size, 1))
                m = np.asarray(data["tzr"][mask])
                out[: m.shape[0]] = m
                tz[mask] = out
        d["tzr"] = tz
    vec_of = {b[0]: b for b in blocks}
    spec_p = replace(spec, dmx=("DMX[]",) if spec.dmx else (), jumps=("JUMP[]",) if spec.jumps else (),
                     fd=("FD[]",), f0_scale=1.0)
    rank = {k: i for i, k in enumerate(("Offset", *order))}
    scalars = sorted((k for k in p if k not in vec_of and (k == "Offset" or fittable(k))),
                     key=lambda k: (rank.get(k, len(rank)), k))
    cols = (*scalars, *vec_of)
    offset, start = {}, 0
    for k in cols:
        offset[k] = start
        start += vec_of[k][2] if k in vec_of else 1
    index = []
    for k in fit:
        if k in where:
            vec, i = where[k]
            index.append(offset[vec] + i)
        elif k in offset and k not in vec_of:
            index.append(offset[k])
        else:
            return None
    index = np.array(index, dtype=np.int64)
    rename = {k: where[k] for k in where}
    return p, d, spec_p, cols, index, rename

