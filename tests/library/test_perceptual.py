"""The perceptual domain of colour recovery."""

import numpy as np

from cvr import solvers
from cvr.solvers import masks, perceptual
from commands import cvr
from cvr.solvers.io import image_io


def test_transfer_is_exactly_invertible_monotone_and_odd():
    x = np.concatenate([-np.logspace(-6, 3, 500)[::-1], [0.0], np.logspace(-6, 3, 500)]).astype(np.float32)
    t = perceptual.encode(x)
    assert np.diff(t).min() > 0  # monotone: no two values meet
    np.testing.assert_allclose(perceptual.decode(t), x, rtol=2e-6, atol=1e-9)
    np.testing.assert_array_equal(perceptual.encode(-x), -t)
    assert perceptual.encode(np.float32(0.0)) == 0
    assert abs(float(perceptual.encode(np.float32(1.0))) - 1) < 1e-6
    assert float(perceptual.encode(np.float32(100.0))) < 10  # HDR compressed, not clipped
    assert np.isfinite(perceptual.encode(np.float32(1e30)))


def display(x):
    return np.clip(x, 0, 1) ** (1 / 2.2)


def test_bright_edge_rings_less_where_it_is_seen():
    """A lamp-bright stripe on a dark wall: linear-domain ringing darkens the wall visibly."""
    image = np.full((60, 80, 3), 0.02, np.float32)
    y, x = np.mgrid[0:60, 0:80]
    image[np.abs(x - 35 + 0.6 * (y - 30)) < 5] = 8.0
    mask = masks.lps_mask(image.shape[:2], 0.3)
    sparse = np.where(mask[..., None], image, 0)
    seen = solvers.recover(sparse, mask, "ss")
    linear = solvers.recover(sparse, mask, "ss", perceptual=False)
    assert solvers.psnr(display(image), display(seen)) > solvers.psnr(display(image), display(linear)) + 2  # measured +2.6 dB


def test_constants_and_negative_values_are_kept():
    """Constant channels beside a varying one (all constant, the solver is skipped: test_recover)."""
    image = np.full((30, 40, 4), [-0.2, 0.0, 3.5, 0.0], np.float32)
    image[..., 3] = np.linspace(0, 1, 40)
    mask = masks.random_mask(image.shape[:2], 0.2, seed=1)
    out = solvers.recover(np.where(mask[..., None], image, np.nan), mask, "ss")
    np.testing.assert_allclose(out[..., :3], image[..., :3], atol=2e-4)


def test_cli_linear_flag(tmp_path, volume):
    image_io.write_image(tmp_path / "sparse.exr", volume)
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    image_io.write_mask(tmp_path / "mask.png", mask)
    outputs = {}
    for flags in ([], ["--linear"]):
        out = tmp_path / f"out{len(flags)}.exr"
        result = cvr("recover", tmp_path / "sparse.exr", "--mask", tmp_path / "mask.png", "-o", out, *flags)
        assert result.returncode == 0, result.stderr
        outputs[bool(flags)] = image_io.read_image(out)[0]
    sparse = np.where(mask[..., None], volume, 0)
    np.testing.assert_allclose(outputs[True], solvers.recover(sparse, mask, perceptual=False), atol=1e-6)
    np.testing.assert_allclose(outputs[False], solvers.recover(sparse, mask), atol=1e-6)
    assert np.abs(outputs[True] - outputs[False]).max() > 1e-4


def test_large_stacks_are_transferred_piece_by_piece_like_small_ones():
    """Above four pieces of 65536 values the transfer runs in threads: the same values as one piece at a time."""
    x = np.random.default_rng(3).normal(0, 2, (3, 300, 400)).astype(np.float32)
    for transfer in (perceptual.encode, perceptual.decode):
        whole = transfer(x)
        by_rows = np.stack([np.stack([transfer(row) for row in channel]) for channel in x])
        np.testing.assert_array_equal(whole, by_rows)
    np.testing.assert_allclose(perceptual.decode(perceptual.encode(x)), x, rtol=2e-6, atol=1e-9)
