"""The adaptive second pass renders only new pixels, where the first recovery was least certain."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import emission_plane_scene  # noqa: E402
from cvr import operators  # noqa: E402
from cvr.operators import adaptive  # noqa: E402
from scipy import ndimage  # noqa: E402


@pytest.fixture(scope="module")
def passes():
    scene = emission_plane_scene(width=64, height=48, samples=4)
    first = operators.render_sparse(scene, 0.15, distribution="lps")
    second = adaptive.adaptive_refine(scene, first, 0.10)
    full = operators.render_sparse(scene, 1.0, backend="mask")
    return scene, first, second, full


def test_only_new_pixels_are_rendered_and_the_first_pass_is_kept_bit_for_bit(passes):
    _, first, second, _ = passes
    new = second.mask & ~first.mask
    assert second.rendered == new.sum() == round(0.10 * first.mask.size)
    assert np.array_equal(second.mask, first.mask | new)
    assert np.array_equal(second.pixels[first.mask], first.pixels[first.mask])  # bit-identical
    assert second.backend == "camera"  # a sparse render of the new pixels only, not a full frame
    assert np.array_equal(second.pixels[~second.mask], np.zeros_like(second.pixels[~second.mask]))


def test_the_new_pixels_hold_the_scene_and_sit_where_it_changes(passes):
    _, first, second, full = passes
    new = second.mask & ~first.mask
    combined = operators.combined_channels(full.channels)[:3]
    assert np.abs(second.pixels[new][:, combined] - full.pixels[new][:, combined]).mean() < 0.02
    rgb = full.pixels[..., combined]
    edges = ndimage.binary_dilation(np.hypot(*np.gradient(rgb.mean(axis=-1))) > 0.05)
    share_new, share_lps = edges[new].mean(), edges[first.mask].mean()
    print(f"on edges: {share_new:.0%} of the adaptive pixels, {share_lps:.0%} of the LPS pixels")
    assert share_new > 1.5 * share_lps


def test_an_adaptive_pass_needs_pixels_left_and_the_same_frame(passes):
    scene, first, _, _ = passes
    with pytest.raises(operators.SparseRenderError, match="no pixels left"):
        adaptive.adaptive_refine(scene, first, 0.0)
    scene.frame_set(scene.frame_current + 1)
    try:
        with pytest.raises(operators.SparseRenderError, match="first pass is of frame"):
            adaptive.adaptive_refine(scene, first, 0.05)
    finally:
        scene.frame_set(scene.frame_current - 1)


def test_choose_pixels_takes_the_highest_scores_among_the_free():
    score = np.arange(12, dtype=float).reshape(3, 4)
    free = np.ones((3, 4), bool)
    free[2, 3] = False  # the highest score, already rendered
    chosen = adaptive.choose_pixels(score, free, 3)
    assert sorted(np.flatnonzero(chosen)) == [8, 9, 10]
