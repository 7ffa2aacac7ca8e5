"""`cvr render` on a real .blend file, run as the installed command."""

import hashlib

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import diffuse_checker_scene, save_moving_camera_blend  # noqa: E402
from commands import cvr  # noqa: E402
from cvr import solvers  # noqa: E402
from cvr.operators import advice  # noqa: E402
from cvr.solvers.io import image_io
from cvr.solvers import masks  # noqa: E402


@pytest.fixture(scope="module")
def blend(tmp_path_factory):
    return save_moving_camera_blend(tmp_path_factory.mktemp("blend") / "scene.blend")


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_render_exr_keeps_passes_and_leaves_the_blend_alone(blend, tmp_path):
    before = (digest(blend), blend.stat().st_mtime_ns)
    out = tmp_path / "frame_##.exr"
    result = cvr("render", blend, "-o", out, "--fraction", 0.3, "--frames", "1-2", "--keep-sparse", tmp_path / "sp")
    assert result.returncode == 0, result.stderr
    assert "frame 1: rendered 360 of 40x30 pixels" in result.stdout
    assert "camera back-end" in result.stdout
    frames = [image_io.read_image(tmp_path / f"frame_{n:02d}.exr") for n in (1, 2)]
    for pixels, names, _ in frames:
        assert pixels.shape[:2] == (30, 40)
        assert {"ViewLayer.Combined.R", "ViewLayer.Depth.Z"} <= set(names)
        assert np.isfinite(pixels).all()
    assert np.abs(frames[0][0][..., :3] - frames[1][0][..., :3]).mean() > 0.01  # the camera moved
    sparse, names, _ = image_io.read_image(tmp_path / "sp" / "frame_01.sparse.exr")
    mask = sparse[..., names.index("Mask.V")] > 0
    assert np.array_equal(mask, masks.lps_mask((30, 40), 0.3))
    assert (digest(blend), blend.stat().st_mtime_ns) == before


def test_render_png_and_upscale(blend, tmp_path):
    out = tmp_path / "up.png"
    result = cvr("render", blend, "-o", out, "--scale", 2)
    assert result.returncode == 0, result.stderr
    assert "grid back-end" in result.stdout
    pixels, _, _ = image_io.read_image(out)
    assert pixels.shape[:2] == (60, 80)


@pytest.mark.parametrize("args,message", [
    (["missing.blend"], "no such file"),
    (["{blend}", "--frames", "1-3"], "needs #"),
    (["{blend}", "--frames", "3-1"], "before the first"),
    (["{blend}", "--backend", "grid", "--distribution", "random"], "grid"),
    (["{blend}", "--guides", "on", "--denoise", "off"], "--denoise on"),
])
def test_render_errors(blend, tmp_path, args, message):
    args = [str(a).format(blend=blend) for a in args]
    out = tmp_path / "out.exr"
    result = cvr("render", *args, "-o", out)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_render_refuses_an_upscale_too_large_for_memory_before_rendering(blend, tmp_path):
    out = tmp_path / "huge.exr"
    result = cvr("render", blend, "-o", out, "--scale", 2000)  # 80000x60000 from the 40x30 scene
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("cvr render: error: --scale 2000: 80000x60000 is too large")
    assert "rendered" not in result.stdout  # refused before any pixel rendered
    assert not out.exists()


def test_output_paths_starting_with_slashes_are_relative_to_the_blend_file(tmp_path):
    folder = tmp_path / "shot"
    folder.mkdir()
    blend = save_moving_camera_blend(folder / "scene.blend")
    result = cvr("render", blend, "-o", "//frames/f_##.exr", "--frames", "1", "--keep-sparse", "//sparse",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (folder / "frames" / "f_01.exr").is_file()
    assert (folder / "sparse" / "f_01.sparse.exr").is_file()


def test_render_a_surface_with_the_albedo_guide(tmp_path):
    diffuse_checker_scene(width=96, height=54, samples=16)
    blend = tmp_path / "checker.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    out = tmp_path / "frame.exr"
    result = cvr("render", blend, "-o", out, "--guide-samples", 4)  # every choice at its default
    assert result.returncode == 0, result.stderr
    # the reasons printed match the choices made
    assert f"denoise the samples: on ({advice.on_surfaces()})" in result.stdout
    assert f"albedo guide: auto ({advice.GUIDES_FROM_THE_FRAME})" in result.stdout
    assert "  note: albedo guide on: held-out samples: the guided recovery predicts them" in result.stdout
    assert "rendering the albedo guide (4 samples" in result.stdout
    assert "guided by the albedo: ViewLayer" in result.stdout
    frame, names, _ = image_io.read_image(out)
    assert frame.shape[:2] == (54, 96)
    # the farm path: the samples and the guide in a file, recovered elsewhere into the same frame
    sparse = tmp_path / "frame.sparse.exr"
    result = cvr("render", blend, "-o", sparse, "--denoise", "on", "--guide-samples", 4, "--sparse-only")
    assert result.returncode == 0, result.stderr
    recovered = tmp_path / "recovered.exr"
    result = cvr("recover", sparse, "-o", recovered)
    assert result.returncode == 0, result.stderr
    again, again_names, _ = image_io.read_image(recovered)
    combined = [names.index(f"ViewLayer.Combined.{c}") for c in "RGB"]
    assert np.allclose(again[..., [again_names.index(names[i]) for i in combined]], frame[..., combined], atol=1e-4)
    quiet = cvr("render", blend, "-o", tmp_path / "plain.exr", "--denoise", "off")
    assert quiet.returncode == 0, quiet.stderr
    assert "albedo guide" not in quiet.stdout  # nothing to say when it is neither asked for nor on


def test_a_damaged_sparse_file_is_rendered_again_on_resume_and_whole_ones_are_kept(blend, tmp_path):
    out = tmp_path / "sparse" / "f_#.sparse.exr"
    first = cvr("render", blend, "--sparse-only", "-o", out, "--frames", "1-3", "--fraction", 0.3)
    assert first.returncode == 0, first.stderr
    files = [tmp_path / "sparse" / f"f_{n}.sparse.exr" for n in (1, 2, 3)]
    whole = solvers.read_sparse(files[1])
    files[1].write_bytes(files[1].read_bytes()[: files[1].stat().st_size // 2])  # truncated on the way to shared storage
    kept = {path: path.stat().st_mtime_ns for path in (files[0], files[2])}

    again = cvr("render", blend, "--sparse-only", "-o", out, "--frames", "1-3", "--fraction", 0.3)
    assert again.returncode == 0, again.stderr
    assert f"frame 1: {files[0]} exists, skipped" in again.stdout
    assert "frame 2: the existing file cannot be used (the file is damaged or truncated" in again.stdout
    assert "frame 2: rendered 360 of 40x30 pixels" in again.stdout
    assert {path: path.stat().st_mtime_ns for path in kept} == kept
    redone = solvers.read_sparse(files[1])  # whole again: the same samples as the first time
    assert np.array_equal(redone.pixels, whole.pixels) and np.array_equal(redone.mask, whole.mask)


def test_the_watching_blender_lets_go_of_the_scene_it_opened_and_leaves_the_file_alone(blend):
    """Under ``--stall-limit`` the command runs in a Blender of its own, which opens the .blend again: the one
    watching it frees what it loaded, so a farm node does not hold a large scene twice."""
    import subprocess
    import sys

    before = (digest(blend), blend.stat().st_mtime_ns)
    code = ("import bpy\nfrom cvr.cvr_addon import watchdog\n"
            f"bpy.ops.wm.open_mainfile(filepath={str(blend)!r}, load_ui=False)\n"
            "loaded = len(bpy.data.objects), len(bpy.data.meshes) + len(bpy.data.cameras)\n"
            "watchdog._let_go_of_the_scene()\n"
            "left = len(bpy.data.objects), len(bpy.data.meshes) + len(bpy.data.cameras)\n"
            "print((loaded, left, len(bpy.data.scenes)))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded, left, scenes = eval(done.stdout.strip().splitlines()[-1])
    assert loaded[0] > 0 and loaded[1] > 0
    assert left == (0, 0) and scenes >= 1
    assert "keeps the scene in memory" not in done.stderr
    assert (digest(blend), blend.stat().st_mtime_ns) == before
