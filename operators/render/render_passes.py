"""Render the scene once and read back every pass of every view layer.

The render is written as a 32-bit multilayer EXR into the caller's temporary
folder (the only way ``bpy`` hands over all passes without a UI) and read with
OpenImageIO. Compositing and the sequencer are switched off for it: they would
work on the rendered pixels as if they were a picture, which a compact render
is not. Only the temporary copy of the scene is changed (see ``scene_state``).
"""

from __future__ import annotations

import numpy as np

from ...solvers.io import image_io
from ..errors import RenderCancelled



def run_render(scene) -> set:
    """Blender's F12 for ``scene``, writing its output file; returns the operator's result."""
    import bpy

    return bpy.ops.render.render(write_still=True, scene=scene.name)


def render_layers(setup, name: str) -> tuple[np.ndarray, list[str]]:
    """Render ``setup.scene`` at its current settings; return ``(pixels (H, W, C), channel names)``."""
    scene = setup.scene
    render = scene.render
    settings = render.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.0 and later
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"
    path = setup.folder / f"{name}.exr"
    render.filepath = str(path)
    render.use_file_extension = False
    render.use_overwrite = True
    render.use_placeholder = False
    render.use_compositing = False
    render.use_sequencer = False
    result = run_render(scene)
    if "FINISHED" not in result:
        raise RenderCancelled(f"the render of {scene.name!r} was cancelled")
    if not path.exists():
        raise RuntimeError(f"Blender finished the render of {scene.name!r} but wrote no image")
    pixels, channels, _ = image_io.read_image(path)
    return pixels, channels
