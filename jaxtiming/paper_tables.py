"""The published numbers of Ellis, McLaughlin & Verbiest (2012), Tables 1 and 2, read from the
package data file ``data/ellis2012_tables.toml`` (copied verbatim from the paper)."""

from __future__ import annotations

import importlib.resources as ir
import tomllib
from functools import cache

__all__ = ["published_table", "published_error", "builtin_par_path", "read_builtin_par", "PULSARS"]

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
        raise ValueError(f"no published table for {psr}; known: {', '.join(PULSARS)}") from None


def published_error(psr: str, param: str, which: str = "tempo2_error") -> float:
    """A published 1-σ error in par-file units (RAJ in hours, DECJ in degrees)."""
    row = published_table(psr)[param]
    return row[which] * row["digit"] * _TO_PAR_UNITS.get(param, 1.0)


def builtin_par_path(psr: str):
    """Path of the built-in par file with the paper's timing model of ``psr``."""
    if psr not in PULSARS:
        raise ValueError(f"no built-in pulsar {psr}; known: {', '.join(PULSARS)}")
    return ir.files("jaxtiming") / "data" / "pulsars" / f"{psr}.par"


def read_builtin_par(psr: str):
    """The built-in par file of ``psr``, read: its Tempo2 (TCB) values converted to TDB without
    the conversion warning, which is expected here (the file says why it is TCB)."""
    import warnings

    from jaxtiming.io.par import TCBConversionWarning, read_par

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TCBConversionWarning)
        return read_par(builtin_par_path(psr))
