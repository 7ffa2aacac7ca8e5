"""Guided recovery (solvers.methods.guides): ``x = max(guide, f) * R(values / max(samples' albedo, f))``.

What it promises: the texture comes back from a full-resolution albedo, the smooth shading from the samples;
the result is as good as the guide; unrendered pixels (of the colour and of the samples' albedo) are not read;
albedo below the floor ``f`` counts as ``f`` (so black or missing albedo divides by nothing small).
"""

import numpy as np
import pytest

from cvr import solvers
from cvr.solvers.methods import guides
from cvr.solvers import masks


def textured_scene(h=64, w=80, seed=0):
    """``(albedo, shading)``: a coloured 4-pixel checker with grain (finer than a 25% lattice resolves) under
    one broad, coloured light (smooth): what a first-hit albedo render and a path tracer see."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    checker = ((yy // 4 + xx // 4) % 2).astype(np.float32)
    grain = rng.random((h, w)).astype(np.float32)
    albedo = np.stack([0.15 + 0.6 * checker + 0.2 * grain, 0.1 + 0.5 * checker + 0.3 * grain, 0.4 + 0.3 * grain], -1)
    light = 0.2 + 1.3 * np.exp(-((xx - 0.6 * w) ** 2 + (yy - 0.4 * h) ** 2) / (2 * (0.35 * w) ** 2))
    shading = light[..., None] * np.array([1.0, 0.9, 0.75])
    return albedo.astype(np.float32), shading.astype(np.float32)


def sampled(colour, fraction=0.25):
    mask = masks.lps_mask(colour.shape[:2], fraction)
    return np.where(mask[..., None], colour, 0).astype(np.float32), mask


def score(reference, candidate):
    return solvers.psnr(reference, candidate, data_range=float(reference.max()))


@pytest.mark.parametrize("method", ["ss", "tv", "auto"])
def test_the_albedo_guide_brings_back_a_texture_the_samples_cannot(method):
    """Measured at 25% LPS: guided 70.8 (SS), 52.4 (TV), 91.1 dB (auto) against 18.6, 17.2 and 18.1 unguided."""
    albedo, shading = textured_scene()
    colour = albedo * shading
    sparse, mask = sampled(colour)
    guided = guides.guided_recover(sparse, mask, albedo, albedo, method)
    plain = solvers.recover(sparse, mask, method)
    assert score(colour, plain) < 25  # the checker is finer than the samples: lost without the guide
    assert score(colour, guided) > 45
    assert score(colour, guided) > score(colour, plain) + 20


def test_the_result_is_as_good_as_the_guide():
    """A noisy guide (a first-hit render at few samples) puts its noise into the result, and nothing worse:
    the PSNR is that of the guide times the true shading (measured within 0.01 dB for SS at 3% and 10%)."""
    albedo, shading = textured_scene()
    colour = albedo * shading
    sparse, mask = sampled(colour)
    rng = np.random.default_rng(5)
    found = {}
    for noise in (0.03, 0.1):
        guide = (albedo * (1 + noise * rng.standard_normal(albedo.shape))).astype(np.float32)
        found[noise] = score(colour, guides.guided_recover(sparse, mask, albedo, guide, "ss"))
        assert found[noise] == pytest.approx(score(colour, guide * shading), abs=0.5), noise
    assert found[0.03] > found[0.1] + 5  # measured 38.9 and 28.5 dB


@pytest.mark.parametrize("method, rtol", [
    ("tv", 1e-5),  # TV keeps the rendered values exactly (measured 3e-7: float32 division and product)
    ("ss", 5e-3),  # the spline within its own tolerance (tests/library/test_recover.py; measured 7e-4)
])
def test_rendered_pixels_are_kept_as_the_method_keeps_them(method, rtol):
    """Where the guide is the samples' own albedo, a rendered pixel is ``a * (y / a) = y``, up to the method."""
    albedo, shading = textured_scene()
    colour = albedo * shading
    sparse, mask = sampled(colour)
    guided = guides.guided_recover(sparse, mask, albedo, albedo, method)
    np.testing.assert_allclose(guided[mask], colour[mask], rtol=rtol)


def test_albedo_below_the_floor_counts_as_the_floor():
    """The world (albedo 0, a sky's colour) and a black material (albedo 0.01, below the floor 0.02): the
    albedo there is the floor, whatever its value, and no division blows up."""
    albedo, shading = textured_scene()
    h, w = albedo.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    world = xx >= 56
    sky = (0.3 + 0.3 * yy / h)[..., None] * np.array([0.6, 0.8, 1.0], np.float32)
    colour = np.where(world[..., None], sky, albedo * shading).astype(np.float32)
    sparse, mask = sampled(colour)
    results = []
    for dark in (0.0, 0.01, guides.ALBEDO_FLOOR):
        a = np.where(world[..., None], np.float32(dark), albedo)
        results.append(guides.guided_recover(sparse, mask, a, a, "tv"))
    for dark, out in zip((0.01, guides.ALBEDO_FLOOR), results[1:]):
        np.testing.assert_array_equal(out, results[0], err_msg=f"albedo {dark}")
    out = results[0]
    assert np.isfinite(out).all()
    # there x = f R(y / f): the rendered sky comes back as it was (TV keeps rendered values)
    np.testing.assert_allclose(out[mask & world], colour[mask & world], rtol=1e-5)
    assert np.abs(out[world] - colour[world]).max() < 0.05  # and its missing pixels near it (measured 0.02)


@pytest.mark.parametrize("floor", [guides.ALBEDO_FLOOR, 0.5])
def test_without_albedo_it_is_the_plain_recovery(floor):
    """Both albedos below the floor everywhere: ``f R(y / f) = R(y)`` for a linear ``R`` (the spline at a fixed
    weight, linear values), whatever the floor."""
    albedo, shading = textured_scene()
    colour = albedo * shading
    sparse, mask = sampled(colour)
    black = np.zeros_like(albedo)
    guided = guides.guided_recover(sparse, mask, black, black, "ss", floor=floor, lam=1e-2, perceptual=False)
    plain = solvers.recover(sparse, mask, "ss", lam=1e-2, perceptual=False)
    np.testing.assert_allclose(guided, plain, atol=1e-4)


def test_unrendered_pixels_are_not_read():
    """Neither the colour nor the samples' albedo outside the mask: NaN and inf there change no bit."""
    albedo, shading = textured_scene()
    colour = albedo * shading
    sparse, mask = sampled(colour)
    clean = guides.guided_recover(sparse, mask, albedo, albedo, "ss")
    garbage = np.where(np.random.default_rng(0).random(colour.shape) < 0.5, np.inf, np.nan).astype(np.float32)
    dirty = guides.guided_recover(np.where(mask[..., None], colour, garbage), mask,
                                  np.where(mask[..., None], albedo, garbage), albedo, "ss")
    np.testing.assert_array_equal(dirty, clean)


def test_shapes_and_dtypes():
    albedo, shading = textured_scene(30, 40)
    rgba = np.concatenate([albedo * shading, np.ones_like(albedo[..., :1])], axis=-1)  # any number of channels
    guide = np.concatenate([albedo, np.ones_like(albedo[..., :1])], axis=-1)
    sparse, mask = sampled(rgba)
    out = guides.guided_recover(sparse.astype(np.float64), mask.astype(np.uint8), guide.astype(np.float64), guide,
                                "ss")
    assert out.shape == rgba.shape
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, guides.guided_recover(sparse, mask, guide, guide, "ss"))  # nonzero: rendered
    np.testing.assert_allclose(out[..., 3], 1, atol=1e-5)


def test_bad_input():
    albedo, shading = textured_scene(30, 40)
    mask = np.ones(albedo.shape[:2], bool)
    with pytest.raises(ValueError, match="one shape"):
        guides.guided_recover(albedo, mask, albedo[:, :-1], albedo)
    with pytest.raises(ValueError, match="one shape"):
        guides.guided_recover(albedo, mask, albedo, albedo[..., :2])
    with pytest.raises(ValueError, match=r"\(H, W, C\)"):
        guides.guided_recover(albedo[..., 0], mask, albedo[..., 0], albedo[..., 0])
    for floor in (0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="floor"):
            guides.guided_recover(albedo, mask, albedo, albedo, floor=floor)


def test_each_view_layer_is_guided_by_its_own_albedo():
    albedo, shading = textured_scene(30, 40)
    colour = albedo * shading
    mask = masks.lps_mask(colour.shape[:2], 0.25)
    channels = [f"{layer}.Combined.{c}" for layer in ("A", "B") for c in "RGBA"]
    pixels = np.zeros(colour.shape[:2] + (8,), np.float32)
    for offset in (0, 4):
        pixels[..., offset:offset + 3] = np.where(mask[..., None], colour, 0)
        pixels[..., offset + 3] = mask
    recovered = solvers.recover_channels(pixels, channels, mask, "ss")
    before = recovered.copy()
    albedo_channels = [f"A.Denoising Albedo.{c}" for c in "RGB"]  # layer B has no albedo
    done = guides.guide_combined(recovered, pixels, channels, mask, albedo, albedo_channels,
                                 {"A": albedo, "B": albedo}, "ss", lam=1e-2)
    assert done == ["A"]
    assert np.array_equal(recovered[..., 4:], before[..., 4:])  # B as it was
    assert np.array_equal(recovered[..., 3], before[..., 3])  # alpha untouched
    error = lambda out: np.abs(out[..., :3] - colour).mean()  # noqa: E731
    assert error(recovered) < 0.5 * error(before)


def test_recover_sparse_recovers_the_guided_colour_once(monkeypatch):
    import types

    from cvr.solvers import passes

    albedo, shading = textured_scene(30, 40)
    colour = albedo * shading
    mask = masks.lps_mask(colour.shape[:2], 0.25)
    pixels = np.concatenate([np.where(mask[..., None], colour, 0), mask[..., None].astype(np.float32)], axis=-1)
    names = [f"ViewLayer.Denoising Albedo.{c}" for c in "RGB"]
    sparse = types.SimpleNamespace(pixels=pixels, channels=[f"ViewLayer.Combined.{c}" for c in "RGBA"], mask=mask,
                                   undenoised=pixels[..., :4], albedo=albedo, albedo_channels=names, guide=albedo,
                                   guide_channels=names)
    shapes = []
    original = passes.recover
    monkeypatch.setattr(passes, "recover", lambda values, *a, **k: shapes.append(values.shape) or original(
        values, *a, **k))
    out = passes.recover_sparse(sparse, "auto")
    assert shapes == [(30, 40, 1)]  # the alpha only: the colour is the guide's work
    assert np.abs(out[..., :3] - colour).mean() < 0.05
    np.testing.assert_allclose(out[..., 3], 1)


def test_the_gain_of_a_guide_is_read_from_the_lattice_itself():
    """Texture in the albedo under smooth light: the held-out lattice pixels are predicted better guided."""
    albedo, shading = textured_scene(h=96, w=120)
    lattice = (albedo * shading)[0::2, 0::2]
    gain = guides.guide_gain(lattice, albedo[0::2, 0::2])
    assert gain > 10


def test_shading_that_does_not_follow_the_albedo_has_a_negative_gain():
    """A reflection (or an emitter) whose colour is not its albedo times a smooth light: demodulating puts the
    albedo's pattern into the shading, which the sparser lattice cannot recover, so the guide predicts worse."""
    albedo, shading = textured_scene(h=96, w=120)
    yy, xx = np.mgrid[0:96, 0:120]
    reflection = (0.6 + 0.3 * np.sin(xx / 9.0) * np.cos(yy / 11.0))[..., None] * np.ones(3, np.float32)
    lattice = reflection[0::2, 0::2].astype(np.float32)
    gain = guides.guide_gain(lattice, albedo[0::2, 0::2])
    assert gain < -3


def test_a_flat_albedo_gains_nothing():
    _, shading = textured_scene(h=96, w=120)
    flat = np.full_like(shading, 0.5)
    assert abs(guides.guide_gain((flat * shading)[0::2, 0::2], flat[0::2, 0::2])) < 0.05


def test_the_gain_refuses_what_it_cannot_score():
    with pytest.raises(ValueError, match="one shape"):
        guides.guide_gain(np.zeros((8, 8, 3)), np.zeros((8, 6, 3)))
    with pytest.raises(ValueError, match="too small"):
        guides.guide_gain(np.zeros((3, 8, 3)), np.zeros((3, 8, 3)))


def test_recover_sparse_takes_the_method_the_render_scored_on_the_lattice():
    import types

    from cvr.solvers import passes

    albedo, shading = textured_scene(30, 40)
    colour = albedo * shading
    mask = masks.grid_mask(colour.shape[:2], 2)
    pixels = np.where(mask[..., None], colour, 0).astype(np.float32)
    sparse = types.SimpleNamespace(pixels=pixels, channels=[f"ViewLayer.Combined.{c}" for c in "RGB"], mask=mask,
                                   undenoised=pixels, lattice_method="tv")
    lines = []
    out = passes.recover_sparse(sparse, "auto", report=lines.append)
    assert lines == ["auto: tv for the denoised lattice (it predicted the held-out lattice best)"]
    np.testing.assert_array_equal(out, passes.recover_channels(pixels, sparse.channels, mask, "tv", denoised=True))
    # a method asked for is kept
    np.testing.assert_array_equal(passes.recover_sparse(sparse, "ss"),
                                  passes.recover_channels(pixels, sparse.channels, mask, "ss", denoised=True))


def test_the_errors_behind_the_gain_name_every_recovery_scored():
    albedo, shading = textured_scene(h=48, w=64)
    lattice = (albedo * shading)[0::2, 0::2]
    errors = guides.lattice_errors(lattice, albedo[0::2, 0::2], against=("ss", "tv"))
    assert set(errors) == {"ss", "tv", "guided"}
    assert errors["guided"] < min(errors["ss"], errors["tv"])
    assert set(guides.lattice_errors(lattice, against=("ss",))) == {"ss"}  # no albedo: no guided recovery
    assert guides.guide_gain(lattice, albedo[0::2, 0::2], against=("ss", "tv")) == pytest.approx(
        10 * np.log10(min(errors["ss"], errors["tv"]) / errors["guided"]))
