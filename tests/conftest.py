import os
import pathlib

import jax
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
