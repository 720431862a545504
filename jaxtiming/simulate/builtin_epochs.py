"""Epoch densities of the built-in schedules: how many observing days and TOAs each backend group
of the public data sets has in every 15-day bin, and their weighted-rms uncertainty.

The built-in pulsars (:mod:`jaxtiming.simulate.builtin`) synthesise their TOAs; these densities say
*when* a schedule like the paper's observes.  They are aggregate statistics of the public sets
(the PPTA legacy set of J0437-4715, which is the paper's own data, and PPTA DR1E J1713+0747 to
MJD 54546.81), stored in ``jaxtiming/data/builtin_epochs.json`` with the source file's SHA-256;
no TOA, day or frequency is copied — inside a bin the days are drawn afresh.

Why 15 days.  The GWB response of the astrometric parameters is set by where in the year the
weight of the data lies (position and proper motion: the annual term; parallax: the semi-annual
one), and that of the spin and DM parameters by the slow trend of the weights.  A 15-day bin
places every day within ±7.5 d (±0.13 rad of annual phase) and resolves the band's highest
frequency, 1e-7 Hz (116 d), eight times over.  Measured with the exact prediction at A = 1e-14
over other draws of the schedule: placing each group's days uniformly over its whole era spread
J0437-4715's RAJ error ratio over 4.6–15 and its PX ratio over 3.3–9.0 (20 draws); bins of days
and TOAs alone gave 11–13 / 4.9–9.2 (30 d) and 14.5–16 / 8.4–12 (15 d, 8 draws each); with each
bin's weighted-rms error too, 15.1–18.0 and 10.6–14.9 (20 draws, ``jaxtiming paper``'s
schedule-spread table; the paper: 19 and 14; the real TOAs: 12.6 and 8.8).

Re-derive with ``python -m jaxtiming.simulate.builtin_epochs ../shared/data`` (the tests check that the
stored file equals the derivation from the shared data).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.results import file_sha256
from jaxtiming.io.tim import read_tim
from jaxtiming.pulsar import select_tim

__all__ = ["BIN_DAYS", "epoch_density", "derive", "load_epochs", "EPOCHS_PATH", "MIN_GROUP_TOAS"]

#: width of the bins [days]
BIN_DAYS = 15
#: backend groups with fewer TOAs are left out of the built-in schedules (J1713+0747: two
#: one-TOA groups of DR1E)
MIN_GROUP_TOAS = 5
EPOCHS_PATH = pathlib.Path(__file__).resolve().parents[1] / "data" / "builtin_epochs.json"


def epoch_density(tim, flag: str = "f", bin_days: int = BIN_DAYS) -> dict:
    """{group: [[bin, observing days, TOAs, error], ...]} of a TimFile's ``-flag`` groups; bin b
    covers MJD [b·bin_days, (b + 1)·bin_days) (UTC days); error = the bin's weighted-rms TOA
    uncertainty sqrt(n/Σσ⁻²) [µs], 4 significant digits."""
    mjd = np.asarray(tim.mjd, dtype=np.float64)
    try:
        groups = np.array([f[flag] for f in tim.flags])
    except KeyError:
        raise JaxtimingError(f"{tim.path}: every TOA needs a -{flag} flag for the epoch density") from None
    err = np.asarray(tim.error_us, dtype=np.float64)
    out = {}
    for g in sorted(set(groups.tolist())):
        m = groups == g
        day, e = np.floor(mjd[m]).astype(np.int64), err[m]
        b = day // bin_days
        rows = []
        for bb in np.unique(b):
            k = b == bb
            rms = math.sqrt(np.count_nonzero(k) / np.sum(e[k] ** -2.0))
            rows.append([int(bb), int(np.unique(day[k]).size), int(np.count_nonzero(k)), float(f"{rms:.4g}")])
        out[g] = rows
    return out


def derive(data_dir, bin_days: int = BIN_DAYS) -> dict:
    """The densities of both built-in pulsars from the shared-data layout under ``data_dir``."""
    out = {}
    for name, spec in REAL_DATA.items():
        rel = spec["tim"][0]
        path = pathlib.Path(data_dir) / rel
        if not path.is_file():
            raise JaxtimingError(f"{path}: not found (the public TOAs of {name})")
        tim = read_tim(path)
        if spec["mjd_max"] is not None:
            tim = select_tim(tim, tim.mjd <= spec["mjd_max"])
        dens = epoch_density(tim, "f", bin_days)
        dropped = {g: sum(r[2] for r in rows) for g, rows in dens.items()
                   if sum(r[2] for r in rows) < MIN_GROUP_TOAS}
        out[name] = {"source": rel, "sha256": file_sha256(path), "mjd_max": spec["mjd_max"],
                     "bin_days": bin_days, "groups": {g: r for g, r in dens.items() if g not in dropped},
                     "dropped_groups": dropped}
    return out


def load_epochs() -> dict:
    """The stored densities (see the module notes)."""
    return json.loads(EPOCHS_PATH.read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="derive the built-in schedules' epoch densities")
    ap.add_argument("data_dir", help="the shared data directory (../shared/data)")
    ap.add_argument("-o", "--output", default=str(EPOCHS_PATH))
    a = ap.parse_args(argv)
    pathlib.Path(a.output).write_text(dump(derive(a.data_dir)))
    print(f"wrote {a.output}")
    return 0


def dump(d: dict) -> str:
    """The stored file's text: one line per group."""
    lines = ["{"]
    for i, (name, v) in enumerate(d.items()):
        head = {k: v[k] for k in ("source", "sha256", "mjd_max", "bin_days", "dropped_groups")}
        lines.append(f" {json.dumps(name)}: {{")
        lines += [f"  {json.dumps(k)}: {json.dumps(x)}," for k, x in head.items()]
        lines.append('  "groups": {')
        gs = list(v["groups"].items())
        lines += [f"   {json.dumps(g)}: {json.dumps(r)}{',' if j < len(gs) - 1 else ''}" for j, (g, r) in enumerate(gs)]
        lines.append("  }")
        lines.append(" }" + ("," if i < len(d) - 1 else ""))
    lines.append("}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())


#: Where the real data sets live under a ``--data`` directory (the shared data layout), and the
#: MJD cut that makes J1713+0747 resemble the paper's set.
REAL_DATA = {
    "J0437-4715": {"tim": ("J0437-4715_IPTADR2/tims/J0437-4715_ppta_legacy.tim", "J0437-4715.tim"),
                   "par": ("J0437-4715_IPTADR2/J0437-4715.IPTADR2.par",), "mjd_max": None},
    "J1713+0747": {"tim": ("J1713+0747_PPTA_DR1E/J1713+0747.tim", "J1713+0747.tim"),
                   "par": ("J1713+0747_PPTA_DR1E/J1713+0747.par",), "mjd_max": 54546.81},
}
