"""Write recovered frames: EXR with every pass, display formats through the scene's view transform.

An EXR holds scene-linear values, so every pass is written as it is, each
channel under its Blender name. A PNG, JPEG or TIFF is a picture: the Combined
pass goes through the scene's colour management (view transform, look,
exposure, gamma, display) by Blender itself, as F12 would save it. The user's
scene is not touched: a temporary scene carries the colour settings and the
output format, and a temporary image the pixels; both are removed afterwards.
Files are written under a temporary name and renamed into place.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..solvers.io import image_io
from ..solvers.passes import combined_channels
from ..solvers.io.sparse_file import EXTRAS, write_sparse


def _copy_colour_settings(source, target) -> None:
    target.display_settings.display_device = source.display_settings.display_device
    for prop in source.view_settings.bl_rna.properties:
        name = prop.identifier
        if prop.is_readonly or prop.type in ("POINTER", "COLLECTION") or name == "rna_type":
            continue
        try:
            setattr(target.view_settings, name, getattr(source.view_settings, name))
        except (AttributeError, TypeError, ValueError):
            pass  # settings that depend on others (a look of another view transform)


def write_display_image(path, rgba: np.ndarray, scene) -> Path:
    """Save linear ``rgba`` (H, W, 3 or 4) to a display format through ``scene``'s colour management."""
    import bpy

    path = Path(path)
    formats = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF"}
    suffix = path.suffix.lower()
    if suffix not in formats:
        raise image_io.ImageIOError(f"{path}: write .exr, .png, .jpg or .tif")
    if not path.parent.is_dir():
        raise image_io.ImageIOError(f"{path}: the folder {path.parent} does not exist")
    h, w = rgba.shape[:2]
    if rgba.shape[2] == 3:
        rgba = np.concatenate([rgba, np.ones((h, w, 1), np.float32)], axis=2)
    image = bpy.data.images.new("cvr output", w, h, alpha=True, float_buffer=True)
    settings_scene = bpy.data.scenes.new("cvr output settings")
    temporary = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        _copy_colour_settings(scene, settings_scene)
        settings = settings_scene.render.image_settings
        settings.file_format = formats[suffix]
        settings.color_mode = "RGBA" if formats[suffix] != "JPEG" else "RGB"
        image.save_render(str(temporary), scene=settings_scene)
        os.replace(temporary, path)
    finally:
        bpy.data.images.remove(image)
        bpy.data.scenes.remove(settings_scene)
        if temporary.exists():
            temporary.unlink()
    return path


def sparse_settings(scene, sparse, *, method: str, method_options: dict, distribution: str, seed: int = 0,
                    scale: int = 1, samples: int | None = None, denoise: bool = False, phase: int | None = None,
                    temporal: int = 0, still_shot: bool = False, **_ignored) -> dict:
    """The header of a sparse-render file (``solvers.io.sparse_file``) for ``sparse``, a SparseRender of ``scene``;
    ``temporal``: the frames on each side ``cvr recover`` recovers it with (its pixels moved with ``phase``;
    ``still_shot``: nothing moves on screen across the frames, so the motion between them is 0)."""
    import bpy

    h, w = sparse.shape
    camera = scene.camera
    return {
        "frame": sparse.frame, "resolution": f"{w}x{h}", "scene": scene.name,
        "blendfile": Path(bpy.data.filepath).name, "camera": camera.name if camera else None,
        "fraction": round(sparse.count / sparse.mask.size, 6), "distribution": distribution, "seed": seed,
        "backend": sparse.backend, "scale": scale, "samples": samples, "method": method,
        "method_options": method_options, "denoise": bool(denoise), "guides": sparse.guide is not None,
        **({"lattice_method": sparse.lattice_method} if sparse.lattice_method else {}),
        **({"phase": int(phase), "temporal": int(temporal), "still_shot": bool(still_shot)}
           if phase is not None else {}),
    }


def save_sparse(path, sparse, settings: dict) -> Path:
    """Write ``sparse`` (a SparseRender) as a sparse-render file, its undenoised samples, their albedo and an
    albedo guide too."""
    extras = {}
    for _, name in EXTRAS:
        extras[name], extras[name + "_channels"] = getattr(sparse, name), getattr(sparse, name + "_channels")
    return write_sparse(path, sparse.pixels, sparse.channels, sparse.mask, settings, **extras)


def sparse_path(path) -> Path:
    """Where the sparse pixels of the frame written to ``path`` go: ``name.sparse.exr`` beside it."""
    path = Path(path)
    return path.with_name(f"{path.stem}.sparse.exr")


def write_frame(path, pixels: np.ndarray, channels, scene) -> Path:
    """Write a recovered frame: all passes to EXR, the Combined pass to display formats."""
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return image_io.write_image(path, pixels, channels)
    return write_display_image(path, pixels[..., combined_channels(channels)], scene)
