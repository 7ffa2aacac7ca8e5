"""The ``mask`` back-end: render the whole frame and keep the chosen pixels.

It saves no render time. It is there for evaluation (the sparse input of a
frame whose full render is the reference) and for every setup the other
back-ends cannot reproduce (other engines, panoramic or custom cameras,
rolling shutter, stereo).
"""

from __future__ import annotations

import numpy as np

from .render_passes import render_layers


def render_pixels(setup, indices: np.ndarray, shape):
    """Render ``setup.scene`` in full; return ``(values (M, C), channel names)`` at the flat ``indices``."""
    h, w = shape
    setup.scene.render.use_border = False
    pixels, channels = render_layers(setup, "full")
    if pixels.shape[:2] != (h, w):
        raise RuntimeError(f"Blender rendered {pixels.shape[1]}x{pixels.shape[0]}, expected {w}x{h}")
    return pixels.reshape(h * w, -1)[indices].copy(), channels
