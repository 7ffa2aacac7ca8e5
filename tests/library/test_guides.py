"""Guided recovery (solvers.methods.guides): texture from a full-resolution albedo, shading from the samples."""

import numpy as np
import pytest

from cvr import solvers
from cvr.solvers.methods import guides
from cvr.solvers import masks


def textured_ramp(h=60, w=80):
    yy, xx = np.mgrid[0:h, 0:w]
    albedo = np.stack([((yy // 3 + xx // 3) % 2) * 0.7 + 0.1] * 3, axis=-1).astype(np.float32)
    albedo[..., 1] *= 0.8  # colour, not grey
    shading = np.stack([1 + 0.01 * xx + 0.02 * yy] * 3, axis=-1).astype(np.float32)
    return albedo, shading


def test_a_texture_on_smooth_light_comes_back_from_its_albedo():
    albedo, shading = textured_ramp()
    colour = albedo * shading
    mask = masks.lps_mask(colour.shape[:2], 0.25)
    sparse = np.where(mask[..., None], colour, 0)
    guided = guides.guided_recover(sparse, mask, albedo, albedo, "ss", lam=1e-2, perceptual=False)
    plain = solvers.recover(sparse, mask, "ss", lam=1e-2, perceptual=False)
    # the spline reproduces the ramp of light; the texture is the guide's (measured 0.005 against 2.4)
    assert np.abs(guided - colour).max() < 0.02
    assert np.abs(plain - colour).max() > 0.5
    assert np.allclose(guided[mask], colour[mask], atol=2e-3)  # rendered pixels kept


def test_without_albedo_it_is_the_plain_recovery():
    albedo, shading = textured_ramp()
    colour = albedo * shading
    mask = masks.lps_mask(colour.shape[:2], 0.25)
    sparse = np.where(mask[..., None], colour, 0)
    black = np.zeros_like(albedo)  # the world, a black material: below the floor
    guided = guides.guided_recover(sparse, mask, black, black, "ss", lam=1e-2, perceptual=False)
    plain = solvers.recover(sparse, mask, "ss", lam=1e-2, perceptual=False)
    assert np.allclose(guided, plain, atol=1e-4)


def test_unrendered_samples_albedo_is_ignored():
    albedo, shading = textured_ramp()
    colour = albedo * shading
    mask = masks.lps_mask(colour.shape[:2], 0.25)
    garbage = np.where(mask[..., None], albedo, np.float32(np.nan))
    out = guides.guided_recover(np.where(mask[..., None], colour, 0), mask, garbage, albedo, "ss", lam=1e-2)
    assert np.isfinite(out).all()


def test_bad_input():
    albedo, shading = textured_ramp()
    mask = np.ones(albedo.shape[:2], bool)
    with pytest.raises(ValueError, match="same shape|one shape"):
        guides.guided_recover(albedo, mask, albedo[:, :-1], albedo)
    with pytest.raises(ValueError, match="floor"):
        guides.guided_recover(albedo, mask, albedo, albedo, floor=0)


def test_each_view_layer_is_guided_by_its_own_albedo():
    albedo, shading = textured_ramp(30, 40)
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

    albedo, shading = textured_ramp(30, 40)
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
    assert np.abs(out[..., :3] - colour).mean() < 0.05 and np.allclose(out[..., 3], 1)
