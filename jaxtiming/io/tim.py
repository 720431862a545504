"""tempo2 ``FORMAT 1`` tim files: read and write.

A TOA line is ``name freq_MHz mjd error_us site [-flag value ...]``.  Commands follow
tempo2's ``readTimfile.C``; per-file state (EFAC, EQUAD, TIME, SKIP, ...) starts afresh in an
INCLUDEd file, while MODE, T2EFAC/T2EQUAD, GLOBAL_EFAC, INFO and the JUMP counter are shared:

* ``EFAC f``/``EQUAD q`` [µs]/``SIGMA s``/``ESET s``/``EFLOOR s``: for the TOAs that follow,
  σ → f·√(σ² + q²) (σ replaced by ``SIGMA`` before and by ``ESET`` after the EFAC, then
  raised to at least ``EFLOOR``).
* ``T2EQUAD -flag value q``/``T2EFAC -flag value f``: for *every* TOA with that flag value
  (wherever the command is), after the above, looping over the TOA's flags in order:
  σ → √(σ² + q²), then σ → f·σ; ``GLOBAL_EFAC g`` finally multiplies all σ.
* ``TIME dt`` [s, cumulative]: added to the following TOAs (as tempo2 does); the flag
  ``-to dt`` [s] adds to its own TOA (as tempo2 and PINT do); the total is kept per TOA in
  :attr:`TimFile.time_offset_s`.
* ``SKIP``/``NOSKIP``: the TOAs between are dropped (counted in :attr:`TimFile.skipped`);
  ``FMAX``/``FMIN``/``EMAX``/``EMIN`` and ``I``-prefixed lines drop TOAs too (counted in
  :attr:`TimFile.deleted`).
* ``JUMP``: lines open and close blocks; TOAs in block *n* get the flag ``tim_jump = "n"``
  (as PINT does), a flag no par-file JUMP refers to.
* ``INFO n`` adds flag ``i = "n"`` (non-integer INFO is ignored, as in tempo2);
  ``PROFILE_DIR d`` prefixes the names; ``END`` stops reading the file; ``C``/``#`` lines
  and blank lines are comments.  Any other command word is an error.

Flags are stored without their leading ``-`` (``flags[i]["fe"]``), values as strings.  A
frequency of 0 means infinite frequency and becomes ``inf``.  Lines end at ``\\n`` only and
tokens are separated by C whitespace only, as tempo2 reads them
(:func:`jaxtiming.io.par.text_lines`, :func:`~jaxtiming.io.par.tokens`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from dataclasses import dataclass

import numpy as np

from jaxtiming.errors import ParseError
from jaxtiming.io.observatory import SiteTable, UnknownSiteError, load_sites
from jaxtiming.io.par import MJD_LIMIT, check_characters, format_mjd, parse_float, split_mjd, text_lines, tokens

__all__ = ["TimFile", "read_tim", "write_tim", "TIM_COMMANDS", "wideband_dm", "WIDEBAND_FLAGS", "with_dm_measurements"]

TIM_COMMANDS = frozenset("FORMAT MODE INCLUDE EFAC EQUAD T2EFAC T2EQUAD GLOBAL_EFAC SIGMA ESET "
                         "EFLOOR EMAX EMIN FMAX FMIN TIME SKIP NOSKIP JUMP END INFO "
                         "PROFILE_DIR PHASE".split())
_COMMAND_WORD = re.compile(r"^[A-Z][A-Z0-9_]*$")
_FLOAT = re.compile(r"^[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eEdD][+-]?[0-9]+)?$", re.ASCII)
#: Deepest INCLUDE nesting followed (a chain this deep is a loop through renamed copies).
MAX_INCLUDE_DEPTH = 32
_FIXED = ("Princeton/Parkes fixed-column TOA format is not supported, convert with "
          "tempo2 -gr transform or PINT")


@dataclass(frozen=True, eq=False)
class TimFile:
    """TOAs of a tim file (and its INCLUDEs) as numpy arrays, in file order.

    Attributes
    ----------
    path : str
    names : (N,) str
    freq_mhz : (N,) float64 — ``inf`` for infinite frequency
    mjd_int, mjd_frac : (N,) int64, float64 — site arrival MJD = int + frac, 0 <= frac < 1,
        TIME offsets included
    error_us, error_us_raw : (N,) float64 — σ [µs] after / before EFAC, EQUAD, T2EFAC, …
    site : (N,) str — canonical observatory code (:func:`jaxtiming.io.observatory.get_site`)
    flags : tuple of dict — ``{flag: value}`` per TOA, flag without ``-``, in file order
    lineno : (N,) int64 — line in ``file``
    file : (N,) str — the file each TOA came from
    time_offset_s : (N,) float64 — the TIME (and ``-to``) offset that was added to each TOA
    skipped, deleted : int — TOAs dropped by SKIP blocks / by I-lines, FMAX, FMIN, EMAX, EMIN
    mode : int or None — the MODE command, if any
    """

    path: str
    names: np.ndarray
    freq_mhz: np.ndarray
    mjd_int: np.ndarray
    mjd_frac: np.ndarray
    error_us: np.ndarray
    error_us_raw: np.ndarray
    site: np.ndarray
    flags: tuple
    lineno: np.ndarray
    file: np.ndarray
    time_offset_s: np.ndarray
    skipped: int = 0
    deleted: int = 0
    mode: int | None = None

    def __len__(self) -> int:
        return len(self.names)

    @property
    def ntoa(self) -> int:
        """Number of TOAs."""
        return len(self.names)

    @property
    def mjd(self) -> np.ndarray:
        """``mjd_int + mjd_frac`` as one float64 (≈1e-11 day resolution; for display only)."""
        return self.mjd_int + self.mjd_frac


class _Ctx:
    """State shared across INCLUDEs."""

    def __init__(self, sites: SiteTable):
        self.sites = sites
        self.rows: list[tuple] = []
        self.t2efac: list[tuple[str, str, float]] = []
        self.t2equad: list[tuple[str, str, float]] = []
        self.global_efac = 1.0
        self.mode = None
        self.info = None
        self.njump = 0
        self.skipped = self.deleted = 0
        self.odd: dict[str, list[str]] = {}  # oddities warned about once, at the end


def _num(tok, what, file, line) -> float:
    """A finite float64 (:func:`jaxtiming.io.par.parse_float`: bounded, ASCII digits)."""
    return parse_float(tok, what, file, line)


def _args(tok, n, file, line) -> list[str]:
    if len(tok) < n + 1:
        raise ParseError(f"{tok[0]} needs {n} argument(s)", file=file, line=line)
    return tok[1:n + 1]


def _looks_fixed_column(line: str) -> bool:
    return (line.startswith(" ") and len(line.rstrip("\r\n")) >= 79) \
        or (len(line) > 1 and line[1] == " " and not line[0].isspace()) \
        or (len(line) > 14 and line[14] == ".")


def _command(tok, st, ctx, file, lineno, stack):
    """Apply one command line; returns False at END."""
    cmd = tok[0].upper()
    if cmd == "FORMAT":
        if _args(tok, 1, file, lineno)[0] != "1":
            raise ParseError(f"unsupported FORMAT {tok[1]} (only FORMAT 1, tempo2's)",
                             file=file, line=lineno)
    elif cmd == "MODE":
        arg = _args(tok, 1, file, lineno)[0]
        if not re.fullmatch(r"[0-9]{1,3}", arg, re.ASCII):
            raise ParseError(f"MODE must be a small non-negative integer, not '{arg[:40]}'",
                             file=file, line=lineno)
        ctx.mode = int(arg)
    elif cmd in ("EFAC", "EQUAD", "SIGMA", "ESET", "EFLOOR", "EMAX", "EMIN", "FMAX", "FMIN",
                 "GLOBAL_EFAC", "TIME"):
        v = _num(_args(tok, 1, file, lineno)[0], cmd, file, lineno)
        if cmd in ("EFAC", "GLOBAL_EFAC") and not v > 0:
            raise ParseError(f"{cmd} {tok[1]} must be > 0 (tempo2 would scale the errors by it)",
                             file=file, line=lineno)
        if cmd == "EQUAD" and v < 0:
            raise ParseError(f"EQUAD {tok[1]} must be >= 0", file=file, line=lineno)
        if cmd == "GLOBAL_EFAC":
            ctx.global_efac = v
        elif cmd == "TIME":
            st["TIME"] += v
        else:
            st[cmd] = v
    elif cmd in ("T2EFAC", "T2EQUAD"):
        flag, val, x = _args(tok, 3, file, lineno)
        if not flag.startswith("-"):
            raise ParseError(f"{cmd} needs '-flag value {cmd[2:].lower()}'", file=file, line=lineno)
        v = _num(x, cmd, file, lineno)
        if (v <= 0) if cmd == "T2EFAC" else (v < 0):
            raise ParseError(f"{cmd} {x} must be " + ("> 0" if cmd == "T2EFAC" else ">= 0"),
                             file=file, line=lineno)
        (ctx.t2efac if cmd == "T2EFAC" else ctx.t2equad).append((flag[1:], val, v))
    elif cmd == "INFO":
        arg = _args(tok, 1, file, lineno)[0]
        if re.fullmatch(r"[+-]?[0-9]{1,18}", arg, re.ASCII):
            ctx.info = str(int(arg))
    elif cmd == "PROFILE_DIR":
        st["PROFILE_DIR"] = _args(tok, 1, file, lineno)[0]
    elif cmd == "SKIP":
        st["SKIP"] = True
    elif cmd == "JUMP":
        ctx.njump += 1
    elif cmd == "END":
        return False
    elif cmd == "INCLUDE":
        name = _args(tok, 1, file, lineno)[0]
        target = os.path.join(os.path.dirname(os.path.realpath(file)), name)
        real = os.path.realpath(target)
        if len(stack) > MAX_INCLUDE_DEPTH:
            raise ParseError(f"INCLUDE nested deeper than {MAX_INCLUDE_DEPTH} files", file=file,
                             line=lineno)
        if real in stack:
            raise ParseError(f"INCLUDE {name} would include itself (recursion)", file=file,
                             line=lineno)
        try:
            with open(real, encoding="utf-8", errors="replace", newline="") as fh:
                text = fh.read()
        except OSError as exc:
            raise ParseError(f"cannot read INCLUDE file '{tok[1]}' ({target}): {exc.strerror}",
                             file=file, line=lineno) from None
        _read_text(text, target, ctx, stack | {real})
    elif cmd == "PHASE":
        raise ParseError("PHASE (phase wrap) commands are not supported", file=file, line=lineno)
    return True


def _bad_flags(rest, file, lineno):
    """The ParseError of the first malformed ``-name value`` pair after the site column."""
    for i in range(0, len(rest), 2):
        t = rest[i]
        if not (t.startswith("-") and len(t) > 1 and not (t[1].isdigit() or t[1] == ".")):
            raise ParseError(f"unexpected '{t}' after the site column (flags are "
                             "'-name value')", file=file, line=lineno)
        if i + 1 >= len(rest):
            raise ParseError(f"flag {t} has no value", file=file, line=lineno)


def _toa(tok, st, ctx, file, lineno):
    if len(tok) < 5:
        raise ParseError(f"TOA line has {len(tok)} columns; a FORMAT 1 TOA needs "
                         "'name freq mjd error site [-flag value ...]'", file=file, line=lineno)
    name, f, m, e, s = tok[:5]
    freq = _num(f, "the frequency (MHz)", file, lineno)
    mi, mf = split_mjd(m, "the MJD", file, lineno)
    err = _num(e, "the TOA error (us)", file, lineno)
    if freq < 0 or err < 0:
        raise ParseError("negative frequency or TOA error", file=file, line=lineno)
    try:
        site = ctx.sites.get(s).code
    except UnknownSiteError as exc:
        raise ParseError(str(exc), file=file, line=lineno) from None
    rest = tok[5:]
    names = rest[0::2]
    if len(rest) % 2 or not all(t[0] == "-" and len(t) > 1 and not (t[1].isdigit() or t[1] == ".") for t in names):
        _bad_flags(rest, file, lineno)
    flags = {}
    for k, v in zip(names, rest[1::2]):
        flags.setdefault(k[1:], v)
    if len(flags) < len(names):         # one entry per repeated flag
        ctx.odd.setdefault("repeated flag (the first value is kept)", []).extend(
            [f"{file}:{lineno}"] * (len(names) - len(flags)))
    if ctx.njump % 2 == 1:
        flags["tim_jump"] = str((ctx.njump + 1) // 2)
    if ctx.info is not None:
        flags["i"] = ctx.info
    if st["SKIP"]:
        ctx.skipped += 1
        return
    sig = math.sqrt(err * err + st["EQUAD"] * st["EQUAD"])  # * gives inf, ** would raise
    sig = (st["SIGMA"] if st["SIGMA"] else sig) * st["EFAC"]
    sig = st["ESET"] if st["ESET"] is not None else sig
    sig = max(sig, st["EFLOOR"]) if st["EFLOOR"] is not None else sig
    lim = {k: st[k] for k in ("EMAX", "EMIN", "FMAX", "FMIN") if st[k] is not None}
    if sig > lim.get("EMAX", math.inf) or sig < lim.get("EMIN", -math.inf) \
            or freq > lim.get("FMAX", math.inf) or freq < lim.get("FMIN", -math.inf):
        ctx.deleted += 1
        return
    offset = st["TIME"]
    if "to" in flags:  # NANOGrav/PINT/tempo2 per-TOA time offset flag [s]
        offset += _num(flags["to"], "the -to time offset (s)", file, lineno)
    if offset:
        mf += offset / 86400.0
        if not abs(mf) < MJD_LIMIT:
            raise ParseError(f"TIME/-to offset {offset!r} s takes the MJD outside ±{MJD_LIMIT:.0e}",
                             file=file, line=lineno)
        whole = math.floor(mf)
        mi, mf = mi + whole, mf - whole
    if st["PROFILE_DIR"]:
        name = f"{st['PROFILE_DIR']}/{name}"
    ctx.rows.append((name, math.inf if freq == 0 else freq, mi, mf, sig, err, site, flags,
                     lineno, file, offset))


def _read_text(text: str, file: str, ctx: _Ctx, stack: frozenset) -> None:
    st = {"EFAC": 1.0, "EQUAD": 0.0, "SIGMA": 0.0, "ESET": None, "EFLOOR": None, "EMAX": None,
          "EMIN": None, "FMAX": None, "FMIN": None, "TIME": 0.0, "SKIP": False, "PROFILE_DIR": ""}
    lines = text_lines(text)
    has_format = any(tokens(ln)[:1] == ["FORMAT"] for ln in lines)
    for lineno, line in enumerate(lines, 1):
        tok = tokens(line)
        if not tok or line.startswith("#") or tok[0].startswith("#"):
            continue
        if line.startswith("C"):
            if len(line) > 1 and not line[1].isspace():
                ctx.odd.setdefault("line starting with 'C' read as a comment, as tempo2 does",
                                   []).append(f"{file}:{lineno}")
            continue
        check_characters(line, file, lineno)
        cmd = tok[0].upper()
        if st["SKIP"] and cmd in TIM_COMMANDS:
            st["SKIP"] = cmd != "NOSKIP"
            continue
        if cmd == "NOSKIP":
            continue
        if cmd in TIM_COMMANDS:
            if not _command(tok, st, ctx, file, lineno, stack):
                return
            continue
        if not has_format:
            raise ParseError(_FIXED if _looks_fixed_column(line) else
                             "no 'FORMAT 1' line: tempo2 would read this file as fixed-column "
                             "TOAs; add 'FORMAT 1' at the top", file=file, line=lineno)
        if tok[0] == "I" and len(tok) >= 6:
            ctx.deleted += 1
            continue
        if _COMMAND_WORD.match(tok[0]) and (len(tok) < 4 or not _FLOAT.match(tok[1])):
            raise ParseError(f"unknown tim command '{tok[0]}'", file=file, line=lineno)
        _toa(tok, st, ctx, file, lineno)


def read_tim(path, *, sites: SiteTable | None = None) -> TimFile:
    """Read a tempo2 FORMAT 1 tim file (following INCLUDEs).

    Parameters
    ----------
    path : str or path-like
    sites : SiteTable, optional, keyword-only
        Observatory table (default :func:`jaxtiming.io.observatory.load_sites`).

    Raises
    ------
    ParseError
        ``"<file>:<line>: <reason>"``: malformed or out-of-range number (as
        :func:`jaxtiming.io.par.parse_number`), MJD outside ±1e7 (TIME offsets included),
        invalid character, EFAC/GLOBAL_EFAC/T2EFAC ≤ 0 or EQUAD/T2EQUAD < 0, a TOA whose
        uncertainty after all commands is not finite and > 0, unknown site, too few columns,
        unknown command, unreadable INCLUDE (naming the including file and line), a file
        without TOAs, or fixed-column (Princeton/Parkes) TOAs.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8", errors="replace", newline="") as fh:
            text = fh.read()
    except OSError as exc:
        raise ParseError(f"cannot read tim file: {exc.strerror}", file=path) from None
    ctx = _Ctx(sites or load_sites())
    _read_text(text, path, ctx, frozenset({os.path.realpath(path)}))
    for what, where in ctx.odd.items():
        warnings.warn(f"{path}: {what}: {len(where)} line(s), first {', '.join(where[:3])}",
                      stacklevel=2)
    if not ctx.rows:
        raise ParseError("no TOAs in tim file" + (f" ({ctx.skipped} skipped)" if ctx.skipped
                                                   else ""), file=path)
    err = np.array([r[4] for r in ctx.rows], dtype=np.float64)
    if ctx.t2efac or ctx.t2equad or ctx.global_efac != 1.0:
        for i, r in enumerate(ctx.rows):
            s = err[i]
            for fk, fv in r[7].items():
                for k, v, q in ctx.t2equad:
                    if k == fk and v == fv:
                        s = math.sqrt(s * s + q * q)
                for k, v, f in ctx.t2efac:
                    if k == fk and v == fv:
                        s *= f
            err[i] = s * ctx.global_efac
    bad = ~(np.isfinite(err) & (err > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ParseError(f"TOA uncertainty {float(err[i])!r} us after EFAC/EQUAD/T2EFAC/T2EQUAD/"
                         f"GLOBAL_EFAC must be finite and > 0 ({int(bad.sum())} such TOA(s))",
                         file=ctx.rows[i][9], line=ctx.rows[i][8])
    col = list(zip(*ctx.rows))
    return TimFile(path=path, names=np.array(col[0], dtype=str),
                   freq_mhz=np.array(col[1], dtype=np.float64),
                   mjd_int=np.array(col[2], dtype=np.int64),
                   mjd_frac=np.array(col[3], dtype=np.float64), error_us=err,
                   error_us_raw=np.array(col[5], dtype=np.float64),
                   site=np.array(col[6], dtype=str), flags=tuple(col[7]),
                   lineno=np.array(col[8], dtype=np.int64), file=np.array(col[9], dtype=str),
                   time_offset_s=np.array(col[10], dtype=np.float64), skipped=ctx.skipped,
                   deleted=ctx.deleted, mode=ctx.mode)


#: The tim flags of a wideband TOA's DM measurement [pc cm⁻³] and its uncertainty [pc cm⁻³]
#: (NANOGrav 12.5-year wideband release; PINT's ``TOAs.get_dm_errors``).
WIDEBAND_FLAGS = ("pp_dm", "pp_dme")


def wideband_dm(tim: TimFile) -> tuple[np.ndarray, np.ndarray] | None:
    """The wideband DM measurements of ``tim``: ``(dm, dm_error)`` [pc cm⁻³] from the ``-pp_dm``
    and ``-pp_dme`` flags of every TOA, or None when no TOA has ``-pp_dm``.

    Every TOA must carry both flags once one does, each a finite number with a positive
    uncertainty: otherwise a one-line :class:`~jaxtiming.errors.ParseError` names the file and
    line of the first TOA that does not (a partial set cannot be fitted jointly; PINT's
    ``WidebandTOAFitter`` also needs a DM for every TOA).
    """
    has = np.array(["pp_dm" in f for f in tim.flags], dtype=bool)
    if not has.any():
        return None
    n = len(tim.flags)
    dm, err = np.empty(n), np.empty(n)
    for i, f in enumerate(tim.flags):
        where = {"file": str(tim.file[i]), "line": int(tim.lineno[i])}
        missing = [k for k in WIDEBAND_FLAGS if k not in f]
        if missing:
            raise ParseError(f"wideband TOA without -{' -'.join(missing)} ({int(has.sum())} of {n} TOAs carry "
                             "-pp_dm: every TOA needs its DM measurement and its uncertainty)", **where)
        dm[i] = _num(f["pp_dm"], "-pp_dm", where["file"], where["line"])
        err[i] = _num(f["pp_dme"], "-pp_dme", where["file"], where["line"])
        if not err[i] > 0:
            raise ParseError(f"-pp_dme {f['pp_dme']} must be > 0 (the DM measurement's uncertainty, pc cm^-3)",
                             **where)
    return dm, err


def with_dm_measurements(tim: TimFile, dm) -> TimFile:
    """A copy of ``tim`` whose wideband DM measurements (``-pp_dm``) are ``dm`` [pc cm⁻³], written
    with ``repr`` precision (read back exactly); the uncertainties ``-pp_dme`` and every other flag
    are kept.  What ``fake`` and ``inject --array`` write for a wideband pulsar."""
    dm = np.asarray(dm, dtype=np.float64)
    if dm.shape != (len(tim),) or not np.all(np.isfinite(dm)):
        raise ValueError(f"{tim.path}: {dm.shape} DM values for {len(tim)} TOAs, or not finite")
    flags = tuple({**f, "pp_dm": repr(float(x))} for f, x in zip(tim.flags, dm))
    return dataclasses.replace(tim, flags=flags)


def write_tim(timfile: TimFile, path, mjd_int=None, mjd_frac=None, error_us=None) -> None:
    """Write ``timfile`` as one tempo2 FORMAT 1 file.

    The TOAs are written with the effective errors (``error_us``, after all EFAC/EQUAD
    commands, which are not written), TIME offsets already added, the ``tim_jump`` flags in
    place of tim JUMP commands, no ``-to`` flags (already added), MJDs as ``int.frac`` with at
    least 20 decimals (exactly the float64 fraction, so reading back gives the same
    ``(int, frac)``), and ``repr`` floats.

    Parameters
    ----------
    timfile : TimFile
    path : str or path-like
    mjd_int, mjd_frac, error_us : array_like, optional
        Replacement arrays (e.g. simulated TOAs), same length as ``timfile``.
    """
    n = len(timfile)
    mi = np.asarray(timfile.mjd_int if mjd_int is None else mjd_int, dtype=np.int64)
    mf = np.asarray(timfile.mjd_frac if mjd_frac is None else mjd_frac, dtype=np.float64)
    er = np.asarray(timfile.error_us if error_us is None else error_us, dtype=np.float64)
    if not (mi.shape == mf.shape == er.shape == (n,)):
        raise ValueError(f"write_tim: mjd_int, mjd_frac and error_us must have shape ({n},)")
    out = ["FORMAT 1"] + ([f"MODE {timfile.mode}"] if timfile.mode is not None else [])
    for i in range(n):
        f = timfile.freq_mhz[i]
        flags = "".join(f" -{k} {v}" for k, v in timfile.flags[i].items() if k != "to")
        out.append(f"{timfile.names[i]} {0.0 if math.isinf(f) else repr(float(f))} "
                   f"{format_mjd(mi[i], mf[i])} {float(er[i])!r} {timfile.site[i]}{flags}")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(out) + "\n")
