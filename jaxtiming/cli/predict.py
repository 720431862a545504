"""``jaxtiming predict``: the exact (Gaussian, no Monte Carlo) GWB-induced spread and error ratio
of every fitted parameter of one pulsar, at each amplitude.  White noise at the TOA uncertainties
and a WLS fit take the fast path (:func:`jaxtiming.predict.predict_from_pulsar`); a noise model
with any term, or ``--fitter gls``, the general one (:func:`jaxtiming.predict.predict_fit`)."""

from __future__ import annotations

import json
import math

import numpy as np

from jaxtiming.cli.common import add_clock, add_noise, add_spectrum, add_target, band, fit_list
from jaxtiming.errors import JaxtimingError
from jaxtiming.gwb.spectra import as_spectrum, powerlaw_gamma
from jaxtiming.montecarlo import DEFAULT_AMPLITUDES, amplitude_grid
from jaxtiming.noise import noise_model_for, resolve_noise
from jaxtiming.predict import predict_fit_from_pulsar, predict_from_pulsar
from jaxtiming.simulate import load_target

__all__ = ["add_parser", "run"]


def add_parser(sub):
    p = sub.add_parser("predict", help="exact Gaussian prediction of the GWB-induced errors (no Monte Carlo)")
    add_target(p)
    add_spectrum(p, None)
    p.add_argument("--no-white", action="store_true", help="ratio = gwb_std/formal (no white noise)")
    p.add_argument("--log10-A", dest="log10_A", type=float, default=None,
                   help="one amplitude, log10 of h_c at 1/yr (instead of --amplitudes)")
    p.add_argument("--gamma", type=float, default=None,
                   help="PSD index of the power law P = A^2/(12 pi^2) f_yr^(gamma-3) f^-gamma "
                        "(enterprise's powerlaw; gamma = 3 - 2 alpha, 13/3 for alpha = -2/3)")
    p.add_argument("--fitter", choices=("wls", "gls"), default="wls",
                   help="the fit whose errors are predicted (gls: with the noise model's covariance)")
    add_noise(p, "noise model of the truth and of the GLS fit")
    p.add_argument("--gls-gwb", action="store_true", help="the GLS covariance includes the background itself")
    p.add_argument("--json", action="store_true")
    add_clock(p)
    p.set_defaults(func=run)
    p.epilog = ("spectra: powerlaw[:ALPHA], red:GAMMA, ng15 (A = 2.4e-15, gamma = 13/3; Agazie et al. 2023), "
                "broken:MODEL")
    return p


def _spectrum_and_amplitudes(a):
    """(Spectrum, amplitudes): --gamma replaces the spectrum by the enterprise power law of that
    PSD index; --log10-A gives one amplitude; else --amplitudes, else the preset's own amplitude
    (``ng15``), else :data:`~jaxtiming.montecarlo.DEFAULT_AMPLITUDES`."""
    if a.gamma is not None:
        if a.spectrum != "powerlaw":
            raise JaxtimingError(f"--gamma {a.gamma} and --spectrum {a.spectrum}: give one of them")
        spec = powerlaw_gamma(a.gamma)
    else:
        spec = as_spectrum(a.spectrum)
    if a.log10_A is not None:
        if a.amplitudes is not None:
            raise JaxtimingError("--log10-A and --amplitudes: give one of them")
        if not math.isfinite(a.log10_A):
            raise JaxtimingError(f"--log10-A {a.log10_A}: must be finite")
        return spec, (10.0 ** a.log10_A,)
    if a.amplitudes is not None:
        return spec, amplitude_grid(a.amplitudes)
    return spec, (spec.amplitude,) if spec.amplitude is not None else amplitude_grid(DEFAULT_AMPLITUDES)


def run(a):
    if a.gls_gwb and a.fitter != "gls":
        raise JaxtimingError("--gls-gwb needs --fitter gls")
    spec, amps = _spectrum_and_amplitudes(a)
    psr, _ = load_target(a.pulsar, a.par, a.tim, clock_dir=a.clock_dir, ephem=a.ephem, fit=fit_list(a.fit))
    noise = resolve_noise(a.noise, psr, gw=False, option="--noise")
    if a.fitter == "wls" and not (noise.white or noise.red or noise.dm or noise.gw) and not psr.is_wideband:
        return _white(a, psr, spec, amps)       # a wideband fit is the joint one: the general path below
    if a.no_white:
        raise JaxtimingError("--no-white applies to the white-noise WLS prediction only (--fitter wls, no noise "
                             "terms: --noise white or a par file without noise keys)")
    nm = noise_model_for(psr, noise)
    preds = predict_fit_from_pulsar(psr, amps, nm, spectrum=spec, band=band(a.band), pulsar_term=not a.no_pulsar_term,
                                    fitter=a.fitter, gls_gwb=a.gls_gwb)
    names = list(psr.fit_names)
    if a.json:
        print(json.dumps({"amplitudes": list(amps), "spectrum": spec.name, "provenance": spec.provenance,
                          "fitter": a.fitter, "gls_gwb": bool(a.gls_gwb), "noise": list(nm.components()),
                          "parameters": {k: {"formal_error": [float(p.formal_error[i]) for p in preds],
                                             "std": [float(p.std[i]) for p in preds],
                                             "ratio": [float(p.ratio[i]) for p in preds]}
                                         for i, k in enumerate(names)}}, indent=1))
        return
    print(f"PSR {psr.name}: {a.fitter.upper()}{' + GWB covariance' if a.gls_gwb else ''} fit, true covariance "
          f"= noise ({', '.join(nm.components())}) + {spec.name} background; error ratio")
    print(f"{'parameter':10s} {'formal error':>13s} " + " ".join(f"{A:>10.3g}" for A in amps[:6]))
    for i, k in enumerate(names):
        print(f"{k:10s} {preds[0].formal_error[i]:13.4e} " + " ".join(f"{p.ratio[i]:10.3g}" for p in preds[:6]))


def _white(a, psr, spec, amps):
    """The white-noise WLS prediction (``--no-white``: the background alone)."""
    pr = {k: np.asarray(v) for k, v in predict_from_pulsar(
        psr, np.asarray(amps), spectrum=spec, band=band(a.band), pulsar_term=not a.no_pulsar_term,
        white=not a.no_white).items()}
    names = list(psr.fit_names)
    if a.json:
        print(json.dumps({"amplitudes": list(amps), "spectrum": spec.name, "parameters": {
            k: {"formal_error": float(pr["formal_error"][i]), "gwb_std": pr["gwb_std"][:, i].tolist(),
                "ratio": pr["ratio"][:, i].tolist()} for i, k in enumerate(names)},
            "chi2_reduced": pr["chi2_reduced"].tolist()}, indent=1))
        return
    print(f"PSR {psr.name}: predicted error ratio ({'with' if not a.no_white else 'without'} white noise)")
    print(f"{'parameter':10s} {'formal error':>13s} " + " ".join(f"{A:>10.3g}" for A in amps[:6]))
    for i, k in enumerate(names):
        print(f"{k:10s} {pr['formal_error'][i]:13.4e} " + " ".join(f"{r:10.3g}" for r in pr["ratio"][:6, i]))
    print("expected reduced chi2: " + " ".join(f"{c:.3g}" for c in pr["chi2_reduced"][:6]))
