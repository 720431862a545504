"""One loader of a release: every pulsar of a directory with its noise model and the published
values and uncertainties of its par file (``impact``, ``inject --array``, ``residuals --array``).

:func:`load_array` pairs the par/tim files of a directory (:func:`jaxtiming.release.find_pairs`),
refuses unsupported models before any barycentring (:func:`jaxtiming.release.check_release`),
and loads each pulsar with the tim file's raw uncertainties; the release's noise file (NANOGrav
``PSR_noise.txt``: EFAC/EQUAD, ECORR, red noise) becomes its :class:`~jaxtiming.noise.NoiseModel`
(which applies EFAC/EQUAD itself, so they are applied once).  A pulsar without a noise file is
given the par file's noise keys, and says so.  :func:`load_release` fits each member once by WLS
for the release table; :func:`load_release_pulsar` loads one pulsar with its noise file's EFAC/EQUAD
applied to the TOA uncertainties, as PINT's ``ScaleToaError`` does (the PINT comparisons).

Host-side Python/numpy; no JAX transforms apply.
"""

from __future__ import annotations

import os
import pathlib
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from jaxtiming.errors import FitError, JaxtimingError
from jaxtiming.fit import compile_fit, weighted_rms, wls_fit
from jaxtiming.io.tim import read_tim
from jaxtiming.noise import (
    ECORR_DT_S,
    apply_white_noise,
    noise_from_nanograv,
    noise_from_par,
    noise_model_for,
    read_noise_file,
    with_red_modes,
)
from jaxtiming.pulsar import load_pulsar
from jaxtiming.release.files import PulsarFiles, check_release, find_pairs

__all__ = ["ArrayMember", "load_array", "ECLIPTIC_NAMES", "ReleaseRow", "release_row", "load_release",
           "load_release_pulsar"]

#: the par file's ecliptic astrometric parameters and the equatorial ones jaxtiming fits
ECLIPTIC_NAMES = {"ELONG": "RAJ", "ELAT": "DECJ", "PMELONG": "PMRA", "PMELAT": "PMDEC"}


@dataclass(frozen=True)
class ArrayMember:
    """One pulsar of the array: the loaded :class:`~jaxtiming.pulsar.Pulsar`, its noise model,
    the par file as published (``published``: the original :class:`~jaxtiming.io.par.ParFile`,
    ecliptic where the file is), the source files and the warnings met while loading."""

    psr: object
    noise: object
    published: object
    par_path: pathlib.Path
    tim_path: pathlib.Path
    noise_path: pathlib.Path | None
    noise_source: str
    seconds: float
    warnings: tuple = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return self.psr.name

    @property
    def ecliptic(self) -> bool:
        return "ELONG" in self.published.params


def load_array(directory, *, noise_dir=None, ephem=None, clock_dir=None, pulsars=None,
               nmodes: int | None = None, progress=None, par_suffix: str | None = None,
               ecorr_dt_s: float = ECORR_DT_S, red_modes: int | None = None,
               compile_fits: bool = False) -> list[ArrayMember]:
    """Load every pulsar of a release directory for :func:`jaxtiming.impact.predict_array`.

    Parameters
    ----------
    directory : path
        par/tim pairs (:func:`jaxtiming.release.find_pairs`): flat (``PSR_*.par``, ``PSR_*.tim``,
        NANOGrav 9/11-year) or in a release's own layout, ``directory/par/*.par`` +
        ``directory/tim/*.tim`` (NANOGrav 12.5-year ``narrowband/``, ``wideband/``).
    noise_dir : path, optional
        ``PSR_noise.txt`` files; default ``directory`` itself.
    ephem : str or path, optional
        Ephemeris for every pulsar (default each par file's ``EPHEM``; a missing one stops here).
    pulsars : sequence of str, optional
        Only these pulsars (names as the par files give them), in this order; an unknown name is
        an error.
    nmodes : int, optional
        Fourier modes of the red/DM noise (default :data:`jaxtiming.noise.DEFAULT_NMODES`).
    progress : callable(done, total, name), optional
    compile_fits : bool
        Compile each member's fit program (:func:`jaxtiming.fit.compile_fit`: the design
        program of its shared layout, what the WLS fit and ``Pulsar.design_matrix(shared=True)``
        run) in a worker thread while the next member is read and barycentred — XLA compiles
        with the GIL released — and return when all are compiled.
    par_suffix : str, optional
        Of a pulsar with several par files, the one named as its tim file without ``.tim`` plus
        ``par_suffix`` (e.g. ``".gls.t2.par"``); default the one that is not a tempo2 alternate
        (``X.gls.par`` over ``X.gls.t2.par``).  The choice is reported in one
        :class:`~jaxtiming.io.array_spec.ParChoiceWarning`.
    ecorr_dt_s : float
        ECORR epoch width [s] (default enterprise's and PINT's 1 s; :mod:`jaxtiming.noise.ecorr`).
    red_modes : int, optional
        Fourier modes of the red noise alone, over ``nmodes`` and a par file's ``TNRedC``.
    """

    directory = pathlib.Path(directory)
    if not directory.is_dir():
        raise JaxtimingError(f"--array {directory}: not a directory")
    files = find_pairs(directory, noise_dir=directory if noise_dir is None else noise_dir, par_suffix=par_suffix)
    if not files:
        raise JaxtimingError(f"{directory}: no par/tim pairs")
    par_warn = []
    pars = check_release(files, ephem=ephem, warnings_out=par_warn)
    if pulsars is not None:
        by_name = {p.psr: i for i, p in enumerate(pars)}
        unknown = [n for n in pulsars if n not in by_name]
        if unknown:
            raise JaxtimingError(f"{directory}: no pulsar {', '.join(unknown)} (has {', '.join(sorted(by_name))})")
        order = [by_name[n] for n in pulsars]
    else:
        order = list(range(len(files)))
    # the fit programs compile in a worker thread (XLA releases the GIL) while the next member loads
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="jaxtiming-compile") if compile_fits else None
    jobs = []
    try:
        out = []
        for done, i in enumerate(order):
            f = files[i]
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                # the par file as check_release read it (its warnings are in par_warn[i])
                psr = load_pulsar(pars[i], f.tim, ephem=ephem, clock_dir=clock_dir, noise=False)
                kw = {} if nmodes is None else {"nmodes": int(nmodes)}
                if f.noise is not None:
                    spec, source = noise_from_nanograv(f.noise, **kw), str(f.noise.name)
                else:
                    spec, source = noise_from_par(psr.par, **kw), "par file (no noise file)"
                nm = noise_model_for(psr, with_red_modes(spec, red_modes), ecorr_dt_s=ecorr_dt_s)
            msgs = list(dict.fromkeys(par_warn[i] + [str(w.message) for w in caught]))
            if f.noise is None:
                msgs.append(f"{psr.name}: no noise file in {noise_dir or directory}; "
                            "the par file's noise keys are used")
            if not np.all(np.isfinite(nm.sigma_s())) or np.any(nm.sigma_s() <= 0):
                raise JaxtimingError(f"{psr.name}: the noise model gives non-positive or non-finite TOA σ")
            out.append(ArrayMember(psr=psr, noise=nm, published=pars[i], par_path=f.par,
                                   tim_path=f.tim, noise_path=f.noise, noise_source=source,
                                   seconds=time.perf_counter() - t0, warnings=tuple(msgs)))
            if pool is not None:
                jobs.append(pool.submit(_compile_quietly, out[-1]))
            if progress is not None:
                progress(done + 1, len(order), psr.name)
        for job in jobs:
            job.result()
    finally:        # a load that fails does not wait for the queued compilations
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return out


@dataclass
class ReleaseRow:
    """One pulsar's line of the release table (wrms in µs)."""

    pulsar: str
    binary: str
    ntoa: int
    prefit_wrms_us: float
    postfit_wrms_us: float
    chi2_reduced: float
    dof: int
    nfit: int
    ephem: str
    noise: str
    seconds: float
    warnings: list = field(default_factory=list)
    #: the fit's one-line :class:`~jaxtiming.errors.FitError` where it stopped (post-fit values NaN)
    fit_error: str | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def load_release_pulsar(files: PulsarFiles, *, par=None, ephem=None, clock_dir=None):
    """Load one pulsar of a release with its noise file's EFAC/EQUAD applied to the TOA
    uncertainties (when it has one): a Pulsar, weighted as PINT's ``ScaleToaError`` weights it."""

    tim = read_tim(os.fspath(files.tim))
    noise = None
    if files.noise is not None:
        noise = read_noise_file(files.noise)
        tim, _ = apply_white_noise(tim, noise, source=str(files.noise))
    psr = load_pulsar(par if par is not None else files.par, tim, ephem=ephem, clock_dir=clock_dir)
    return psr


def release_row(member: ArrayMember, *, fit: bool = True) -> ReleaseRow:
    """One pulsar's table row: the member's pulsar weighted by its noise model's white σ
    (EFAC/EQUAD of the release's noise file, else of the par file) and, with ``fit``, one
    linearised WLS fit of the par file's fitted parameters."""
    t0 = time.perf_counter()
    sigma_us = np.asarray(member.noise.sigma_s(), dtype=np.float64) * 1e6
    psr = replace(member.psr, toas=replace(member.psr.toas, error_us=sigma_us))
    fit_error = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = wls_fit(psr, iterations=1) if fit else None
        except FitError as e:         # this pulsar's row says so; the release goes on
            res, fit_error = None, str(e)
    msgs = list(dict.fromkeys(list(member.warnings) + [str(w.message) for w in caught]))
    if fit_error is not None:
        msgs.append(f"fit failed: {fit_error}")
    sigma = sigma_us * 1e-6
    pre = res.prefit_wrms_us if res else weighted_rms(psr.residuals(), sigma) * 1e6
    # post-fit: the model re-evaluated at the fitted values (what PINT and Tempo2 report;
    # equal to the linearised r − MΔp unless the step is nonlinear, e.g. DDK's KIN)
    post = weighted_rms(res.refit_residuals_s, sigma) * 1e6 if res else float("nan")
    return ReleaseRow(
        pulsar=psr.name, binary=psr.par.binary or "none", ntoa=len(psr.toas), prefit_wrms_us=pre,
        postfit_wrms_us=post, chi2_reduced=res.chi2_reduced if res else float("nan"),
        dof=res.dof if res else 0, nfit=len(res.names) if res else 0,
        ephem=psr.ephemeris_label,
        noise=member.noise_path.name if member.noise_path else member.noise_source,
        seconds=member.seconds + time.perf_counter() - t0, warnings=msgs, fit_error=fit_error)


def load_release(directory, *, noise_dir=None, ephem=None, clock_dir=None, fit: bool = True,
                 progress=None, par_suffix: str | None = None) -> list[ReleaseRow]:
    """Load every pulsar of ``directory`` (:func:`load_array`) and fit each once by WLS
    (:func:`release_row`): the rows of ``jaxtiming residuals --array``.

    Parameters
    ----------
    directory : path
        The par/tim pairs, flat or ``directory/par/`` + ``directory/tim/`` (:func:`load_array`).
    noise_dir : path, optional
        NANOGrav ``PSR_noise.txt`` files (default the release directory itself, as for
        :func:`load_array`); a pulsar without one is weighted by its par file's noise keys.
    ephem : str or path, optional
        Ephemeris for every pulsar (an installed ``DEnnn`` or an SPK kernel path); default each
        par file's EPHEM (a missing one stops the release in :func:`check_release`).  A
        substitution is recorded in each row's ``ephem`` and warnings.
    clock_dir : path, optional
        tempo2 clock files (default ``$JAXTIMING_CLOCK_DIR``).
    fit : bool
        One linearised WLS fit of the par file's fitted parameters (else pre-fit only).  A fit
        that stops with a :class:`~jaxtiming.errors.FitError` (it leaves the model's domain,
        a singular solve, ...) leaves that row's post-fit values NaN, its ``fit_error`` and a
        ``fit failed: ...`` warning; the other pulsars are fitted as usual.
    progress : callable(done, total, name), optional
    par_suffix : str, optional
        Which of a pulsar's several par files (:func:`load_array`).
    """
    # with a fit, each pulsar's fit program compiles in a worker thread while the next one loads
    members = load_array(directory, noise_dir=noise_dir, ephem=ephem, clock_dir=clock_dir, progress=progress,
                         par_suffix=par_suffix, compile_fits=fit)
    return [release_row(m, fit=fit) for m in members]


def _compile_quietly(member: ArrayMember) -> None:
    """:func:`~jaxtiming.fit.compile_fit` for a member, ahead of its fit.  Only a cache warm-up:
    whatever goes wrong here (a model not finite at the par values, ...) the fit itself meets
    again and reports, so it is not raised from the worker."""
    try:
        compile_fit(member.psr)
    except Exception:      # noqa: BLE001 — the fit re-raises it with its context
        pass
