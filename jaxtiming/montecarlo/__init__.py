"""The Monte-Carlo grid: inject GW backgrounds into one pulsar or an array and refit, batched.

Public API (everything else here is private to the package):

* :func:`sweep` and :class:`SweepConfig` — one pulsar, amplitudes × realisations;
* :func:`sweep_array` — an array with one shared (Hellings–Downs correlated) background, and
  :func:`inject_array_residuals` — that background as residuals at every pulsar's TOAs;
* :func:`inject_residuals` — the backgrounds a sweep injects, as residuals at the TOAs (one
  random-number convention: equal seeds, equal backgrounds), and :func:`shifted_tim`;
* :func:`gaussian_monte_carlo` — Gaussian noise and background drawn at the TOAs and fitted by
  fixed factors (the check of :func:`jaxtiming.predict.predict_fit`), :func:`mc_ratio_error`;
* :func:`run_sweep` — a checkpointed sweep written to a NetCDF results file (one pulsar or an
  array), with :func:`sweep_output` (the output checked and locked) and :func:`sweep_noise_model`;
* :func:`amplitude_grid` (:data:`DEFAULT_AMPLITUDES` the default grid), :func:`default_workers`,
  :func:`auto_chunk`, :func:`parse_dask`;
  :class:`ArrayPartStore` (an array sweep's checkpoint parts); :data:`RNG_BLOCK` (realisations per
  random-number block: a constant of the algorithm).

Layout (private modules, imports run downwards): ``_inject`` → ``_sweep`` (config, RNG blocks, task runner,
process pool) → ``_kernel`` (per-pulsar compiled kernels: fast and direct paths) and
``_nonlinear`` (iterated fits, phase wrap); ``_array`` (array kernels and runner) →
``_array_fast`` (the array's exact fast path) and ``_dask`` (Dask executor); ``run`` (public: the
checkpointed, written run) on top.

The package is called ``montecarlo`` rather than ``sweep`` so that ``jaxtiming.sweep`` is simply the
function.
"""

from jaxtiming.montecarlo._array import (
    DEFAULT_DISTANCE_KPC,
    ArrayPartStore,
    build_array_kernel,
    inject_array_residuals,
    pulsar_term_distance_kpc,
    sweep_array,
)
from jaxtiming.montecarlo._checkpoint import PartStore, TaskLedger
from jaxtiming.montecarlo._dask import parse_dask
from jaxtiming.montecarlo._inject import config_json, inject_residuals, shifted_tim
from jaxtiming.montecarlo._sweep import (
    DEFAULT_AMPLITUDES,
    RNG_BLOCK,
    SweepConfig,
    amplitude_grid,
    auto_chunk,
    default_workers,
    sweep,
)
from jaxtiming.montecarlo.gaussian import gaussian_monte_carlo, mc_ratio_error
from jaxtiming.montecarlo.run import run_sweep, sweep_noise_model, sweep_output

__all__ = ["DEFAULT_DISTANCE_KPC", "pulsar_term_distance_kpc", "sweep", "SweepConfig", "sweep_array", "build_array_kernel", "amplitude_grid",
           "default_workers",
           "auto_chunk", "parse_dask", "ArrayPartStore", "RNG_BLOCK", "PartStore", "TaskLedger",
           "inject_residuals", "inject_array_residuals", "shifted_tim", "config_json",
           "gaussian_monte_carlo", "mc_ratio_error", "run_sweep", "sweep_output", "sweep_noise_model",
           "DEFAULT_AMPLITUDES"]
