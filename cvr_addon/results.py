"""Show a recovered frame in Blender: images for the result, the sparse input and the error."""

from __future__ import annotations

import bpy
import numpy as np

from .. import solvers
from ..operators import combined_channels

RECOVERED, SPARSE, ERROR = "CVR Recovered", "CVR Sparse", "CVR Error"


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


def show_frame(context, frame, reference=None, *, keep_sparse: bool = False) -> dict:
    """Images of ``frame`` (a CompressiveFrame): recovered, optionally sparse and error; shown in image editors."""
    index = combined_channels(frame.channels)
    recovered = frame.recovered[..., index]
    images = {RECOVERED: image_from_pixels(RECOVERED, recovered)}
    if keep_sparse:
        sparse = frame.sparse.pixels[..., index].copy()
        if sparse.shape[-1] == 4:
            sparse[..., 3] = frame.sparse.mask
        images[SPARSE] = image_from_pixels(SPARSE, sparse)
    if reference is not None:
        images[ERROR] = image_from_pixels(ERROR, solvers.error_image(reference[..., :3], recovered[..., :3]))
    window_manager = context.window_manager if context else None
    for window in (window_manager.windows if window_manager else []):
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = images[RECOVERED]
    return images
