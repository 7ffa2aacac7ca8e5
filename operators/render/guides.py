"""The albedo guide: a cheap full-resolution render of what the surfaces' texture is.

Cycles renders the frame at every pixel with no bounces (the first hit only) and
its denoising passes stored; the "Denoising Albedo" pass of each view layer is
the guide of :func:`solvers.methods.guides.guided_recover`. Its cost is charged to the
frame. Samples: the guide is only as good as its anti-aliasing, so texture
detail needs more than a few samples per pixel; and with no bounces a sample
still costs a camera ray, the first hit's shading and its light samples, so a
guide costs about as much as a low-sample full render. Gains and costs per
sample count: ``benchmarks/guides.py`` (docs/benchmarks/guides.md).
"""

from __future__ import annotations

import time

import numpy as np

from ...solvers.passes import pass_groups
from ..errors import SparseRenderError
from .render_passes import render_layers
from .scene_state import render_copy
from .sparse import ALBEDO_PASS, GUIDE_SAMPLES, frame_shape


def render_albedo_guide(scene, *, samples: int = GUIDE_SAMPLES, report=None) -> tuple[dict, float]:
    """``({view layer: (H, W, 3) albedo}, seconds)`` of ``scene``'s current frame (a temporary copy renders it)."""
    if scene.render.engine != "CYCLES":
        raise SparseRenderError(f"an albedo guide needs Cycles, the scene renders with {scene.render.engine}")
    if int(samples) < 1:
        raise SparseRenderError(f"the guide needs at least one sample per pixel, got {samples}")
    start = time.perf_counter()
    if report:
        report(f"rendering the albedo guide ({samples} samples, first hits only)")
    with render_copy(scene) as setup:
        copy = setup.scene
        copy.cycles.samples = int(samples)
        copy.cycles.max_bounces = 0
        copy.cycles.use_denoising = False
        copy.cycles.use_adaptive_sampling = False
        copy.render.use_border = False
        for layer in copy.view_layers:
            layer.cycles.denoising_store_passes = True
        pixels, channels = render_layers(setup, "guide")
    shape = frame_shape(scene)
    if pixels.shape[:2] != shape:
        raise RuntimeError(f"Blender rendered the guide at {pixels.shape[1]}x{pixels.shape[0]}, expected "
                           f"{shape[1]}x{shape[0]}")
    guides = {}
    for group, index in pass_groups(channels).items():
        layer, _, name = group.partition(".")
        if name == ALBEDO_PASS:
            guides[layer] = np.ascontiguousarray(pixels[..., index[:3]], dtype=np.float32)
    return guides, time.perf_counter() - start
