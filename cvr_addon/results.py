"""Show a compressive render in Blender: one set of images per scene, shown where renders are shown.

Each scene has a recovered image, the sparse input (rendered pixels, alpha 0
elsewhere) and, after a comparison, the error image; the panel's view buttons
switch between them in one click. The recovered image carries the last
render's figures (``image["cvr_summary"]``), which the panel shows. Images are
float buffers, so Image > Save As writes them like any render.
"""

from __future__ import annotations

import bpy
import numpy as np

from .. import solvers
from ..solvers.passes import combined_channels

VIEWS = ("recovered", "sparse", "error")
SUMMARY = "cvr_summary"


def image_name(scene, view: str = "recovered") -> str:
    """The name of ``scene``'s image of ``view`` (one of VIEWS), e.g. ``CVR Recovered [Scene]``."""
    return f"CVR {view.title()} [{scene.name}]"


def scene_image(scene, view: str = "recovered"):
    return bpy.data.images.get(image_name(scene, view))


def image_from_pixels(name: str, pixels: np.ndarray):
    """A float image ``name`` holding ``pixels`` ((H, W, 1, 3 or 4), top row first), created or updated."""
    h, w = pixels.shape[:2]
    c = pixels.shape[2] if pixels.ndim == 3 else 1
    rgba = np.ones((h, w, 4), dtype=np.float32)
    if c == 1:
        rgba[..., :3] = pixels.reshape(h, w, 1)
    else:
        rgba[..., :min(c, 4)] = pixels[..., :4]
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (w, h):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
    image.update()
    return image


def pixels_of(image) -> np.ndarray:
    """``(H, W, 4)`` float32 pixels of a Blender image, top row first."""
    w, h = image.size
    flat = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(flat)
    return flat.reshape(h, w, 4)[::-1].copy()


def show_frame(scene, frame, *, summary: str | None = None) -> dict:
    """The recovered and sparse images of ``frame`` (a CompressiveFrame) for ``scene``: ``{view: image}``."""
    index = combined_channels(frame.channels)
    recovered = image_from_pixels(image_name(scene, "recovered"), frame.recovered[..., index])
    sparse = frame.sparse.pixels[..., index].copy()
    if sparse.shape[-1] == 4:
        sparse[..., 3] = frame.sparse.mask
    images = {"recovered": recovered, "sparse": image_from_pixels(image_name(scene, "sparse"), sparse)}
    recovered[SUMMARY] = summary or frame_summary(frame)
    return images


def frame_summary(frame) -> str:
    sparse = frame.sparse
    return (f"{sparse.count / sparse.mask.size:.0%} of the pixels rendered in {frame.render_seconds:.1f} s, "
            f"recovered in {frame.recovery_seconds or 0.0:.1f} s")


def show_comparison(scene, frame, reference_pixels: np.ndarray, full_seconds: float) -> str:
    """The error image of ``frame`` against the full render, and the figures (also on the recovered image)."""
    index = combined_channels(frame.channels)
    recovered = frame.recovered[..., index][..., :3]
    reference = reference_pixels[..., :3]
    image_from_pixels(image_name(scene, "error"), solvers.error_image(reference, recovered))
    saved = 1.0 - frame.render_seconds / full_seconds if full_seconds > 0 else 0.0
    summary = (f"{frame_summary(frame)}; full render {full_seconds:.1f} s ({saved:.0%} saved), "
               f"{solvers.display_psnr(reference, recovered):.1f} dB PSNR")
    image = scene_image(scene, "recovered")
    if image is not None:
        image[SUMMARY] = summary
    return summary


def _image_editors(window_manager):
    return [area for window in window_manager.windows for area in window.screen.areas
            if area.type == "IMAGE_EDITOR"]


def present(context, image) -> str:
    """Show ``image`` where Blender shows a render; returns where: ``editor``, ``window``, ``area`` or ``none``.

    An Image Editor already showing one of this add-on's images, else any open Image Editor, takes it; with
    none open, Blender's Preferences > Interface > Editors > Temporary Editors > Render In decides, as for
    F12: a new window, an area of the current window (full screen for "Maximized Area"), or nowhere.
    """
    window_manager = context.window_manager
    editors = _image_editors(window_manager) if window_manager else []
    if editors:
        ours = [area for area in editors
                if area.spaces.active.image is not None and area.spaces.active.image.name.startswith("CVR ")]
        (ours or editors)[0].spaces.active.image = image
        return "editor"
    display = context.preferences.view.render_display_type
    window = context.window
    if display == "NONE" or window is None or bpy.app.background:  # headless: nowhere to show it
        return "none"
    if display == "WINDOW":
        with context.temp_override(window=window):
            bpy.ops.render.view_show("INVOKE_DEFAULT")
        editors = _image_editors(window_manager)
        if editors:
            editors[-1].spaces.active.image = image
            return "window"
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    area.type = "IMAGE_EDITOR"
    area.spaces.active.image = image
    if display == "SCREEN":
        with context.temp_override(window=window, area=area):
            bpy.ops.screen.screen_full_area()
    return "area"
