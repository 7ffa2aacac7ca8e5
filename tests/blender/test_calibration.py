"""The camera back-end puts every pixel where it belongs, and checks that itself on each Blender build.

The probe is the calibration scene: an emissive plane whose colour at each full-frame
pixel encodes that pixel's column and row, so a rendered sparse pixel says exactly where
it was traced.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import diff, fingerprint  # noqa: E402
from cvr import operators  # noqa: E402
from cvr.operators.render import calibration, camera_backend  # noqa: E402

ORIGINAL_TEXELS = camera_backend.mapping_texels


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty cache folder and no verdict in memory: the next check calibrates."""
    monkeypatch.setenv("CVR_CACHE_DIR", str(tmp_path))
    calibration.forget()
    yield tmp_path
    calibration.forget()


@pytest.fixture
def probe():
    """The position-coded calibration scene at 48x36, removed afterwards."""
    scene, blocks = calibration._calibration_scene((36, 48))
    yield scene
    for collection, block in blocks:
        if block.name in collection:
            collection.remove(block)


def misplaced(sparse) -> int:
    red = sparse.channels.index(next(c for c in sparse.channels if c.endswith("Combined.R")))
    indices = np.flatnonzero(sparse.mask.ravel())
    values = sparse.pixels.reshape(-1, sparse.pixels.shape[-1])[indices]
    return calibration.misplaced_pixels(values[:, red:red + 2], indices, sparse.shape)


def shifted_texels(indices, width, compact, block=2):
    """A mapping one column off: the kind of silent error a Blender release can introduce."""
    texels = ORIGINAL_TEXELS(indices, width, compact, block).copy()
    texels[..., 0] += 1
    return texels


def flipped_texels(indices, width, compact, block=2):
    """The mapping file upside down: what a release that counts texture rows from the other end sees."""
    return ORIGINAL_TEXELS(indices, width, compact, block)[::-1].copy()


@pytest.mark.parametrize("backend", ["camera", "auto"])
@pytest.mark.parametrize("distribution", ["lps", "random"])
def test_probe_has_no_misplaced_pixels(probe, backend, distribution):
    sparse = operators.render_sparse(probe, 0.3, distribution=distribution, seed=5, backend=backend)
    assert sparse.backend == "camera"
    assert sparse.count == round(0.3 * 36 * 48)
    assert misplaced(sparse) == 0
    # the probe does see a misplacement: the same values checked against the next column
    assert misplaced(type(sparse)(**{**sparse.__dict__, "mask": np.roll(sparse.mask, 1, axis=1),
                                     "pixels": np.roll(sparse.pixels, 1, axis=1)})) == sparse.count


def test_simplify_does_not_shrink_the_mapping(probe):
    probe.render.use_simplify = True
    probe.cycles.texture_limit_render = "128"
    if hasattr(probe.cycles, "texture_resolution_render"):  # Blender 5.3
        probe.cycles.texture_resolution_render = 0.25
    sparse = operators.render_sparse(probe, 0.6, distribution="random", backend="camera")
    assert misplaced(sparse) == 0


def test_the_lookup_does_not_trust_the_row_convention(fresh_cache, monkeypatch):
    monkeypatch.setattr(camera_backend, "mapping_texels", flipped_texels)
    check = calibration.run_calibration()
    assert check.ok
    assert check.misplaced == 0


def test_calibration_passes_once_per_build_and_is_cached(fresh_cache, monkeypatch):
    runs = []
    original = calibration.run_calibration
    monkeypatch.setattr(calibration, "run_calibration", lambda **kw: runs.append(1) or original(**kw))
    lines = []
    first = calibration.camera_check(lines.append)
    assert first.ok
    assert first.misplaced == 0
    assert first.checked > 400
    assert first.blender == bpy.app.version_string
    print(f"calibration on Blender {first.blender}: {first.checked} pixels, {first.seconds:.3f} s")
    assert first.seconds < 5.0  # measured 0.1-0.2 s here; a generous bound, not a speed target
    assert lines
    assert "once" in lines[0]
    cached = json.loads((fresh_cache / calibration.CACHE_FILE).read_text())
    (entry,) = cached.values()
    assert entry["ok"]
    assert bpy.app.version_string in next(iter(cached))
    calibration.forget()  # a new process: the verdict comes from the cache file
    assert calibration.camera_check() == first
    operators.render_sparse(_scene(), 0.2, backend="camera")
    assert runs == [1]


def _scene():
    from blender_scenes import emission_plane_scene

    return emission_plane_scene()


def test_a_broken_mapping_is_caught_and_never_renders_silently(fresh_cache, monkeypatch):
    scene = _scene()
    monkeypatch.setattr(camera_backend, "mapping_texels", shifted_texels)
    before = fingerprint(scene)
    with pytest.raises(operators.SparseRenderError) as error:
        operators.render_sparse(scene, 0.3, backend="camera")
    message = str(error.value)
    assert "\n" not in message
    assert f"Blender {bpy.app.version_string}" in message
    assert "grid" in message
    assert "mask" in message
    sparse = operators.render_sparse(scene, 0.3, backend="auto")
    assert sparse.backend == "mask"
    assert any(f"Blender {bpy.app.version_string}" in note for note in sparse.notes)
    assert operators.render_sparse(scene, 0.25, distribution="grid").backend == "grid"
    assert diff(before, fingerprint(scene)) == []
    assert not calibration.known_check().ok


def test_calibration_leaves_nothing_behind(fresh_cache):
    scene = _scene()
    before = fingerprint(scene)
    names = {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in ("scenes", "images", "texts")}
    assert calibration.run_calibration().ok
    assert diff(before, fingerprint(scene)) == []
    assert names == {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in ("scenes", "images", "texts")}
