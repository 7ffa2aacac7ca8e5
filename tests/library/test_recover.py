"""Properties of the recovery methods that could fail."""
import numpy as np
import pytest

from cvr import solvers
from cvr.solvers.methods import cs_gradient, tv
from cvr.solvers._numerics import fill, irls_tv
from cvr.solvers import masks, synthetic
from cvr.solvers import perceptual as perceptual_domain

ALL = list(solvers.METHODS)
FAST = ["ss", "hybrid", "tv"]


@pytest.mark.parametrize("perceptual", [True, False])
def test_ss_reproduces_a_linear_ramp_exactly(perceptual):
    """A ramp in the domain the recovery works in: display values by default, linear values without."""
    i, j = np.mgrid[0:50, 0:70]
    ramp = np.stack([0.01 * i + 0.002 * j, 0.5 - 0.004 * j, 0.003 * i + 0.1], axis=-1)
    image = perceptual_domain.decode(ramp) if perceptual else ramp
    mask = masks.random_mask(ramp.shape[:2], 0.1, seed=2)
    out = solvers.recover(np.where(mask[..., None], image, 0), mask, "ss", tol=1e-7, perceptual=perceptual)
    seen = perceptual_domain.encode(out) if perceptual else out
    assert np.abs(seen - ramp).max() < 1e-4


def test_cs_gradient_reproduces_a_linear_ramp():
    i, j = np.mgrid[0:32, 0:40]
    ramp = 0.01 * i + 0.02 * j
    mask = cs_gradient.gradient_sampling_mask(masks.random_mask(ramp.shape, 0.1, seed=1))
    out = solvers.recover(np.where(mask, ramp, 0), mask, "cs-gradient", perceptual=False)  # a linear-domain ramp
    assert np.abs(out - ramp).max() < 1e-3


@pytest.mark.parametrize("method, share", [("tv", 0.02)])
def test_piecewise_constant_image_is_kept(method, share):
    image = np.full((48, 64), 0.2)
    image[10:30, 20:50] = 0.8
    image[35:, :15] = 0.5
    mask = masks.lps_mask(image.shape, 0.3)
    out = solvers.recover(np.where(mask, image, 0), mask, method)
    wrong = np.abs(out - image) > 0.02
    assert wrong.mean() < share, f"{wrong.mean():.3%} of pixels off"
    assert solvers.psnr(image, out) > 30


@pytest.mark.parametrize("method", ["tv", "cs-wavelet", "cs-gradient"])
def test_constrained_methods_keep_rendered_pixels(volume, method):
    mask = masks.lps_mask(volume.shape[:2], 0.4)
    out = solvers.recover(np.where(mask[..., None], volume, 0), mask, method, maxiter=200)
    assert np.abs(out[mask] - volume[mask]).max() < 1e-5


def test_ss_stays_close_to_rendered_pixels(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    out = solvers.recover(np.where(mask[..., None], volume, 0), mask, "ss", lam=1e-2)
    assert np.abs(out[mask] - volume[mask]).max() < 5e-3
    # the automatic weight smooths a little even on noise-free samples (test_noise states by how much)
    # a larger lambda smooths more: the fit to the samples gets looser
    loose = solvers.recover(np.where(mask[..., None], volume, 0), mask, "ss", lam=10.0)
    assert np.abs(loose[mask] - volume[mask]).max() > np.abs(out[mask] - volume[mask]).max()


@pytest.mark.parametrize("method", ALL)
def test_unrendered_pixels_have_no_effect(volume, method):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    clean = np.where(mask[..., None], volume, 0)
    garbage = np.where(mask[..., None], volume, np.nan).astype(np.float32)
    garbage[~mask] = np.where(np.random.default_rng(0).random((int((~mask).sum()), 3)) < 0.5, np.inf, np.nan)
    options = {"maxiter": 100} if "maxiter" in solvers.method_options(method) else {}
    a = solvers.recover(clean, mask, method, **options)
    b = solvers.recover(garbage, mask, method, **options)
    assert np.isfinite(b).all()
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", ALL)
def test_deterministic(volume, method):
    mask = masks.random_mask(volume.shape[:2], 0.3, seed=4)
    sparse = np.where(mask[..., None], volume, 0)
    options = {"maxiter": 50} if "maxiter" in solvers.method_options(method) else {}
    np.testing.assert_array_equal(solvers.recover(sparse, mask, method, **options),
                                  solvers.recover(sparse, mask, method, **options))


@pytest.mark.parametrize("fraction", [0.3, 0.4, 0.5])
def test_the_papers_ordering_on_a_smooth_volume(volume, fraction):
    """SS above CS-Gradient above CS-Wavelet at one pixel budget (Liu and Alim, Table 3; CS-Gradient renders a
    third of it as locations and their neighbours). Measured on the 64x80 volume at 30/40/50%: SS 48.9 / 51.5 /
    53.7 dB, CS-Gradient 41.4 / 46.3 / 50.5, CS-Wavelet 22.8 / 23.8 / 25.2 (SS ahead by at least 3.2 dB, at
    least 1.5 on the volumes of seeds 3 and 7; CS-Wavelet behind by at least 18). TV is not asserted: here it
    is level with CS-Gradient at 30% and below it at 40-50% (41.6 / 44.4 / 46.7 dB), as at 30% missing in
    docs/evaluation.md."""
    mask = masks.lps_mask(volume.shape[:2], fraction)
    pairs = cs_gradient.gradient_sampling_mask(masks.lps_mask(volume.shape[:2], fraction / 3))
    assert pairs.mean() <= fraction

    def score(method, m, **options):
        return solvers.psnr(volume, solvers.recover(np.where(m[..., None], volume, 0), m, method, **options))

    ss = score("ss", mask)
    gradient = score("cs-gradient", pairs, maxiter=100)  # within 0.05 dB of the default 1500 steps' PSNR
    wavelet = score("cs-wavelet", mask, maxiter=100)  # within 0.1 dB
    assert ss > gradient + 1
    assert gradient > wavelet + 10


@pytest.mark.parametrize("method", FAST)
def test_better_than_nearest_neighbour_on_smooth_image(volume, method):
    mask = masks.lps_mask(volume.shape[:2], 0.2)
    sparse = np.where(mask[..., None], volume, 0)
    nearest = np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1)
    out = solvers.recover(sparse, mask, method)
    assert solvers.psnr(volume, out) > solvers.psnr(volume, nearest) + 3


def test_channel_layouts(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    passes = np.concatenate([volume, volume[..., :1] ** 2, np.ones_like(volume[..., :1])], axis=-1)  # 5 channels
    sparse = np.where(mask[..., None], passes, 0)
    last = solvers.recover(sparse, mask, "ss")
    assert last.shape == passes.shape
    assert last.dtype == np.float32
    first = solvers.recover(np.moveaxis(sparse, -1, 0), mask, "ss", channel_axis=0)
    np.testing.assert_allclose(np.moveaxis(first, 0, -1), last, atol=1e-6)
    # with a given spline weight the channels are independent (the automatic one is chosen for them all)
    last = solvers.recover(sparse, mask, "ss", lam=1e-2)
    single = solvers.recover(sparse[..., 3], mask, "ss", lam=1e-2)
    assert single.shape == volume.shape[:2]
    np.testing.assert_allclose(single, last[..., 3], atol=1e-5)
    np.testing.assert_allclose(last[..., 4], 1.0, atol=1e-5)
    assert solvers.recover(sparse.astype(np.float64), mask, "ss").dtype == np.float64


@pytest.mark.parametrize("method", ALL)
def test_threads_do_not_change_the_result(method, monkeypatch):
    """200 rows: the solvers' operators run on two row slabs in threads (one below 128 rows)."""
    image = synthetic.isosurface_image((200, 96))
    mask = masks.lps_mask(image.shape[:2], 0.3)
    sparse = np.where(mask[..., None], image, 0)
    options = {"maxiter": 40} if "maxiter" in solvers.method_options(method) else {}
    monkeypatch.setenv("CVR_THREADS", "1")
    one = solvers.recover(sparse, mask, method, **options)
    monkeypatch.setenv("CVR_THREADS", "2")
    two = solvers.recover(sparse, mask, method, **options)
    np.testing.assert_allclose(two, one, atol=1e-5)


@pytest.mark.parametrize("method", ALL)
def test_constant_channels_are_filled_without_solving(method):
    """An opaque film's alpha: 1 at every rendered pixel, so 1 everywhere, exactly and at no cost."""
    alpha = np.where(masks.lps_mask((40, 50), 0.3), 1.0, np.nan).astype(np.float32)
    mask = np.isfinite(alpha)
    steps = []
    watch = {"callback": lambda k, *_: steps.append(k) and False} if method != "cs-gradient" else {}
    out = solvers.recover(alpha, mask, method, **watch)
    np.testing.assert_array_equal(out, np.ones_like(alpha))
    assert steps == []


def test_anisotropic_tv_is_channel_wise(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    sparse = np.where(mask[..., None], volume, 0)
    options = dict(norm="anisotropic", tol=1e-6, maxiter=400, perceptual=False)
    together = solvers.recover(sparse, mask, "tv", **options)
    alone = solvers.recover(sparse[..., 1], mask, "tv", **options)
    # separable problem; only the shared adaptive step sizes differ
    assert np.abs(together[..., 1] - alone).max() < 2e-2


def test_tv_minimises_its_norm(isosurface):
    mask = masks.lps_mask(isosurface.shape[:2], 0.3)
    sparse = np.where(mask[..., None], isosurface, 0)
    out = solvers.recover(sparse, mask, "tv")
    for other in (solvers.recover(sparse, mask, "ss"),
                  np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1)):
        assert tv.tv_norm(np.moveaxis(out, -1, 0)) < tv.tv_norm(np.moveaxis(other.astype(np.float32), -1, 0))


def test_upscale_places_the_low_resolution_frame_on_the_lattice(volume):
    low = volume[::2, ::2]
    up = solvers.upscale(low, 2, "ss", lam=1e-2)
    assert up.shape == (2 * low.shape[0], 2 * low.shape[1], 3)
    np.testing.assert_allclose(up[0::2, 0::2], low, atol=5e-3)
    np.testing.assert_allclose(solvers.upscale(low, 2, "ss")[0::2, 0::2], low, atol=1.5e-2)  # the automatic weight
    nearest = np.repeat(np.repeat(low, 2, axis=0), 2, axis=1)
    reference = np.repeat(np.repeat(low, 2, axis=0), 2, axis=1)  # shape of the truth at 2x
    assert up.shape == reference.shape
    assert solvers.psnr(volume[: up.shape[0], : up.shape[1]], up) > solvers.psnr(volume, nearest)


@pytest.mark.parametrize("kwargs, message", [
    (dict(method="nope"), "unknown method"),
    (dict(method="ss", lam=1, bogus=2), "no option"),
])
def test_bad_arguments(volume, kwargs, message):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    with pytest.raises(ValueError, match=message):
        solvers.recover(volume, mask, **kwargs)


def test_bad_shapes_and_empty_mask(volume):
    with pytest.raises(ValueError, match="empty"):
        solvers.recover(volume, np.zeros(volume.shape[:2], bool))
    with pytest.raises(ValueError, match="mask is"):
        solvers.recover(volume, np.ones((10, 10), bool))


def test_nan_in_a_rendered_pixel_is_dropped_with_a_warning(volume):
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    sparse = np.where(mask[..., None], volume, 0).astype(np.float32)
    y, x = np.argwhere(mask)[5]
    sparse[y, x, 0] = np.nan
    with pytest.warns(RuntimeWarning, match="NaN"):
        out = solvers.recover(sparse, mask, "ss")
    assert np.isfinite(out).all()


def test_irls_tv_keeps_rendered_pixels_and_lowers_the_tv_norm(isosurface):
    mask = masks.lps_mask(isosurface.shape[:2], 0.3)
    data = np.moveaxis(np.where(mask[..., None], isosurface, 0), -1, 0).astype(np.float32)
    spline = solvers.recover(data, mask, "ss", channel_axis=0, perceptual=False)
    out = irls_tv.irls_tv_recover(data, mask, x0=spline)
    np.testing.assert_array_equal(out[:, mask], data[:, mask])
    assert tv.tv_norm(out) < 0.97 * tv.tv_norm(np.where(mask, data, spline))
    exact = solvers.recover(data, mask, "tv", channel_axis=0, perceptual=False)
    assert tv.tv_norm(out) < 1.05 * tv.tv_norm(exact)  # close to the TV minimiser


def test_irls_tv_fills_single_holes_in_one_step():
    image = np.full((1, 20, 30), 0.3, np.float32)
    image[:, :, 15:] = 0.9
    mask = np.ones((20, 30), bool)
    mask[5, 10] = mask[7, 15] = False
    once = irls_tv.irls_tv_recover(image, mask, rounds=1, maxiter=1)
    assert abs(once[0, 5, 10] - 0.3) < 1e-6  # inside a flat region: exact after one Jacobi step
    settled = irls_tv.irls_tv_recover(image, mask, rounds=8, maxiter=1)
    assert abs(settled[0, 7, 15] - 0.9) < 0.02  # on the edge: the side three of its four neighbours are on
    np.testing.assert_array_equal(settled[:, mask], image[:, mask])


def test_hybrid_is_the_spline_on_smooth_images_and_sharp_at_edges():
    y, x = np.mgrid[0:48, 0:64]
    blob = np.stack([0.2 + 0.5 * np.exp(-((x - 30) ** 2 + (y - 25) ** 2) / 400.0)] * 3, axis=-1).astype(np.float32)
    mask = masks.lps_mask(blob.shape[:2], 0.3)
    sparse = np.where(mask[..., None], blob, 0)
    # the spline fits a smooth image to 1e-4: the TV fill gets a share of 1% at most
    np.testing.assert_allclose(solvers.recover(sparse, mask, "hybrid"), solvers.recover(sparse, mask, "ss", lam=1e-2),
                               atol=5e-4)
    image = np.full((48, 64, 3), 0.05, np.float32)
    image[10:30, 20:50] = [0.9, 0.6, 0.2]
    mask = masks.lps_mask(image.shape[:2], 0.5)
    sparse = np.where(mask[..., None], image, 0)
    sharp = solvers.recover(sparse, mask, "hybrid")
    spline = solvers.recover(sparse, mask, "ss")
    assert solvers.psnr(image, sharp) > solvers.psnr(image, spline) + 5
    assert np.abs(sharp[mask] - image[mask]).max() < 5e-3  # rendered pixels kept within SS's tolerance
