"""A plain (non-editable) `pip install .` gives a working `cvr render`: the package carries its data files.

The package is built into a wheel from a copy of the sources and installed into a new
virtual environment, which borrows this environment's dependencies (bpy, numpy, scipy, ...)
through a path file, but not its editable install of the sources.
"""

import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import save_moving_camera_blend  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def run(*args, **kwargs):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=600, **kwargs)


def test_installed_wheel_renders(tmp_path):
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".venv*", ".git", "build", "dist", "*.egg-info",
                                                                "__pycache__", "demo_out", "bench_out"))
    built = run(sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                "-w", tmp_path / "wheels", source)
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (tmp_path / "wheels").glob("compressive_rendering-*.whl")

    environment = tmp_path / "env"
    venv.EnvBuilder(with_pip=False).create(environment)
    python = environment / "bin" / "python"
    site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip())
    # this environment's packages as plain paths: .pth files in them (the editable install) are not run
    (site / "borrowed.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    installed = run(sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps", wheel)
    assert installed.returncode == 0, installed.stderr[-2000:]

    where = run(python, "-c", "import cvr, cvr.operators.render.camera_backend as c; print(cvr.__file__); "
                "print(c.SHADER_PATH.is_file())", cwd=tmp_path)
    module_file, shader_found = where.stdout.split()
    assert Path(module_file).is_relative_to(site), module_file  # the installed copy, not the sources
    assert shader_found == "True"

    blend = save_moving_camera_blend(tmp_path / "scene.blend")
    out = tmp_path / "frame.png"
    rendered = run(environment / "bin" / "cvr", "render", blend, "-o", out, "--fraction", 0.3, "--frames", "1",
                   "--backend", "camera", cwd=tmp_path)
    assert rendered.returncode == 0, rendered.stderr[-2000:]
    assert "camera back-end" in rendered.stdout
    assert out.is_file()
