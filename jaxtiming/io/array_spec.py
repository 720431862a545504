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
import pathlib

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.results import write_netcdf_atomic

__all__ = ["read_array_toml", "read_array_dir", "read_array_spec", "write_array_results", "pair_files", "file_stem"]


def read_array_toml(path):
    """[(par, tim), ...] from a TOML file of ``[[pulsar]]`` tables (paths relative to it)."""
    import tomllib

    path = pathlib.Path(path)
    try:
        d = tomllib.loads(path.read_text())
    except OSError as e:
        raise ParseError(f"cannot read the array file: {e.strerror}", file=str(path)) from None
    except tomllib.TOMLDecodeError as e:
        raise ParseError(f"not valid TOML: {e}", file=str(path)) from None
    rows = d.get("pulsar")
    if not isinstance(rows, list) or not rows:
        raise ParseError("expected one or more [[pulsar]] tables with par = ... and tim = ...", file=str(path))
    out = []
    for i, r in enumerate(rows):
        if not isinstance(r, dict) or not {"par", "tim"} <= set(r):
            raise ParseError(f"[[pulsar]] number {i + 1} needs both par and tim", file=str(path))
        extra = sorted(set(r) - {"par", "tim"})
        if extra:
            raise ParseError(f"[[pulsar]] number {i + 1}: unknown key(s) {', '.join(extra)} (par, tim)", file=str(path))
        pair = []
        for k in ("par", "tim"):
            p = pathlib.Path(str(r[k]))
            p = p if p.is_absolute() else path.parent / p
            if not p.is_file():
                raise ParseError(f"[[pulsar]] number {i + 1}: {k} file {p} not found", file=str(path))
            pair.append(str(p))
        out.append(tuple(pair))
    return out


def write_array_results(path, out: dict, *, config_json: str, seed: int, inputs: dict,
                        extra_attrs: dict | None = None, note="") -> None:
    """Write the results of :func:`jaxtiming.montecarlo._array.sweep_array` to NetCDF-4 (atomically)."""
    import xarray as xr

    from jaxtiming.io.results import VARIABLE_UNITS, versions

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
    for k, u in VARIABLE_UNITS.items():
        if k in ds:
            ds[k].attrs["units"] = u
    ds["amplitude"].attrs["units"] = "1 (h_c at f = 1/yr)"
    ds["offset"].attrs["description"] = "fitted minus true parameter value (NaN: parameter not in this pulsar's fit)"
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
    two par or two tim candidates is one error naming every such file: nothing is left out silently.
    """
    d = pathlib.Path(directory)
    if not d.is_dir():
        raise ParseError("not a directory", file=str(d))
    pars, tims = {}, {}
    for f in sorted(d.iterdir()):
        if f.is_file() and f.suffix == ".par":
            pars.setdefault(file_stem(f), []).append(f)
        elif f.is_file() and f.suffix == ".tim":
            tims.setdefault(file_stem(f), []).append(f)
    if not pars and not tims:
        raise ParseError("no par/tim pairs in this directory", file=str(d))
    problems = []
    for s in sorted(set(pars) | set(tims)):
        p, t = pars.get(s, []), tims.get(s, [])
        if not t:
            problems.append(f"{', '.join(x.name for x in p)} has no tim file {s}*.tim")
        elif not p:
            problems.append(f"{', '.join(x.name for x in t)} has no par file {s}*.par")
        elif len(p) > 1 or len(t) > 1:
            problems.append(f"stem {s} has {len(p)} par and {len(t)} tim candidates: "
                            f"{', '.join(x.name for x in p + t)}")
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
