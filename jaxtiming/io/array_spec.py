"""Array-mode files: the pulsar list (a directory of par/tim pairs, :func:`pair_files`, or TOML), the
NetCDF results with a ``pulsar`` dimension.

The TOML list::

    [[pulsar]]
    par = "J0437-4715.par"      # paths relative to the TOML file
    tim = "J0437-4715.tim"

The results file: dimensions (pulsar, amplitude, realisation, parameter) — with several spectra
a leading ``spectrum`` — coordinate ``pulsar`` = the pulsar names; ``parameter`` is the names
when every pulsar fits the same parameters, else an index, with the names in the variable
``parameter_name`` (pulsar, parameter; "" on padding, where the values are NaN).  Global
attributes as the single-pulsar file (:func:`jaxtiming.io.results.write_results`) plus
``executor``, ``n_tasks`` and ``ref_mjd`` (the common time origin of the background).
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import tomllib

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.results import label_variables, versions, write_netcdf_atomic

__all__ = ["read_array_toml", "read_array_dir", "read_array_spec", "write_array_results", "pair_files", "file_stem"]


#: Longest line of an array TOML read: a key and a path (PATH_MAX is 4096 on Linux).  tomllib
#: takes time quadratic in a line's length on some bad input (19 s for a 300 kB line).
MAX_TOML_LINE = 5000
_TOML_AT = re.compile(r"\(at line (\d+), column \d+\)")


def _show(name: str) -> str:
    """A file name as a one-line message shows it (``repr`` when it holds control characters)."""
    return name if name.isprintable() else repr(name)


def read_array_toml(path):
    """[(par, tim), ...] from a TOML file of ``[[pulsar]]`` tables (paths relative to it).

    ParseError (naming the file; the line for TOML syntax) for: undecodable or invalid TOML, a
    top-level key other than ``pulsar``, a table without ``par`` and ``tim`` or with other keys,
    a path that is not a non-empty string, names no regular file, or is listed twice.
    """
    path = pathlib.Path(path)
    f = str(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ParseError(f"cannot read the array file: {e.strerror or e}", file=f) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ParseError(f"not UTF-8 (byte {e.start})", file=f, line=data[:e.start].count(b"\n") + 1) from None
    for n, ln in enumerate(text.split("\n"), 1):
        if len(ln) > MAX_TOML_LINE:
            raise ParseError(f"line longer than {MAX_TOML_LINE} characters", file=f, line=n)
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = _TOML_AT.search(str(e))
        raise ParseError(f"not valid TOML: {_TOML_AT.sub('', str(e)).strip()}", file=f,
                         line=int(m.group(1)) if m else None) from None
    except RecursionError:
        raise ParseError("not valid TOML: nested too deeply", file=f) from None
    extra = sorted(set(d) - {"pulsar"})
    if extra:
        raise ParseError(f"unknown top-level key(s) {', '.join(map(repr, extra))} (only [[pulsar]] tables)", file=f)
    rows = d.get("pulsar")
    if not isinstance(rows, list) or not rows:
        raise ParseError("expected one or more [[pulsar]] tables with par = ... and tim = ...", file=f)
    out, seen = [], {}
    for i, r in enumerate(rows, 1):
        if not isinstance(r, dict) or not {"par", "tim"} <= set(r):
            raise ParseError(f"[[pulsar]] number {i} needs both par and tim", file=f)
        extra = sorted(set(r) - {"par", "tim"})
        if extra:
            raise ParseError(f"[[pulsar]] number {i}: unknown key(s) {', '.join(map(repr, extra))} (par, tim)",
                             file=f)
        pair = []
        for k in ("par", "tim"):
            v = r[k]
            if not isinstance(v, str) or not v or "\0" in v:
                raise ParseError(f"[[pulsar]] number {i}: {k} must be a file path (a non-empty string), "
                                 f"not {v!r:.60}", file=f)
            p = pathlib.Path(v)
            p = p if p.is_absolute() else path.parent / p
            try:
                ok = p.is_file()
            except OSError as e:          # e.g. a name too long for the file system
                raise ParseError(f"[[pulsar]] number {i}: {k} file {_show(str(p))!s:.200}: {e.strerror or e}",
                                 file=f) from None
            if not ok:
                raise ParseError(f"[[pulsar]] number {i}: {k} file {_show(str(p))!s:.200} not found "
                                 "(or not a regular file)", file=f)
            key = os.path.realpath(p)   # never raises (Path.resolve: RuntimeError on a link loop)
            if key in seen:
                raise ParseError(f"[[pulsar]] number {i}: {k} file {_show(str(p))!s:.200} is already "
                                 f"[[pulsar]] number {seen[key]}", file=f)
            seen[key] = i
            pair.append(str(p))
        out.append(tuple(pair))
    return out


def write_array_results(path, out: dict, *, config_json: str, seed: int, inputs: dict,
                        extra_attrs: dict | None = None, note="") -> None:
    """Write the results of :func:`jaxtiming.montecarlo._array.sweep_array` to NetCDF-4 (atomically)."""
    # lazy: xarray costs 0.4 s to import and only the NetCDF writers need it
    import xarray as xr

    names = list(out["pulsars"])
    params = out["parameters"]
    npar = out["formal_error"].shape[1]
    table = np.array([list(p) + [""] * (npar - len(p)) for p in params], dtype=object)
    same = all(tuple(p) == tuple(params[0]) for p in params)
    multi = out["offset"].ndim == 5
    lead = ("spectrum",) if multi else ()
    coords = {"pulsar": ("pulsar", np.array(names, dtype=object)),
              "amplitude": ("amplitude", np.asarray(out["amplitudes"])),
              "realisation": ("realisation", np.arange(out["chi2"].shape[-1])),
              "parameter": ("parameter", table[0] if same else np.arange(npar))}
    if multi:
        coords["spectrum"] = ("spectrum", np.array(out["spectra"], dtype=object))
    d4 = (*lead, "pulsar", "amplitude", "realisation", "parameter")
    d3 = (*lead, "pulsar", "amplitude", "realisation")
    ds = xr.Dataset({
        "offset": (d4, out["offset"]),
        "formal_error_scaled": (d4, out["formal_error_scaled"]),
        "formal_error": (("pulsar", "parameter"), out["formal_error"]),
        "chi2": (d3, out["chi2"]),
        "wrms": (d3, out["wrms_us"]),
        "parameter_name": (("pulsar", "parameter"), table),
        "ntoa": (("pulsar",), np.asarray(out["ntoa"], dtype=np.int64)),
    }, coords=coords)
    label_variables(ds, offset="fitted minus true parameter value (NaN: parameter not in this pulsar's fit)")
    ds["formal_error"].attrs["description"] = "linearised fit's formal error (the same in every realisation)"
    ds.attrs.update({
        "title": f"jaxtiming array sweep: {len(names)} pulsars", "pulsars": json.dumps(names),
        "config": config_json, "seed": int(seed), "versions": json.dumps(versions()),
        "inputs": json.dumps(inputs), "executor": out["executor"], "n_tasks": int(out["timing"]["tasks"]),
        "ref_mjd": float(out["ref_mjd"]), "spectra": json.dumps(list(out["spectra"])),
        "timing": json.dumps(out.get("timing", {})),
        "conventions": "offset in par-file units; RAJ in hours, DECJ in degrees; one background per "
                       "realisation shared by all pulsars (common time origin ref_mjd, TDB)",
    })
    if extra_attrs:
        ds.attrs.update(extra_attrs)
    write_netcdf_atomic(ds, path, note=note)


def file_stem(path) -> str:
    """A file's name up to its first dot (``B1855+09_NANOGrav_9yv1.gls.par`` → ``B1855+09_NANOGrav_9yv1``)."""
    return pathlib.Path(path).name.split(".", 1)[0]


def pair_files(directory) -> list[tuple[str, pathlib.Path, pathlib.Path]]:
    """[(stem, par, tim), ...] of a directory of par/tim pairs, sorted by stem.

    Pairing rule: a file's stem is its name up to the first dot (:func:`file_stem`); ``STEM*.par``
    pairs with the one ``STEM*.tim`` of the same stem (``X.gls.par`` with ``X.tim``, ``X.par``
    with ``X.tim``).  A par file without a tim file, a tim file without a par file, or a stem with
    two par or two tim candidates, a ``.par``/``.tim`` entry that is not a regular file (a
    directory, a broken link) or has no stem (``.x.par``) is one error naming every such file:
    nothing is left out silently.
    """
    d = pathlib.Path(directory)
    if not d.is_dir():
        raise ParseError("not a directory", file=str(d))
    pars, tims, problems = {}, {}, []
    try:
        entries = sorted(d.iterdir())
    except OSError as e:
        raise ParseError(f"cannot list the directory: {e.strerror or e}", file=str(d)) from None
    for f in entries:
        if f.suffix not in (".par", ".tim"):
            continue
        if not f.is_file():     # a directory, a broken link: not silently left out
            problems.append(f"{_show(f.name)} is not a regular file")
        elif not file_stem(f):
            problems.append(f"{_show(f.name)} has no stem (its name starts with a dot)")
        else:
            (pars if f.suffix == ".par" else tims).setdefault(file_stem(f), []).append(f)
    if not pars and not tims and not problems:
        raise ParseError("no par/tim pairs in this directory", file=str(d))
    for s in sorted(set(pars) | set(tims)):
        p, t = pars.get(s, []), tims.get(s, [])
        if not t:
            problems.append(f"{', '.join(_show(x.name) for x in p)} has no tim file {_show(s)}*.tim")
        elif not p:
            problems.append(f"{', '.join(_show(x.name) for x in t)} has no par file {_show(s)}*.par")
        elif len(p) > 1 or len(t) > 1:
            problems.append(f"stem {_show(s)} has {len(p)} par and {len(t)} tim candidates: "
                            f"{', '.join(_show(x.name) for x in p + t)}")
    if problems:
        raise ParseError("cannot pair par/tim files: " + "; ".join(problems), file=str(d))
    return [(s, pars[s][0], tims[s][0]) for s in sorted(pars)]


def read_array_dir(path):
    """[(par, tim), ...] of a directory of par/tim pairs (:func:`pair_files`), sorted by stem."""
    return [(str(p), str(t)) for _, p, t in pair_files(path)]


def read_array_spec(path):
    """The pulsars of ``--array PATH``: a directory (:func:`read_array_dir`) or a TOML list
    (:func:`read_array_toml`)."""
    return read_array_dir(path) if pathlib.Path(path).is_dir() else read_array_toml(path)
