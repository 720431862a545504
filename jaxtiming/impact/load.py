"""A real array for the impact report: every pulsar of a release with its noise model and the
published values and uncertainties of its par file.

:func:`load_array` pairs the par/tim files of a directory (:func:`jaxtiming.release.find_pairs`),
refuses unsupported models before any barycentring (:func:`jaxtiming.release.check_release`),
and loads each pulsar with the tim file's raw uncertainties; the release's noise file (NANOGrav
``PSR_noise.txt``: EFAC/EQUAD, ECORR, red noise) becomes its :class:`~jaxtiming.noise.NoiseModel`
(which applies EFAC/EQUAD itself, so they are applied once).  A pulsar without a noise file is
given the par file's noise keys, and says so.

Host-side Python/numpy; no JAX transforms apply.
"""

from __future__ import annotations

import os
import pathlib
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from jaxtiming.errors import JaxtimingError

__all__ = ["ArrayMember", "load_array", "ECLIPTIC_NAMES"]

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
               nmodes: int | None = None, progress=None) -> list[ArrayMember]:
    """Load every pulsar of a release directory for :func:`jaxtiming.impact.predict_array`.

    Parameters
    ----------
    directory : path
        par/tim pairs (the NANOGrav layout: ``PSR_*.par``, ``PSR_*.tim``).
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
    """
    from jaxtiming.io.par import read_par
    from jaxtiming.noise import noise_from_nanograv, noise_from_par, noise_model_for
    from jaxtiming.pulsar import load_pulsar
    from jaxtiming.release import check_release, find_pairs

    directory = pathlib.Path(directory)
    if not directory.is_dir():
        raise JaxtimingError(f"--array {directory}: not a directory")
    files = find_pairs(directory, noise_dir=directory if noise_dir is None else noise_dir)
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
    out = []
    for done, i in enumerate(order):
        f = files[i]
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            psr = load_pulsar(f.par, f.tim, ephem=ephem, clock_dir=clock_dir, noise=False)
            kw = {} if nmodes is None else {"nmodes": int(nmodes)}
            if f.noise is not None:
                spec, source = noise_from_nanograv(f.noise, **kw), str(f.noise.name)
            else:
                spec, source = noise_from_par(psr.par, **kw), "par file (no noise file)"
            nm = noise_model_for(psr, spec)
        msgs = list(dict.fromkeys(par_warn[i] + [str(w.message) for w in caught]))
        if f.noise is None:
            msgs.append(f"{psr.name}: no noise file in {noise_dir or directory}; the par file's noise keys are used")
        if not np.all(np.isfinite(nm.sigma_s())) or np.any(nm.sigma_s() <= 0):
            raise JaxtimingError(f"{psr.name}: the noise model gives non-positive or non-finite TOA σ")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")    # already collected above
            published = read_par(os.fspath(f.par))
        out.append(ArrayMember(psr=psr, noise=nm, published=published, par_path=f.par,
                               tim_path=f.tim, noise_path=f.noise, noise_source=source,
                               seconds=time.perf_counter() - t0, warnings=tuple(msgs)))
        if progress is not None:
            progress(done + 1, len(order), psr.name)
    return out
