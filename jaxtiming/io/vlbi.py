"""VLBI parallaxes of pulsars: the CSV table ``jaxtiming impact --vlbi`` compares timing with.

One row per pulsar, a header line naming the columns (any order; columns not listed here are
ignored)::

    psr,px_mas,px_err_plus_mas,px_err_minus_mas,ref_epoch_mjd,source_label
    J1713+0747,0.95,0.06,0.05,52275.0,Chatterjee 2009

* ``psr`` (required) — the pulsar's name (letters, digits and ``+-_.``), once per file;
* ``px_mas`` (required) — the VLBI parallax [mas], a finite number (it may be ≤ 0);
* ``px_err_plus_mas``, ``px_err_minus_mas`` (required) — the upper and lower 1σ errors as
  published [mas], finite and > 0;
* ``ref_epoch_mjd`` (optional, may be empty) — the astrometric reference epoch, finite;
* ``source_label`` (optional) — where the value comes from.

Blank lines and lines starting with ``#`` are skipped.  A line is a line of the file (split at
``\\n``, a trailing ``\\r`` removed); fields are split by :mod:`csv` (double quotes allowed inside
one line).  Numbers are plain ASCII decimals (``1.5``, ``-0.2``, ``3e-1``): no ``nan``, ``inf``,
Fortran exponents, underscores or non-ASCII digits.

Every refusal is one :class:`~jaxtiming.errors.ParseError` line ``FILE:LINE: column NAME: reason``
(no column for a line-level fault: a field count that differs from the header's, a duplicated
pulsar, a missing required column of the header).  Pure Python, no numpy.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass, field

from jaxtiming.errors import ParseError

__all__ = ["VlbiParallax", "read_vlbi", "parse_vlbi", "vlbi_csv_text", "REQUIRED", "OPTIONAL"]

REQUIRED = ("psr", "px_mas", "px_err_plus_mas", "px_err_minus_mas")
OPTIONAL = ("ref_epoch_mjd", "source_label")
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NAME = re.compile(r"[A-Za-z0-9+\-_.]+")
#: characters refused anywhere in a line (control characters other than tab, and Unicode line
#: and paragraph separators, which other readers would take for line breaks)
_BAD_CHAR = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\x85\u2028\u2029]")


@dataclass(frozen=True)
class VlbiParallax:
    """One VLBI parallax [mas]: value, upper and lower 1σ error, reference epoch (MJD or None),
    source label ('' if none); ``line`` the file line it was read from (not compared)."""

    px_mas: float
    err_plus_mas: float
    err_minus_mas: float
    ref_epoch_mjd: float | None = None
    source: str = ""
    line: int | None = field(default=None, compare=False)

    def error_towards(self, value: float) -> float:
        """The error on the side of ``value``: the upper one if value > px, else the lower one
        (the Ellis et al. 2012 Sect. 4.3 rule)."""
        return self.err_plus_mas if value > self.px_mas else self.err_minus_mas


def _number(tok: str, *, file, line, column, positive=False) -> float:
    s = tok.strip()
    if not _NUMBER.fullmatch(s):
        raise ParseError(f"column {column}: {tok!r} is not a number", file, line)
    x = float(s)
    if not math.isfinite(x):
        raise ParseError(f"column {column}: {tok!r} is not finite", file, line)
    if positive and not x > 0:
        raise ParseError(f"column {column}: {tok!r} must be > 0 (a 1σ error)", file, line)
    return x


def _split(text_line: str, *, file, line) -> list[str]:
    bad = _BAD_CHAR.search(text_line)
    if bad:
        raise ParseError(f"control character {bad.group()!r} at character {bad.start() + 1}", file, line)
    try:
        rows = list(csv.reader([text_line], strict=True))
    except csv.Error as e:
        raise ParseError(f"not a CSV line ({e})", file, line) from None
    return [f.strip() for f in rows[0]] if rows else []


def parse_vlbi(text: str, file: str = "<vlbi>") -> dict[str, VlbiParallax]:
    """The table of ``text`` (see the module notes) as {pulsar: :class:`VlbiParallax`}, in file order."""
    header, cols, out = None, {}, {}
    lines = text.split("\n")
    for n, raw in enumerate(lines, start=1):
        s = raw[:-1] if raw.endswith("\r") else raw
        if not s.strip() or s.lstrip().startswith("#"):
            continue
        fields = _split(s, file=file, line=n)
        if header is None:
            header = fields
            for j, name in enumerate(header):
                if name in cols:
                    raise ParseError(f"column {name!r} appears twice in the header", file, n)
                cols[name] = j
            missing = [c for c in REQUIRED if c not in cols]
            if missing:
                raise ParseError(f"header has no column {', '.join(missing)} (needs {', '.join(REQUIRED)})",
                                 file, n)
            continue
        if len(fields) != len(header):
            what = (f"missing column {', '.join(header[len(fields):])}" if len(fields) < len(header)
                    else f"{len(fields) - len(header)} field(s) more than the header")
            raise ParseError(f"{len(fields)} fields, the header has {len(header)} ({what})", file, n)
        name = fields[cols["psr"]]
        if not _NAME.fullmatch(name):
            raise ParseError(f"column psr: {name!r} is not a pulsar name", file, n)
        if name in out:
            raise ParseError(f"pulsar {name} appears twice (first on line {out[name].line})", file, n)
        kw = dict(file=file, line=n)
        px = _number(fields[cols["px_mas"]], column="px_mas", **kw)
        up = _number(fields[cols["px_err_plus_mas"]], column="px_err_plus_mas", positive=True, **kw)
        lo = _number(fields[cols["px_err_minus_mas"]], column="px_err_minus_mas", positive=True, **kw)
        ep = None
        if "ref_epoch_mjd" in cols and fields[cols["ref_epoch_mjd"]] != "":
            ep = _number(fields[cols["ref_epoch_mjd"]], column="ref_epoch_mjd", **kw)
        src = fields[cols["source_label"]] if "source_label" in cols else ""
        out[name] = VlbiParallax(px, up, lo, ep, src, line=n)
    if header is None:
        raise ParseError("no header line (expected the columns " + ",".join(REQUIRED + OPTIONAL) + ")", file)
    if not out:
        raise ParseError("no pulsar rows after the header", file)
    return out


def read_vlbi(path) -> dict[str, VlbiParallax]:
    """Read a VLBI parallax CSV file (module notes); a file that is not UTF-8 text, or does not
    exist, is one :class:`ParseError` line too."""
    file = os.fspath(path)
    try:
        with open(file, "rb") as fh:
            data = fh.read()
    except OSError as e:
        raise ParseError(f"cannot read ({e.strerror or e})", file) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise ParseError(f"not UTF-8 text (byte {e.start + 1})", file, line) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return parse_vlbi(text, file)


def vlbi_csv_text(table: dict[str, VlbiParallax]) -> str:
    """``table`` written in the format :func:`read_vlbi` reads (floats as ``repr``: exact round trip)."""
    out = [",".join(REQUIRED + OPTIONAL)]
    for name, v in table.items():
        src = v.source
        if any(c in src for c in ',"'):
            src = '"' + src.replace('"', '""') + '"'
        out.append(",".join([name, repr(v.px_mas), repr(v.err_plus_mas), repr(v.err_minus_mas),
                             "" if v.ref_epoch_mjd is None else repr(v.ref_epoch_mjd), src]))
    return "\n".join(out) + "\n"
