"""``jaxtiming fit``: the weighted (``--fitter wls``) or generalised (``--fitter gls``, with the
``--noise`` model's covariance) least-squares fit of one pulsar; a table of fitted values (every
digit the fit holds: F0 with its sub-ulp remainder, :meth:`jaxtiming.fit.FitResult.value_text`) and
errors, or with ``--json`` the :meth:`jaxtiming.fit.FitResult.to_dict` layout."""

from __future__ import annotations

import json

from jaxtiming.cli.common import add_clock, add_nmodes, add_noise, add_target, count, fit_list
from jaxtiming.errors import JaxtimingError
from jaxtiming.fit import fit
from jaxtiming.simulate import load_target

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("fit", help="weighted (wls) or generalised (gls) least-squares fit")
    add_target(p)
    p.add_argument("--iterations", type=count, default=1,
                   help="Gauss–Newton iterations (1: linearised fit); for gls the most taken, stopping "
                        "once every step is below 1e-3 of its formal error")
    p.add_argument("--fitter", default="wls", choices=["wls", "gls"],
                   help="wls: white noise only; gls: with the noise model's ECORR, red and DM noise")
    add_noise(p, "noise model of --fitter gls (wls: 'par' only, the par file's white noise)")
    add_nmodes(p)
    p.add_argument("--downhill", action="store_true",
                   help="wls: halve a step that raises chi2 or leaves the model's domain (PINT's DownhillWLSFitter), "
                        "and say so")
    p.add_argument("--json", action="store_true")
    add_clock(p)
    p.set_defaults(func=run)
    return p


def run(a):
    if a.fitter != "gls" and a.noise not in (None, "par"):
        raise JaxtimingError("--noise white|FILE needs --fitter gls (the WLS fit weights by the par file's "
                             "white noise)")
    gls = a.fitter == "gls"
    if gls and a.downhill:
        raise JaxtimingError("--downhill applies to --fitter wls (PINT's DownhillWLSFitter rule)")
    psr, _ = load_target(a.pulsar, a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=fit_list(a.fit))
    res = fit(psr, fitter=a.fitter, noise=(a.noise or "par") if gls else None, nmodes=a.nmodes,
              iterations=a.iterations, **({"downhill": True} if a.downhill else {}))
    if a.json:
        print(json.dumps(res.to_dict(), indent=2))
    elif gls:
        _print_gls(psr, res, a)
    else:
        _print_wls(psr, res)


def _print_wls(psr, res):
    print(f"PSR {psr.name}: {len(psr.toas)} TOAs, {len(res.names)} fitted parameters")
    print(f"{'parameter':10s} {'value':>34s} {'formal error':>14s} {'scaled error':>14s}")
    for k, e, s in zip(res.names, res.formal_error, res.formal_error_scaled):
        print(f"{k:10s} {res.value_text(k):>34s} {e:14.4e} {s:14.4e}")
    print(f"pre-fit wrms {res.prefit_wrms_us:.4f} us; post-fit wrms {res.wrms_us:.4f} us; "
          f"reduced chi2 {res.chi2_reduced:.4f} ({res.dof} dof)")
    _print_dm(psr, res)


def _print_dm(psr, res):
    """A wideband pulsar's DM block (its fit is the joint one: χ² and dof count both blocks)."""
    if res.dm_postfit_residuals is not None:
        wrms = f"post-fit DM wrms {res.dm_wrms:.4g} pc cm^-3; " if res.dm_wrms is not None else ""
        print(f"wideband: {len(psr.toas)} DM measurements fitted jointly with the TOAs; {wrms}"
              "chi2 and dof count both blocks")


def _print_gls(psr, res, a):
    print(f"PSR {psr.name}: {len(psr.toas)} TOAs, {len(res.names)} fitted parameters, GLS (noise: {res.noise})")
    print(f"{'parameter':10s} {'value':>34s} {'formal error':>14s}")
    for k, e in zip(res.names, res.formal_error):
        print(f"{k:10s} {res.value_text(k):>34s} {e:14.4e}")
    print(f"chi2 {res.chi2:.4f} ({res.dof} dof; reduced {res.chi2_reduced:.4f})")
    _print_dm(psr, res)
    if a.iterations > 1:
        print(f"{res.iterations} Gauss–Newton step(s); "
              f"{'converged' if res.converged else 'NOT converged'} (every step < {res.tol_sigma:g} σ)")
