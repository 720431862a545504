"""astropy's bundled IERS table (polar motion, UT1 − UTC), read once per installation.

Every process that barycentres ground TOAs needs astropy's Earth-orientation table
(``astropy.utils.iers.IERS_Auto``: the ``finals2000A.all`` IERS-A file of ``astropy-iers-data``
combined with its IERS-B file).  astropy parses those text files in each new process, ~1 s —
as much as reading and barycentring a 10,000-TOA pulsar, and paid again by every command and
every worker process that barycentres.  :func:`prime_iers_table` keeps the parsed table's columns in jaxtiming's
cache directory (:func:`jaxtiming.caches.cache_dir`) as an ``.npz`` file (no pickle) keyed by
the astropy and astropy-iers-data versions and the two files' paths, sizes and modification
times, and gives astropy that table in later processes — column for column the table astropy
reads (``tests/toas/test_iers_table.py``), so no number changes.

It does nothing where astropy would not read the bundled files: downloads allowed
(``iers.conf.auto_download``), a ``finals2000A.all`` in the working directory (astropy's
deprecated override), a table already loaded, or no cache directory.  Host-side.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os

import astropy
import astropy.units as u
import numpy as np
from astropy.table import Column, MaskedColumn
from astropy.utils import iers

from jaxtiming.caches import cache_dir

__all__ = ["prime_iers_table", "iers_cache_path"]


def _bundled_files() -> tuple:
    return (iers.IERS_A_FILE, iers.IERS_B_FILE)


def iers_cache_path():
    """The cache file for this installation's bundled IERS table (None: no caching here)."""
    if iers.conf.auto_download or os.path.exists("finals2000A.all"):
        return None
    d = cache_dir()
    if d is None:
        return None
    try:
        data_version = importlib.metadata.version("astropy-iers-data")
    except importlib.metadata.PackageNotFoundError:
        data_version = ""
    h = hashlib.sha256(f"{astropy.__version__}|{data_version}".encode())
    for f in _bundled_files():
        try:
            st = os.stat(f)
        except OSError:
            return None
        h.update(f"|{os.fspath(f)}|{st.st_size}|{st.st_mtime_ns}".encode())
    return d / f"iers-auto-{h.hexdigest()[:16]}.npz"


def _columns_to_arrays(tab) -> dict:
    arrays, spec = {}, []
    for i, name in enumerate(tab.colnames):
        col = tab[name]
        if isinstance(col, u.Quantity):
            spec.append([name, "quantity", col.unit.to_string()])
            arrays[f"c{i}"] = np.asarray(col.value)
        elif isinstance(col, MaskedColumn):
            spec.append([name, "masked", None])
            arrays[f"c{i}"] = np.asarray(col.data.data)
            arrays[f"m{i}"] = np.asarray(col.mask)
        else:
            spec.append([name, "column", None])
            arrays[f"c{i}"] = np.asarray(col)
    meta = []
    for k, v in tab.meta.items():
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, str, np.integer, np.floating)):
            raise TypeError(f"IERS table meta {k!r}: {type(v).__name__} is not kept")
        meta.append([k, "int" if isinstance(v, (int, np.integer)) else "float" if isinstance(
            v, (float, np.floating)) else "str", v.item() if isinstance(v, np.generic) else v])
    arrays["spec"] = np.array(json.dumps({"columns": spec, "meta": meta}))
    return arrays


def _table_from_arrays(z):
    spec = json.loads(str(z["spec"]))
    cols = []
    for i, (name, kind, unit) in enumerate(spec["columns"]):
        a = z[f"c{i}"]
        if kind == "quantity":
            cols.append(u.Quantity(a, u.Unit(unit), copy=False))
        elif kind == "masked":
            cols.append(MaskedColumn(a, mask=z[f"m{i}"], name=name))
        else:
            cols.append(Column(a, name=name))
    cast = {"int": np.int64, "float": np.float64, "str": str}
    meta = {k: cast[t](v) for k, t, v in spec["meta"]}
    return iers.IERS_Auto(cols, names=[c[0] for c in spec["columns"]], meta=meta)


def prime_iers_table() -> None:
    """Give astropy its bundled IERS table from jaxtiming's cache (reading the files and
    storing the table there the first time); a no-op once a table is loaded or where astropy
    would not read the bundled files (see the module docstring)."""
    if iers.IERS_Auto.iers_table is not None:
        return
    path = iers_cache_path()
    if path is None:
        return
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                iers.IERS_Auto.iers_table = _table_from_arrays(z)
            return
        except (OSError, ValueError, KeyError, TypeError):
            pass             # unreadable or from another layout: astropy reads the files again below
    tab = iers.IERS_Auto.open()
    try:
        arrays = _columns_to_arrays(tab)
    except TypeError:
        return               # a table this module cannot keep whole: astropy's own, uncached
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
