"""Array-mode files: the pulsar list (a directory of par/tim pairs, :func:`pair_files` — flat, or a
release's own ``par/`` + ``tim/`` layout — or TOML), the NetCDF results with a ``pulsar`` dimension.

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
import warnings
from dataclasses import dataclass, field

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.results import label_variables, versions, write_netcdf_atomic

__all__ = ["read_array_toml", "read_array_dir", "read_array_spec", "write_array_results", "pair_files", "file_stem",
           "pair_release", "PairedFiles", "ParChoiceWarning", "is_tempo2_alternate", "release_dirs"]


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


class ParChoiceWarning(UserWarning):
    """Some pulsars of a release directory have several par files and one was taken for each
    (:func:`pair_files`); the one-line message names them, the file taken and the others."""


def is_tempo2_alternate(name) -> bool:
    """Whether a par file's name marks it as a release's tempo2 alternate: a ``t2`` component
    between its stem and ``.par`` (``X.gls.t2.par``, ``X.t2.par``, ``X.t2.gls.par``; NANOGrav:
    "tempo2 requires an alternate par file")."""
    parts = pathlib.Path(name).name.split(".")[1:-1]
    return any(p.lower() == "t2" for p in parts)


@dataclass(frozen=True)
class PairedFiles:
    """The par/tim pairs of a release directory (:func:`pair_release`).

    ``layout``: ``"flat"`` (``DIR/*.par`` + ``DIR/*.tim``) or ``"par/tim"`` (``DIR/par/*.par`` +
    ``DIR/tim/*.tim``, a release's own layout); ``pairs``: (stem, par, tim), sorted by stem;
    ``alternates``: {stem: (par, ...)} the par files not taken where a stem had several;
    ``par_suffix``: the option that chose among them (None: the default rule).
    """

    directory: pathlib.Path
    layout: str
    pairs: tuple
    alternates: dict = field(default_factory=dict)
    par_suffix: str | None = None

    def report(self) -> str | None:
        """One line naming every pulsar with several par files, the one taken and the others
        (None when no pulsar had a choice)."""
        if not self.alternates:
            return None
        taken = {s: p for s, p, _ in self.pairs}
        rule = (f"par_suffix {self.par_suffix} where a pulsar has it, else the one that is not a tempo2 "
                "alternate" if self.par_suffix else "the one that is not a tempo2 alternate (*.t2.*)")
        items = [f"{_show(taken[s].name)} (not {', '.join(_show(x.name) for x in alt)})"
                 for s, alt in sorted(self.alternates.items())]
        n = len(items)
        return (f"{self.directory}: {n} pulsar{'s' if n > 1 else ''} with several par files, one taken "
                f"each ({rule}; par_suffix= / --par-suffix chooses another): " + "; ".join(items))


def _check_par_suffix(par_suffix):
    if par_suffix is None:
        return None
    if not isinstance(par_suffix, str) or not par_suffix.startswith(".") or not par_suffix.endswith(".par") \
            or "/" in par_suffix or os.sep in par_suffix or len(par_suffix) < 5:
        raise ParseError(f"par_suffix must be a file-name ending that starts with '.' and ends with '.par' "
                         f"(e.g. .gls.t2.par), not {par_suffix!r:.60}")
    return par_suffix


def release_dirs(directory) -> tuple[str, pathlib.Path, pathlib.Path]:
    """(layout, par directory, tim directory) of ``directory``: ``"par/tim"`` when it has both a
    ``par/`` and a ``tim/`` subdirectory and no ``*.par``/``*.tim`` of its own, else ``"flat"``.
    Both at once is an error (which set is meant is not clear)."""
    d = pathlib.Path(directory)
    if not d.is_dir():
        raise ParseError("not a directory", file=str(d))
    if not ((d / "par").is_dir() and (d / "tim").is_dir()):
        return "flat", d, d
    try:
        own = sorted(f.name for f in d.iterdir() if f.suffix in (".par", ".tim"))
    except OSError as e:
        raise ParseError(f"cannot list the directory: {e.strerror or e}", file=str(d)) from None
    if own:
        raise ParseError(f"both par/ and tim/ subdirectories and par/tim files of its own ({_show(own[0])}"
                         f"{', ...' if len(own) > 1 else ''}): give the directory that holds one set",
                         file=str(d))
    return "par/tim", d / "par", d / "tim"


def _candidates(folder, suffixes, d, problems):
    """{stem: [file, ...]} of the ``suffixes`` entries of ``folder``; odd entries to ``problems``."""
    out = {}
    try:
        entries = sorted(folder.iterdir())
    except OSError as e:
        raise ParseError(f"cannot list the directory: {e.strerror or e}", file=str(folder)) from None
    for f in entries:
        if f.suffix not in suffixes:
            continue
        shown = _show(str(f.relative_to(d)))
        if not f.is_file():     # a directory, a broken link: not silently left out
            problems.append(f"{shown} is not a regular file")
        elif not file_stem(f):
            problems.append(f"{shown} has no stem (its name starts with a dot)")
        else:
            out.setdefault(file_stem(f), []).append(f)
    return out


def _release_hint(d) -> str:
    """Why a directory without pairs may still be meant: it has ``par/`` but no ``tim/`` (or the
    reverse), or it holds release folders (``SUB/par`` + ``SUB/tim``: NANOGrav's ``narrowband/``,
    ``wideband/``); else ''."""
    one = [n for n in ("par", "tim") if (d / n).is_dir()]
    if len(one) == 1:
        return f" (it has a {one[0]}/ subdirectory but no {'tim' if one[0] == 'par' else 'par'}/)"
    try:
        subs = sorted(s.name for s in d.iterdir() if s.is_dir() and (s / "par").is_dir() and (s / "tim").is_dir())
    except OSError:
        return ""
    return (f" (its subdirector{'ies' if len(subs) > 1 else 'y'} {', '.join(map(_show, subs))} "
            f"{'are release folders' if len(subs) > 1 else 'is a release folder'}, par/ + tim/: give one)"
            if subs else "")


def _choose(stem, pars, tim, par_suffix):
    """(the par file taken, the others) of a stem with several par files, or None (ambiguous)."""
    base = tim.name[: -len(".tim")]
    if par_suffix is not None:
        hit = [p for p in pars if p.name == base + par_suffix]
        if hit:
            return hit[0], tuple(p for p in pars if p is not hit[0])
    primary = [p for p in pars if not is_tempo2_alternate(p.name)]
    if len(primary) == 1:
        return primary[0], tuple(p for p in pars if p is not primary[0])
    return None


def pair_release(directory, *, par_suffix: str | None = None) -> PairedFiles:
    """The par/tim pairs of a release directory, flat or in its own layout, with the choices made.

    Layout (:func:`release_dirs`): ``DIR/*.par`` + ``DIR/*.tim``, or ``DIR/par/*.par`` +
    ``DIR/tim/*.tim`` (the NANOGrav 12.5-year release's ``narrowband/`` and ``wideband/``).

    Pairing rule: a file's stem is its name up to the first dot (:func:`file_stem`); ``STEM*.par``
    pairs with the one ``STEM*.tim`` of the same stem (``X.gls.par`` with ``X.tim``,
    ``X.wb.gls.par`` with ``X.wb.tim``, ``X.par`` with ``X.tim``).  A stem with several par files
    takes, with ``par_suffix``, the one named as its tim file without ``.tim`` plus ``par_suffix``
    (``X.gls.t2.par`` for ``X.tim`` and ``.gls.t2.par``) where it has one; otherwise the one that
    is not a tempo2 alternate (:func:`is_tempo2_alternate`: ``X.gls.par`` over ``X.gls.t2.par``,
    the tempo-format file, NANOGrav's primary); the others are in ``alternates``
    (:meth:`PairedFiles.report`).  One error naming every such file: a par file without a tim
    file, a tim file without a par file, a stem with two tim files or with several par files and
    no rule to choose (``X.par`` and ``X.gls.par``), a ``.par``/``.tim`` entry that is not a
    regular file (a directory, a broken link) or has no stem (``.x.par``), and a ``par_suffix``
    that names no par file of the directory: nothing is left out silently.
    """
    par_suffix = _check_par_suffix(par_suffix)
    d = pathlib.Path(directory)
    layout, par_dir, tim_dir = release_dirs(d)
    problems = []
    if layout == "flat":
        found = _candidates(d, (".par", ".tim"), d, problems)
        pars = {s: [f for f in v if f.suffix == ".par"] for s, v in found.items()}
        tims = {s: [f for f in v if f.suffix == ".tim"] for s, v in found.items()}
        pars, tims = ({s: v for s, v in x.items() if v} for x in (pars, tims))
    else:
        pars = _candidates(par_dir, (".par",), d, problems)
        tims = _candidates(tim_dir, (".tim",), d, problems)
    if not pars and not tims and not problems:
        raise ParseError("no par/tim pairs in this directory" + (
            " (nor in its par/ and tim/)" if layout != "flat" else _release_hint(d)), file=str(d))
    par_glob = "par/" if layout != "flat" else ""
    tim_glob = "tim/" if layout != "flat" else ""
    pairs, alternates = [], {}
    for s in sorted(set(pars) | set(tims)):
        p, t = pars.get(s, []), tims.get(s, [])
        names = [_show(str(x.relative_to(d))) for x in p + t]
        if not t:
            problems.append(f"{', '.join(names)} has no tim file {tim_glob}{_show(s)}*.tim")
        elif not p:
            problems.append(f"{', '.join(names)} has no par file {par_glob}{_show(s)}*.par")
        elif len(t) > 1:
            problems.append(f"stem {_show(s)} has {len(p)} par and {len(t)} tim candidates: {', '.join(names)}")
        elif len(p) == 1:
            pairs.append((s, p[0], t[0]))
        else:
            choice = _choose(s, p, t[0], par_suffix)
            if choice is None:
                problems.append(f"stem {_show(s)} has {len(p)} par candidates and no rule to choose one "
                                f"(give par_suffix= / --par-suffix): {', '.join(names)}")
            else:
                pairs.append((s, choice[0], t[0]))
                alternates[s] = choice[1]
    if par_suffix is not None and not any(p.name.endswith(par_suffix) for v in pars.values() for p in v):
        problems.append(f"par_suffix {par_suffix}: no par file {par_glob}*{par_suffix}")
    if problems:
        raise ParseError("cannot pair par/tim files: " + "; ".join(problems), file=str(d))
    return PairedFiles(directory=d, layout=layout, pairs=tuple(pairs), alternates=alternates,
                       par_suffix=par_suffix)


def pair_files(directory, *, par_suffix: str | None = None) -> list[tuple[str, pathlib.Path, pathlib.Path]]:
    """[(stem, par, tim), ...] of a release directory (:func:`pair_release`: flat or ``par/`` +
    ``tim/``), sorted by stem.  Where a pulsar had several par files, the choice is reported in
    one :class:`ParChoiceWarning` (:meth:`PairedFiles.report`)."""
    found = pair_release(directory, par_suffix=par_suffix)
    msg = found.report()
    if msg is not None:
        warnings.warn(msg, ParChoiceWarning, stacklevel=2)
    return list(found.pairs)


def read_array_dir(path, *, par_suffix: str | None = None):
    """[(par, tim), ...] of a directory of par/tim pairs (:func:`pair_files`), sorted by stem."""
    return [(str(p), str(t)) for _, p, t in pair_files(path, par_suffix=par_suffix)]


def read_array_spec(path, *, par_suffix: str | None = None):
    """The pulsars of ``--array PATH``: a directory (:func:`read_array_dir`, flat or ``par/`` +
    ``tim/``) or a TOML list (:func:`read_array_toml`; ``par_suffix`` applies to a directory only)."""
    if pathlib.Path(path).is_dir():
        return read_array_dir(path, par_suffix=par_suffix)
    if par_suffix is not None:
        raise ParseError("par_suffix (--par-suffix) chooses among a directory's par files; a TOML list "
                         "names each par file itself", file=str(path))
    return read_array_toml(path)
