"""Pulsars as Apache Arrow Feather tables: the layout of discovery's ``Pulsar.read_feather``.

One row per TOA.  Columns (all required, as discovery's reader needs them):

* ``toas`` (barycentric arrival times, TDB [s]), ``stoas`` (site arrival times [s]),
  ``toaerrs`` (σ [s], finite and > 0), ``residuals`` [s], ``freqs`` [MHz] (float64);
* ``backend_flags`` (string: the value that keys white noise);
* ``flags_<name>`` (string: every tim flag);
* ``Mmat_<i>`` (column i of the design matrix), ``sunssb_<i>``, ``pos_t_<i>``,
  ``planetssb_<i>_<j>`` (float64; ``planetssb`` may be NaN, as in files made without
  planet positions), numbered 0, 1, … in the file's column order (discovery's
  reader takes columns in file order, so any other order would give it another matrix).

The schema metadata key ``json`` holds a JSON object: ``name``, ``pos`` (3 numbers), and
optionally ``phi``, ``theta``, ``pdist``, ``dm``, ``dmx``, ``noisedict`` (key → number or
``null``), kept as stored; other keys (``fitpars``, ``setpars``) are kept in ``extra``.

:func:`read_feather` refuses a damaged file with a one-line
:class:`~jaxtiming.errors.ParseError` that names the file and the column or key.
:func:`write_feather` writes the same layout atomically (:func:`jaxtiming.io.output.atomic_write`).
pyarrow is the optional ``feather`` extra.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from jaxtiming.errors import JaxtimingError, ParseError
from jaxtiming.io.output import atomic_write

__all__ = ["FeatherPulsar", "read_feather", "write_feather", "SCALAR_COLUMNS", "VECTOR_COLUMNS"]

#: Per-TOA float64 columns (``backend_flags`` is the string one).
SCALAR_COLUMNS = ("toas", "stoas", "toaerrs", "residuals", "freqs")
#: Column families ``<name>_<i>`` → the FeatherPulsar field.
VECTOR_COLUMNS = {"Mmat": "Mmat", "sunssb": "sunssb", "pos_t": "pos_t"}
_FIELD = {"toas": "toas_s", "stoas": "stoas_s", "toaerrs": "toaerrs_s", "residuals": "residuals_s",
          "freqs": "freqs_mhz"}
_META = ("name", "pos", "phi", "theta", "pdist", "dm", "dmx", "noisedict")
_VEC_RE = re.compile(r"^(Mmat|sunssb|pos_t)_(0|[1-9][0-9]*)$")
_TEN_RE = re.compile(r"^planetssb_(0|[1-9][0-9]*)_(0|[1-9][0-9]*)$")
#: discovery groups ``planetssb_<i>_<j>`` by sorting the text ``planetssb_<i>`` and matching
#: prefixes, right only for i, j < 10.
_MAX_TENSOR = 10
_SHOWN = 60


def _short(s) -> str:
    s = repr(s)
    return s if len(s) <= _SHOWN else s[: _SHOWN - 4] + "...'"


@dataclass(frozen=True, eq=False)
class FeatherPulsar:
    """One pulsar of a Feather file (host arrays, N TOAs).

    toas_s, stoas_s, toaerrs_s, residuals_s : (N,) [s]; freqs_mhz : (N,) [MHz];
    backend_flags : (N,) str; flags : {name: (N,) str} (file order);
    Mmat : (N, ncol) design matrix [s per parameter unit]; sunssb : (N, 6); pos_t : (N, 3);
    planetssb : (N, nplanet, 6) (discovery's axes); pos : (3,) unit vector; phi, theta [rad];
    pdist ([kpc, σ]), dm, dmx, noisedict: as stored (``None`` where absent);
    extra : other metadata keys, kept for writing; path : the file read ("" if built).
    """

    name: str
    toas_s: np.ndarray
    stoas_s: np.ndarray
    toaerrs_s: np.ndarray
    residuals_s: np.ndarray
    freqs_mhz: np.ndarray
    backend_flags: np.ndarray
    flags: dict
    Mmat: np.ndarray
    sunssb: np.ndarray
    pos_t: np.ndarray
    planetssb: np.ndarray
    pos: np.ndarray
    phi: float | None = None
    theta: float | None = None
    pdist: object = None
    dm: float | None = None
    dmx: object = None
    noisedict: dict | None = None
    extra: dict = field(default_factory=dict)
    path: str = ""

    @property
    def ntoa(self) -> int:
        return len(self.toas_s)

    def flag_dicts(self, names=None) -> tuple:
        """Per-TOA flag dicts (the tim reader's ``flags``) of the named flags (default all) and
        ``backend_flags`` under that key."""
        keys = list(self.flags) if names is None else list(names)
        cols = [self.flags[k] for k in keys]
        return tuple({"backend_flags": str(b), **{k: str(c[i]) for k, c in zip(keys, cols)}}
                     for i, b in enumerate(self.backend_flags))


def _pyarrow():
    try:
        # lazy: pyarrow.feather costs 0.21-0.26 s (python -X importtime) and is the optional 'feather' extra
        import pyarrow

        # lazy: as above
        import pyarrow.feather
    except ImportError as exc:
        raise JaxtimingError(f"Feather files need pyarrow (pip install 'jaxtiming[feather]'): {exc}") from None
    return pyarrow


def _one_line(exc) -> str:
    s = " ".join(str(exc).split())
    return s if len(s) <= 200 else s[:197] + "..."


def _bad_json_constant(c):
    raise ValueError(f"{c} is not a number (JSON has no NaN/Infinity)")


def _meta_number(meta, key, path, *, required=False):
    if key not in meta or meta[key] is None:
        if required:
            raise ParseError(f"metadata json has no {key!r}", file=path)
        return None
    v = meta[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ParseError(f"metadata json[{key!r}]: expected a finite number, got {_short(v)}", file=path)
    return float(v) if isinstance(v, float) else v


def _read_meta(schema_meta, path):
    if not schema_meta or b"json" not in schema_meta:
        raise ParseError("no schema metadata key 'json' (name, pos, noisedict)", file=path)
    try:
        meta = json.loads(schema_meta[b"json"].decode("utf-8"), parse_constant=_bad_json_constant)
    except UnicodeDecodeError as exc:
        raise ParseError(f"metadata json: not UTF-8 (byte {exc.start})", file=path) from None
    except json.JSONDecodeError as exc:
        raise ParseError(f"metadata json: not JSON: {exc.msg} (character {exc.pos})", file=path) from None
    except (ValueError, RecursionError) as exc:
        raise ParseError(f"metadata json: {_one_line(exc)}", file=path) from None
    if not isinstance(meta, dict):
        raise ParseError(f"metadata json: expected an object, not a {type(meta).__name__}", file=path)
    name = meta.get("name")
    if not isinstance(name, str) or not name or not name.isprintable():
        raise ParseError(f"metadata json['name']: expected a pulsar name, got {_short(name)}", file=path)
    pos = meta.get("pos")
    if (not isinstance(pos, list) or len(pos) != 3
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in pos)):
        raise ParseError(f"metadata json['pos']: expected 3 finite numbers, got {_short(pos)}", file=path)
    nd = meta.get("noisedict")
    if nd is not None:
        if not isinstance(nd, dict):
            raise ParseError(f"metadata json['noisedict']: expected an object, got {type(nd).__name__}", file=path)
        for k, v in nd.items():
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                                  or not math.isfinite(v)):
                raise ParseError(f"noisedict[{_short(k)}]: expected a finite number or null, got {_short(v)}",
                                 file=path)
    pdist = meta.get("pdist")
    if pdist is not None and (not isinstance(pdist, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in pdist)):
        raise ParseError(f"metadata json['pdist']: expected finite numbers, got {_short(pdist)}", file=path)
    return meta, name, np.asarray(pos, dtype=np.float64), nd, pdist


def _float_column(table, col, path, pa, nan_ok=False):
    arr = table.column(col)
    if not pa.types.is_floating(arr.type) and not pa.types.is_integer(arr.type):
        raise ParseError(f"column {_short(col)}: expected numbers, got {arr.type}", file=path)
    if arr.null_count:
        raise ParseError(f"column {_short(col)}: {arr.null_count} null value(s)", file=path)
    x = np.asarray(arr.to_numpy(), dtype=np.float64)
    bad = ~np.isfinite(x) & ~(nan_ok & np.isnan(x))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParseError(f"column {_short(col)}: row {i} is {x[i]} ({int(bad.sum())} not finite)", file=path)
    return x


def _string_column(table, col, path, pa):
    arr = table.column(col)
    if not (pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type)):
        raise ParseError(f"column {_short(col)}: expected strings, got {arr.type}", file=path)
    if arr.null_count:
        raise ParseError(f"column {_short(col)}: {arr.null_count} null value(s)", file=path)
    return arr.to_numpy(zero_copy_only=False).astype(str) if len(arr) else np.zeros(0, dtype="<U1")


def read_feather(path) -> FeatherPulsar:
    """Read one pulsar's Feather file (discovery's layout, module docstring).

    Raises
    ------
    ParseError
        ``"<file>: <reason>"`` on one line, naming the column or metadata key: not a Feather
        file (or truncated), a missing column (``toas`` … ``backend_flags``, no ``Mmat_*``,
        ``sunssb_*``, ``pos_t_*``, ``planetssb_*_*``), columns out of order or with a gap, an
        unknown column, a null or non-finite value, a ``toaerrs`` ≤ 0, no ``json`` metadata or
        one that is not a JSON object with ``name`` and ``pos``.
    """
    pa = _pyarrow()
    path = os.fspath(path)
    try:
        table = pa.feather.read_table(path, memory_map=False)
    except FileNotFoundError:
        raise ParseError("no such file", file=path) from None
    except IsADirectoryError:
        raise ParseError("is a directory, not a Feather file", file=path) from None
    except (pa.ArrowException, OSError, ValueError, TypeError, IndexError, KeyError) as exc:
        raise ParseError(f"not a Feather file ({_one_line(exc)})", file=path) from None
    meta, name, pos, nd, pdist = _read_meta(table.schema.metadata, path)
    names = table.column_names
    if len(set(names)) != len(names):
        dup = next(c for c in names if names.count(c) > 1)
        raise ParseError(f"column {_short(dup)} given twice", file=path)
    vec, ten, flag_cols = {k: [] for k in VECTOR_COLUMNS}, [], []
    for c in names:
        if c in SCALAR_COLUMNS or c == "backend_flags":
            continue
        if c.startswith("flags_") and len(c) > len("flags_"):
            flag_cols.append(c)
            continue
        m = _VEC_RE.match(c)
        if m:
            vec[m.group(1)].append((int(m.group(2)), c))
            continue
        m = _TEN_RE.match(c)
        if m:
            ten.append((int(m.group(1)), int(m.group(2)), c))
            continue
        raise ParseError(f"unknown column {_short(c)}", file=path)
    for c in SCALAR_COLUMNS + ("backend_flags",):
        if c not in names:
            raise ParseError(f"no column {c!r}", file=path)
    out = {_FIELD[c]: _float_column(table, c, path, pa) for c in SCALAR_COLUMNS}
    err = out["toaerrs_s"]
    if np.any(err <= 0):
        i = int(np.flatnonzero(err <= 0)[0])
        raise ParseError(f"column 'toaerrs': row {i} is {err[i]} (uncertainties must be > 0)", file=path)
    if table.num_rows == 0:
        raise ParseError("no TOAs (0 rows)", file=path)
    for fam, cols in vec.items():
        if not cols:
            raise ParseError(f"no {fam}_* columns", file=path)
        idx = [i for i, _ in cols]
        if idx != list(range(len(idx))):
            raise ParseError(f"{fam}_* columns are not {fam}_0 … {fam}_{len(idx) - 1} in order "
                             f"(found {_short(' '.join(c for _, c in cols))})", file=path)
        out[VECTOR_COLUMNS[fam]] = np.stack([_float_column(table, c, path, pa) for _, c in cols], axis=1)
    if not ten:
        raise ParseError("no planetssb_*_* columns", file=path)
    ni, nj = max(i for i, _, _ in ten) + 1, max(j for _, j, _ in ten) + 1
    want = [(i, j) for i in range(ni) for j in range(nj)]
    if [(i, j) for i, j, _ in ten] != want or ni > _MAX_TENSOR or nj > _MAX_TENSOR:
        raise ParseError(f"planetssb_*_* columns are not planetssb_0_0 … planetssb_{ni - 1}_{nj - 1} in order "
                         f"(at most {_MAX_TENSOR} × {_MAX_TENSOR})", file=path)
    pl = np.stack([_float_column(table, c, path, pa, nan_ok=True) for _, _, c in ten], axis=1)
    out["planetssb"] = pl.reshape(table.num_rows, ni, nj)
    flags = {c[len("flags_"):]: _string_column(table, c, path, pa) for c in flag_cols}
    return FeatherPulsar(name=name, **out, backend_flags=_string_column(table, "backend_flags", path, pa),
                         flags=flags, pos=pos, phi=_meta_number(meta, "phi", path),
                         theta=_meta_number(meta, "theta", path), pdist=pdist,
                         dm=_meta_number(meta, "dm", path), dmx=meta.get("dmx"), noisedict=nd,
                         extra={k: v for k, v in meta.items() if k not in _META}, path=path)


def _metadata(p: FeatherPulsar) -> dict:
    meta = {"name": p.name, "pos": [float(x) for x in np.asarray(p.pos, dtype=np.float64)]}
    for k in ("phi", "theta", "pdist", "dm", "dmx", "noisedict"):
        v = getattr(p, k)
        if v is not None:
            meta[k] = v.tolist() if isinstance(v, np.ndarray) else v
    meta.update(p.extra)
    return meta


def write_feather(path, p: FeatherPulsar) -> None:
    """Write ``p`` as a Feather file in discovery's layout (``read_feather`` and discovery's
    ``Pulsar.read_feather`` read it back unchanged), atomically.  Column order: the scalar
    columns, ``backend_flags``, ``Mmat_*``, ``sunssb_*``, ``pos_t_*``, ``planetssb_*_*``,
    ``flags_*`` (discovery's ``save_feather``)."""
    pa = _pyarrow()
    path = os.fspath(path)
    n = len(p.toas_s)
    cols = {}
    for c in SCALAR_COLUMNS:
        cols[c] = np.asarray(getattr(p, _FIELD[c]), dtype=np.float64)
    cols["backend_flags"] = [str(b) for b in p.backend_flags]
    for fam, fld in VECTOR_COLUMNS.items():
        a = np.asarray(getattr(p, fld), dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != n or a.shape[1] == 0:
            raise JaxtimingError(f"{path}: {fld} must be ({n}, k ≥ 1), not {a.shape}")
        cols.update({f"{fam}_{i}": a[:, i] for i in range(a.shape[1])})
    pl = np.asarray(p.planetssb, dtype=np.float64)
    if pl.ndim != 3 or pl.shape[0] != n or not (0 < pl.shape[1] <= _MAX_TENSOR and 0 < pl.shape[2] <= _MAX_TENSOR):
        raise JaxtimingError(f"{path}: planetssb must be ({n}, ≤{_MAX_TENSOR}, ≤{_MAX_TENSOR}), not {pl.shape}")
    cols.update({f"planetssb_{i}_{j}": pl[:, i, j] for i in range(pl.shape[1]) for j in range(pl.shape[2])})
    cols.update({f"flags_{k}": [str(x) for x in v] for k, v in p.flags.items()})
    bad = [k for k, v in cols.items() if len(v) != n]
    if bad:
        raise JaxtimingError(f"{path}: column {_short(bad[0])} has {len(cols[bad[0]])} rows, not {n}")
    try:
        meta = json.dumps(_metadata(p), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise JaxtimingError(f"{path}: metadata cannot be written as JSON: {_one_line(exc)}") from None
    table = pa.Table.from_pydict(cols, metadata={"json": meta})
    atomic_write(path, lambda tmp: pa.feather.write_feather(table, str(tmp)))
