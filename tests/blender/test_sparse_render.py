"""Sparse rendering with real Cycles renders of tiny scenes.

Rendered values are compared statistically: a correct sparse pixel differs
from the full render's pixel by Monte-Carlo noise only, so its mean absolute
difference is that of two full renders with different seeds; a pixel traced
in the wrong place differs by the image's own variation, many times more.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import diff, eevee_engine, emission_plane_scene, fingerprint  # noqa: E402
from cvr import operators, solvers  # noqa: E402
from cvr.operators.render import camera_backend, render_passes  # noqa: E402
from cvr.solvers import masks  # noqa: E402
from cvr.solvers.perceptual import encode  # noqa: E402


def full_render(scene, seed=0):
    scene.cycles.seed = seed
    try:
        return operators.render_sparse(scene, 1.0, backend="mask")
    finally:
        scene.cycles.seed = 0


def assert_matches_full(scene, sparse, *, slack=1.3):
    """The sparse pixels agree with a full render at those pixels within its noise."""
    a = full_render(scene, seed=11).pixels
    b = full_render(scene, seed=12).pixels
    m = sparse.mask
    colour = slice(0, 3)
    noise = np.abs(b[m][:, colour] - a[m][:, colour]).mean()
    error = np.abs(sparse.pixels[m][:, colour] - a[m][:, colour]).mean()
    misplaced = np.abs(sparse.pixels[m][:, colour] - np.roll(a, 1, axis=1)[m][:, colour]).mean()
    assert error < slack * noise + 1e-5, (error, noise)
    assert misplaced > 5 * noise, (misplaced, noise)


@pytest.fixture
def scene():
    return emission_plane_scene()


@pytest.fixture
def render_sizes(monkeypatch):
    """The render resolution of each Blender render the test makes, in order (the sparse camera's calibration,
    made once per Blender build by whichever test uses the camera first, is made before counting)."""
    from cvr.operators.render import calibration

    calibration.camera_check()
    sizes = []
    original = render_passes.run_render

    def spy(render_scene):
        sizes.append((render_scene.render.resolution_x, render_scene.render.resolution_y))
        return original(render_scene)

    monkeypatch.setattr(render_passes, "run_render", spy)
    return sizes


def test_camera_backend_renders_the_chosen_pixels(scene):
    sparse = operators.render_sparse(scene, 0.3, distribution="lps", backend="camera")
    assert sparse.backend == "camera"
    assert sparse.count == masks.pixel_count(sparse.shape, 0.3)
    assert np.array_equal(sparse.mask, masks.lps_mask(sparse.shape, 0.3))
    assert np.all(sparse.pixels[~sparse.mask] == 0)
    assert_matches_full(scene, sparse)


def test_compact_render_costs_pixels_not_frame(scene, render_sizes):
    sizes = render_sizes
    sparse = operators.render_sparse(scene, 0.1, distribution="random", backend="camera")
    (w, h), = sizes
    assert sparse.count <= w * h < sparse.count + w
    assert w * h < 0.15 * sparse.shape[0] * sparse.shape[1]


@pytest.mark.parametrize("setup", ["shift_vertical_fit", "orthographic", "non_square_pixels",
                                   "depth_of_field", "camera_motion_blur"])
def test_custom_camera_reproduces_builtin_camera(scene, setup):
    camera = scene.camera.data
    if setup == "shift_vertical_fit":
        camera.sensor_fit = "VERTICAL"
        camera.sensor_height = 20.0
        camera.shift_x, camera.shift_y = 0.15, -0.1
        camera.lens = 40.0
    elif setup == "orthographic":
        camera.type = "ORTHO"
        camera.ortho_scale = 7.0
        camera.shift_x = 0.1
    elif setup == "non_square_pixels":
        scene.render.pixel_aspect_x = 2.0
        scene.render.pixel_aspect_y = 1.0
        camera.shift_y = 0.05
    elif setup == "depth_of_field":
        camera.dof.use_dof = True
        camera.dof.focus_distance = 3.0
        camera.dof.aperture_fstop = 0.4
        camera.dof.aperture_blades = 5
        scene.cycles.samples = 32
    else:
        scene.render.use_motion_blur = True
        scene.render.motion_blur_shutter = 1.0
        obj = scene.camera
        obj.location = (0.0, 0.0, 5.0)
        obj.keyframe_insert("location", frame=1)
        obj.location = (0.6, 0.0, 5.0)
        obj.keyframe_insert("location", frame=2)
        scene.frame_set(1)
        scene.cycles.samples = 32
    sparse = operators.render_sparse(scene, 0.5, distribution="random", seed=3, backend="camera")
    assert_matches_full(scene, sparse)


def test_depth_pass_is_z_depth_like_the_builtin_camera(scene):
    scene.view_layers[0].use_pass_z = True
    sparse = operators.render_sparse(scene, 0.4, backend="camera")
    full = full_render(scene)
    z = sparse.channels.index("ViewLayer.Depth.Z")
    m = sparse.mask
    relative = np.abs(sparse.pixels[m][:, z] / full.pixels[m][:, z] - 1)
    assert np.median(relative) < 1e-3
    assert sparse.pixels[m][:, z].std() > 0.01  # the tilted plane's depth varies


def test_all_passes_come_back(scene):
    layer = scene.view_layers[0]
    layer.use_pass_normal = True
    layer.use_pass_diffuse_color = True
    aov = layer.aovs.add()
    aov.name = "Mark"
    sparse = operators.render_sparse(scene, 0.25, backend="camera")
    groups = solvers.pass_groups(sparse.channels)
    assert {"ViewLayer.Combined", "ViewLayer.Normal", "ViewLayer.Mark"} <= set(groups)
    # Blender 4.5 writes the short pass names into a multilayer EXR, 5.x the long ones
    assert {"ViewLayer.Diffuse Color", "ViewLayer.DiffCol"} & set(groups)
    normal = sparse.passes()["ViewLayer.Normal"][sparse.mask]
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0, atol=1e-3)


@pytest.mark.parametrize("factor", [2, 3])
def test_grid_backend_renders_the_lattice_pixels(scene, factor):
    scene.cycles.pixel_filter_type = "BLACKMAN_HARRIS"
    scene.cycles.filter_width = 1.5
    scene.cycles.samples = 32
    scene.render.resolution_x, scene.render.resolution_y = 48, 36
    sparse = operators.render_sparse(scene, 1 / factor**2, distribution="grid")
    assert sparse.backend == "grid"
    assert np.array_equal(sparse.mask, masks.grid_mask(sparse.shape, factor))
    assert_matches_full(scene, sparse)


@pytest.mark.parametrize("fraction, factor, renders", [(1 / 2, 2, 2), (3 / 4, 2, 3), (2 / 9, 3, 2)])
def test_grid_backend_renders_a_union_of_shifted_lattices(scene, fraction, factor, renders, render_sizes):
    scene.cycles.pixel_filter_type = "BLACKMAN_HARRIS"  # a box cannot be narrowed exactly (grid_backend)
    scene.cycles.filter_width = 1.5
    scene.cycles.samples = 32
    scene.render.resolution_x, scene.render.resolution_y = 48, 36
    lines = []
    sparse = operators.render_sparse(scene, fraction, distribution="grid", report=lines.append)
    assert sparse.backend == "grid"
    assert render_sizes == [(48 // factor, 36 // factor)] * renders  # one low-resolution render per lattice
    assert f"rendering lattice {renders} of {renders}" in lines
    assert np.array_equal(sparse.mask, masks.make_mask(sparse.shape, fraction, "grid"))
    assert sparse.count == round(fraction * 48 * 36)
    assert_matches_full(scene, sparse)
    # a mask that is such a union renders the same way: the same renders, the same seeds, the same values
    again = operators.render_sparse(scene, mask=sparse.mask, backend="grid")
    assert np.array_equal(again.mask, sparse.mask)
    assert np.array_equal(again.pixels, sparse.pixels)


@pytest.mark.parametrize("size", [(48, 36), (47, 35)])
def test_camera_backend_on_a_lattice_computes_its_mapping(scene, size, render_sizes, monkeypatch):
    scene.render.resolution_x, scene.render.resolution_y = size
    sizes = render_sizes
    sparse = operators.render_sparse(scene, 1 / 9, distribution="grid", backend="camera")
    assert np.array_equal(sparse.mask, masks.grid_mask(sparse.shape, 3))
    assert sizes == [(len(range(1, size[0], 3)), len(range(1, size[1], 3)))]
    monkeypatch.undo()
    assert_matches_full(scene, sparse)


def test_grid_backend_with_eevee(scene):
    scene.render.engine = eevee_engine()
    scene.eevee.taa_render_samples = 16
    full = operators.render_sparse(scene, 1.0, backend="mask").pixels[..., :3]
    sparse = operators.render_sparse(scene, 1 / 4, distribution="grid")
    assert sparse.backend == "grid"
    m = sparse.mask
    error = np.abs(sparse.pixels[m][:, :3] - full[m]).mean()
    misplaced = np.abs(sparse.pixels[m][:, :3] - np.roll(full, 1, axis=1)[m]).mean()
    assert error < 0.15 * misplaced, (error, misplaced)  # measured 0.009 against 0.10


def test_progressive_refinement_renders_only_new_pixels(scene, monkeypatch):
    rendered = []
    original = camera_backend.render_pixels

    def spy(setup, indices, shape, **kw):
        rendered.append(np.array(indices))
        return original(setup, indices, shape, **kw)

    monkeypatch.setattr(camera_backend, "render_pixels", spy)
    first = operators.render_sparse(scene, 0.1, distribution="lps")
    second = operators.refine(scene, first, 0.3)
    assert second.rendered == second.count - first.count
    assert len(np.intersect1d(rendered[0], rendered[1])) == 0
    assert np.array_equal(second.mask, masks.lps_mask(first.shape, 0.3))
    assert np.array_equal(second.pixels[first.mask], first.pixels[first.mask])
    assert_matches_full(scene, second)
    with pytest.raises(operators.SparseRenderError, match="larger fraction"):
        operators.refine(scene, second, 0.2)


def _cvr_temp_folders():
    """This process's temporary render folders (other test workers render at the same time)."""
    return set(Path(tempfile.gettempdir()).glob(f"cvr-render-{os.getpid()}-*"))


@pytest.mark.parametrize("backend,distribution", [("camera", "lps"), ("grid", "grid"), ("mask", "random")])
def test_scene_is_untouched_after_success(scene, backend, distribution):
    scene.view_layers[0].use_pass_z = True
    before, folders = fingerprint(scene), _cvr_temp_folders()
    operators.render_sparse(scene, 0.25, distribution=distribution, backend=backend)
    assert diff(before, fingerprint(scene)) == []
    assert _cvr_temp_folders() == folders


@pytest.mark.parametrize("fault", ["error_after_render", "cancelled", "interrupted"])
def test_scene_is_untouched_after_failure_and_cancel(scene, monkeypatch, fault):
    original = render_passes.run_render

    def faulty(render_scene):
        if fault == "cancelled":
            return {"CANCELLED"}
        original(render_scene)
        if fault == "interrupted":
            raise KeyboardInterrupt
        raise RuntimeError("injected fault")

    monkeypatch.setattr(render_passes, "run_render", faulty)
    before, folders = fingerprint(scene), _cvr_temp_folders()
    expected = {"cancelled": operators.RenderCancelled, "interrupted": KeyboardInterrupt,
                "error_after_render": RuntimeError}[fault]
    with pytest.raises(expected):
        operators.render_sparse(scene, 0.3, backend="camera")
    assert diff(before, fingerprint(scene)) == []
    assert _cvr_temp_folders() == folders


def test_no_camera_is_a_clear_error(scene):
    scene.camera = None
    before = fingerprint(scene)
    with pytest.raises(operators.SparseRenderError, match="no camera"):
        operators.render_sparse(scene, 0.3)
    assert diff(before, fingerprint(scene)) == []


def test_panoramic_camera_needs_the_mask_backend(scene):
    scene.camera.data.type = "PANO"
    with pytest.raises(operators.SparseRenderError, match="mask"):
        operators.render_sparse(scene, 0.3, backend="camera")
    sparse = operators.render_sparse(scene, 0.3, backend="auto")
    assert sparse.backend == "mask"
    assert sparse.notes
    assert "panoramic" in sparse.notes[0]


def test_gpu_without_osl_falls_back(scene):
    preferences = bpy.context.preferences.addons["cycles"].preferences
    previous = preferences.compute_device_type
    scene.cycles.device = "GPU"
    preferences.compute_device_type = "CUDA"
    try:
        with pytest.raises(operators.SparseRenderError, match="CUDA.*CPU"):
            operators.choose_backend(scene, "camera", None)
        assert operators.choose_backend(scene, "auto", None)[0] == "mask"
        assert operators.choose_backend(scene, "auto", 2)[0] == "grid"
    finally:
        preferences.compute_device_type = previous


def test_other_engines_use_the_mask_backend(scene):
    scene.render.engine = "BLENDER_WORKBENCH"
    with pytest.raises(operators.SparseRenderError, match="Cycles"):
        operators.choose_backend(scene, "camera", None)
    assert operators.choose_backend(scene, "auto", None)[0] == "mask"


def test_bad_requests_are_clear_errors(scene):
    with pytest.raises(operators.SparseRenderError, match="fraction"):
        operators.render_sparse(scene, 1.5)
    with pytest.raises(operators.SparseRenderError, match="mask is"):
        operators.render_sparse(scene, mask=np.ones((3, 3), bool))
    with pytest.raises(operators.SparseRenderError, match="no pixels"):
        operators.render_sparse(scene, mask=np.zeros((36, 48), bool))
    with pytest.raises(operators.SparseRenderError, match="ordering"):
        operators.render_sparse(scene, 0.3, order=np.arange(36 * 48) + 1)
    with pytest.raises(operators.SparseRenderError, match="back-end"):
        operators.render_sparse(scene, 0.3, backend="magic")
    with pytest.raises(operators.SparseRenderError, match="lattice|grid"):
        operators.render_sparse(scene, 0.3, distribution="random", backend="grid")


def test_recovered_passes_keep_shapes_and_rendered_values(scene):
    scene.view_layers[0].use_pass_z = True
    sparse = operators.render_sparse(scene, 0.3)
    # an interpolating spline (the default smooths noisy samples: tests/library/test_noise.py)
    full = solvers.recover_channels(sparse.pixels, sparse.channels, sparse.mask, "ss", lam=1e-2)
    assert full.shape == sparse.pixels.shape
    assert np.isfinite(full).all()
    z = sparse.channels.index("ViewLayer.Depth.Z")
    rendered_depths = set(np.round(sparse.pixels[sparse.mask][:, z], 4))
    assert set(np.round(full[..., z].ravel(), 4)) <= rendered_depths  # depth is filled, never blended
    rgb = solvers.combined_channels(sparse.channels)[:3]
    # SS fits the rendered pixels closely: their mean is kept in the domain it works in (display-like values)
    seen = encode(full[..., rgb][sparse.mask])
    assert math.isclose(float(seen.mean()), float(encode(sparse.pixels[..., rgb][sparse.mask]).mean()), rel_tol=1e-3)
    linear = solvers.recover_channels(sparse.pixels, sparse.channels, sparse.mask, "ss", lam=1e-2, perceptual=False)
    assert math.isclose(float(linear[..., rgb][sparse.mask].mean()),
                        float(sparse.pixels[..., rgb][sparse.mask].mean()), rel_tol=1e-3)
    assert not np.array_equal(linear[..., rgb], full[..., rgb])
    np.testing.assert_array_equal(linear[..., z], full[..., z])  # data passes are never encoded
