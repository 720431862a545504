"""Observatory clock corrections from tempo2 ``.clk`` files (host side, numpy only).

A TOA is time-stamped by the observatory clock, e.g. UTC(PKS).  The chain to
terrestrial time is::

    UTC(PKS) --pks2gps.clk--> UTC(GPS) --gps2utc.clk--> UTC --leap seconds--> TAI
             --tai2tt_bipm2015.clk--> TT(BIPM2015)

Each ``.clk`` file links the two clocks named on its first line (``# FROM TO [badness]``);
its rows ``MJD offset_s`` give ``t_TO = t_FROM + offset``, interpolated linearly.  As in
tempo2, the chain is a shortest-path search over *all* files of the clock directory (links
usable backwards, sign flipped): no file name is hard-coded.  UTC → TAI (leap seconds) is
left to astropy/ERFA; the ``TAI → TT(BIPMyyyy)`` files hold the full TT − TAI (32.184 s +
a few tens of µs).  Beyond tempo2: ``UTC(USNO)`` counts as ``UTC`` (``gps2utc.clk`` names
its target so, but tabulates the BIPM's UTC − GPS; UTC − UTC(USNO) is a few ns); outside a
table tempo2 drops the link, here the end value is used with one warning per evaluation
naming the file, its range and the MJDs outside.  The directory is ``clock_dir`` or
``$JAXTIMING_CLOCK_DIR``; with neither, no observatory clock correction is applied and one
warning says so.  ``TT(TAI)`` needs no file.

References
----------
Hobbs, Edwards & Manchester 2006, MNRAS 369, 655, sect. 2.3 (tempo2 clock corrections);
tempo2 ``clkcorr.C`` (chain search); IPTA ``pulsar-clock-corrections`` repository (files).
"""

from __future__ import annotations

import functools
import heapq
import os
import pathlib
import re
import warnings
from typing import NamedTuple

import numpy as np

from jaxtiming.caches import register
from jaxtiming.constants import DAY_S
from jaxtiming.errors import JaxtimingError, ParseError
from jaxtiming.io.par import MJD_LIMIT, check_characters, parse_float, text_lines, tokens

__all__ = [
    "CLOCK_DIR_ENV", "TT_TAI_S", "ClockFile", "ClockCorrection", "site_clock_name",
    "resolve_clock_dir", "tt_clock_name", "resolve_tt_clock", "clock_chain", "clock_correction_s",
    "tt_bipm_correction_s",
]

CLOCK_DIR_ENV = "JAXTIMING_CLOCK_DIR"
TT_TAI_S = 32.184  # TT(TAI) − TAI [s], exact by definition

# Clock names that tempo2 treats as identical for chaining (see module notes).
_EQUIVALENT = {"UTC(USNO)": "UTC"}

# tempo2 observatory aliases -> the code whose clock is UTC(CODE) (tempo2's default
# clock name is "UTC(<code>)", compared case-insensitively).
_SITE_ALIASES = {"pks": "PKS", "parkes": "PKS", "pk": "PKS", "7": "PKS", "ao": "AO",
                 "arecibo": "AO", "aoutc": "AO", "3": "AO", "gbt": "GBT", "gb": "GBT", "1": "GBT"}
# Sites whose TOAs carry no observatory clock (barycentric or geocentric TOAs).
# (the keys of jaxtiming.io.observatory's BARYCENTRE_KEYS and GEOCENTRE_KEYS)
_NO_CLOCK_SITES = {"@", "bat", "ssb", "bary", "barycenter", "barycentre", "coe", "geo",
                   "geocenter", "geocentre", "0", "o"}


def _canon(name: str) -> str:
    up = name.strip().upper()
    return _EQUIVALENT.get(up, up)


@functools.lru_cache(maxsize=64)
def _parse(path: str, _mtime_ns: int, _size: int):
    """Parse one .clk file -> (clock_from, clock_to, badness, mjd, offset). Cached per version."""
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        lines = text_lines(fh.read())
    if not lines[0].startswith("#"):
        raise ParseError("first line must be '# CLOCK_FROM CLOCK_TO [badness]'", path, 1)
    check_characters(lines[0], path, 1)
    head = tokens(lines[0][1:])
    if len(head) < 2:
        raise ParseError("first line must be '# CLOCK_FROM CLOCK_TO [badness]'", path, 1)
    badness = 1.0  # tempo2's default; a non-numeric third word is a comment
    if len(head) > 2:
        try:
            badness = parse_float(head[2], "the badness", path, 1)
        except ParseError:
            pass
        if badness < 0:  # a negative weight could make the chain search loop for ever
            raise ParseError(f"badness {head[2]} must be >= 0", path, 1)
    mjd, off = [], []
    for lineno, line in enumerate(lines[1:], start=2):
        tok = tokens(line)
        if not tok or tok[0].startswith("#"):
            continue
        check_characters(line, path, lineno)
        if len(tok) < 2:
            raise ParseError(f"expected 'MJD offset_seconds', got {line.strip()[:60]!r}", path,
                             lineno)
        m = parse_float(tok[0], "the clock-file MJD", path, lineno)
        if not abs(m) < MJD_LIMIT:
            raise ParseError(f"MJD {tok[0]} is outside ±{MJD_LIMIT:.0e}", path, lineno)
        mjd.append(m)
        off.append(parse_float(tok[1], "the clock offset (s)", path, lineno))
    if not mjd:
        raise ParseError("no 'MJD offset' rows", path)
    mjd = np.asarray(mjd, dtype=np.float64)
    off = np.asarray(off, dtype=np.float64)
    if np.any(np.diff(mjd) < 0):
        # tempo2 assumes increasing MJDs; equal MJDs (steps) are kept, disorder is sorted.
        warnings.warn(f"clock file {path}: MJDs are not in increasing order; sorting them",
                      stacklevel=3)
        order = np.argsort(mjd, kind="stable")
        mjd, off = mjd[order], off[order]
    mjd.setflags(write=False)
    off.setflags(write=False)
    return head[0], head[1], badness, mjd, off


class ClockFile:
    """One tempo2 clock-correction file: ``t_to = t_from + offset(MJD)``.

    ``path``: first line ``# CLOCK_FROM CLOCK_TO [badness]``, then ``MJD offset_seconds`` rows
    (extra columns and ``#`` lines ignored).  Attributes: ``path``, ``clock_from``,
    ``clock_to`` (as written), ``badness`` (tempo2's path weight, default 1), ``mjd`` and
    ``offset_s`` ((M,) float64, read-only; MJD and s).  Raises ``ParseError`` (``file:line:``).
    """

    def __init__(self, path):
        p = pathlib.Path(path)
        try:
            st = p.stat()
        except OSError as exc:
            raise ParseError(f"cannot read clock file ({exc.strerror})", str(p)) from None
        cf, ct, bad, mjd, off = _parse(str(p.resolve()), st.st_mtime_ns, st.st_size)
        self.path, self.clock_from, self.clock_to, self.badness = str(p), cf, ct, bad
        self.mjd, self.offset_s = mjd, off

    def __repr__(self) -> str:
        return (f"ClockFile({os.path.basename(self.path)!r}: {self.clock_from} -> {self.clock_to}, "
                f"MJD {self.mjd[0]:.2f}-{self.mjd[-1]:.2f})")

    @property
    def mjd_range(self) -> tuple[float, float]:
        """First and last tabulated MJD."""
        return float(self.mjd[0]), float(self.mjd[-1])

    def reversed(self) -> ClockFile:
        """The same link used backwards: ``clock_to -> clock_from`` with the offsets negated."""
        new = object.__new__(ClockFile)
        new.path, new.badness = self.path, self.badness
        new.clock_from, new.clock_to = self.clock_to, self.clock_from
        new.mjd = self.mjd
        neg = -self.offset_s
        neg.setflags(write=False)
        new.offset_s = neg
        return new

    def evaluate(self, mjd) -> np.ndarray:
        """``t_to − t_from`` [s] at ``mjd`` (float64 MJD in ``clock_from``), linearly interpolated.

        Warns once per call if any MJD lies outside the table; the end values are used there.
        """
        x = np.asarray(mjd, dtype=np.float64)
        lo, hi = self.mjd_range
        out = (x < lo) | (x > hi)
        if np.any(out):
            warnings.warn(
                f"clock file {self.path} ({self.clock_from} -> {self.clock_to}) covers MJD "
                f"{lo:.2f}-{hi:.2f}; {int(out.sum())} time(s) at MJD {x[out].min():.2f}-"
                f"{x[out].max():.2f} are outside it and use the end value", stacklevel=2)
        return np.interp(x, self.mjd, self.offset_s)


def site_clock_name(site_code: str) -> str:
    """Tempo2 clock name of an observatory: ``UTC(<code>)`` (e.g. ``'parkes' -> 'UTC(PKS)'``)."""
    code = str(site_code).strip()
    return f"UTC({_SITE_ALIASES.get(code.lower(), code.upper())})"


def resolve_clock_dir(clock_dir=None) -> pathlib.Path | None:
    """``clock_dir`` if given, else ``$JAXTIMING_CLOCK_DIR``, else None (JaxtimingError if missing)."""
    d = clock_dir if clock_dir is not None else os.environ.get(CLOCK_DIR_ENV) or None
    if d is None:
        return None
    d = pathlib.Path(d)
    if not d.is_dir():
        raise JaxtimingError(f"clock directory {d} does not exist (set clock_dir or ${CLOCK_DIR_ENV})")
    return d


def _clock_files(clock_dir: pathlib.Path) -> list[ClockFile]:
    return [ClockFile(p) for p in sorted(clock_dir.glob("*.clk"))]


_BIPM_RE = re.compile(r"^TT\(BIPM(\d*)\)$")


def tt_clock_name(clock: str) -> str:
    """Canonical ``'TT(TAI)'``, ``'TT(BIPM)'`` or ``'TT(BIPMyyyy)'``; JaxtimingError otherwise."""
    c = str(clock).strip().upper().replace(" ", "")
    if c in ("TT(TAI)", "TAI"):
        return "TT(TAI)"
    if not _BIPM_RE.match(c):
        raise JaxtimingError(f"unknown clock {clock!r}: use 'TT(TAI)', 'TT(BIPM)' or 'TT(BIPMyyyy)'")
    return c


def resolve_tt_clock(clock: str, clock_dir=None) -> str:
    """``'TT(TAI)'`` or ``'TT(BIPMyyyy)'``; ``'TT(BIPM)'`` (no year) is the newest TT(BIPMyyyy)
    of the clock directory, with a warning naming it (two-digit years count as 20yy).
    JaxtimingError for other names, or TT(BIPM) without a directory or BIPM file."""
    c = tt_clock_name(clock)
    if c != "TT(BIPM)":
        return c
    d = resolve_clock_dir(clock_dir)
    if d is None:
        raise JaxtimingError("clock 'TT(BIPM)' needs a clock directory to pick the newest "
                             f"TT(BIPMyyyy) file: pass clock_dir or set ${CLOCK_DIR_ENV}")

    def year(name):
        y = int(_BIPM_RE.match(name).group(1))
        return y + 2000 if y < 100 else y

    names = {_canon(n) for f in _clock_files(d) for n in (f.clock_from, f.clock_to)}
    bipm = sorted((n for n in names if _BIPM_RE.match(n) and _BIPM_RE.match(n).group(1)), key=year)
    if not bipm:
        raise JaxtimingError(f"no TT(BIPMyyyy) clock file in {d}")
    warnings.warn(f"clock 'TT(BIPM)' has no year: using the newest available, {bipm[-1]}",
                  stacklevel=2)
    return bipm[-1]


def _shortest_chain(files: list[ClockFile], start: str, goal: str) -> list[ClockFile] | None:
    """Dijkstra over clock names (edges = files, usable both ways), as tempo2 clkcorr.C."""
    start, goal = _canon(start), _canon(goal)
    if start == goal:
        return []
    adj: dict[str, list[tuple[str, int, bool]]] = {}
    for k, f in enumerate(files):
        a, b = _canon(f.clock_from), _canon(f.clock_to)
        adj.setdefault(a, []).append((b, k, False))
        adj.setdefault(b, []).append((a, k, True))
    dist, prev, heap = {start: 0.0}, {}, [(0.0, start)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == goal:
            break
        if d > dist.get(u, np.inf):
            continue
        for v, k, back in adj.get(u, ()):
            nd = d + files[k].badness
            if nd < dist.get(v, np.inf):
                dist[v], prev[v] = nd, (u, k, back)
                heapq.heappush(heap, (nd, v))
    if goal not in prev:
        return None
    chain, v = [], goal
    while v != start:
        u, k, back = prev[v]
        chain.append(files[k].reversed() if back else files[k])
        v = u
    return chain[::-1]


def _site_part(files: list[ClockFile], site_code: str, clock_dir) -> list[ClockFile]:
    if str(site_code).strip().lower() in _NO_CLOCK_SITES:
        return []
    name = site_clock_name(site_code)
    chain = _shortest_chain(files, name, "UTC")
    if chain is None:
        warnings.warn(f"no clock chain from {name} to UTC in {clock_dir}: assuming {name} = UTC",
                      stacklevel=3)
        return []
    return chain


def _tt_part(files: list[ClockFile], tt: str, clock_dir) -> list[ClockFile]:
    if tt == "TT(TAI)":
        return []
    chain = _shortest_chain(files, "TAI", tt)
    if chain is None:
        raise JaxtimingError(f"no clock file from TAI to {tt} in {clock_dir}")
    return chain


_NO_DIR = "no clock directory (clock_dir or $" + CLOCK_DIR_ENV + "): no observatory clock correction"


def clock_chain(site_code: str, clock: str = "TT(BIPM2015)", clock_dir=None) -> list[ClockFile]:
    """The clock files that take a site's clock to UTC, then TAI to ``clock``.

    ``site_code``: tempo2 code or alias (``'pks'``, ``'parkes'``, ``'ao'``, ``'gbt'``...);
    ``clock``: ``'TT(TAI)'``, ``'TT(BIPMyyyy)'`` or ``'TT(BIPM)'``; ``clock_dir``: default
    ``$JAXTIMING_CLOCK_DIR``.  Returns the ``site -> ... -> UTC`` links in order (reversed links
    negated), then for a BIPM clock the ``TAI -> TT(BIPMyyyy)`` file (values include 32.184 s).
    UTC → TAI (leap seconds) is not in the list: astropy/ERFA apply it.

    Warns if there is no clock directory, or no chain from the site's clock to UTC (the
    site clock is then taken as UTC, as tempo2 does).
    """
    tt_clock_name(clock)
    d = resolve_clock_dir(clock_dir)
    if d is None:
        warnings.warn(_NO_DIR + " and no BIPM correction applied", stacklevel=2)
        return []
    files = _clock_files(d)
    return _site_part(files, site_code, d) + _tt_part(files, resolve_tt_clock(clock, d), d)


def _evaluate_chain(chain: list[ClockFile], mjd: np.ndarray) -> np.ndarray:
    """Sum of the links, each evaluated at the time already corrected (tempo2 getCorrection)."""
    corr = np.zeros_like(mjd)
    for f in chain:
        corr = corr + f.evaluate(mjd + corr / DAY_S)
    return corr


class ClockCorrection(NamedTuple):
    """``site_to_utc_s`` (N,): UTC − site clock [s], added to the arrival time before UTC → TT;
    ``tt_bipm_s`` (N,): TT(clock) − TT(TAI) [s], added to TT (zero for TT(TAI))."""

    site_to_utc_s: np.ndarray
    tt_bipm_s: np.ndarray


def tt_bipm_correction_s(mjd_int, mjd_frac, *, clock: str = "TT(TAI)", clock_dir=None) -> np.ndarray:
    """``TT(BIPMyyyy) − TT(TAI)`` [s] at the given MJDs (zeros for ``TT(TAI)``).

    The ``TAI -> TT(BIPMyyyy)`` file holds TT − TAI; 32.184 s is subtracted.  Evaluated at the
    given MJD (UTC or TAI alike: the table varies over years).  JaxtimingError for a BIPM
    clock without a clock directory or matching file.
    """
    mjd = np.asarray(mjd_int, dtype=np.float64) + np.asarray(mjd_frac, dtype=np.float64)
    if tt_clock_name(clock) == "TT(TAI)":
        return np.zeros_like(mjd)
    d = resolve_clock_dir(clock_dir)
    if d is None:
        raise JaxtimingError(f"clock {clock} needs a clock directory: pass clock_dir or set "
                             f"${CLOCK_DIR_ENV}")
    chain = _tt_part(_clock_files(d), resolve_tt_clock(clock, d), d)
    return _evaluate_chain(chain, mjd) - TT_TAI_S


def clock_correction_s(mjd_int, mjd_frac, site_code, *, clock: str = "TT(TAI)",
                       clock_dir=None) -> ClockCorrection:
    """Clock corrections of TOAs: site clock → UTC, and TT(TAI) → TT(BIPMyyyy).

    Parameters
    ----------
    mjd_int, mjd_frac : (N,) array_like
        Site arrival times, MJD = int + frac, in the site clock's time scale.
    site_code : str or (N,) array of str
        Observatory code per TOA (or one for all); ``'@'``, ``'coe'``... get no correction.
    clock : str
        ``'TT(TAI)'``, ``'TT(BIPMyyyy)'`` or ``'TT(BIPM)'``.
    clock_dir : path-like, optional
        Directory of ``.clk`` files; default ``$JAXTIMING_CLOCK_DIR``.

    Returns
    -------
    ClockCorrection
        ``(site_to_utc_s, tt_bipm_s)``, each (N,) float64 [s].

    Warns exactly once if there is no clock directory: both parts are then zero.  Also warns
    for out-of-range tables (clamped) and sites without a chain (taken as UTC).
    """
    mi = np.atleast_1d(np.asarray(mjd_int))
    mjd = mi.astype(np.float64) + np.atleast_1d(np.asarray(mjd_frac, dtype=np.float64))
    sites = np.broadcast_to(np.asarray(site_code, dtype=str), mjd.shape)
    site_corr = np.zeros_like(mjd)
    tt = tt_clock_name(clock)  # validate the name even when no file is read
    d = resolve_clock_dir(clock_dir)
    if d is None:
        extra = "" if tt == "TT(TAI)" else f" applied, and {clock} is taken as TT(TAI)"
        warnings.warn(_NO_DIR + (extra or " applied"), stacklevel=2)
        return ClockCorrection(site_corr, np.zeros_like(mjd))
    files = _clock_files(d)
    for site in np.unique(sites):
        chain = _site_part(files, site, d)
        if chain:
            sel = sites == site
            site_corr[sel] = _evaluate_chain(chain, mjd[sel])
    return ClockCorrection(site_corr, tt_bipm_correction_s(mjd, 0.0, clock=clock, clock_dir=d))


register("toas.clock_files", _parse)
