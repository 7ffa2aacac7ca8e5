"""Shared fixtures, and the floor of each test from its folder.

``tests/library`` needs only numpy and scipy (``solvers`` and the ``cvr``
command's file work), ``tests/blender`` the ``bpy`` module (real Cycles renders,
the panel, the extension zip), ``tests/farm`` Blender's command line and the
Flamenco Manager and Worker, ``tests/benchmarks`` the benchmark scripts' quick
modes. Each test carries its folder's marker, so ``pytest -m blender`` runs one
floor. ``tests/helpers`` holds the modules the tests share (not tests).
"""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from cvr.solvers import synthetic

TESTS = Path(__file__).resolve().parent
FLOORS = ("library", "blender", "farm", "benchmarks")
sys.path.insert(0, str(TESTS / "helpers"))


def pytest_configure(config):
    for floor in FLOORS:
        config.addinivalue_line("markers", f"{floor}: a test of tests/{floor}")


def pytest_collection_modifyitems(config, items):
    for item in items:
        floor = Path(item.fspath).resolve().relative_to(TESTS).parts[0]
        if floor in FLOORS:
            item.add_marker(floor)


@pytest.fixture(scope="session")
def volume():
    """A smooth, noise-free volume rendering, (64, 80, 3)."""
    return synthetic.volume_image((64, 80))


@pytest.fixture(scope="session")
def isosurface():
    """Hard silhouettes and flat regions, (64, 80, 3)."""
    return synthetic.isosurface_image((64, 80))


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session", autouse=True)
def private_cache_folder(tmp_path_factory):
    """The camera calibration's verdicts go to a temporary folder, never the user's cache (subprocesses too)."""
    os.environ["CVR_CACHE_DIR"] = str(tmp_path_factory.mktemp("cvr-cache"))
