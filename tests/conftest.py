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
