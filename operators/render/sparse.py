"""Render only the chosen pixels of a frame: :func:`render_sparse` and :func:`refine`.

A pixel's journey: a mask or an ordering from ``solvers.masks`` picks the
pixels; a back-end renders them (``camera``: a compact render through an OSL
camera, cost proportional to the pixel count; ``grid``: a low-resolution
render for regular lattices, on any Cycles device; ``mask``: the full frame,
for evaluation and for what the others cannot reproduce); the values come back
scattered into full-frame arrays for every pass of every view layer, ready for
``solvers.recover``. The back-ends change a temporary copy of the scene,
removed before these functions return or raise; the scene itself is never
edited.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ... import solvers
from ...solvers import masks
from . import calibration, camera_backend, grid_backend, mask_backend
from .camera_view import scene_camera, view_plane
from ..errors import SparseRenderError, UnsupportedCamera
from ...solvers.passes import pass_groups
from .scene_state import render_copy

BACKENDS = ("auto", "camera", "grid", "mask")

#: GPU back-ends of Cycles that run OSL (and so the sparse camera)
OSL_DEVICES = ("NONE", "OPTIX")


@dataclass
class SparseRender:
    """Rendered pixels of one frame, scattered into the full frame.

    ``pixels`` is ``(H, W, C)`` float32 holding every channel of every pass
    (names in ``channels``, e.g. ``"ViewLayer.Combined.R"``), zero where
    ``mask`` is False. ``order`` is the pixel ordering the mask is the first
    ``count`` pixels of, when there is one (LPS): :func:`refine` continues it.
    """

    pixels: np.ndarray
    channels: list
    mask: np.ndarray
    backend: str
    frame: int
    seconds: float
    #: pixels rendered by the call that made this object (refine: the new ones only)
    rendered: int
    order: np.ndarray | None = None
    notes: list = field(default_factory=list)
    #: with ``denoise``: the samples as rendered, before Cycles denoised them (``(H, W, K)``, zero elsewhere)
    undenoised: np.ndarray | None = None
    undenoised_channels: list = field(default_factory=list)
    #: with ``denoise``: Cycles' albedo of the samples ("<layer>.Denoising Albedo.R", ...), for guided recovery
    albedo: np.ndarray | None = None
    albedo_channels: list = field(default_factory=list)
    #: with ``guides``: the full-resolution albedo guide ("<layer>.Denoising Albedo.R", ...; ``operators.render.guides``)
    guide: np.ndarray | None = None
    guide_channels: list = field(default_factory=list)
    #: with ``guides="auto"`` and no guide rendered: the method that recovered the held-out lattice best, which
    #: "auto" then recovers the frame with (``solvers.recover_sparse``) instead of scoring it again
    lattice_method: str | None = None

    @property
    def count(self) -> int:
        return int(self.mask.sum())

    @property
    def shape(self) -> tuple[int, int]:
        return self.mask.shape

    def passes(self) -> dict:
        """``{pass name: (H, W, c) array}``, e.g. ``"ViewLayer.Combined"`` -> RGBA."""
        return {name: self.pixels[..., idx] for name, idx in pass_groups(self.channels).items()}


def frame_shape(scene) -> tuple[int, int]:
    """``(H, W)`` of the frame Blender renders: resolution times percentage."""
    render = scene.render
    scale = render.resolution_percentage / 100.0
    return max(1, int(render.resolution_y * scale)), max(1, int(render.resolution_x * scale))


def upscale_lattice(scale: int) -> tuple[float, str]:
    """``(fraction, distribution)`` that render, for a frame ``scale`` times larger, the pixels of a
    render at the scene's own resolution: the ``1/scale**2`` lattice."""
    return 1.0 / scale**2, "grid"


def _camera_problem(scene, verify: bool = True, report=None) -> str | None:
    """Why the sparse camera cannot reproduce this scene's render, or None.

    With ``verify`` the camera must also have passed this Blender build's calibration render
    (``calibration.camera_check``, rendered on first use); without, only a verdict already known counts.
    """
    try:
        view_plane(scene)
    except UnsupportedCamera as error:
        return str(error)
    if scene.render.use_multiview:
        return "stereoscopy/multi-view is on: the sparse camera renders one view; use the mask back-end"
    if scene.render.use_motion_blur and scene.cycles.rolling_shutter_type != "NONE":
        return ("rolling shutter times each sample by its row, which a compact render scrambles: "
                "switch Rolling Shutter off or use the grid or mask back-end")
    if scene.cycles.device == "GPU":
        import bpy

        addon = bpy.context.preferences.addons.get("cycles")
        kind = addon.preferences.compute_device_type if addon else "NONE"
        if kind not in OSL_DEVICES:
            return (f"Cycles renders on {kind}, which has no OSL and so no custom cameras: set Device to CPU "
                    "(or OptiX), or use the grid back-end (regular lattices) or the mask back-end")
    verdict = calibration.camera_check(report) if verify else calibration.known_check()
    if verdict is not None and not verdict.ok:
        return f"{verdict.problem()}: use the grid back-end (regular lattices) or the mask back-end"
    return None


def choose_backend(scene, requested: str, lattice_factor: int | None, shape=None, *, verify: bool = True,
                   report=None) -> tuple[str, list]:
    """The back-end that renders this scene, and notes on why (raises for an impossible request).

    The camera back-end is checked by a calibration render once per Blender build (``verify=False``,
    e.g. in a panel's draw, only uses a verdict already known).
    """
    if requested not in BACKENDS:
        raise SparseRenderError(f"unknown back-end {requested!r}; choose one of {', '.join(BACKENDS)}")
    scene_camera(scene)
    shape = shape or frame_shape(scene)
    cycles = scene.render.engine == "CYCLES"
    grid_problem = None
    if lattice_factor is None:
        grid_problem = "the grid back-end renders regular lattices only (distribution 'grid')"
    elif scene.render.engine not in grid_backend.GRID_ENGINES:
        grid_problem = f"the grid back-end needs Cycles or EEVEE, the scene renders with {scene.render.engine}"
    else:
        try:
            grid_backend.check_grid(shape, lattice_factor)
            view_plane(scene)
        except (grid_backend.GridUnavailable, UnsupportedCamera) as error:
            grid_problem = str(error)
    if requested == "grid" and grid_problem:
        raise SparseRenderError(grid_problem)
    if requested == "grid" or requested == "mask" or (requested == "auto" and grid_problem is None):
        return (requested if requested != "auto" else "grid"), []
    camera_problem = (f"the camera back-end needs Cycles, the scene renders with {scene.render.engine}: "
                      "use the mask back-end") if not cycles else _camera_problem(scene, verify, report)
    if requested == "camera" and camera_problem:
        raise SparseRenderError(camera_problem)
    if camera_problem is None:
        return "camera", []
    return "mask", [f"rendering the full frame (mask back-end, no time saved): {camera_problem}"]


#: what Cycles adds to a view layer when it denoises with its passes stored: the undenoised Combined and
#: guides named "Denoising ..." (Albedo, Normal, Depth; 5.x adds Specular Albedo and Roughness)
UNDENOISED_PASS = "Noisy Image"
DENOISING_GUIDES = "Denoising "
ALBEDO_PASS = "Denoising Albedo"
#: samples per pixel of an albedo guide: enough to anti-alias texture detail, a first-hit render's cost
#: (docs/benchmarks/guides.md)
GUIDE_SAMPLES = 16


def _split_denoising_passes(scene, values, channels):
    """``(kept, undenoised, albedo)``, each ``(values, channels)``: the passes a denoised render added are taken
    out (the undenoised Combined and the albedo kept apart, the other guides dropped), except on layers that
    store them anyway (whose albedo is also kept apart, as a copy)."""
    kept, undenoised, albedo = [], [], []
    storing = {layer.name for layer in scene.view_layers if layer.cycles.denoising_store_passes}
    for i, channel in enumerate(channels):
        layer, _, rest = channel.partition(".")
        name = rest.rpartition(".")[0]
        if name == ALBEDO_PASS:
            albedo.append(i)
        if layer in storing or not (name == UNDENOISED_PASS or name.startswith(DENOISING_GUIDES)):
            kept.append(i)
        elif name == UNDENOISED_PASS:
            undenoised.append(i)
    return tuple((values[:, part], [channels[i] for i in part]) for part in (kept, undenoised, albedo))


def wants_motion_passes(scene) -> bool:
    """Whether a frame rendered for the windowed recovery (``phase``) renders the Vector and Depth passes too: the
    motion ``solvers.temporal`` follows on surfaces. Not with motion blur (Cycles then writes no motion vectors),
    not for a scene of volumes only (none for them either), not with the OSL camera (it cannot give them), and
    only with Cycles."""
    from ..advice import is_volume_scene  # it reads this module

    return scene.render.engine == "CYCLES" and not scene.render.use_motion_blur and not is_volume_scene(scene)


def _render(scene, indices, shape, backend: str, lattice, samples, report, denoise=False, motion_passes=False):
    if report:
        report(f"rendering {len(indices)} of {shape[0] * shape[1]} pixels ({backend} back-end)")
    with render_copy(scene) as setup:
        if motion_passes:  # the copy's view layers: the user's keep their own passes
            for layer in setup.scene.view_layers:
                layer.use_pass_vector, layer.use_pass_z = True, True
        if shape != frame_shape(scene):  # an upscaled frame: same view, more pixels
            render = setup.scene.render
            render.resolution_percentage = 100
            render.resolution_y, render.resolution_x = shape
        if samples is not None:
            if scene.render.engine == "CYCLES":
                setup.scene.cycles.samples = int(samples)
            elif hasattr(scene, "eevee"):
                setup.scene.eevee.taa_render_samples = int(samples)
        if backend == "camera":
            # a single lattice's mapping is computed in the shader: no mapping texture to write and look up
            centred = (grid_backend.lattice_offset(lattice.factor),) * 2 if lattice is not None else None
            single = lattice is not None and len(lattice.offsets) == 1 and tuple(lattice.offsets[0]) == centred
            computed = (lattice.factor, centred[0]) if single else None
            return camera_backend.render_pixels(setup, indices, shape, lattice=computed)
        if backend == "grid":
            return grid_backend.render_pixels(setup, indices, shape, factor=lattice.factor, offsets=lattice.offsets,
                                              denoise=denoise, report=report)
        return mask_backend.render_pixels(setup, indices, shape)


def _lattice_of(mask) -> masks.Lattice | None:
    """The (union of shifted) lattice(s) ``mask`` is, if it is one."""
    h, w = mask.shape
    factor = int(round(np.sqrt(h * w / max(int(mask.sum()), 1))))
    if factor > 1 and np.array_equal(mask, masks.grid_mask(mask.shape, factor)):
        return masks.Lattice(factor, ((grid_backend.lattice_offset(factor),) * 2,))
    rows, cols = np.nonzero(mask)
    for factor in range(2, masks.MAX_LATTICE_FACTOR + 1):
        present = set(zip((rows % factor).tolist(), (cols % factor).tolist()))
        if len(present) < factor**2 and np.array_equal(mask, masks.lattice_mask(mask.shape, factor, present)):
            spread = masks.lattice_offsets(factor, len(present))
            if set(spread) == present:  # the fraction's own union: the same renders, the same seeds
                return masks.Lattice(factor, spread)
            centre = (grid_backend.lattice_offset(factor),) * 2
            return masks.Lattice(factor, tuple(sorted(sorted(present), key=lambda cell: cell != centre)))
    return None


def _selection(shape, fraction, distribution, seed, mask, order, phase=None):
    """``(indices in render order, ordering or None, masks.Lattice or None)``; with ``phase`` (a frame of an
    animation) a lattice moves through its block (``masks.moving_lattice``) and the other distributions take
    ``seed + phase``."""
    h, w = shape
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != shape:
            raise SparseRenderError(f"the mask is {mask.shape[1]}x{mask.shape[0]} but the frame renders at {w}x{h}")
        indices = np.flatnonzero(mask.ravel())
        if len(indices) == 0:
            raise SparseRenderError("the mask selects no pixels")
        return indices, None, _lattice_of(mask)
    if fraction is None:
        raise SparseRenderError("give a fraction of pixels, a mask or an ordering")
    if not 0.0 < fraction <= 1.0:
        raise SparseRenderError(f"the fraction of pixels must be in (0, 1], got {fraction}")
    if phase is not None and order is None:
        if distribution == "grid":
            try:
                still = masks.lattice_for_fraction(fraction)
            except ValueError as error:
                raise SparseRenderError(str(error)) from None
            moving = masks.Lattice(still.factor, masks.moving_lattice(still.factor, len(still.offsets), phase))
            chosen = masks.lattice_mask(shape, *moving)
            return np.flatnonzero(chosen.ravel()), None, moving
        seed = seed + int(phase)
    if order is not None:
        order = np.asarray(order, dtype=np.int64).ravel()
        if len(order) != h * w or not np.array_equal(np.sort(order), np.arange(h * w)):
            raise SparseRenderError(f"the ordering must list each of the {h * w} pixels once")
    elif distribution == "lps":
        order = masks.lps_order(shape, offset=seed)
    if order is not None:
        return order[: masks.pixel_count(shape, fraction)], order, None
    try:
        chosen = solvers.make_mask(shape, fraction, distribution, seed=seed)
    except ValueError as error:
        raise SparseRenderError(str(error)) from None
    lattice = masks.lattice_for_fraction(fraction) if distribution == "grid" else None
    return np.flatnonzero(chosen.ravel()), None, lattice


def render_sparse(scene, fraction: float | None = 0.25, *, distribution: str = "lps", seed: int = 0,
                  mask=None, order=None, backend: str = "auto", samples: int | None = None,
                  scale: int = 1, denoise: bool = False, guides: bool | str = False, guide_samples: int = GUIDE_SAMPLES,
                  phase: int | None = None, report: Callable[[str], None] | None = None) -> SparseRender:
    """Render a fraction of the pixels of ``scene``'s current frame.

    Parameters
    ----------
    scene : bpy.types.Scene
    fraction : float, optional
        Fraction of the frame's pixels to render, in (0, 1].
    distribution : {"lps", "random", "poisson", "grid"}, optional
        How the pixels are chosen (``solvers.masks``); LPS is progressive.
    seed : int, optional
        Random/Poisson seed, LPS ordering offset.
    mask : (H, W) bool array, optional
        Render exactly these pixels (overrides ``fraction`` and ``distribution``).
    order : (H*W,) int array, optional
        A pixel ordering; the first ``fraction`` of it is rendered.
    backend : {"auto", "camera", "grid", "mask"}, optional
        ``auto`` picks ``grid`` for regular lattices, else ``camera`` where
        the OSL camera reproduces the scene camera, else ``mask``.
    samples : int, optional
        Samples per pixel for this render (default: the scene's).
    scale : int, optional
        The frame is ``scale`` times the scene's resolution (upscaling: with
        ``distribution="grid"`` and ``fraction=1/scale**2`` the rendered
        pixels are as many as a render at the scene's resolution).
    denoise : bool, optional
        Denoise the samples before they are recovered: a lattice (``distribution="grid"``) rendered by the
        grid back-end is a proper low-resolution image, which Cycles denoises (OpenImageDenoise with its
        albedo and normal passes) at that resolution. The samples as rendered come back too
        (``undenoised``), and their albedo (``albedo``). Monte-Carlo noise, not the missing pixels, limits
        most Cycles frames.
    guides : bool or "auto", optional
        With ``denoise``: also render a full-resolution albedo guide of ``guide_samples`` (``guide``;
        :mod:`operators.render.guides`), which ``solvers.recover_sparse`` then recovers the colour with. Its time
        counts in ``seconds``. ``"auto"``: only where the frame's own denoised lattice says the guide helps
        (``operators.render.guides.guide_decision``; the choice and why in ``notes``).
    guide_samples : int, optional
        Samples per pixel of the guide.
    phase : int, optional
        For a frame of an animation recovered with its neighbours (``solvers.temporal``), usually the frame
        number: a lattice moves through its block with it (``solvers.masks.moving_lattice``: every ``k^2 / m``
        consecutive frames render every pixel once), LPS, random and Poisson masks take ``seed + phase``; on
        surfaces the Vector and Depth passes come too (:func:`wants_motion_passes`), the motion the window follows.
    report : callable, optional
        Called with a line of text at each stage.

    Returns
    -------
    SparseRender
    """
    start = time.perf_counter()
    if int(scale) != scale or scale < 1:
        raise SparseRenderError(f"the scale must be a positive integer, got {scale}")
    h, w = frame_shape(scene)
    shape = (h * int(scale), w * int(scale))
    indices, ordering, lattice = _selection(shape, fraction, distribution, seed, mask, order, phase)
    if denoise:
        _check_denoise(scene, lattice, backend)
    if guides and not denoise:
        raise SparseRenderError("the albedo guide upsamples denoised lattices: denoise the samples too")
    if guides and scale != 1:
        raise SparseRenderError("the albedo guide renders the scene's own resolution: it does not upscale")
    chosen, notes = choose_backend(scene, backend, lattice.factor if lattice else None, shape, report=report)
    for note in notes:
        if report:
            report(note)
    motion_passes = phase is not None and chosen != "camera" and wants_motion_passes(scene)
    values, channels = _render(scene, indices, shape, chosen, lattice, samples, report, denoise, motion_passes)
    undenoised, undenoised_channels, albedo, albedo_channels = None, [], None, []
    if denoise:
        (values, channels), (noisy, undenoised_channels), (albedo, albedo_channels) = _split_denoising_passes(
            scene, values, channels)
        undenoised, albedo = _scatter(noisy, indices, shape), _scatter(albedo, indices, shape)
    pixels = _scatter(values, indices, shape)
    guide, guide_channels, lattice_method = None, [], None
    if guides == "auto":
        from .guides import guide_decision  # it renders through this module's helpers

        guides, why, unguided = guide_decision(pixels, channels, albedo, albedo_channels, lattice)
        notes.append(f"albedo guide {'on' if guides else 'off'}: {why}")
        lattice_method = None if guides else unguided
        if report:
            report(notes[-1])
    if guides:
        from .guides import render_albedo_guide

        layers, _ = render_albedo_guide(scene, samples=guide_samples, report=report)
        guide_channels = [f"{layer}.{ALBEDO_PASS}.{c}" for layer in layers for c in "RGB"]
        guide = np.concatenate(list(layers.values()), axis=-1) if layers else None
    selected = np.zeros(shape[0] * shape[1], dtype=bool)
    selected[indices] = True
    return SparseRender(pixels=pixels, channels=list(channels),
                        mask=selected.reshape(shape), backend=chosen, frame=scene.frame_current,
                        seconds=time.perf_counter() - start, rendered=len(indices), order=ordering, notes=notes,
                        undenoised=undenoised, undenoised_channels=undenoised_channels, albedo=albedo,
                        albedo_channels=albedo_channels, guide=guide, guide_channels=guide_channels,
                        lattice_method=lattice_method)


def _scatter(values, indices, shape) -> np.ndarray:
    pixels = np.zeros((shape[0] * shape[1], values.shape[1]), dtype=np.float32)
    pixels[indices] = values
    return pixels.reshape(*shape, -1)


def _check_denoise(scene, lattice, backend: str) -> None:
    if lattice is None:
        raise SparseRenderError("denoising the samples needs them on a lattice: distribution 'grid' "
                                "(fraction 1/4, 1/2, 3/4, 1/9, 2/9, ...)")
    if scene.render.engine != "CYCLES":
        raise SparseRenderError(f"denoising the samples needs Cycles, the scene renders with {scene.render.engine}")
    if backend not in ("auto", "grid"):
        raise SparseRenderError(f"denoising the samples renders them with the grid back-end, not {backend!r}")


def refine(scene, previous: SparseRender, fraction: float, *, backend: str = "auto", samples: int | None = None,
           report: Callable[[str], None] | None = None) -> SparseRender:
    """Render more pixels of ``previous``'s ordering and merge them: nothing is rendered twice.

    ``fraction`` is the new total fraction; the pixels ``previous.count`` up to
    it of the ordering are rendered (with the camera back-end where possible)
    and added to a copy of ``previous``.
    """
    start = time.perf_counter()
    if previous.order is None:
        raise SparseRenderError("progressive refinement continues an ordering: render with distribution 'lps' "
                                "(or an explicit order) first")
    shape = previous.shape
    h, w = frame_shape(scene)
    if shape[0] % h or shape[1] % w or shape[0] // h != shape[1] // w:
        raise SparseRenderError(f"the frame renders at {w}x{h} now, the earlier pixels are "
                                f"{shape[1]}x{shape[0]}")
    if scene.frame_current != previous.frame:
        raise SparseRenderError(f"the earlier pixels are of frame {previous.frame}, the scene is at frame "
                                f"{scene.frame_current}")
    total = masks.pixel_count(shape, fraction)
    if total <= previous.count:
        raise SparseRenderError(f"{previous.count} pixels are rendered already; ask for a larger fraction "
                                f"than {previous.count / (shape[0] * shape[1]):.4f}")
    indices = previous.order[previous.count: total]
    chosen, notes = choose_backend(scene, backend, None, shape, report=report)
    values, channels = _render(scene, indices, shape, chosen, None, samples, report)
    if list(channels) != list(previous.channels):
        raise SparseRenderError("the view layer passes changed since the earlier pixels were rendered")
    pixels = previous.pixels.reshape(-1, len(channels)).copy()
    pixels[indices] = values
    selected = previous.mask.ravel().copy()
    selected[indices] = True
    return SparseRender(pixels=pixels.reshape(*shape, -1), channels=list(channels), mask=selected.reshape(shape),
                        backend=chosen, frame=previous.frame, seconds=time.perf_counter() - start,
                        rendered=len(indices), order=previous.order, notes=notes)
