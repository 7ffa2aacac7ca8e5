"""Check that the sparse camera puts every pixel where it belongs, once per Blender build.

A release can change how Cycles runs the camera shader (Blender 5.2 turned OSL
``texture()`` upside down, which misplaces nearly every pixel of a compact
render while the image mean stays right). So before the first camera render on a
Blender build, :func:`camera_check` renders a tiny calibration scene through the
same code (``camera_backend.render_pixels``): an emissive plane seen by an
orthographic camera whose colour at full-frame pixel ``(x, y)`` lies inside
``[x/W, (x+1)/W) x [y/H, (y+1)/H)`` (red: column; green: row from the bottom),
so every rendered compact pixel says which full-frame pixel it was traced as.
It is rendered with a texture mapping (a random 40% of an odd, non-square
frame: a flip, a transpose or a shift cannot pass), with a computed lattice
mapping, and where Blender has it with Simplify's texture resolution at 25%
(which shrinks the mapping texture too). The verdict is cached in the user's cache folder per
Blender build and add-on code, and in the process.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import camera_backend, grid_backend
from .scene_state import render_copy

#: rows, columns of the calibration frame: odd and non-square
SHAPE = (23, 37)
FRACTION = 0.4
LATTICE = 3
CACHE_FILE = "camera-calibration.json"

_verdicts: dict = {}


@dataclass(frozen=True)
class CameraCheck:
    """The outcome of a calibration render."""

    ok: bool
    blender: str
    checked: int
    misplaced: int
    seconds: float

    def problem(self) -> str | None:
        """Why the camera back-end must not be used on this build, or None."""
        if self.ok:
            return None
        return (f"the sparse camera misplaces pixels on Blender {self.blender} ({self.misplaced} of "
                f"{self.checked} calibration pixels)")


def cache_folder() -> Path:
    """``$CVR_CACHE_DIR``, else the platform's per-user cache folder + ``compressive-rendering``."""
    if os.environ.get("CVR_CACHE_DIR"):
        return Path(os.environ["CVR_CACHE_DIR"])
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "compressive-rendering"


def blender_build() -> str:
    import bpy

    app = bpy.app
    parts = [app.version_string, app.build_hash, app.build_date, app.build_time]
    return " ".join(p.decode() if isinstance(p, bytes) else str(p) for p in parts)


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """The add-on code a verdict holds for: the shader and the modules that drive and check it."""
    digest = hashlib.sha256()
    for path in (camera_backend.SHADER_PATH, Path(camera_backend.__file__), Path(__file__)):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _calibration_scene(shape):
    """A new scene (and the data-blocks to remove with it) whose pixel colours encode their positions."""
    import bpy

    h, w = shape
    scene = bpy.data.scenes.new("cvr calibration")
    blocks = [(bpy.data.scenes, scene)]

    def keep(collection, block):
        blocks.append((collection, block))
        return block

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 4
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.render.use_simplify = False

    mesh = keep(bpy.data.meshes, bpy.data.meshes.new("cvr calibration"))
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    plane = keep(bpy.data.objects, bpy.data.objects.new("cvr calibration plane", mesh))
    plane.scale = (1.0, h / w, 1.0)  # object coordinates are (column, row from the bottom) / size
    scene.collection.objects.link(plane)
    material = keep(bpy.data.materials, bpy.data.materials.new("cvr calibration"))
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    coordinates = tree.nodes.new("ShaderNodeTexCoord")
    emission = tree.nodes.new("ShaderNodeEmission")
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(coordinates.outputs["Object"], emission.inputs["Color"])
    tree.links.new(emission.outputs[0], output.inputs["Surface"])
    mesh.materials.append(material)

    data = keep(bpy.data.cameras, bpy.data.cameras.new("cvr calibration"))
    data.type = "ORTHO"
    data.ortho_scale = 1.0
    data.sensor_fit = "HORIZONTAL"
    camera = keep(bpy.data.objects, bpy.data.objects.new("cvr calibration camera", data))
    camera.location = (0.5, 0.5 * h / w, 1.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    # users first, so nothing is left pointing at removed data
    order = [bpy.data.scenes, bpy.data.objects, bpy.data.cameras, bpy.data.meshes, bpy.data.materials]
    blocks.sort(key=lambda item: order.index(item[0]))
    return scene, blocks


def misplaced_pixels(values: np.ndarray, indices: np.ndarray, shape) -> int:
    """How many rendered calibration values were not traced inside their full-frame pixel."""
    h, w = shape
    column = values[:, 0] * w
    row_from_bottom = values[:, 1] * h
    want_column = indices % w
    want_row = h - 1 - indices // w
    off = (np.abs(column - (want_column + 0.5)) >= 0.5) | (np.abs(row_from_bottom - (want_row + 0.5)) >= 0.5)
    return int(np.count_nonzero(off | ~np.isfinite(column) | ~np.isfinite(row_from_bottom)))


def run_calibration() -> CameraCheck:
    """Render the calibration scene through the camera back-end and count misplaced pixels."""
    import bpy

    start = time.perf_counter()
    h, w = SHAPE
    rng = np.random.default_rng(20151025)
    random_pixels = np.sort(rng.choice(h * w, size=int(FRACTION * h * w), replace=False))
    offset = grid_backend.lattice_offset(LATTICE)
    lattice_pixels = np.array([r * w + c for r in range(offset, h, LATTICE) for c in range(offset, w, LATTICE)])
    scene, blocks = _calibration_scene(SHAPE)
    misplaced = checked = 0
    try:
        cases = [(random_pixels, None, 1.0), (lattice_pixels, (LATTICE, offset), 1.0)]
        if hasattr(scene.cycles, "texture_resolution_render"):
            cases.append((random_pixels, None, 0.25))
        for indices, lattice, texture_resolution in cases:
            with render_copy(scene) as setup:
                if texture_resolution < 1.0:
                    setup.scene.render.use_simplify = True
                    setup.scene.cycles.texture_resolution_render = texture_resolution
                values, channels = camera_backend.render_pixels(setup, indices, SHAPE, lattice=lattice)
            red = channels.index(next(c for c in channels if c.endswith("Combined.R")))
            misplaced += misplaced_pixels(values[:, red:red + 2], indices, SHAPE)
            checked += len(indices)
    finally:
        for collection, block in blocks:
            if block.name in collection:
                collection.remove(block)
    return CameraCheck(ok=misplaced == 0, blender=bpy.app.version_string, checked=checked, misplaced=misplaced,
                       seconds=round(time.perf_counter() - start, 3))


def _key() -> str:
    return f"{blender_build()} | {_code_digest()}"


def known_check() -> CameraCheck | None:
    """The verdict for this Blender build if one was reached before (in this process or cached), else None."""
    key = _key()
    if key not in _verdicts:
        try:
            cached = json.loads((cache_folder() / CACHE_FILE).read_text()).get(key)
            _verdicts[key] = CameraCheck(**cached)
        except (OSError, ValueError, TypeError, AttributeError):
            return None
    return _verdicts[key]


def camera_check(report=None) -> CameraCheck:
    """The verdict on the camera back-end for this Blender build; calibrates on first use."""
    known = known_check()
    if known is not None:
        return known
    if report:
        report("checking the sparse camera on this Blender build (once)")
    verdict = run_calibration()
    _verdicts[_key()] = verdict
    _store(cache_folder() / CACHE_FILE, _key(), verdict)
    return verdict


def _store(path: Path, key: str, verdict: CameraCheck) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            entries = json.loads(path.read_text())
        except (OSError, ValueError):
            entries = {}
        entries[key] = asdict(verdict)
        temporary = path.with_name(f".{path.name}.{os.getpid()}")
        temporary.write_text(json.dumps(entries, indent=1))
        os.replace(temporary, path)
    except OSError:
        pass  # a read-only cache only costs a calibration per process


def forget() -> None:
    """Drop the in-process verdicts (the next check reads the cache file or calibrates)."""
    _verdicts.clear()
