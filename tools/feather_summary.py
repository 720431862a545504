"""Summary of Feather pulsar files: pulsars, TOAs, design-matrix columns and noise terms mapped
and warned (jaxtiming.io.feather, jaxtiming.noise.feather).

    python tools/feather_summary.py [DIR_OR_FILE ...]     (default: $JAXTIMING_SHARED/data/*_feather)
"""

from __future__ import annotations

import glob
import os
import re
import sys
import warnings

from jaxtiming.io.feather import read_feather
from jaxtiming.noise.feather import feather_noise_model, noise_from_feather


def summary_row(path) -> dict:
    """One file: name, TOAs, Mmat columns, backends, noise keys, white/ECORR terms, GP blocks
    (name:modes), ECORR epochs and the keys warned as not modelled."""
    fp = read_feather(path)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        spec = noise_from_feather(fp)
    warned = [str(x.message) for x in w]
    nm = feather_noise_model(fp, spec)
    gps = [f"{b}:{(stop - start) // 2}" for b, start, stop in nm.blocks]
    kinds = [t.kind for t in spec.white]
    return {"file": os.path.basename(path), "name": fp.name, "ntoa": fp.ntoa, "ncol": fp.Mmat.shape[1],
            "backends": len(set(fp.backend_flags.tolist())), "keys": len(fp.noisedict or {}),
            "efac": kinds.count("T2EFAC"), "equad": kinds.count("T2EQUAD") + kinds.count("TNEQ"),
            "ecorr": kinds.count("ECORR"), "epochs": len(nm.ecorr_s), "gp": " ".join(gps) or "-",
            "warned": sum(int(re.search(r": (\d+) noise key\(s\)", m).group(1)) for m in warned)}


def table(rows) -> str:
    head = f"{'pulsar':<12} {'TOAs':>6} {'Mmat':>5} {'BE':>3} {'keys':>4} {'efac':>4} {'equad':>5} " \
           f"{'ecorr':>5} {'epochs':>6} {'warned':>6}  GPs (modes)"
    lines = [head]
    for r in rows:
        lines.append(f"{r['name']:<12} {r['ntoa']:>6} {r['ncol']:>5} {r['backends']:>3} {r['keys']:>4} "
                     f"{r['efac']:>4} {r['equad']:>5} {r['ecorr']:>5} {r['epochs']:>6} {r['warned']:>6}  {r['gp']}")
    tot = {k: sum(r[k] for r in rows) for k in ("ntoa", "ncol", "keys", "efac", "equad", "ecorr", "epochs", "warned")}
    lines.append(f"{len(rows):>3} pulsars {tot['ntoa']:>6} TOAs, {tot['ncol']} Mmat columns, {tot['keys']} noise keys: "
                 f"{tot['efac']} efac, {tot['equad']} equad, {tot['ecorr']} ecorr ({tot['epochs']} epochs), "
                 f"{sum(r['gp'] != '-' for r in rows)} with GPs, {tot['warned']} key(s) warned as not modelled")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args:
        shared = os.environ.get("JAXTIMING_SHARED", "/work/shared")
        args = sorted(glob.glob(os.path.join(shared, "data", "*_feather")))
    for a in args:
        files = sorted(glob.glob(os.path.join(a, "*.feather"))) if os.path.isdir(a) else [a]
        print(f"\n{a}")
        print(table([summary_row(f) for f in files]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
