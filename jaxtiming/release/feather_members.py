"""A Feather release (NANOGrav 15-year, EPTA DR2 as discovery loads them) as members of the impact
prediction (:func:`jaxtiming.impact.predict.predict_pulsar`).

A :class:`FeatherMember` offers what the prediction needs without a par file or a jaxtiming
:class:`~jaxtiming.pulsar.Pulsar`: ``design()`` the file's own design matrix ``Mmat`` (the model
the release fitted), ``names`` the column labels of :func:`jaxtiming.release.feather_columns.
label_columns` (``col_<i>`` where no candidate matched), ``noise`` the noise model of the file's
noise dictionary (:func:`jaxtiming.noise.feather.feather_noise_model`), ``t_mjd`` the TDB times
``toas`` [MJD], ``direction`` the unit vector ``pos``.  The files carry no parameter values and
no uncertainties: ``published_value`` is NaN, and the published uncertainty of each parameter is
taken to be the GLS formal error of the file's own model (design matrix and noise dictionary).

Host-side numpy.
"""

from __future__ import annotations

import os
import pathlib
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from jaxtiming.errors import JaxtimingError
from jaxtiming.io.feather import FeatherPulsar, read_feather
from jaxtiming.noise.ecorr import ECORR_DT_S
from jaxtiming.noise.feather import feather_noise_model
from jaxtiming.release.feather_columns import label_columns

__all__ = ["FeatherMember", "feather_member", "load_feather", "feather_files"]


@dataclass(frozen=True, eq=False)
class FeatherMember:
    """One pulsar of a Feather release for the impact prediction (module notes)."""

    fp: FeatherPulsar
    noise: object
    labels: tuple
    noise_source: str
    seconds: float = 0.0
    warnings: tuple = field(default_factory=tuple)

    #: no par file: the prediction's frame transform and published values do not apply
    ecliptic = False
    feather = True

    @property
    def name(self) -> str:
        return self.fp.name

    @property
    def names(self) -> tuple:
        return tuple(lab.label for lab in self.labels)

    @property
    def columns(self) -> dict:
        """{label: its column index in the file}."""
        return {lab.label: lab.index for lab in self.labels}

    @property
    def units(self) -> tuple:
        return tuple("file" for _ in self.labels)

    @property
    def t_mjd(self) -> np.ndarray:
        return np.asarray(self.fp.toas_s, dtype=np.float64) / 86400.0

    @property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.fp.pos, dtype=np.float64)
        return d / np.linalg.norm(d)

    @property
    def ntoa(self) -> int:
        return self.fp.ntoa

    @property
    def distance_kpc(self) -> float | None:
        """The file's ``pdist[0]`` [kpc] (discovery's pulsar-term distance), ``None`` if absent or ≤ 0."""
        pd = self.fp.pdist
        d = float(pd[0]) if isinstance(pd, (list, tuple)) and pd else None
        return d if d is not None and d > 0 else None

    def design(self) -> np.ndarray:
        return np.asarray(self.fp.Mmat, dtype=np.float64)

    def published_arrays(self, names) -> tuple:
        """(values, errors): NaN — the files carry neither (module notes)."""
        return np.full(len(names), np.nan), np.full(len(names), np.nan)


def feather_member(path_or_fp, *, ecorr_dt_s: float = ECORR_DT_S, red_modes: int | None = None) -> FeatherMember:
    """Read one file (or take a :class:`FeatherPulsar`), label its columns and build its noise
    model: ECORR epochs ``ecorr_dt_s`` wide [s] (default enterprise's 1 s), ``red_modes`` Fourier
    modes of the red noise (default the dictionary's ``PSR_red_components``, else 30;
    :func:`jaxtiming.noise.feather.noise_from_feather`)."""
    t0 = time.perf_counter()
    fp = path_or_fp if isinstance(path_or_fp, FeatherPulsar) else read_feather(path_or_fp)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        nm = feather_noise_model(fp, ecorr_dt_s=ecorr_dt_s, red_modes=red_modes)
    labels = tuple(label_columns(fp))
    return FeatherMember(fp=fp, noise=nm, labels=labels, noise_source=f"{fp.path or fp.name}: noisedict",
                         seconds=time.perf_counter() - t0, warnings=tuple(str(w.message) for w in caught))


def feather_files(source) -> list[pathlib.Path]:
    """The ``*.feather`` files of a directory, or the files (and directories) of a list, sorted."""
    items = [source] if isinstance(source, (str, os.PathLike)) else list(source)
    out = []
    for it in items:
        p = pathlib.Path(it)
        if p.is_dir():
            out += sorted(p.glob("*.feather"))
        elif p.is_file():
            out.append(p)
        else:
            raise JaxtimingError(f"{p}: no such Feather file or directory")
    if not out:
        raise JaxtimingError(f"no *.feather files in {', '.join(map(str, items))}")
    return out


def load_feather(source, *, pulsars=None, progress=None, ecorr_dt_s: float = ECORR_DT_S,
                 red_modes: int | None = None) -> list[FeatherMember]:
    """Every Feather file of ``source`` (a directory, a file, or a list of them) as members;
    ``pulsars`` a subset by name (in that order; an unknown name is an error); ``ecorr_dt_s``,
    ``red_modes``: as :func:`feather_member`."""
    files = feather_files(source)
    members = []
    for i, f in enumerate(files):
        members.append(feather_member(f, ecorr_dt_s=ecorr_dt_s, red_modes=red_modes))
        if progress is not None:
            progress(i + 1, len(files), members[-1].name)
    if pulsars is not None:
        by = {m.name: m for m in members}
        bad = [p for p in pulsars if p not in by]
        if bad:
            raise JaxtimingError(f"no Feather file for {', '.join(bad)} (have {', '.join(sorted(by))})")
        members = [by[p] for p in pulsars]
    return members
