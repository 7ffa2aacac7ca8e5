"""Animations through `cvr render --frames` and `cvr recover`: the lattice moves with the frame and each frame is
recovered with its neighbours (real Cycles renders of the demo volume, the installed command)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import save_moving_camera_blend  # noqa: E402
from commands import cvr  # noqa: E402
from cvr import operators, solvers  # noqa: E402
from cvr.operators import demo_scene  # noqa: E402
from cvr.solvers.io import image_io  # noqa: E402

SIZE = dict(width=48, height=28, samples=4)


def save_volume(path, *, cut_at=None):
    """The demo volume held still over frames 1-4 (its camera and cloud do not move); with ``cut_at``, a camera
    marker there switches to a second camera (a new shot)."""
    scene = demo_scene.build_demo_scene(**SIZE)
    scene.frame_start, scene.frame_end = 1, 4
    if cut_at is not None:
        other = scene.camera.copy()
        other.location.x += 0.4
        scene.collection.objects.link(other)
        scene.timeline_markers.new("A", frame=1).camera = scene.camera
        scene.timeline_markers.new("B", frame=cut_at).camera = other
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    folder = tmp_path_factory.mktemp("still")
    blend = save_volume(folder / "still.blend")
    scene = demo_scene.build_demo_scene(**{**SIZE, "samples": 128})
    reference = operators.render_sparse(scene, 1.0, backend="mask")
    return blend, solvers.combined_rgb(reference.pixels, reference.channels)


def combined(path):
    pixels, names, _ = image_io.read_image(path)
    return solvers.combined_rgb(pixels, names)


def mask_of(path):
    pixels, names, _ = image_io.read_image(path)
    return pixels[..., names.index("Mask.V")] > 0


def test_a_still_shot_renders_every_pixel_once_in_four_frames_and_each_frame_gains_from_them(still, tmp_path):
    blend, reference = still
    result = cvr("render", blend, "-o", tmp_path / "on_####.exr", "--frames", "1-4", "--keep-sparse", tmp_path / "sp")
    assert result.returncode == 0, result.stderr
    assert "temporal: on, 2 frames each side" in result.stdout
    assert "nothing moves on screen" in result.stdout
    assert "note: temporal: 3 neighbouring frames" in result.stdout  # frame 2: 1, 3 and 4
    rendered = [mask_of(tmp_path / "sp" / f"on_{n:04d}.sparse.exr") for n in range(1, 5)]
    assert (np.sum(rendered, axis=0) == 1).all(), "four frames of a moving 2x2 lattice render each pixel once"
    off = cvr("render", blend, "-o", tmp_path / "off_####.exr", "--frames", "1-4", "--temporal", "off",
              "--keep-sparse", tmp_path / "sp")
    assert off.returncode == 0, off.stderr
    assert "temporal: off (as asked" in off.stdout
    fixed = [mask_of(tmp_path / "sp" / f"off_{n:04d}.sparse.exr") for n in range(1, 5)]
    assert all(np.array_equal(m, fixed[0]) for m in fixed), "alone, every frame renders the still's lattice"
    for n in range(1, 5):
        with_neighbours = solvers.display_psnr(reference, combined(tmp_path / f"on_{n:04d}.exr"))
        alone = solvers.display_psnr(reference, combined(tmp_path / f"off_{n:04d}.exr"))
        assert with_neighbours > alone + 0.5, f"frame {n}: {with_neighbours:.2f} dB with neighbours, {alone:.2f} alone"


def test_sparse_files_recovered_in_two_farm_chunks_equal_the_one_step_render(still, tmp_path):
    blend, _ = still
    one = cvr("render", blend, "-o", tmp_path / "one_####.exr", "--frames", "1-4")
    assert one.returncode == 0, one.stderr
    for chunk in ("1-2", "3-4"):
        sparse = cvr("render", blend, "-o", tmp_path / "sparse_####.exr", "--frames", chunk, "--animation", "1-4",
                     "--sparse-only")
        assert sparse.returncode == 0, sparse.stderr
    first = cvr("recover", tmp_path / "sparse_0001.exr", tmp_path / "sparse_0002.exr", "-o", tmp_path / "r_####.exr",
                "--neighbours", tmp_path / "sparse_0003.exr", tmp_path / "sparse_0004.exr")
    assert first.returncode == 0, first.stderr
    assert not (tmp_path / "r_0003.exr").exists(), "a neighbour is read, not recovered"
    second = cvr("recover", tmp_path / "sparse_0003.exr", tmp_path / "sparse_0004.exr", "-o", tmp_path / "r_####.exr",
                 "--neighbours", tmp_path / "sparse_0001.exr", tmp_path / "sparse_0002.exr",
                 tmp_path / "sparse_0005.exr")
    assert second.returncode == 0, second.stderr
    assert "sparse_0005.exr is not there" in second.stderr
    for n in range(1, 5):
        assert np.abs(image_io.read_image(tmp_path / f"r_{n:04d}.exr")[0]
                      - image_io.read_image(tmp_path / f"one_{n:04d}.exr")[0]).max() < 1e-5
    # a frame missing from the sequence is named and its neighbours are recovered without it
    (tmp_path / "sparse_0002.exr").unlink()
    gap = cvr("recover", tmp_path / "sparse_####.exr", "-o", tmp_path / "g_####.exr")
    assert gap.returncode == 0, gap.stderr
    assert "frame(s) 2 missing: frames 1 and 3 are recovered without them" in gap.stderr
    assert sorted(p.name for p in tmp_path.glob("g_*.exr")) == ["g_0001.exr", "g_0003.exr", "g_0004.exr"]
    assert "temporal: the frame alone" in gap.stdout  # frame 1: its only neighbours were beyond the gap


def test_a_resumed_render_renders_the_samples_of_the_windows_again_and_equals_an_uninterrupted_one(still, tmp_path):
    blend, _ = still
    whole = cvr("render", blend, "-o", tmp_path / "w_####.exr", "--frames", "1-4")
    assert whole.returncode == 0, whole.stderr
    for n in (1, 2, 4):  # as if the run had died while frame 3's window was open
        (tmp_path / f"r_{n:04d}.exr").write_bytes((tmp_path / f"w_{n:04d}.exr").read_bytes())
    kept = {n: (tmp_path / f"r_{n:04d}.exr").stat().st_mtime_ns for n in (1, 2, 4)}
    resumed = cvr("render", blend, "-o", tmp_path / "r_####.exr", "--frames", "1-4")
    assert resumed.returncode == 0, resumed.stderr
    assert resumed.stdout.count("exists, kept; its samples are rendered again") == 3, resumed.stdout
    assert {n: (tmp_path / f"r_{n:04d}.exr").stat().st_mtime_ns for n in (1, 2, 4)} == kept  # not written again
    assert "note: temporal: 3 neighbouring frames" in resumed.stdout
    assert np.abs(image_io.read_image(tmp_path / "r_0003.exr")[0]
                  - image_io.read_image(tmp_path / "w_0003.exr")[0]).max() < 1e-5
    # frames 1 and 2 written, 3 and 4 not: frame 1 is out of every unwritten frame's window (radius 2)
    for n in (3, 4):
        (tmp_path / f"r_{n:04d}.exr").unlink()
    again = cvr("render", blend, "-o", tmp_path / "r_####.exr", "--frames", "1-4", "--temporal", "1")
    assert again.returncode == 0, again.stderr
    assert "frame 1: " in again.stdout and "r_0001.exr exists, skipped" in again.stdout
    assert "r_0002.exr exists, kept" in again.stdout


def test_a_camera_marker_starts_a_new_shot(tmp_path):
    blend = save_volume(tmp_path / "cut.blend", cut_at=3)
    result = cvr("render", blend, "-o", tmp_path / "c_####.exr", "--frames", "1-4")
    assert result.returncode == 0, result.stderr
    notes = [line for line in result.stdout.splitlines() if "note: temporal" in line]
    assert len(notes) == 4
    assert "a cut after this frame" in notes[1] and "a cut before this frame" in notes[2]
    assert "nothing moves on screen" not in result.stdout  # the camera changes at the cut


def test_surfaces_are_recovered_alone_unless_asked_and_then_follow_their_vector_pass(tmp_path):
    blend = save_moving_camera_blend(tmp_path / "moving.blend", width=40, height=30)
    result = cvr("render", blend, "-o", tmp_path / "a_####.exr", "--frames", "1-3", "--keep-sparse", tmp_path / "sp")
    assert result.returncode == 0, result.stderr
    assert "temporal: off (surfaces:" in result.stdout and "note: temporal" not in result.stdout
    fixed = [mask_of(tmp_path / "sp" / f"a_{n:04d}.sparse.exr") for n in range(1, 4)]
    assert all(np.array_equal(m, fixed[0]) for m in fixed), "recovered alone, every frame keeps the still's lattice"
    asked = cvr("render", blend, "-o", tmp_path / "m_####.exr", "--frames", "1-3", "--temporal", "2")
    assert asked.returncode == 0, asked.stderr
    assert "temporal: on, 2 frames each side (up to 2 frames on each side, as asked" in asked.stdout
    assert "nothing moves on screen" not in asked.stdout
    assert asked.stdout.count("note: temporal: 2 neighbouring frames, motion from the Vector pass") == 3
    for n in range(1, 4):
        pixels, names, _ = image_io.read_image(tmp_path / f"m_{n:04d}.exr")
        assert np.isfinite(pixels).all()
        assert "ViewLayer.Vector.X" in names, "the frame carries the motion its window followed"
    assert "ViewLayer.Vector.X" not in image_io.read_image(tmp_path / "a_0001.exr")[1], "not asked, not rendered"
