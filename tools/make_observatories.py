#!/usr/bin/env python
"""Generate ``jaxtiming/data/observatories.json`` from tempo2's observatory tables.

Usage::

    python tools/make_observatories.py [TEMPO2_OBSERVATORY_DIR] [-o OUTPUT.json]

The folder (default ``../shared/data/observatory`` next to the repository, or
``$JAXTIMING_SHARED/data/observatory``) holds tempo2's ``observatories.dat``, ``aliases`` and
``oldcodes.dat`` (``T2runtime/observatory/`` of tempo2).  Every lookup word (code, full name,
alias, old one-character code) is resolved once, with tempo2's precedence, by
:func:`jaxtiming.io.observatory.read_tempo2_tables`; the output lists each reachable site with
its ITRF position and the words that resolve to it, plus a ``provenance`` record (input
files with SHA-256, tempo2 snapshot from the folder's README, notes on skipped or odd rows).
The package reads only the JSON, so it works without the tempo2 files at run time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jaxtiming.io.observatory import read_tempo2_tables  # noqa: E402


def _default_dir() -> pathlib.Path:
    shared = os.environ.get("JAXTIMING_SHARED")
    base = pathlib.Path(shared) if shared else ROOT.parent / "shared"
    return base / "data" / "observatory"


def _sha256(path: str) -> str:
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def build(obs_dir: pathlib.Path) -> dict:
    """The JSON document for the tempo2 tables in ``obs_dir``."""
    tables = read_tempo2_tables(str(obs_dir))
    readme = obs_dir / "README.md"
    source_note = ""
    if readme.exists():
        lines = [ln.strip() for ln in readme.read_text(encoding="utf-8").splitlines()]
        source_note = " ".join(ln for ln in lines if ln.startswith(("Source", "3c9", "Licence"))
                               or "snapshot" in ln)
    sites = []
    for s in tables["sites"]:
        rec = {"code": s["code"], "name": s["name"], "kind": s["kind"],
               "itrf_m": s["itrf_m"], "aliases": sorted(s["aliases"])}
        if s.get("shadowed"):
            rec["shadowed"] = s["shadowed"]
        sites.append(rec)
    return {
        "format": "jaxtiming-observatories/1",
        "provenance": {
            "generator": "tools/make_observatories.py",
            "source": "tempo2 observatory tables (T2runtime/observatory/observatories.dat, "
                      "aliases, oldcodes.dat); tempo2 is GPL-3.0",
            "source_detail": source_note,
            "inputs": [{"file": os.path.basename(p), "sha256": _sha256(p)}
                       for p in tables["inputs"]],
            "rules": "lookup is case-insensitive; special sites first, then aliases (first "
                     "line wins, '#' starts a comment), then codes and full names (first row "
                     "wins, observatories.dat before other .dat files); 'aliases' lists every "
                     "word other than the code and name that resolves to the site; 'shadowed' "
                     "names the site's own code or name when that word resolves elsewhere",
            "notes": tables["notes"],
        },
        "sites": sites,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("obs_dir", nargs="?", default=str(_default_dir()))
    ap.add_argument("-o", "--output",
                    default=str(ROOT / "jaxtiming" / "data" / "observatories.json"))
    args = ap.parse_args(argv)
    doc = build(pathlib.Path(args.obs_dir))
    out = pathlib.Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {out}: {len(doc['sites'])} sites, {len(doc['provenance']['notes'])} notes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
