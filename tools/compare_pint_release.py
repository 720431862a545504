"""Per-pulsar table: jaxtiming against PINT 1.1.8 on the NANOGrav 9-year release (+ J1713 excerpt).

Usage::

    PYTHONPATH=. .venv/bin/python tools/compare_pint_release.py OUT.json [--only PSR ...]

Reads PINT's stored outputs (``tests/data/pint_release/``, made by
``make_pint_release_reference.py``), loads each data set with jaxtiming (DE421, the shared clock
files, the release's EFAC/EQUAD) and prints, per pulsar: binary model, NTOA, rms and max of the
pre-fit residual difference (mean removed) [ns], post-fit WLS wrms of both codes [µs] (the model
re-evaluated after one linearised step, as PINT's ``fit_toas(maxiter=1)`` reports it), and a
structure diagnosis of the difference: the fraction of its variance explained by (a) one constant
per ``-f`` backend, (b) a ν⁻² (dispersion-like) term, (c) the first orbital harmonic
(sin/cos of the orbital phase, binaries), next to a known cause where one was found.  Writes the
rows as JSON to ``OUT.json``.  Pulsars whose model cannot be built are listed with the error.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
import warnings

import numpy as np

from jaxtiming.fit import wls_fit

ROOT = pathlib.Path(__file__).resolve().parents[1]
REF = ROOT / "tests" / "data" / "pint_release"

#: Causes of differences that had structure, and what fixed them (keyed by pulsar).  The
#: "structure" column shows what is left: the fraction of the difference's variance explained by
#: backend offsets, a ν⁻² term and orbital harmonics (all ~0 since the fixes).
CAUSES: dict = {
    "B1855+09": "was 5.3 ns rms / 19 ns max: the binary was evaluated at t minus the FD and JUMP delays "
                "(PINT: FD after the binary, JUMP a phase); fixed in model/timing.py",
    "J1640+2224": "was 91 ns rms / 147 ns max (mostly the JUMPs in the binary's time); fixed with the delay order",
    "J1903+0327": "was 2.7 ns rms / 8.0 ns max (FD and JUMP in the binary's time); fixed with the delay order",
    "J2145-0750": "was 21 ns rms / 43 ns max (mostly the JUMPs); fixed with the delay order",
    "J1713+0747": "was 489 ns rms / 836 ns max: ecliptic DDK KOM turned by +psi where -psi is right "
                  "(DT92 KOM = 90 deg - position angle); fixed in pulsar.ecliptic_to_equatorial. Post-fit "
                  "wrms 1.6% above PINT's: PINT's analytic DDK PX/PMRA/PMDEC columns omit the Kopeikin terms, "
                  "so its WLS step differs",
    "J1741+1351": "PINT's own WLS step fails (it takes SINI above 1): no post-fit reference",
}


def explained(d, X):
    """Fraction of the variance of ``d`` explained by least squares on columns ``X`` (+ constant)."""
    A = np.column_stack([np.ones(len(d)), X])
    c, *_ = np.linalg.lstsq(A, d, rcond=None)
    r = d - A @ c
    v = np.var(d)
    return float(1 - np.var(r) / v) if v > 0 else 0.0


def structure(psr, d):
    be = np.array([f.get("f", "") for f in psr.tim.flags])
    u = np.unique(be)
    out = {"backend": explained(d, np.column_stack([(be == b).astype(float) for b in u[1:]])) if len(u) > 1 else 0.0,
           "nu^-2": explained(d, (1400.0 / psr.toas.freq_mhz) ** 2)}
    p = psr.params
    if "PB" in p:
        t = psr.toas.tdb_mjd
        t0 = p.get("T0", p.get("TASC", t[0]))
        ph = 2 * np.pi * ((t - t0) / p["PB"] % 1.0)
        out["orbital"] = explained(d, np.column_stack([np.sin(ph), np.cos(ph)]))
    return out


def compare(name, files, clock_dir):
    from jaxtiming.fit import weighted_rms
    from jaxtiming.release import check_release, load_release_pulsar

    ref = np.load(REF / f"{name}.npz")
    row = {"pulsar": name, "binary": str(ref["binary"]), "ntoa": int(len(ref["mjd"])),
           "pint_postfit_wrms_us": float(ref["postfit_wrms_us"])}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            [par] = check_release([files], ephem="DE421")
            psr = load_release_pulsar(files, par=par, ephem="DE421", clock_dir=clock_dir)
    except ValueError as e:
        row["error"] = str(e).splitlines()[0]
        return row
    d = psr.residuals() - ref["resid_s"]
    d = d - np.median(d)
    k = np.round(d * psr.params["F0"])
    d = d - k / psr.params["F0"]
    d = d - d.mean()
    res = wls_fit(psr, iterations=1)
    post = weighted_rms(psr.residuals({**psr.params, **res.values}), psr.toas.error_us * 1e-6) * 1e6
    row.update(rms_ns=float(np.sqrt(np.mean(d**2)) * 1e9), max_ns=float(np.max(np.abs(d)) * 1e9),
               folded=int(np.count_nonzero(k)), postfit_wrms_us=float(post), linear_postfit_wrms_us=float(res.wrms_us),
               wrms_rel=float(post / row["pint_postfit_wrms_us"] - 1),
               structure=structure(psr, d), cause=CAUSES.get(name, ""),
               seconds=time.perf_counter() - t0)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output", help="JSON file for the table")
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--only", nargs="*")
    a = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxtiming.release import PulsarFiles, find_pairs

    data = pathlib.Path(a.data)
    ng = data / "NANOGrav_9yv1"
    sets = {f.stem.split("_")[0]: f for f in find_pairs(ng, noise_dir=ng)}
    s = "J1713+0747_NANOGrav_11yv0_short"
    d = data / s
    sets["J1713+0747"] = PulsarFiles(stem=s, par=d / f"{s}.gls.par", tim=d / f"{s}.tim")
    rows = []
    hdr = (f"{'pulsar':11s} {'binary':6s} {'NTOA':>6s} {'rms ns':>7s} {'max ns':>7s} {'wrms us':>9s} "
           f"{'PINT us':>9s} {'rel':>9s}  structure / cause")
    print(hdr)
    for name in sorted(sets):
        if a.only and name not in a.only:
            continue
        r = compare(name, sets[name], data / "clock")
        rows.append(r)
        if "error" in r:
            print(f"{name:11s} {r['binary']:6s} {r['ntoa']:6d}   not run: {r['error'][:90]}", flush=True)
            continue
        st = ", ".join(f"{k} {v:.2f}" for k, v in r["structure"].items())
        print(f"{name:11s} {r['binary']:6s} {r['ntoa']:6d} {r['rms_ns']:7.3f} {r['max_ns']:7.3f} "
              f"{r['postfit_wrms_us']:9.5f} {r['pint_postfit_wrms_us']:9.5f} {r['wrms_rel']:+9.1e}  {st}"
              f"{'; ' + r['cause'] if r['cause'] else ''}", flush=True)
    pathlib.Path(a.output).write_text(json.dumps({"rows": rows, "python": sys.version.split()[0]}, indent=1) + "\n")


if __name__ == "__main__":
    main()
