"""Noise-aware SS: the spline weight chosen from the samples, fireflies kept from spreading."""

import numpy as np
import pytest

from cvr import solvers
from cvr.solvers import masks, noise, synthetic
from cvr.solvers import perceptual as perceptual_domain


@pytest.fixture(scope="module")
def volume():
    """A smooth, noise-free volume rendering large enough for cross-validation (6400 samples at 25%)."""
    return synthetic.volume_image((160, 160), seed=1)


def _display_noise(image, sigma, seed=0):
    shown = perceptual_domain.encode(image.astype(np.float32))
    return perceptual_domain.decode(shown + np.random.default_rng(seed).normal(0, sigma, shown.shape).astype(np.float32))


def _stack(image, mask):
    return perceptual_domain.encode(np.where(mask[..., None], image, 0).astype(np.float32)).transpose(2, 0, 1)


def test_noise_free_samples_are_kept_closely(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    out = solvers.recover(np.where(mask[..., None], volume, 0), mask, "ss")
    seen = perceptual_domain.encode(out[mask]) - perceptual_domain.encode(volume[mask])
    # the smallest weight is chosen: the spline interpolates (on smaller or busier images GCV may take 0.03)
    assert np.abs(seen).max() < 5e-3
    assert noise.gcv_lambda(_stack(volume, mask), mask) == noise.LAMBDA_CANDIDATES[0]


def test_noisy_samples_get_a_smoother_spline_and_a_better_frame(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    noisy = _display_noise(volume, 0.03)
    clean_weight = noise.gcv_lambda(_stack(volume, mask), mask)
    noisy_weight = noise.gcv_lambda(_stack(noisy, mask), mask)
    assert noisy_weight > clean_weight
    sparse = np.where(mask[..., None], noisy, 0)
    interpolated = solvers.display_psnr(volume, solvers.recover(sparse, mask, "ss", lam=1e-2))
    automatic = solvers.display_psnr(volume, solvers.recover(sparse, mask, "ss"))
    print(f"noisy samples: {interpolated:.2f} dB interpolated, {automatic:.2f} dB automatic")
    assert automatic > interpolated + 2.0  # measured 39.2 vs 32.8 dB


@pytest.fixture
def firefly():
    """A smooth ramp, 25% LPS, and one sample near the middle 100 times too bright."""
    image = np.full((96, 128, 3), 0.2, np.float32) + np.linspace(0, 0.1, 128, dtype=np.float32)[None, :, None]
    mask = masks.lps_mask(image.shape[:2], 0.25)
    rows, cols = np.nonzero(mask)
    k = np.argmin((rows - 48) ** 2 + (cols - 64) ** 2)
    bright = image.copy()
    bright[rows[k], cols[k]] = 20.0
    return image, bright, mask, (rows[k], cols[k])


def test_a_firefly_does_not_become_a_blob(firefly):
    image, bright, mask, (row, col) = firefly
    sparse = np.where(mask[..., None], bright, 0)
    off = lambda out: int((np.abs(out - image).max(axis=-1) > 0.05).sum())  # noqa: E731
    assert off(solvers.recover(sparse, mask, "ss", lam=0.3, fireflies=False)) > 9  # a blob: 39 pixels
    assert off(solvers.recover(sparse, mask, "ss", lam=0.3)) == 0
    assert off(solvers.recover(sparse, mask, "ss")) == 0
    weights = noise.firefly_weights(_stack(bright, mask), mask)
    assert weights[row, col] < 0.05
    assert weights[mask & (np.arange(128)[None, :] != col)].min() > 0.9


def test_bright_detail_in_a_varied_neighbourhood_keeps_its_weight():
    rng = np.random.default_rng(3)
    texture = rng.uniform(0.05, 0.9, (40, 40, 3)).astype(np.float32)
    mask = masks.lps_mask(texture.shape[:2], 0.3)
    rows, cols = np.nonzero(mask)
    texture[rows[100], cols[100]] = 1.0
    weights = noise.firefly_weights(_stack(texture, mask), mask)
    assert weights[rows[100], cols[100]] > 0.5
    np.testing.assert_array_equal(weights[~mask], 1)


def test_a_zero_weight_is_a_pixel_not_rendered(volume):
    from cvr.solvers.methods.ss import ss_recover

    mask = masks.lps_mask(volume.shape[:2], 0.3)
    values = _stack(volume, mask)
    dropped = mask.copy()
    rows, cols = np.nonzero(mask)
    dropped[rows[::7], cols[::7]] = False
    weights = dropped.astype(np.float32)
    with_weights = ss_recover(values, mask, lam=1e-2, weights=weights, fireflies=False, tol=1e-7)
    without = ss_recover(values, dropped, lam=1e-2, fireflies=False, tol=1e-7)
    assert np.abs(with_weights - without).max() < 1e-4


def test_bad_spline_weight_is_refused(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    with pytest.raises(ValueError, match="'auto'"):
        solvers.recover(np.where(mask[..., None], volume, 0), mask, "ss", lam="smooth")


def test_passes_choose_the_weight_for_noisy_colour_only(volume):
    channels = ["ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B", "ViewLayer.Combined.A",
                "ViewLayer.Normal.X", "ViewLayer.Normal.Y", "ViewLayer.Normal.Z"]
    noisy = _display_noise(volume, 0.03)
    normal = np.repeat(volume[..., :1], 3, axis=-1)
    pixels = np.concatenate([noisy, np.ones_like(volume[..., :1]), normal], axis=-1)
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    automatic = solvers.recover_channels(pixels, channels, mask, "ss")
    interpolating = solvers.recover_channels(pixels, channels, mask, "ss", lam=1e-2)
    assert np.abs(automatic[..., :3] - interpolating[..., :3]).max() > 1e-2  # colour: smoothed
    np.testing.assert_array_equal(automatic[..., 3:], interpolating[..., 3:])  # alpha, data: interpolated
    # samples the denoise mode denoised already: interpolated too
    np.testing.assert_array_equal(solvers.recover_channels(pixels, channels, mask, "ss", denoised=True),
                                  interpolating)
    # and where the method is auto (the default), the candidate it chose, with the same interpolating weight
    lines = []
    chosen = solvers.recover_channels(pixels, channels, mask, denoised=True, report=lines.append)
    name = lines[0].split()[1]
    np.testing.assert_array_equal(chosen[..., :3],
                                  solvers.recover_channels(pixels, channels, mask, name, denoised=True)[..., :3])


@pytest.mark.parametrize("shape", [(60, 70), (7, 5), (1, 6), (4, 1), (2, 2)])
@pytest.mark.parametrize("radius", [1, 2, 3])
def test_ring_maximum_is_the_footprint_filter(shape, radius):
    """The neighbours' maximum by separable passes equals scipy's footprint filter without the centre."""
    from scipy import ndimage

    rng = np.random.default_rng(radius)
    image = rng.random(shape).astype(np.float32)
    image[rng.random(shape) < 0.6] = -np.inf  # unrendered pixels
    around = np.ones((2 * radius + 1,) * 2, dtype=bool)
    around[radius, radius] = False
    expected = ndimage.maximum_filter(image, footprint=around, mode="constant", cval=-np.inf)
    np.testing.assert_array_equal(noise.ring_maximum(image, radius), expected)


def test_firefly_weights_do_not_depend_on_the_threads(monkeypatch):
    """Computed in row slabs: the slabs' seams must see the whole square around each pixel."""
    rng = np.random.default_rng(3)
    values = rng.random((3, 300, 90)).astype(np.float32)
    values[:, rng.random((300, 90)) < 0.01] *= 40  # fireflies, some at the seams
    mask = rng.random((300, 90)) < 0.4
    monkeypatch.setenv("CVR_THREADS", "1")
    one = noise.firefly_weights(values, mask)
    monkeypatch.setenv("CVR_THREADS", "3")
    assert np.array_equal(noise.firefly_weights(values, mask), one)
    assert np.array_equal(noise.firefly_weights(values, mask, workers=2), one)
    assert one[mask].min() < 0.1  # the test has fireflies to judge
