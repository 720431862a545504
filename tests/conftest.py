"""Shared fixtures and paths of the test suite.

Layout
------
The tests are arranged by the package they test (``tests/io/``, ``tests/toas/``, ``tests/model/``,
``tests/noise/``, ``tests/pulsar/``, ``tests/fit/``, ``tests/gwb/``, ``tests/predict/``, ``tests/montecarlo/``,
``tests/simulate/``, ``tests/release/``, ``tests/impact/``, ``tests/paper/``, ``tests/cli/``); the
top level keeps only the cross-cutting files (API, import graph, README, notebooks, benchmarks
table, interoperability).  Every folder is a package (an empty ``__init__.py``), so pytest
(default ``prepend`` import mode) imports each file under its full dotted name
(``tests.model.test_binary``, ``tests.model.conftest``, ...): two files or two conftests may share
a base name, and nothing depends on which directory pytest happened to put on ``sys.path`` last —
the same in a plain run, a run of one file and under ``pytest-xdist`` (``-n 2``: every worker
collects the same way).

Helpers
-------
* This file is importable as ``conftest`` (``from conftest import DATA, PINT_REF, std_and_se``):
  pytest loads it (as ``tests.conftest``) before any test module, and it registers itself under
  the plain name below, so the plain import returns this very module, never another folder's
  conftest and never a second copy.
* A helper module lives beside its users and is imported relatively
  (``from .pint_binary_cases import ...`` in ``tests/model/``); so does a test that reuses another
  file's helper (``from .test_gls import _toy``).
* Stored reference outputs stay in ``tests/data/`` (``TEST_DATA``), shared by several folders;
  the real data are ``$JAXTIMING_SHARED/data`` (``DATA``), default ``../shared`` beside the
  repository.
* Session fixtures that serve several folders are defined here; those that serve one folder
  are in that folder's ``conftest.py``.
"""
import os
import pathlib
import sys

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

sys.modules.setdefault("conftest", sys.modules[__name__])    # ``from conftest import ...`` is this module

TESTS = pathlib.Path(__file__).resolve().parent
ROOT = TESTS.parent
TEST_DATA = TESTS / "data"
SHARED = pathlib.Path(os.environ.get("JAXTIMING_SHARED", ROOT.parent / "shared"))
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
    path = os.environ.get("JAXTIMING_TEST_XLA_CACHE") or str(ROOT / ".pytest_cache" / "xla")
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
