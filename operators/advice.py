"""How to spend a render's samples: denoise them on a lattice first, or recover them as rendered.

Cycles frames are limited by Monte-Carlo noise, not by missing pixels. A 2x2
lattice (25% of the pixels) rendered by the grid back-end is a proper
half-resolution image, which OpenImageDenoise denoises at that resolution with
its own albedo and normal passes before SS restores the full frame: on the
smooth volume (benchmarks/equal_time.py, docs/evaluation.md) that reaches the
quality of a full frame at a quarter of the samples + OIDN in less time. On
surfaces the half-resolution step loses edges and texture that a full-resolution
denoised render keeps, so there ``auto`` leaves the samples as rendered and the
reason says what to do instead.
"""

from __future__ import annotations

from ..solvers.masks import lattice_for_fraction
from .sparse import frame_shape

DENOISE_MODES = ("auto", "on", "off")

ON_VOLUMES = ("a volume scene: its samples render on a lattice, are denoised there and then recovered "
              "(measured on volumes: a denoised full render's quality in less time)")
ON_SURFACES = ("surfaces: denoising a half-resolution lattice loses their edges and texture; for the best frame "
               "in the time, a full render with fewer samples and Cycles' denoiser is better on such scenes")


def _linked(material, socket: str) -> bool:
    tree = material.node_tree if material and material.node_tree else None
    if tree is None:
        return socket == "Surface"  # a material without nodes shades a surface
    outputs = [node for node in tree.nodes if node.bl_idname == "ShaderNodeOutputMaterial"
               and getattr(node, "is_active_output", True)]
    return any(node.inputs[socket].is_linked for node in outputs)


def is_volume_scene(scene) -> bool:
    """Every object the render sees is a volume: its materials shade a volume and no surface."""
    seen = False
    for obj in scene.objects:
        if obj.hide_render or obj.type not in ("MESH", "CURVE", "SURFACE", "META", "FONT", "VOLUME"):
            continue
        if obj.type == "VOLUME":
            seen = True
            continue
        materials = [slot.material for slot in obj.material_slots] or [None]
        for material in materials:
            if _linked(material, "Surface") or not _linked(material, "Volume"):
                return False
        seen = True
    return seen


def lattice_factor(fraction: float) -> int | None:
    """``k`` where ``fraction`` is ``m/k^2`` (one or a union of shifted ``k x k`` lattices), ``k >= 2``, else
    None."""
    try:
        factor = lattice_for_fraction(fraction).factor
    except ValueError:
        return None
    return factor if factor >= 2 else None


def choose_denoise(scene, mode: str, *, fraction: float, backend: str = "auto", scale: int = 1,
                   distribution: str | None = None) -> tuple[bool, str]:
    """``(denoise the samples?, why)`` for ``mode`` (``auto``, ``on`` or ``off``); ``distribution``: the one
    asked for, if any (``auto`` keeps any but the grid as asked)."""
    if mode not in DENOISE_MODES:
        raise ValueError(f"unknown denoise mode {mode!r}; choose one of {', '.join(DENOISE_MODES)}")
    if mode == "on":
        return True, "asked for"
    if mode == "off":
        return False, "off"
    if scene.render.engine != "CYCLES":
        return False, f"the scene renders with {scene.render.engine}, not Cycles"
    if distribution not in (None, "grid"):
        return False, f"the {distribution} distribution was asked for; denoising renders a lattice (grid)"
    if scale != 1:
        return False, "upscaling renders its own lattice"
    if backend not in ("auto", "grid"):
        return False, f"the {backend} back-end was asked for; denoising renders with the grid back-end"
    factor = lattice_factor(fraction)
    if factor is None:
        return False, f"{fraction:g} of the pixels is no union of lattices (1/4, 1/2, 3/4, 1/9, 2/9, ...)"
    h, w = frame_shape(scene)
    if h % factor or w % factor:
        return False, f"the frame ({w}x{h}) does not divide into {factor}x{factor} blocks for a lattice"
    if not is_volume_scene(scene):
        return False, ON_SURFACES
    return True, ON_VOLUMES
