"""Batch and farm: frame sequences, sparse-only renders recovered later, resume, damaged files.

The Flamenco job type runs on a real Manager and Worker in tests/farm/test_flamenco.py."""

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from commands import cvr
from cvr.cvr_addon.render_commands import RenderCommandError, parse_frames
from cvr.solvers.io import image_io
from cvr.solvers import masks
from cvr.solvers.io.sparse_file import SparseFileError, read_sparse, write_sparse
from cvr.solvers import synthetic

HERE = Path(__file__).resolve().parent
HELPERS = HERE.parent / "helpers"
ROOT = HERE.parents[1]
#: Blender's command line, played by the bpy module (tests/helpers/bpy_blender.py)
BLENDER = [sys.executable, str(HELPERS / "bpy_blender.py")]


@pytest.fixture(scope="module")
def blend(tmp_path_factory):
    pytest.importorskip("bpy")
    from blender_scenes import save_moving_camera_blend

    return save_moving_camera_blend(tmp_path_factory.mktemp("blend") / "scene.blend")


def read(path):
    return image_io.read_image(path)[:2]


def test_frames_ranges_steps_and_lists():
    assert parse_frames("7") == [7]
    assert parse_frames("1-5") == [1, 2, 3, 4, 5] == parse_frames("1..5")
    assert parse_frames("1-9:4") == [1, 5, 9]
    assert parse_frames("1,4-6, 10") == [1, 4, 5, 6, 10]
    for bad in ("5-1", "a-b", "1-5:0", ""):
        with pytest.raises(RenderCommandError):
            parse_frames(bad)


def test_sparse_file_round_trip(tmp_path):
    shape = (24, 32)
    mask = masks.lps_mask(shape, 0.3)
    pixels = np.where(mask[..., None], synthetic.volume_image(shape), 0).astype(np.float32)
    settings = {"frame": 12, "fraction": 0.3, "distribution": "lps", "seed": 4, "method": "tv",
                "method_options": {"eps": 0.01}, "resolution": "32x24", "camera": "Camera", "backend": "camera"}
    path = write_sparse(tmp_path / "f.sparse.exr", pixels, ["L.Combined.R", "L.Combined.G", "L.Combined.B"], mask,
                        settings)
    sparse = read_sparse(path)
    assert sparse.channels == ["L.Combined.R", "L.Combined.G", "L.Combined.B"]
    assert np.array_equal(sparse.mask, mask) and np.array_equal(sparse.pixels, pixels)
    assert sparse.settings == settings
    assert sparse.method == "tv" and sparse.method_options == {"eps": 0.01}
    image_io.write_image(tmp_path / "plain.exr", pixels)
    with pytest.raises(SparseFileError, match="not a sparse render"):
        read_sparse(tmp_path / "plain.exr")


def test_sparse_only_then_recover_equals_one_step_render(blend, tmp_path):
    result = cvr("render", blend, "--sparse-only", "-o", tmp_path / "sparse" / "f_####.sparse.exr",
                 "--frames", "1-3", "--fraction", 0.3, "--method", "ss", "--lam", 0.02)
    assert result.returncode == 0, result.stderr
    first = read_sparse(tmp_path / "sparse" / "f_0002.sparse.exr")
    assert first.settings["frame"] == 2 and first.settings["resolution"] == "40x30"
    assert first.settings["camera"] == "Camera" and first.settings["method_options"] == {"lam": 0.02}
    assert first.settings["distribution"] == "lps" and first.settings["backend"] == "camera"
    assert np.array_equal(first.mask, masks.lps_mask((30, 40), 0.3))
    assert "ViewLayer.Depth.Z" in first.channels

    # the file says everything: no argument but the files
    result = cvr("recover", tmp_path / "sparse" / "f_####.sparse.exr", "-o", tmp_path / "split_####.exr")
    assert result.returncode == 0, result.stderr
    result = cvr("render", blend, "-o", tmp_path / "one_####.exr", "--frames", "1-3", "--fraction", 0.3,
                 "--method", "ss", "--lam", 0.02)
    assert result.returncode == 0, result.stderr
    for n in (1, 2, 3):
        split, split_names = read(tmp_path / f"split_{n:04d}.exr")
        one, one_names = read(tmp_path / f"one_{n:04d}.exr")
        assert split_names == one_names
        assert np.abs(split - one).max() < 1e-5

    # beside the input by default, and resumable: a second run skips what exists
    result = cvr("recover", tmp_path / "sparse" / "f_0001.sparse.exr")
    assert result.returncode == 0 and (tmp_path / "sparse" / "f_0001.exr").is_file()
    again = cvr("render", blend, "--sparse-only", "-o", tmp_path / "sparse" / "f_####.sparse.exr", "--frames", "1-3")
    assert again.returncode == 0 and again.stdout.count("skipped") == 3


def _slow_sequence(folder, frames=4, size=160):
    shape = (size, size)
    mask = masks.lps_mask(shape, 0.2)
    for n in range(1, frames + 1):
        image = synthetic.volume_image(shape, seed=n)
        write_sparse(folder / f"s_{n:04d}.sparse.exr", np.where(mask[..., None], image, 0), ["V.Combined.R",
                     "V.Combined.G", "V.Combined.B"], mask, {"frame": n, "method": "tv", "method_options": {}})
    return mask


def test_resume_after_a_killed_recovery(tmp_path):
    _slow_sequence(tmp_path)
    process = subprocess.Popen([shutil.which("cvr", path=str(Path(sys.executable).parent)), "recover",
                                str(tmp_path / "s_####.sparse.exr"), "--jobs", "1"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not (tmp_path / "s_0001.exr").exists() and time.time() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    done = sorted(p.name for p in tmp_path.glob("s_????.exr"))
    assert "s_0001.exr" in done and len(done) < 4, done
    kept = {name: (tmp_path / name).stat().st_mtime_ns for name in done}
    for name in done:  # what exists is whole
        pixels, _ = read(tmp_path / name)
        assert pixels.shape == (160, 160, 3) and np.isfinite(pixels).all()

    result = cvr("recover", tmp_path / "s_####.sparse.exr")
    assert result.returncode == 0, result.stderr
    assert "skipped" in result.stderr
    assert sorted(p.name for p in tmp_path.glob("s_????.exr")) == [f"s_{n:04d}.exr" for n in range(1, 5)]
    assert {name: (tmp_path / name).stat().st_mtime_ns for name in done} == kept  # not redone
    assert not list(tmp_path.glob(".*partial*"))


def test_a_damaged_frame_fails_alone(tmp_path):
    _slow_sequence(tmp_path, frames=3, size=48)
    damaged = tmp_path / "s_0002.sparse.exr"
    damaged.write_bytes(damaged.read_bytes()[: damaged.stat().st_size // 2])
    result = cvr("recover", tmp_path / "s_####.sparse.exr")
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "s_0002.sparse.exr" in errors[0]
    assert (tmp_path / "s_0001.exr").is_file() and (tmp_path / "s_0003.exr").is_file()
    assert not (tmp_path / "s_0002.exr").exists()


def test_batch_script_inside_blender(blend, tmp_path):
    """`blender -b scene.blend --python cvr_batch.py -- render ...`, Blender played by tests/helpers/bpy_blender.py."""
    run = subprocess.run([*BLENDER, "-b", str(blend), "--python", str(ROOT / "cvr_batch.py"), "--", "render",
                          "-o", str(tmp_path / "b_##.exr"), "--frames", "1-3:2", "--fraction", "0.3"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert sorted(p.name for p in tmp_path.glob("b_*.exr")) == ["b_01.exr", "b_03.exr"]
    direct = cvr("render", blend, "-o", tmp_path / "d_##.exr", "--frames", "3", "--fraction", 0.3)
    assert direct.returncode == 0
    assert np.abs(read(tmp_path / "b_03.exr")[0] - read(tmp_path / "d_03.exr")[0]).max() < 1e-5
    failing = subprocess.run([*BLENDER, "-b", str(blend), "--python", str(ROOT / "cvr_batch.py"), "--", "render",
                              "-o", str(tmp_path / "x.png"), "--sparse-only"], capture_output=True, text=True,
                             timeout=300)
    assert failing.returncode != 0 and "--sparse-only writes multilayer EXR" in failing.stderr
