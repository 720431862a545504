"""A data release: one loader of a release directory and its noise, and the writer of simulated ones.

* :func:`find_pairs` / :func:`check_release` — the par/tim pairs of a directory (flat, or the
  release's own ``par/`` + ``tim/``; of several par files of a pulsar the tempo-format one, or
  ``par_suffix``'s, the choice reported), every model checked before any TOA is barycentred (one
  error listing every pulsar);
* :func:`load_array` → :class:`ArrayMember` — every pulsar loaded with its noise model (the
  release's ``PSR_noise.txt``, else the par file's keys) and its published par file: what
  ``impact`` and ``inject --array`` use;
* :func:`load_release` → :class:`ReleaseRow` — the same pulsars fitted once by WLS, one table row
  each (``residuals --array``);
* :func:`inject_release` / :class:`InjectArrayConfig` — a simulated release (one shared
  background per realisation plus each pulsar's release noise) of a par/tim or a Feather release,
  written as par + tim files or Feather files (:mod:`jaxtiming.release.feather_out`);
* :mod:`~jaxtiming.release.feather_members`, :mod:`~jaxtiming.release.feather_columns` (with
  :mod:`~jaxtiming.release.feather_orbit`): a Feather release's members and its design-matrix
  columns' names.

Modules: ``files`` → ``load`` → ``inject``; ``feather_orbit`` → ``feather_columns`` →
``feather_members`` → ``inject``; ``feather_out`` → ``inject``.
"""

from jaxtiming.release.files import PulsarFiles, check_release, find_pairs
from jaxtiming.release.inject import FORMATS, InjectArrayConfig, inject_release, noise_key
from jaxtiming.release.load import (
    ECLIPTIC_NAMES,
    ArrayMember,
    ReleaseRow,
    load_array,
    load_release,
    load_release_pulsar,
    release_row,
)

__all__ = ["PulsarFiles", "find_pairs", "check_release", "ArrayMember", "load_array", "ECLIPTIC_NAMES",
           "ReleaseRow", "release_row", "load_release", "load_release_pulsar", "InjectArrayConfig", "inject_release",
           "noise_key", "FORMATS"]
