"""The ``grid`` back-end: a regular lattice as a low-resolution render.

For a lattice of one pixel per ``k x k`` block (``solvers.masks.grid_mask``),
the frame is rendered at ``W/k x H/k`` with the scene's pixel filter narrowed
``k`` times, so every low-resolution pixel is filtered exactly as its
full-resolution pixel would be; for even ``k`` the camera is shifted by half a
full-resolution pixel so that pixel is the lattice's. It needs no OSL, so it
works on every Cycles device, and with EEVEE (whose filter radius is narrowed
the same way). A union of ``m`` shifted lattices (``solvers.masks.lattice_mask``:
1/2, 3/4, 2/9, ... of the pixels) is ``m`` such renders, each with its own camera
shift and sampling seed. Cycles always makes a box filter one pixel wide, so a box is
replaced by a Blackman-Harris filter one full-resolution pixel wide, the filter
whose low-resolution render comes closest to a full-resolution box render (a
Gaussian of that width spreads further). The shift is set on a copy of the camera.
"""

from __future__ import annotations

import numpy as np

from .camera_view import view_plane
from ..errors import GridUnavailable, SparseRenderError
from .render_passes import render_layers


#: engines whose pixel filter can be narrowed (EEVEE is "BLENDER_EEVEE_NEXT" in Blender 4.x)
GRID_ENGINES = ("CYCLES", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT")



def lattice_offset(factor: int) -> int:
    return (factor - 1) // 2


def check_grid(shape, factor: int) -> None:
    h, w = shape
    if factor < 1 or w % factor or h % factor:
        raise GridUnavailable(f"the grid back-end needs the frame size ({w}x{h}) divisible by the lattice "
                              f"factor {factor}: change the resolution, the fraction, or use the camera back-end")


def render_pixels(setup, indices: np.ndarray, shape, *, factor: int, offsets=None, denoise: bool = False,
                  report=None):
    """Render the lattice pixels ``indices`` of ``setup.scene``; returns ``(values (M, C), channel names)``.

    ``offsets``: the ``(row, column)`` positions in each ``factor x factor`` block of a union of shifted
    lattices (``solvers.masks.lattice_mask``; default the centred one of ``grid_mask``). Each shifted lattice
    is one low-resolution render, its camera moved by the offset and its sampling seed its own (the same seed
    would give neighbouring pixels of two lattices the same noise).

    With ``denoise`` Cycles denoises each low-resolution image it renders (OpenImageDenoise with its own
    albedo and normal passes): a lattice's samples form a proper image at that resolution, so a denoiser
    sees neighbours as neighbours. Cycles then also writes the undenoised Combined ("Noisy Image") and its
    guide passes ("Denoising ..."), which come back with the others.
    """
    scene = setup.scene
    h, w = shape
    check_grid(shape, factor)
    centre = lattice_offset(factor)
    offsets = tuple(offsets) if offsets is not None else ((centre, centre),)
    rows, cols = indices // w, indices % w
    position = (rows % factor) * factor + cols % factor
    wanted = np.array([r * factor + c for r, c in offsets])
    if not np.isin(position, wanted).all():
        raise GridUnavailable("the grid back-end renders regular lattices only (distribution 'grid')")
    if scene.render.engine not in GRID_ENGINES:
        raise GridUnavailable(f"the grid back-end needs Cycles or EEVEE, the scene renders with "
                              f"{scene.render.engine}: use the mask back-end")

    plane = view_plane(scene)
    camera = setup.use_camera_copy().data
    base_shift = camera.shift_x, camera.shift_y
    step = 1e-2
    camera.shift_x += step
    camera.shift_y += step
    moved = view_plane(scene)
    camera.shift_x, camera.shift_y = base_shift
    per_shift_x = (moved.left - plane.left) / step
    per_shift_y = (moved.top - plane.top) / step

    render = scene.render
    render.resolution_percentage = 100
    render.resolution_x, render.resolution_y = w // factor, h // factor
    render.use_border = False
    if scene.render.engine != "CYCLES":  # EEVEE: one filter, its radius in pixels
        render.filter_size = render.filter_size / factor
    elif scene.cycles.pixel_filter_type == "BOX":
        scene.cycles.pixel_filter_type = "BLACKMAN_HARRIS"
        scene.cycles.filter_width = 1.0 / factor
    else:
        scene.cycles.filter_width = scene.cycles.filter_width / factor
    if scene.render.engine == "CYCLES" and denoise:
        scene.cycles.use_denoising = True
        scene.cycles.denoiser = "OPENIMAGEDENOISE"
        scene.cycles.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        for layer in scene.view_layers:
            layer.cycles.denoising_store_passes = True
    elif scene.render.engine == "CYCLES":
        # the scene's own denoiser at low resolution would blur across k full pixels at once: only on request
        scene.cycles.use_denoising = False
    seed = scene.cycles.seed if scene.render.engine == "CYCLES" else None

    values, channels = None, None
    for number, (row, col) in enumerate(offsets):
        chosen = position == row * factor + col
        if not chosen.any():
            continue
        if report and len(offsets) > 1:
            report(f"rendering lattice {number + 1} of {len(offsets)}")
        # The low-resolution pixel centre lies at k (i + 1/2) full pixels, the lattice
        # pixel's at k i + offset + 1/2: move the view by the difference.
        camera.shift_x = base_shift[0] + (col + 0.5 - factor / 2.0) * (plane.right - plane.left) / w / per_shift_x
        camera.shift_y = base_shift[1] - (row + 0.5 - factor / 2.0) * (plane.top - plane.bottom) / h / per_shift_y
        if seed is not None:
            scene.cycles.seed = seed + number
        pixels, names = render_layers(setup, f"lattice-{number}")
        if channels is not None and list(names) != list(channels):
            raise SparseRenderError("the shifted lattices of one frame rendered different passes")
        channels = names
        lowres = pixels.reshape(h // factor, w // factor, -1)
        if values is None:
            values = np.empty((len(indices), lowres.shape[-1]), dtype=np.float32)
        values[chosen] = lowres[rows[chosen] // factor, cols[chosen] // factor]
    # Cycles' motion vectors count the low-resolution render's pixels: in the frame's, they are factor times longer
    motion = [i for i, name in enumerate(channels or ()) if ".Vector." in name]
    if motion:
        values[:, motion] *= factor
    return values, channels
