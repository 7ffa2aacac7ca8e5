"""``cvr build-extension``: the installable zips, one per platform, with the wheels the add-on needs.

Blender ships numpy (and OpenImageIO) but not scipy, scikit-image or
PyWavelets. Their wheels (and scikit-image's own dependencies) are downloaded
with pip for every platform and Python that Blender 4.5 and later run on,
listed in a copy of the manifest, and packed by Blender's own ``blender_ext.py
build --split-platforms``, which puts into each zip the wheels of its platform.
Nothing is written into the source tree except the wheel cache (``build/``).
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SOURCE_ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIRS = ("cvr_addon", "operators", "solvers")
PACKAGE_FILES = ("__init__.py", "blender_manifest.toml", "LICENSE", "cvr_batch.py")
#: developer-only files inside PACKAGE_DIRS, left out of the zip
DEVELOPER_ONLY = ("build_extension.py",)

#: Blender platform -> pip platform tag (the oldest OS Blender 4.5 supports that the wheels allow)
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "windows-arm64": "win_arm64",
    "macos-x64": "macosx_11_0_x86_64",
    "macos-arm64": "macosx_12_0_arm64",  # scipy's arm64 wheels need macOS 12
}
#: Python of Blender 4.5 to 5.0, and of 5.1 and later
PYTHONS = ("3.11", "3.13")
#: what the add-on imports at run time, and scikit-image's dependencies; never numpy (Blender's own)
REQUIREMENTS = (
    "scipy==1.17.1", "scikit-image==0.26.0", "PyWavelets==1.9.0", "lazy-loader==0.6", "packaging==26.4",
    "networkx==3.6.1", "pillow==13.0.0", "imageio==2.38.2", "tifffile==2026.3.3",
)
#: (platform, requirement) without a wheel on PyPI; the add-on runs without it (CS-Wavelet says so)
UNAVAILABLE = {("windows-arm64", "PyWavelets==1.9.0")}


class BuildError(RuntimeError):
    """The extension could not be built (the message names the step)."""


def blender_ext_script() -> Path:
    """Blender's ``blender_ext.py``, inside the installed ``bpy`` module (found without importing it)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        raise BuildError("building the extension needs Blender's blender_ext.py: install the bpy module "
                         "(pip install bpy==5.3.0)")
    found = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise BuildError(f"no blender_ext.py inside {Path(spec.origin).parent}")
    return found[-1]


def download_wheels(platform: str, python: str, cache: Path, *, log=print) -> list[Path]:
    """The wheels for one Blender platform and Python version (downloaded into ``cache`` once)."""
    folder = cache / f"{platform}-cp{python.replace('.', '')}"
    wanted = [r for r in REQUIREMENTS if (platform, r) not in UNAVAILABLE]
    names = {re.split(r"==", r)[0].lower().replace("-", "_") for r in wanted}
    have = list(folder.glob("*.whl")) if folder.is_dir() else []
    if {w.name.split("-")[0].lower() for w in have} >= names:
        return sorted(have)
    log(f"downloading wheels for {platform}, Python {python}")
    folder.mkdir(parents=True, exist_ok=True)
    abi = "cp" + python.replace(".", "")
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
               "--platform", PLATFORMS[platform], "--python-version", python, "--implementation", "cp",
               "--abi", abi, "--dest", str(folder), *wanted]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        reason = (result.stderr.strip().splitlines() or ["pip failed"])[-1]
        raise BuildError(f"pip could not download the wheels for {platform}, Python {python}: {reason}")
    return sorted(folder.glob("*.whl"))


def manifest_with_wheels(text: str, platforms, wheels) -> str:
    """The manifest text with ``platforms`` and ``wheels`` set (top-level keys, before any table)."""
    text = re.sub(r"(?m)^(platforms|wheels)\s*=.*$\n?", "", text)
    listing = "".join(f'  "./wheels/{name}",\n' for name in wheels)
    keys = f"platforms = {json.dumps(list(platforms))}\nwheels = [\n{listing}]\n"
    first_table = re.search(r"(?m)^\[", text)
    at = first_table.start() if first_table else len(text)
    return text[:at] + keys + "\n" + text[at:]


def stage_sources(staging: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", *DEVELOPER_ONLY)
    for name in PACKAGE_DIRS:
        shutil.copytree(SOURCE_ROOT / name, staging / name, ignore=ignore)
    for name in PACKAGE_FILES:
        if (SOURCE_ROOT / name).is_file():
            shutil.copy2(SOURCE_ROOT / name, staging / name)


def build_extension(output: Path, platforms=None, *, cache: Path | None = None, log=print) -> list[Path]:
    """Build one zip per platform into ``output``; returns their paths."""
    platforms = list(platforms or PLATFORMS)
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform {unknown[0]!r}; choose from {', '.join(PLATFORMS)}")
    cache = Path(cache or SOURCE_ROOT / "build" / "wheels")
    script = blender_ext_script()
    output.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cvr-extension-") as folder:
        staging = Path(folder) / "compressive_rendering"
        stage_sources(staging)
        (staging / "wheels").mkdir()
        names = []
        for platform in platforms:
            for python in PYTHONS:
                for wheel in download_wheels(platform, python, cache, log=log):
                    if wheel.name not in names:
                        shutil.copy2(wheel, staging / "wheels" / wheel.name)
                        names.append(wheel.name)
        manifest = staging / "blender_manifest.toml"
        manifest.write_text(manifest_with_wheels(manifest.read_text(), platforms, sorted(names)))
        command = [sys.executable, str(script), "build", "--source-dir", str(staging), "--output-dir", str(output),
                   "--split-platforms"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            detail = (result.stdout + result.stderr).strip().splitlines()
            raise BuildError(f"blender_ext.py build failed: {detail[-1] if detail else result.returncode}")
    identity = re.search(r'(?m)^id\s*=\s*"([^"]+)"', manifest_text := (SOURCE_ROOT / "blender_manifest.toml").read_text())
    version = re.search(r'(?m)^version\s*=\s*"([^"]+)"', manifest_text)
    zips = [output / f"{identity.group(1)}-{version.group(1)}-{p.replace('-', '_')}.zip" for p in platforms]
    missing = [z for z in zips if not z.is_file()]
    if missing:
        raise BuildError(f"blender_ext.py did not write {missing[0].name}")
    for path in zips:
        log(f"built {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return zips
