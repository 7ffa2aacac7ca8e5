"""The extension as a user gets it: built into a zip, installed into Blender, driven headless.

Blender runs in a subprocess (tests/helpers/extension_driver.py) whose user folder is a
temporary one (BLENDER_USER_RESOURCES is read when bpy starts); the real user
folder is checked to be untouched.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("bpy")

from commands import cvr  # noqa: E402
from cvr.cvr_addon import build_extension  # noqa: E402

HELPERS = Path(__file__).resolve().parents[1] / "helpers"
REAL_USER_FOLDER = Path.home() / ".config" / "blender"


def _listing(folder: Path):
    return sorted(str(p) for p in folder.rglob("*")) if folder.exists() else None


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    result = cvr("build-extension", "-o", out, "--platform", "linux-x64")
    assert result.returncode == 0, result.stderr
    zips = sorted(out.glob("*.zip"))
    assert [z.name for z in zips] == ["compressive_rendering-0.1.0-linux_x64.zip"]
    return zips[0]


def blender_ext(*args):
    """Blender's own extension tool, from this Blender line's bpy wheel."""
    return subprocess.run([sys.executable, str(build_extension.blender_ext_script()), *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_manifest_passes_blender_validation():
    result = blender_ext("validate", build_extension.SOURCE_ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Success" in result.stdout, result.stdout + result.stderr


def test_built_zip_passes_blender_validation(extension_zip):
    result = blender_ext("validate", extension_zip)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Success" in result.stdout, result.stdout + result.stderr


def test_blenders_own_build_in_a_working_tree_packs_only_the_add_on(tmp_path):
    """``blender_ext.py build`` on the source folder as a developer has it: the manifest's exclusions keep
    Blender's defaults (dot-folders, caches, zips, .blend backups) and leave the developer's files out."""
    source = tmp_path / "compressive_rendering"
    root = build_extension.SOURCE_ROOT
    for name in (*build_extension.PACKAGE_DIRS, "tests", "benchmarks", "docs"):
        shutil.copytree(root / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("__init__.py", "blender_manifest.toml", "LICENSE", "cvr_batch.py", "README.md", "Makefile",
                 "pyproject.toml"):
        shutil.copy2(root / name, source / name)
    junk = [".pytest_cache/v/cache/lastfailed", ".venv/bin/python", ".git/HEAD", "solvers/__pycache__/ss.pyc",
            "old-build.zip", "scene.blend1", "build/wheels/x.whl", "dist/y.zip"]
    for name in junk:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        (source / name).write_text("junk")
    out = tmp_path / "out"
    out.mkdir()
    result = blender_ext("build", "--source-dir", source, "--output-dir", out)
    assert result.returncode == 0, result.stdout + result.stderr
    (built,) = out.glob("*.zip")
    with zipfile.ZipFile(built) as archive:
        names = set(archive.namelist())
    for name in ("LICENSE", "__init__.py", "cvr_batch.py", "solvers/methods/ss.py", "operators/render/sparse.py",
                 "operators/render/sparse_camera.osl", "operators/measured_advice.json", "cvr_addon/ui.py"):
        assert name in names
    for name in ("README.md", "Makefile", "pyproject.toml", "cvr_addon/build_extension.py", *junk):
        assert name not in names
    assert not [n for n in names if n.startswith(("tests/", "benchmarks/", "docs/", ".", "build/", "dist/"))]


def test_zip_holds_the_add_on_and_its_wheels_but_not_numpy(extension_zip):
    with zipfile.ZipFile(extension_zip) as archive:
        names = archive.namelist()
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    assert manifest["platforms"] == ["linux-x64"]
    assert manifest["blender_version_min"] == "4.5.0" and "files" in manifest["permissions"]
    wheels = [Path(w).name for w in manifest["wheels"]]
    for package in ("scipy", "scikit_image", "pywavelets", "lazy_loader"):
        for python in ("cp311", "cp313"):
            assert any(w.startswith(package + "-") and (python in w or "py3-none" in w) for w in wheels), (
                package, python)
    assert not any(w.lower().startswith("numpy") for w in wheels)
    assert all(f"wheels/{w}" in names for w in wheels)
    for name in ("LICENSE", "solvers/methods/ss.py", "operators/render/sparse_camera.osl", "cvr_addon/ui.py",
                 "cvr_addon/cli.py", "cvr_batch.py"):
        assert name in names
    for name in ("README.md", "cvr_addon/build_extension.py"):  # developer-only, or long docs
        assert name not in names
    assert not any(n.startswith(("tests/", ".venv/", "benchmarks/", "build/", "docs/")) for n in names)
    assert manifest["website"].startswith("https://")
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    with zipfile.ZipFile(extension_zip) as archive:
        assert archive.read("LICENSE").decode().lstrip().startswith("GNU GENERAL PUBLIC LICENSE")


#: the add-on's own dependencies (and theirs), which Blender does not ship: the extension's wheels bring them
ADD_ON_DEPENDENCIES = ("scipy", "scikit_image", "skimage", "pywt", "pywavelets", "lazy_loader", "networkx",
                       "imageio", "tifffile", "pil", "pillow")


def blender_like_site(folder: Path) -> Path:
    """This environment's packages less the add-on's dependencies and the editable install: Blender's Python."""
    folder.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        name = entry.name.lower().replace("-", "_")
        if name.startswith(ADD_ON_DEPENDENCIES) or name.startswith(("__editable__", "compressive_rendering")):
            continue
        (folder / entry.name).symlink_to(entry)
    return folder


def test_installed_extension_in_blender(extension_zip, tmp_path):
    user = tmp_path / "blender-user"
    user.mkdir()
    real_before = _listing(REAL_USER_FOLDER)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user), PYTHONPATH=str(blender_like_site(tmp_path / "site")))
    # -S: no site-packages but those above, so scipy & co. can only come from the extension
    result = subprocess.run([sys.executable, "-S", str(HELPERS / "extension_driver.py"), str(extension_zip),
                             str(tmp_path)], capture_output=True, text=True, env=env, timeout=600)
    lines = [line for line in result.stdout.splitlines() if line.startswith("FACTS ")]
    assert result.returncode == 0 and lines, result.stdout[-3000:] + result.stderr[-3000:]
    facts = json.loads(lines[-1][len("FACTS "):])

    assert facts["install"] == ["FINISHED"] and facts["enabled"] and facts["has_scene_settings"]
    assert facts["installed_under"].startswith(str(user))
    assert {"scipy", "skimage", "pywt", "lazy_loader"} <= set(facts["wheels_installed"])  # Blender installed them
    assert "numpy" not in facts["wheels_installed"]
    # the wheels of this Blender's Python (cp311 in 4.5, cp313 in 5.1 and later), imported from the extension
    assert facts["python"] == f"cp{sys.version_info.major}{sys.version_info.minor}"
    assert facts["scipy_wheel_tags"] and all(t.startswith(facts["python"] + "-") for t in facts["scipy_wheel_tags"])
    assert facts["scipy_imported_from"].startswith(str(user))
    print(f"extension on Blender {facts['blender']}: {facts['scipy_wheel_tags'][0]} wheels")
    assert facts["preferences_threads"] == 0

    # the execute path: the recovered image is the library's recovery of the rendered pixels
    assert facts["execute"] == ["FINISHED"] and facts["mask_is_lps"]
    assert facts["execute_vs_library"] < 1e-5
    assert facts["smoothing_options"] == [{}, {"lam": pytest.approx(1e-2)}]
    assert facts["fingerprint_after_execute"] == [".images: [] -> ['CVR Recovered [Scene]', 'CVR Sparse [Scene]']"]

    # the modal path, timer driven, gives the same image; without a Blender executable it renders in-process
    assert facts["modal"]["state"] == ["FINISHED"] and facts["modal"]["steps"] >= 2
    assert facts["modal"]["reports"][0] == [["INFO"], "No Blender executable to render in the background: "
                                                      "rendering here"]
    assert facts["modal_vs_execute"] < 1e-5
    # in a background Blender, the installed extension's own child script: the same pixels, recovered here
    assert facts["background"]["state"] == ["FINISHED"], facts["background"]["reports"]
    assert facts["background"]["mask_is_lps"] and facts["background"]["vs_library"] < 1e-4

    # Esc: cancelled, no frame written, the scene's frame put back
    assert facts["cancel"]["state"] == ["CANCELLED"] and facts["cancel"]["files"] == []
    assert facts["cancel"]["frame"] == 5

    assert facts["animation"]["state"] == ["FINISHED"]
    assert facts["animation"]["files"] == ["frame_0001.exr", "frame_0001.sparse.exr", "frame_0002.exr",
                                           "frame_0002.sparse.exr"]
    assert facts["animation"]["frame"] == 5

    assert facts["recover_image"] == ["FINISHED"] and facts["recover_image_vs_library"] < 1e-5
    assert "choose the mask" in facts["recover_image_without_mask"]

    assert facts["panel_methods"] == ["auto", "ss", "triharmonic", "hybrid", "tv", "cs-wavelet", "cs-gradient"]  # TGV left the menu
    assert facts["options_refused"] == {}  # every method of the menu takes the options the panel gives it
    assert facts["panel_states"] == 7 * 4 * 2  # methods x back-ends x two settings states
    assert ("prop", "perceptual") in [tuple(c) for c in facts["panel_props"]]
    assert set(facts["panel_operators"]) == {"cvr.render_compressive", "cvr.render_compressive_animation",
                                             "cvr.recover_image", "cvr.show_result", "cvr.steady_animation"}
    assert "frames are rendered at" in facts["steady_without_renders"]  # registered, and says what to do first
    assert any("CUDA" in label for label in facts["panel_labels"])  # says why the sparse camera is unavailable

    for round_ in (0, 1):
        assert facts[f"disabled_{round_}"] == {"scene_settings": False, "operator": False, "panel": False}
        assert facts[f"enabled_{round_}"]

    assert _listing(REAL_USER_FOLDER) == real_before
