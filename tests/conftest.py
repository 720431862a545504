import os
import pathlib

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

SHARED = pathlib.Path(os.environ.get("JAXTIMING_SHARED", pathlib.Path(__file__).resolve().parents[2] / "shared"))
DATA = SHARED / "data"
PINT_REF = DATA / "pint_reference"


@pytest.fixture(scope="session")
def shared_data():
    if not DATA.is_dir():
        pytest.skip(f"shared data not found at {DATA}")
    return DATA


def std_and_se(x):
    """Standard deviation per column and its standard error, kurtosis-aware (the plane-wave
    distribution has heavier tails than a Gaussian): se(s)/s = sqrt((kurt − 1)/(4n))."""
    s = x.std(axis=0)
    k = np.mean((x - x.mean(axis=0)) ** 4, axis=0) / s**4
    return s, s * np.sqrt((k - 1) / (4 * x.shape[0]))


def pytest_configure(config):
    """Persistent XLA compilation cache for the test session, shared by the xdist workers and the
    worker processes that sweeps start: a program compiled once (by any of them, in this run or an
    earlier one on this machine) is loaded instead of compiled again.  The directory is
    ``$JAXTIMING_TEST_XLA_CACHE``, else ``.pytest_cache/xla`` under the repository (git-ignored)."""
    path = os.environ.get("JAXTIMING_TEST_XLA_CACHE") or str(pathlib.Path(__file__).resolve().parents[1]
                                                              / ".pytest_cache" / "xla")
    os.makedirs(path, exist_ok=True)
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)           # inherited by worker processes
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (a 4000-realisation Monte Carlo, a converged 15-step GLS fit, a
    generator cross-check, compile-bound checks of the iterated fit, shared programs and the
    upper-limit gradient: up to minutes each on 2 cores) run only when asked for —
    ``JAXTIMING_SLOW=1`` or ``-m slow`` — so that the default suite (CI) stays within its ten
    minutes.  Run them before a release (``JAXTIMING_SLOW=1 python -m pytest -n 2``)."""
    if os.environ.get("JAXTIMING_SLOW") or os.environ.get("JAXTIMING_RELEASE_FULL") or config.getoption("markexpr", ""):
        return
    skip = pytest.mark.skip(reason="slow: set JAXTIMING_SLOW=1 (or -m slow) to run it")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
