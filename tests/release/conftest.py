"""Fixtures of tests/release/: the NANOGrav 12.5-year comparison inputs (:mod:`.ng12`)."""

import pytest

from .ng12 import ng12_paths


@pytest.fixture(scope="session")
def ng12(shared_data, tmp_path_factory):
    return ng12_paths(tmp_path_factory)
