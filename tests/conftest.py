import os

import numpy as np
import pytest

from cvr.solvers import synthetic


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
