"""The image-quality metrics (solvers.metrics): PSNR, display PSNR, SSIM, the CIELUV error."""
import numpy as np
import pytest

from cvr import solvers


def test_psnr_and_ssim(volume):
    assert solvers.psnr(volume, volume) == float("inf")
    noisy = volume + 0.01
    assert solvers.psnr(volume, noisy) == pytest.approx(40.0, abs=1e-3)
    assert solvers.ssim(volume, volume) == pytest.approx(1.0)
    assert solvers.ssim(volume, noisy[::-1]) < 0.9


def test_cieluv_error_image(volume):
    np.testing.assert_array_equal(solvers.delta_e_luv(volume, volume), 0)
    shifted = volume.copy()
    shifted[..., 0] *= 1.5
    err = solvers.error_image(volume, shifted)
    assert err.shape == volume.shape[:2]
    assert 0 <= err.min()
    assert err.max() <= 1
    assert err.mean() > 0.01
    scores = solvers.evaluate(volume, shifted)
    assert set(scores) == {"psnr", "ssim", "delta_e_luv_mean"}
    assert scores["delta_e_luv_mean"] > 0.2


def test_display_psnr_scores_what_a_display_shows():
    reference = np.full((8, 8, 3), 0.25, np.float32)
    brighter = reference * 1.1
    expected = solvers.psnr(reference ** (1 / 2.2), brighter ** (1 / 2.2))
    assert abs(solvers.display_psnr(reference, brighter) - expected) < 1e-4
    # above white, nothing more is seen: an HDR difference there costs nothing
    assert solvers.display_psnr(np.full((4, 4), 2.0), np.full((4, 4), 5.0)) == float("inf")
