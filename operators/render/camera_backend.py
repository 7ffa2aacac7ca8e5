"""The ``camera`` back-end: trace only the chosen pixels through an OSL camera.

For ``M`` chosen pixels the render resolution becomes ``W' x H'`` with
``W' = ceil(sqrt(M))`` and ``W' H' >= M``; compact pixel ``k`` (row-major from
the top) is traced as the ``k``-th chosen full-frame pixel by the shader in
``sparse_camera.osl``, which reads the full-frame coordinates from a mapping
EXR (or computes them, for a regular lattice) and rebuilds the scene camera's
ray. The cost of the render scales with ``M``; the few padding pixels are
skipped by the shader.

The render uses a copy of the scene camera (same transform, animation,
parent and constraints) turned into the custom camera; the user's camera is
never edited.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from ...solvers.io import image_io
from .camera_view import view_plane
from .render_passes import render_layers

SHADER_PATH = Path(__file__).with_name("sparse_camera.osl")


def compact_size(count: int) -> tuple[int, int]:
    """``(W', H')`` of the compact render for ``count`` pixels."""
    width = max(1, math.isqrt(count - 1) + 1) if count > 1 else 1
    return width, -(-count // width)


def texture_shrink(scene) -> float:
    """The factor Cycles shrinks image textures by for this render (Simplify > Texture Resolution, 5.3+)."""
    factor = getattr(scene.cycles, "texture_resolution_render", 1.0)
    return float(factor) if scene.render.use_simplify and 0.0 < factor < 1.0 else 1.0


def block_size(shrink: float = 1.0) -> int:
    """Texels a side per compact pixel in the mapping: 2, or more so a shrunk texture keeps 2."""
    return 2 * (1 << max(0, math.ceil(math.log2(1.0 / shrink) - 1e-9)))


def mapping_texels(indices: np.ndarray, full_width: int, compact: tuple[int, int], block: int = 2) -> np.ndarray:
    """``(block H', block W', 3)`` texels: a ``block x block`` square per compact pixel ``k`` holding its
    full-frame column, row (from the top) and ``k`` (the shader's check); ``-1`` for padding. See
    ``sparse_camera.osl``."""
    width, height = compact
    squares = np.full((width * height, 3), -1.0, dtype=np.float32)
    squares[: len(indices), 0] = indices % full_width
    squares[: len(indices), 1] = indices // full_width
    squares[: len(indices), 2] = np.arange(len(indices))
    return np.repeat(np.repeat(squares.reshape(height, width, 3), block, axis=0), block, axis=1)


def _compile(camera_data, shader, folder: Path) -> None:
    import cycles.osl

    image_io.oiio()  # Cycles' oslquery needs Blender's own OpenImageIO loaded first
    messages = []
    previous = tempfile.tempdir
    tempfile.tempdir = str(folder)  # Cycles leaves its .oso files in the temporary folder
    try:
        camera_data.custom_shader = shader  # Cycles compiles on assignment, quietly
        ok = cycles.osl.update_custom_camera_shader(camera_data, lambda kind, text: messages.append(text))
    finally:
        tempfile.tempdir = previous
    if not ok:
        raise RuntimeError("Cycles could not compile the sparse camera shader: " + "; ".join(messages))


def correct_depth(values: np.ndarray, channels, indices, shape, plane) -> None:
    """Turn the custom camera's Depth (distance to the camera) into the built-in camera's z-depth."""
    h, w = shape
    columns = [i for i, c in enumerate(channels) if c.endswith("Depth.Z") or c == "Z"]
    if not columns:
        return
    x = plane.left + (indices % w + 0.5) / w * (plane.right - plane.left)
    y = plane.top - (indices // w + 0.5) / h * (plane.top - plane.bottom)
    for c in columns:
        d = values[:, c]
        if plane.orthographic:
            values[:, c] = np.sqrt(np.maximum(d * d - x * x - y * y, 0.0))
        else:
            values[:, c] = d / np.sqrt(x * x + y * y + 1.0)


def render_pixels(setup, indices: np.ndarray, shape, *, lattice: tuple[int, int] | None = None):
    """Render the full-frame pixels ``indices`` (flat, row-major from the top) of ``setup.scene``.

    Returns ``(values (M, C), channel names)``. With ``lattice = (factor, offset)``
    the mapping is computed in the shader; ``indices`` must then be that lattice.
    """
    import bpy

    scene = setup.scene
    h, w = shape
    plane = view_plane(scene)
    if lattice is not None:  # the compact image is the lattice itself
        factor, offset = lattice
        compact = (len(range(offset, w, factor)), len(range(offset, h, factor)))
        if compact[0] * compact[1] != len(indices):
            raise ValueError("the pixels are not the lattice given")
    else:
        compact = compact_size(len(indices))

    camera = setup.use_camera_copy().data
    shader = setup.adopt(bpy.data.texts, bpy.data.texts.new("cvr_sparse_camera.osl"))
    shader.from_string(SHADER_PATH.read_text())
    camera.type = "CUSTOM"
    # the view plane carries the shift; Cycles would shift the compact raster too
    camera.shift_x = camera.shift_y = 0.0
    camera.custom_mode = "INTERNAL"
    _compile(camera, shader, setup.folder)

    parameters = camera.cycles_custom
    for key, value in plane.shader_parameters().items():
        parameters[key] = value
    parameters["full_width"] = w
    parameters["full_height"] = h
    if lattice is not None:
        parameters["lattice_factor"], parameters["lattice_offset"] = lattice
    else:
        # Simplify's texture resolution (5.3) shrinks the mapping too: larger squares keep it readable
        texels = mapping_texels(indices, w, compact, block_size(texture_shrink(scene)))
        mapping = image_io.write_image(setup.folder / "mapping.exr", texels, ["R", "G", "B"])
        parameters["mapping"] = str(mapping)
        # Blender 5.2 made t = 0 the bottom row: a right first guess saves the shader a second lookup
        parameters["mapping_from_bottom"] = int(bpy.app.version >= (5, 2, 0))

    render = scene.render
    render.resolution_percentage = 100
    render.resolution_x, render.resolution_y = compact
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    render.use_border = False
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 1.0
    # neighbouring compact pixels are unrelated: denoising would mix them
    scene.cycles.use_denoising = False

    pixels, channels = render_layers(setup, "compact")
    values = pixels.reshape(-1, pixels.shape[-1])[: len(indices)].copy()
    correct_depth(values, channels, indices, shape, plane)
    return values, channels
