"""CS-Gradient (solvers.methods.cs_gradient): the gradient's Fourier l1 recovery, then a Poisson solve."""
import numpy as np
import pytest

from cvr import solvers
from cvr.solvers import masks
from cvr.solvers._numerics import fill, linops
from cvr.solvers.methods import cs_gradient

#: PDHG steps of each Fourier l1 problem: on the 64x80 volume the PSNR after 100 is within 0.05 dB of that
#: after the default 1500 (measured 41.41 / 46.30 / 50.55 dB against 41.36 / 46.30 / 50.51 at 30/40/50%), in
#: a tenth of the time
STEPS = 100


def budget_mask(shape, fraction):
    """What CS-Gradient renders for a budget of ``fraction`` of the pixels: a third of it as locations, each
    with the neighbours that make its two differences (as ``benchmarks/recovery.py`` gives it)."""
    return cs_gradient.gradient_sampling_mask(masks.lps_mask(shape, fraction / 3))


def test_each_location_gets_a_horizontal_and_a_vertical_pair():
    """The method reads differences where both pixels were rendered: every location must be in one pair of
    each direction, with at most two pixels more."""
    locations = masks.lps_mask((40, 50), 0.05)
    locations[[0, -1], :] = locations[:, [0, -1]] = False  # (on the border a neighbour may be off the frame)
    rendered = cs_gradient.gradient_sampling_mask(locations)
    horizontal = np.zeros_like(rendered)
    horizontal[:, :-1] = rendered[:, :-1] & rendered[:, 1:]  # pairs, at their left pixel
    vertical = np.zeros_like(rendered)
    vertical[:-1, :] = rendered[:-1, :] & rendered[1:, :]
    in_horizontal = horizontal | np.roll(horizontal, 1, axis=1)
    in_vertical = vertical | np.roll(vertical, 1, axis=0)
    assert in_horizontal[locations].all()
    assert in_vertical[locations].all()
    assert rendered[locations].all()
    assert rendered.sum() <= 3 * locations.sum()
    # the neighbours are the right and lower ones: each location's own differences x[i, j+1] - x[i, j] and
    # x[i+1, j] - x[i, j] are measured, as the docstrings say
    assert horizontal[locations].all()
    assert vertical[locations].all()


def test_the_true_gradient_integrates_to_the_image(volume):
    """Step 3 alone: with the exact differences the Poisson solve gives back the image (to its CG tolerance),
    from few rendered pixels (measured: 6e-6 at 5%)."""
    image = np.moveaxis(volume, -1, 0).astype(np.float64)
    mask = masks.lps_mask(image.shape[1:], 0.05)
    out = cs_gradient.poisson_integrate(linops.grad(image), np.where(mask, image, 0), mask)
    np.testing.assert_array_equal(out[:, mask], image[:, mask])  # the Dirichlet data
    np.testing.assert_allclose(out, image, atol=1e-4)


@pytest.mark.parametrize("fraction", [0.3, 0.4, 0.5])
def test_beats_nearest_neighbour_on_a_smooth_volume(volume, fraction):
    """Measured on the 64x80 volume, both from the same pixels: 41.4 / 46.3 / 50.5 dB against nearest
    neighbour's 33.7 / 35.1 / 36.4 (7.7 / 11.2 / 14.2 dB ahead; on two other volumes, seeds 3 and 7, at least
    6.2 / 8.9 / 12.1)."""
    mask = budget_mask(volume.shape[:2], fraction)
    assert mask.mean() <= fraction  # no more pixels than the budget
    sparse = np.where(mask[..., None], volume, 0)
    nearest = np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1)
    out = solvers.recover(sparse, mask, "cs-gradient", maxiter=STEPS)
    assert solvers.psnr(volume, out) > solvers.psnr(volume, nearest) + 4
    np.testing.assert_allclose(out[mask], volume[mask], atol=1e-5)  # the rendered pixels kept
