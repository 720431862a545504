"""jaxtiming: a JAX-vectorised, differentiable pulsar-timing simulator.

Importing the package enables 64-bit floats in JAX (``jax_enable_x64``): pulsar
timing needs float64 everywhere (phases of 1e10 cycles, delays of 500 s kept to
nanoseconds).  Do this before creating any JAX array.

The public API (imported lazily, so that ``import jaxtiming`` stays cheap)::

    load_pulsar, builtin_pulsar          # par + tim → Pulsar (model, design matrix)
    fit, FitResult                       # fit(psr, fitter="wls"|"gls", noise=..., iterations=...)
    read_par, write_par, read_tim, write_tim
    sweep, SweepConfig, sweep_array      # the Monte-Carlo grid (one pulsar; an array)
    inject_residuals                     # GW-background residuals of one pulsar
    predict, predict_from_pulsar         # exact Gaussian prediction of the error ratios (WLS)
    predict_fit                          # ... for any linear fit against noise + background
    clear_caches                         # drop every in-memory cache (see jaxtiming.caches)
    JaxtimingError, ParseError, ModelError, FitError, DegenerateFitError
    run_paper                            # the whole reproduction (``jaxtiming paper``)
    wls_factor, wls_apply, formal_errors # the batched WLS fit
"""

import importlib as _importlib
import sys as _sys
import types as _types

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from jaxtiming.caches import clear_caches  # noqa: E402
from jaxtiming.errors import DegenerateFitError, FitError, JaxtimingError, ModelError, ParseError  # noqa: E402

__version__ = "0.1.0"

_LAZY = {
    "load_pulsar": "jaxtiming.pulsar", "Pulsar": "jaxtiming.pulsar",
    "builtin_pulsar": "jaxtiming.simulate.builtin",
    "read_par": "jaxtiming.io.par", "write_par": "jaxtiming.io.par",
    "read_tim": "jaxtiming.io.tim", "write_tim": "jaxtiming.io.tim",
    "sweep": "jaxtiming.montecarlo", "SweepConfig": "jaxtiming.montecarlo", "sweep_array": "jaxtiming.montecarlo",
    "inject_residuals": "jaxtiming.montecarlo",
    "wls_factor": "jaxtiming.fit", "wls_apply": "jaxtiming.fit", "formal_errors": "jaxtiming.fit",
    "fit": "jaxtiming.fit", "FitResult": "jaxtiming.fit",
    "predict": "jaxtiming.predict", "predict_from_pulsar": "jaxtiming.predict", "predict_fit": "jaxtiming.predict",
    "run_paper": "jaxtiming.paper",
}

__all__ = ["JaxtimingError", "ParseError", "ModelError", "FitError", "DegenerateFitError", "clear_caches",
           "__version__", *_LAZY]


class _Package(_types.ModuleType):
    """The type of the ``jaxtiming`` module: ``fit`` and ``predict`` are packages *and* the public
    functions of the same names.  Importing a subpackage makes the import system bind it as an
    attribute of its parent (``jaxtiming.fit = <module>``), which would hide the function; this
    type refuses that binding for the names of :data:`_LAZY`, so ``jaxtiming.fit`` is always the
    function (import the package's contents with ``from jaxtiming.fit import ...``)."""

    def __setattr__(self, name, value):
        if name in _LAZY and isinstance(value, _types.ModuleType):
            return
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package


def __getattr__(name):
    if name in _LAZY:
        return getattr(_importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'jaxtiming' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
