"""The adaptive second pass renders only new pixels, where the first recovery was least certain."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import emission_plane_scene  # noqa: E402
from cvr import operators, solvers  # noqa: E402
from cvr.operators.render import adaptive  # noqa: E402
from scipy import ndimage  # noqa: E402


@pytest.fixture(scope="module")
def passes():
    scene = emission_plane_scene(width=64, height=48, samples=4)
    first = operators.render_sparse(scene, 0.15, distribution="lps")
    second = adaptive.adaptive_refine(scene, first, 0.10)
    full = operators.render_sparse(scene, 1.0, backend="mask")
    scene.cycles.seed = 5
    other = operators.render_sparse(scene, 1.0, backend="mask")  # the noise between two renders
    scene.cycles.seed = 0
    return scene, first, second, (full, other)


def test_only_new_pixels_are_rendered_and_the_first_pass_is_kept_bit_for_bit(passes):
    _, first, second, _ = passes
    new = second.mask & ~first.mask
    assert second.rendered == new.sum() == round(0.10 * first.mask.size)
    assert np.array_equal(second.mask, first.mask | new)
    assert np.array_equal(second.pixels[first.mask], first.pixels[first.mask])  # bit-identical
    assert second.backend == "camera"  # a sparse render of the new pixels only, not a full frame
    assert np.array_equal(second.pixels[~second.mask], np.zeros_like(second.pixels[~second.mask]))


def test_the_new_pixels_hold_the_scene_and_sit_where_it_changes(passes):
    _, first, second, (full, other) = passes
    new = second.mask & ~first.mask
    combined = solvers.combined_channels(full.channels)[:3]
    difference = np.abs(second.pixels[new][:, combined] - full.pixels[new][:, combined]).mean()
    noise = np.abs(other.pixels[new][:, combined] - full.pixels[new][:, combined]).mean()
    assert difference < 1.3 * noise  # the right pixels: they differ from a full render by its noise only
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


def test_render_compressive_spends_the_adaptive_share_in_a_second_pass(passes):
    scene = passes[0]
    frame = operators.render_compressive(scene, fraction=0.25, adaptive=0.4)
    n = frame.sparse.mask.size
    assert abs(frame.sparse.count - 0.25 * n) <= 1
    assert frame.sparse.rendered == frame.sparse.count - round(0.15 * n)  # the second pass: 10% of the frame
    with pytest.raises(operators.SparseRenderError, match="off the lattice"):
        operators.render_compressive(scene, fraction=0.25, distribution="grid", adaptive=0.4)
    with pytest.raises(operators.SparseRenderError, match="adaptive share"):
        operators.render_compressive(scene, fraction=0.25, adaptive=0.95)
