"""jaxtiming: a JAX-vectorised, differentiable pulsar-timing simulator.

Importing the package enables 64-bit floats in JAX (``jax_enable_x64``): pulsar
timing needs float64 everywhere (phases of 1e10 cycles, delays of 500 s kept to
nanoseconds).  Do this before creating any JAX array.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from jaxtiming.errors import DegenerateFitError, FitError, ModelError, ParseError  # noqa: E402

__version__ = "0.1.0"

__all__ = ["ParseError", "ModelError", "FitError", "DegenerateFitError", "__version__"]
