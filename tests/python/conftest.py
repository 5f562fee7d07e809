import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def repo_dir():
    return REPO


def pytest_collection_modifyitems(config, items):
    """The long tests (``@pytest.mark.slow``) first: under pytest-xdist (scripts/test.sh runs ``-n 2``) the short
    ones then fill in around them, instead of one long test running alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)   # stable: the rest keep their order
