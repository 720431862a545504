"""The published numbers of Ellis, McLaughlin & Verbiest (2012), Tables 1 and 2, read from the
package data file ``data/ellis2012_tables.toml`` (copied verbatim from the paper)."""

from __future__ import annotations

import importlib.resources as ir
import tomllib
from functools import cache

from jaxtiming.caches import register
from jaxtiming.errors import JaxtimingError

__all__ = ["published_table", "published_error", "PULSARS"]

PULSARS = ("J0437-4715", "J1713+0747")

#: Conversion of the tables' RAJ (seconds of time) and DECJ (arcsec) errors to par-file units.
_TO_PAR_UNITS = {"RAJ": 1.0 / 3600.0, "DECJ": 1.0 / 3600.0}


@cache
def _tables() -> dict:
    return tomllib.loads((ir.files("jaxtiming") / "data" / "ellis2012_tables.toml").read_text())


def published_table(psr: str) -> dict:
    """The table of one pulsar: ``{PARAM: {value, tempo2_error, gwb_error, ratio, digit, ...}}``
    plus the data-set rows (``mjd_range``, ``ntoa``, ``rms_us``, epochs)."""
    try:
        return _tables()[psr]
    except KeyError:
        raise JaxtimingError(f"no published table for {psr}; known: {', '.join(PULSARS)}") from None


def published_error(psr: str, param: str, which: str = "tempo2_error") -> float:
    """A published 1-σ error in par-file units (RAJ in hours, DECJ in degrees)."""
    row = published_table(psr)[param]
    return row[which] * row["digit"] * _TO_PAR_UNITS.get(param, 1.0)


register("paper.published_tables", _tables)
