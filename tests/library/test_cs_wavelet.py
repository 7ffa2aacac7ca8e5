"""CS-Wavelet (solvers.methods.cs_wavelet): Sen and Darabi's l1 recovery in a blurred wavelet basis."""
import numpy as np
import pytest

from cvr import solvers
from cvr.solvers import masks
from cvr.solvers._numerics import fill
from cvr.solvers.methods import cs_wavelet

pywt = pytest.importorskip("pywt")

#: PDHG steps: on the 64x80 volume the PSNR after 100 is within 0.1 dB of the default run's (measured
#: 22.81 / 23.79 / 25.22 dB against 22.86 / 23.79 / 25.13 at 30/40/50%), in a sixth of the time
STEPS = 100


def model_objective(x, *, blur=20.0, floor=0.2, wavelet="db4", level=4):
    """``||W Phi x||_1`` over the detail bands (the module docstring's model), for a ``(C, H, W)`` stack whose
    sides are multiples of ``2**level``: ``Phi(k) = max(exp(-|k|^2 / (2 blur^2)), floor)``, ``k`` in cycles
    per image."""
    h, w = x.shape[-2:]
    ky = np.fft.fftfreq(h) * h
    kx = np.fft.rfftfreq(w) * w
    phi = np.maximum(np.exp(-(ky[:, None] ** 2 + kx[None, :] ** 2) / (2 * blur ** 2)), floor)
    blurred = np.fft.irfft2(np.fft.rfft2(x, norm="ortho") * phi, s=(h, w), norm="ortho")
    _, *details = pywt.wavedec2(blurred, wavelet, mode="periodization", level=level, axes=(-2, -1))
    return float(sum(np.abs(band).sum() for bands in details for band in bands))


def test_it_minimises_its_model(volume):
    """The solver's part: the result's objective below that of the truth and of the fill it starts from, the
    rendered pixels kept (measured at 50% LPS after 100 steps: 101 against 163 and 151)."""
    image = np.moveaxis(volume, -1, 0).astype(np.float32)  # 64x80: multiples of 2**4
    mask = masks.lps_mask(image.shape[1:], 0.5)
    data = np.where(mask, image, 0)
    out = cs_wavelet.cs_wavelet_recover(data, mask, maxiter=STEPS)
    start = fill.push_pull_fill(data, mask)
    assert model_objective(out) < 0.8 * model_objective(image)
    assert model_objective(out) < 0.8 * model_objective(start)
    np.testing.assert_allclose(out[:, mask], image[:, mask], atol=1e-5)


@pytest.mark.parametrize("fraction", [0.3, 0.4, 0.5])
def test_beats_the_mean_on_a_smooth_volume(volume, fraction):
    """Measured on the 64x80 volume: 22.8 / 23.8 / 25.2 dB against 14.2 for the rendered pixels' mean (8.6 /
    9.6 / 11.0 dB ahead; at least 5.2 / 5.9 / 7.1 on the volumes of seeds 3 and 7). Not against nearest
    neighbour (34.8 / 35.7 / 36.5 dB), which it does not beat: its model, not its solver
    (:func:`test_it_minimises_its_model`), is what costs it."""
    mask = masks.lps_mask(volume.shape[:2], fraction)
    sparse = np.where(mask[..., None], volume, 0)
    mean = np.broadcast_to(volume[mask].mean(axis=0), volume.shape)
    out = solvers.recover(sparse, mask, "cs-wavelet", maxiter=STEPS)
    assert solvers.psnr(volume, out) > solvers.psnr(volume, mean) + 4
