"""The numpy neighbourhood filters of the default recovery equal scipy.ndimage's, which recovery no longer imports."""

import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage

from cvr.solvers._numerics import filters

SHAPES = [(60, 70), (7, 5), (1, 6), (4, 1), (2, 2), (3, 9, 11)]


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("radius", [1, 2, 3])
def test_sliding_maximum_is_scipys(shape, radius):
    image = np.random.default_rng(radius).standard_normal(shape).astype(np.float32)
    for axis in (-1, -2):
        expected = ndimage.maximum_filter1d(image, 2 * radius + 1, axis=axis, mode="constant", cval=-np.inf)
        np.testing.assert_array_equal(filters.sliding_maximum(image, radius, axis), expected)


@pytest.mark.parametrize("shape", SHAPES[:5])
@pytest.mark.parametrize("radius", [1, 2, 4])
def test_square_maximum_is_scipys(shape, radius):
    image = np.random.default_rng(radius).random(shape).astype(np.float32)
    expected = ndimage.maximum_filter(image, size=2 * radius + 1)  # hybrid's call before (mode "reflect")
    np.testing.assert_array_equal(filters.square_maximum(image, radius), expected)


@pytest.mark.parametrize("shape", SHAPES)
def test_blur_121_is_scipys(shape):
    image = np.random.default_rng(0).standard_normal(shape).astype(np.float32)
    taps = np.array([0.25, 0.5, 0.25], dtype=np.float32)
    for axis in (-1, -2):
        expected = ndimage.correlate1d(image, taps, axis=axis, mode="nearest")
        np.testing.assert_allclose(filters.blur_121(image, axis), expected, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("small, shape", [((5, 7), (9, 13)), ((5, 7), (10, 14)), ((1, 3), (1, 6)), ((2, 1), (3, 1)),
                                          ((1, 1), (1, 1)), ((1, 1), (2, 2)), ((30, 40), (60, 79))])
def test_the_fills_upsampling_is_repeat_then_blur_bit_for_bit(small, shape):
    """The pull-push fill doubles each level from the level itself: the same bits as repeating it and blurring."""
    from cvr.solvers._numerics import fill

    coarse = np.random.default_rng(1).random((3,) + small, dtype=np.float32)
    up = np.repeat(np.repeat(coarse, 2, axis=-2), 2, axis=-1)[..., :shape[0], :shape[1]]
    expected = filters.blur_121(filters.blur_121(up, -1), -2)
    np.testing.assert_array_equal(fill._upsample(coarse, shape), expected)


def test_default_recovery_does_not_import_scipy_ndimage(tmp_path):
    """Its 0.45 s import would come back with any top-level ``from scipy import ndimage`` on the path of
    ``cvr recover`` (the command line and its parser, the library, and every method ``auto`` may choose)."""
    script = f"""
import sys
import numpy as np
from cvr.cvr_addon import cli
from cvr import solvers
from cvr.solvers.io import image_io
from cvr.solvers import synthetic
image = synthetic.isosurface_image((64, 80))
mask = solvers.make_mask(image.shape[:2], 0.3, "lps")
for method in ("auto", "ss", "triharmonic", "hybrid", "tv"):
    solvers.recover(image, mask, method)
folder = {str(tmp_path)!r}
image_io.write_image(folder + "/sparse.exr", np.where(mask[..., None], image, 0))
image_io.write_mask(folder + "/mask.png", mask)
cli.main(["recover", folder + "/sparse.exr", "--mask", folder + "/mask.png", "-o", folder + "/out.exr"])
print(sorted(m for m in sys.modules if m.startswith(("scipy.ndimage", "skimage"))))
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.strip().splitlines()[-1] == "[]", result.stdout
    assert (tmp_path / "out.exr").is_file()
