"""The `cvr` command as installed in the environment, run as a subprocess."""
import json
import re

import numpy as np
import pytest

from commands import cvr
from cvr import solvers
from cvr.cvr_addon import cli
from cvr.solvers.io import image_io


@pytest.fixture
def scene(tmp_path, volume):
    reference = tmp_path / "reference.exr"
    image_io.write_image(reference, volume)
    mask_path = tmp_path / "mask.png"
    result = cvr("mask", "--size", f"{volume.shape[1]}x{volume.shape[0]}", "--fraction", 0.3, "-o", mask_path)
    assert result.returncode == 0, result.stderr
    mask = image_io.read_mask(mask_path)
    sparse = tmp_path / "sparse.exr"
    image_io.write_image(sparse, np.where(mask[..., None], volume, np.nan))
    return tmp_path, reference, mask_path, sparse


def test_mask_recover_eval(scene, volume):
    folder, reference, mask_path, sparse = scene
    mask = image_io.read_mask(mask_path)
    assert mask.sum() == round(0.3 * mask.size)
    np.testing.assert_array_equal(mask, solvers.lps_mask(mask.shape, 0.3))
    out = folder / "out.exr"
    result = cvr("recover", sparse, "--mask", mask_path, "-o", out, "--method", "ss")
    assert result.returncode == 0, result.stderr
    recovered, _, _ = image_io.read_image(out)
    expected = solvers.recover(np.where(mask[..., None], volume, 0), mask, "ss")
    np.testing.assert_allclose(recovered, expected, atol=1e-6)
    for weight in ("auto", "0.01"):  # the automatic weight is the default; a number is passed through
        result = cvr("recover", sparse, "--mask", mask_path, "-o", folder / "weighted.exr", "--lam", weight)
        assert result.returncode == 0, result.stderr
        options = {} if weight == "auto" else {"lam": 0.01}
        np.testing.assert_allclose(image_io.read_image(folder / "weighted.exr")[0],  # the default method: auto
                                   solvers.recover(np.where(mask[..., None], volume, 0), mask, **options),
                                   atol=1e-6)
        assert "recovered with auto (ss)" in result.stdout  # what it chose: the spline, on a smooth volume
    result = cvr("eval", reference, out, "--error-image", folder / "err.png")
    assert result.returncode == 0, result.stderr
    scores = json.loads(result.stdout)
    assert scores["psnr"] == pytest.approx(solvers.psnr(volume, expected), abs=1e-3)
    assert (folder / "err.png").is_file()


def test_upscale_command(scene, volume):
    folder, reference, _, _ = scene
    out = folder / "up.png"
    result = cvr("recover", reference, "--scale", 2, "-o", out, "--method", "tv")
    assert result.returncode == 0, result.stderr
    assert image_io.read_image(out)[0].shape == (2 * volume.shape[0], 2 * volume.shape[1], 3)


#: the arguments each command's help must list (the contract in cvr_addon/cli.py's docstring)
DOCUMENTED_FLAGS = {
    "mask": ["--size", "--fraction", "--distribution", "--seed", "-o"],
    "recover": ["--mask", "--scale", "-o", "--method", "--jobs", "--overwrite"] + [
        flag for flag, _, _ in cli.METHOD_FLAGS.values()],
    "eval": ["--error-image"],
    "render": ["-o", "--fraction", "--distribution", "--seed", "--method", "--backend", "--samples", "--scale",
               "--frames", "--keep-sparse", "--sparse-only", "--overwrite"],
    "demo": ["-o", "--fraction", "--method", "--width", "--height", "--samples"],
    "build-extension": ["-o", "--platform"],
}


#: bad input, what the error line must name (the argument or file at fault) and say
BAD_INPUT = [
    (["mask", "--size", "10x10", "--fraction", "0", "-o", "{o}"], ["argument --fraction", "must be in (0, 1], got 0"]),
    (["mask", "--size", "10x10", "--fraction", "1.5", "-o", "{o}"], ["argument --fraction", "got 1.5"]),
    (["mask", "--size", "ax3", "--fraction", "0.5", "-o", "{o}"], ["argument --size", "'ax3'"]),
    (["mask", "--size", "10x10"], ["required", "--fraction", "-o/--output"]),
    (["mask", "--size", "10x10", "--fraction", "0.2", "--distribution", "grid", "-o", "{o}"],
     ["grid", "0.2 is none of"]),
    (["recover", "{missing}", "--mask", "{mask}", "-o", "{o}"], ["{missing}: no such file"]),
    (["recover", "{bad}", "--mask", "{mask}", "-o", "{o}"], ["{bad}: cannot read"]),
    (["recover", "{sparse}", "--mask", "{small}", "-o", "{o}"], ["{sparse} is 80x64", "the mask {small} is 5x5"]),
    (["recover", "{sparse}", "--mask", "{empty}", "-o", "{o}"], ["the mask is empty"]),
    (["recover", "{sparse}", "{sparse}", "--mask", "{mask}", "-o", "{o}"], ["--mask", "one image"]),
    (["recover", "{sparse}", "--mask", "{mask}", "-o", "{o}", "--method", "magic"], ["argument --method",
                                                                                   "invalid choice: 'magic'"]),
    (["recover", "{sparse}", "--mask", "{mask}", "-o", "{o}", "--method", "tv", "--lam", "1"],
     ["--lam does not apply to method 'tv'"]),
    (["recover", "{sparse}", "--mask", "{mask}", "-o", "{o}", "--lam", "smooth"], ["argument --lam",
                                                                                 "a number or 'auto', got 'smooth'"]),
    (["eval", "{reference}", "{small}"], ["{reference} is 80x64x3", "but {small} is 5x5x1"]),
    (["frobnicate"], ["argument COMMAND", "invalid choice: 'frobnicate'"]),
    ([], ["required: COMMAND"]),
]


@pytest.mark.parametrize("args, names", BAD_INPUT, ids=lambda value: " ".join(value)[:60] or "nothing")
def test_bad_input_fails_cleanly(scene, args, names):
    """Exit status 2, no traceback, and one error line that names what was wrong (after argparse's usage, for
    the errors argparse finds; alone otherwise); no output file, not even a partial one."""
    folder, reference, mask_path, sparse = scene
    (folder / "bad.exr").write_bytes(b"garbage")
    image_io.write_mask(folder / "small.png", np.ones((5, 5), bool))
    image_io.write_mask(folder / "empty.png", np.zeros(image_io.read_mask(mask_path).shape, bool))
    target = folder / "should_not_exist.exr"
    paths = dict(o=target, missing=folder / "missing.exr", bad=folder / "bad.exr", mask=mask_path,
                 small=folder / "small.png", empty=folder / "empty.png", sparse=sparse, reference=reference)
    result = cvr(*[a.format(**paths) for a in args])
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    command = f"cvr {args[0]}" if args and args[0] in DOCUMENTED_FLAGS else "cvr"  # whose error it is
    errors = [line for line in lines if line.startswith(f"{command}: error: ")]
    assert errors == [lines[-1]], result.stderr  # one error line, the last
    if not lines[0].startswith("usage: "):
        assert len(lines) == 1, result.stderr  # not argparse's: the line alone
    for name in names:
        assert name.format(**paths) in errors[0]
    assert not target.exists()
    assert not list(folder.glob(".*partial*"))


@pytest.mark.parametrize("command", list(DOCUMENTED_FLAGS))
def test_help(command):
    result = cvr(command, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert result.stdout.startswith(f"usage: cvr {command} ")
    for flag in DOCUMENTED_FLAGS[command]:
        assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", result.stdout), flag


def test_demo(tmp_path):
    result = cvr("demo", "-o", tmp_path / "d", "--width", 64, "--height", 36, "--samples", 4)
    assert result.returncode == 0, result.stderr
    assert "PSNR" in result.stdout
    assert "time saved" in result.stdout
    for name in ("full.png", "sparse.png", "recovered.png", "recovered.exr", "error.png"):
        assert (tmp_path / "d" / name).is_file()
    recovered, names, _ = image_io.read_image(tmp_path / "d" / "recovered.exr")
    assert recovered.shape[:2] == (36, 64)
    assert "ViewLayer.Combined.R" in names


def test_a_long_recovery_shows_its_steps_on_one_line(volume):
    """What runs and its step count, throttled; auto's line names its choice; watching changes nothing."""
    import io

    from cvr.cvr_addon.cli import RecoveryProgress
    from cvr.solvers import masks

    mask = masks.lps_mask(volume.shape[:2], 0.3)
    sparse = np.where(mask[..., None], volume, 0)
    stream = io.StringIO()
    progress = RecoveryProgress("auto", stream=stream, every=0)
    chosen = []
    out = solvers.recover(sparse, mask, callback=progress.step,
                          report=lambda method, errors: chosen.append(method) or progress.chosen(method))
    progress.close()
    lines = stream.getvalue().split("\r")
    assert lines[1].startswith("recover: scoring the candidates, step 1")
    assert any(line.startswith(f"recover: {chosen[0]}, step 1") for line in lines)
    assert stream.getvalue().endswith("\n")
    assert stream.getvalue().count("\n") == 1
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask))
    quiet = io.StringIO()
    short = RecoveryProgress("tv", stream=quiet, every=3600)
    short.step(1, None)
    short.close()
    assert quiet.getvalue() == ""  # a recovery shorter than the interval prints nothing
