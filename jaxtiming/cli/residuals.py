"""``jaxtiming residuals``: one pulsar's pre-fit (and with ``--fit`` post-fit) residuals, weighted
rms and reduced χ², optionally plotted against MJD and orbital phase; with ``--array DIR`` every
pulsar of a release loaded and fitted once, as a table."""

from __future__ import annotations

import json

from jaxtiming.cli.common import ARRAY_DIR_HELP, BUILTIN_HELP, Progress, add_clock, add_par_suffix, count
from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import plot_residuals, residuals_report
from jaxtiming.release import load_release
from jaxtiming.simulate import load_target

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("residuals", help="pre- and post-fit residuals, weighted rms, reduced chi2, plot "
                                         "(one pulsar, or a whole release with --array)")
    p.add_argument("--pulsar", help=BUILTIN_HELP)
    p.add_argument("--par", help="par file (required without --pulsar or --array)")
    p.add_argument("--tim", help="tim file (required without --pulsar or --array)")
    p.add_argument("--array", metavar="DIR",
                   help=f"every par/tim pair of {ARRAY_DIR_HELP}: load, one WLS fit each, print the table")
    p.add_argument("--noise", metavar="DIR",
                   help="with --array: the NANOGrav PSR_noise.txt files (default: the --array directory)")
    add_par_suffix(p)
    p.add_argument("--fit", action="store_true", help="fit the par file's fitted parameters and JUMPs")
    p.add_argument("--iterations", type=count, default=2, help="Gauss–Newton iterations of the fit")
    p.add_argument("--downhill", action="store_true",
                   help="with --fit: halve a step that raises chi2 or leaves the model's domain (PINT's "
                        "DownhillWLSFitter), and say so")
    p.add_argument("--no-noise", action="store_true",
                   help="ignore the par file's T2EFAC/T2EQUAD/TNEF/TNEQ (tim-file errors only)")
    p.add_argument("-o", "--output", help="residual plot (PNG/PDF): against MJD and orbital phase")
    p.add_argument("--json", action="store_true")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def run(a):
    if a.array:
        return _run_array(a)
    if not (a.pulsar or (a.par and a.tim)):
        raise JaxtimingError("give --par and --tim, --pulsar NAME, or --array DIR")
    for opt, v in (("--noise DIR", a.noise), ("--par-suffix", a.par_suffix)):
        if v is not None:
            raise JaxtimingError(f"{opt} applies to --array only")
    if a.downhill and not a.fit:
        raise JaxtimingError("--downhill needs --fit")
    psr, _ = load_target(a.pulsar, a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, noise=not a.no_noise)
    rep = residuals_report(psr, fit=a.fit, iterations=a.iterations, downhill=a.downhill)
    if a.output:
        plot_residuals(psr, rep, a.output)
    if a.json:
        out = {"ntoa": rep["ntoa"], "prefit": {"wrms_us": rep["prefit"]["wrms_us"]}}
        if "postfit" in rep:
            out["postfit"] = {k: rep["postfit"][k] for k in ("wrms_us", "chi2_reduced")}
        if "dm" in rep:
            out["dm"] = {k: v for k, v in rep["dm"].items() if k != "residuals"}
        print(json.dumps(out, indent=2))
        return
    print(f"PSR {psr.name}: {rep['ntoa']} TOAs; pre-fit wrms {rep['prefit']['wrms_us']:.4f} us")
    if "dm" in rep:
        print(f"wideband: {rep['dm']['ndm']} DM measurements; pre-fit DM wrms {rep['dm']['prefit_wrms']:.4g} pc cm^-3")
    if "postfit" in rep:
        pf = rep["postfit"]
        print(f"post-fit wrms {pf['wrms_us']:.4f} us; reduced chi2 {pf['chi2_reduced']:.4f} ({pf['dof']} dof)"
              + (" of both blocks" if "dm" in rep else ""))
        if "dm" in rep:
            print(f"post-fit DM wrms {rep['dm']['postfit_wrms']:.4g} pc cm^-3")
    if a.output:
        print(f"wrote {a.output}")


def _run_array(a):
    if a.pulsar or a.par or a.tim or a.output:
        raise JaxtimingError("--array replaces --par/--tim (and has no plot, -o)")
    prog = Progress("release")
    rows = load_release(a.array, noise_dir=a.noise, ephem=a.ephem, clock_dir=a.clock_dir,
                        par_suffix=a.par_suffix, progress=lambda i, n, name: prog(i, n))
    if a.json:
        print(json.dumps({"pulsars": [r.to_dict() for r in rows]}, indent=1))
        return
    print(f"{'pulsar':12s} {'binary':6s} {'NTOA':>6s} {'pre wrms us':>12s} {'post wrms us':>12s} "
          f"{'chi2r':>7s} {'nfit':>5s} {'s':>5s}  ephemeris / warnings")
    for r in rows:
        print(f"{r.pulsar:12s} {r.binary:6s} {r.ntoa:6d} {r.prefit_wrms_us:12.4f} {r.postfit_wrms_us:12.4f} "
              f"{r.chi2_reduced:7.3f} {r.nfit:5d} {r.seconds:5.1f}  {r.ephem}; {len(r.warnings)} warning(s)")
    for r in rows:
        for w in r.warnings:
            print(f"warning: {r.pulsar}: {w}")
