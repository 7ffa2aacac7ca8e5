"""How to spend a render's samples: denoise them on a lattice first, or recover them as rendered.

Cycles frames are limited by Monte-Carlo noise, not by missing pixels. A 2x2
lattice (25% of the pixels) rendered by the grid back-end is a proper
half-resolution image, which OpenImageDenoise denoises at that resolution with
its own albedo and normal passes before the frame is recovered from it. On
volumes that reaches the quality of a denoised full render in less time
(docs/evaluation/equal_time.md); on surfaces it is the better of the
compressive routes on every scene of the advice benchmark, though a full
render with fewer samples and the denoiser does better still there
(docs/benchmarks/advice.md), and the reason printed says so. Unions of shifted
lattices (1/2, 3/4, 2/9, ... of the pixels) are denoised lattice by lattice up
to :data:`UNION_DENOISE_SAMPLES` samples: with more samples the lattices carry
little noise, and denoising each apart costs more detail than the noise it
removes (docs/benchmarks/lattices.md, measured on a volume).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..solvers.masks import lattice_for_fraction
from .render.sparse import frame_shape

DENOISE_MODES = ("auto", "on", "off")

ON_VOLUMES = ("a volume scene: its samples render on a lattice, are denoised there and then recovered "
              "(on volumes: a denoised full render's quality in less time)")
#: what the benchmarks measured, for the reasons printed: benchmarks/advice.py (docs/benchmarks/advice.md) and
#: benchmarks/animation.py (docs/benchmarks/animation.md) each write their own keys (:func:`record`)
MEASURED = Path(__file__).with_name("measured_advice.json")
LATTICE_LEAD = "denoised lattice over the samples as rendered, surfaces (dB)"
FULL_RENDER_LEAD = "full render with the denoiser over the defaults, surfaces (dB)"
STEADY_LEAD = "animation rendered in full and steadied over the full render, surfaces (dB)"
STEADY_FLICKER = "animation rendered in full and steadied, its flicker against the full render's, surfaces"


def measured(key: str) -> tuple[float, float] | None:
    """The range ``(low, high)`` that ``benchmarks/advice.py`` measured for ``key``, or None without it."""
    try:
        low, high = json.loads(MEASURED.read_text())[key]
        return float(low), float(high)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def record(values: dict) -> None:
    """Keep ``values`` (key -> ``[low, high]``) in :data:`MEASURED`, beside what the other benchmark wrote there."""
    try:
        stored = json.loads(MEASURED.read_text())
    except (OSError, ValueError):
        stored = {}
    stored.update(values)
    stored["source"] = ("benchmarks/advice.py (docs/benchmarks/advice.md) and benchmarks/animation.py "
                        "(docs/benchmarks/animation.md), each regenerating its own figures")
    MEASURED.write_text(json.dumps(stored, indent=2) + "\n")


def lead_in_words(span) -> str:
    """A range of leads in dB as words: "1.3-12.3 dB better", "from 4.6 dB worse to 5.9 dB better"."""
    low, high = span
    if low >= 0:
        return f"{low:.1f}-{high:.1f} dB better"
    if high <= 0:
        return f"{-high:.1f}-{-low:.1f} dB worse"
    return f"from {-low:.1f} dB worse to {high:.1f} dB better"


def on_surfaces() -> str:
    """Why the samples of a surface scene are denoised on a lattice, and what to compare it with."""
    lattice, full = measured(LATTICE_LEAD), measured(FULL_RENDER_LEAD)
    return ("surfaces: of the compressive routes the denoised lattice recovers the best frame"
            + (f" ({lead_in_words(lattice)} than the samples as rendered on the advice scenes)" if lattice else "")
            + "; for the best frame in the time, compare a full render with a quarter of the samples and "
            "Cycles' denoiser"
            + (f", which was {lead_in_words(full)} there (docs/benchmarks/advice.md)" if full else ""))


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


#: samples per pixel up to which two or more shifted lattices gain from denoising, each at its resolution
#: (above it their own noise is low enough that recovering them as rendered does better;
#: docs/benchmarks/lattices.md)
UNION_DENOISE_SAMPLES = 32


def lattice_of(fraction: float):
    """The ``solvers.masks.Lattice`` (``k >= 2``) that keeps ``fraction`` of the pixels, or None."""
    try:
        lattice = lattice_for_fraction(fraction)
    except ValueError:
        return None
    return lattice if lattice.factor >= 2 else None


def choose_denoise(scene, mode: str, *, fraction: float, backend: str = "auto", scale: int = 1,
                   distribution: str | None = None, samples: int | None = None) -> tuple[bool, str]:
    """``(denoise the samples?, why)`` for ``mode`` (``auto``, ``on`` or ``off``); ``distribution``: the one
    asked for, if any (``auto`` keeps any but the grid as asked); ``samples``: per pixel, if not the scene's."""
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
    lattice = lattice_of(fraction)
    if lattice is None:
        return False, f"{fraction:g} of the pixels is no union of lattices (1/4, 1/2, 3/4, 1/9, 2/9, ...)"
    factor = lattice.factor
    h, w = frame_shape(scene)
    if h % factor or w % factor:
        return False, f"the frame ({w}x{h}) does not divide into {factor}x{factor} blocks for a lattice"
    samples = scene.cycles.samples if samples is None else samples
    if len(lattice.offsets) > 1 and samples > UNION_DENOISE_SAMPLES:
        return False, (f"{len(lattice.offsets)} shifted lattices at {samples} samples: above "
                       f"{UNION_DENOISE_SAMPLES} samples such lattices recover better as rendered than "
                       "denoised; 1/4 of the pixels (one lattice) denoises at any sample count")
    return True, ON_VOLUMES if is_volume_scene(scene) else on_surfaces()


GUIDE_MODES = ("auto", "on", "off")
GUIDES_FROM_THE_FRAME = ("decided for each frame from its denoised lattice: rendered where a guided recovery "
                         "predicts held-out samples better (texture), not where the shading does not follow the "
                         "albedo (gloss, glass, light)")

#: the adaptive second pass's share of the pixels by default (``cvr render --adaptive``, the panel)
ADAPTIVE_SHARE = 0.0


def choose_guides(scene, mode: str, *, denoise: bool) -> tuple[bool | str, str]:
    """``(render an albedo guide?, why)`` for ``mode`` (``auto``, ``on`` or ``off``) when the samples are
    (``denoise``) or are not denoised on a lattice; ``"auto"``: decided for each frame from its own samples
    (``render_sparse(guides="auto")``)."""
    if mode not in GUIDE_MODES:
        raise ValueError(f"unknown guides mode {mode!r}; choose one of {', '.join(GUIDE_MODES)}")
    if mode == "off":
        return False, "off"
    if not denoise:
        if mode == "on":
            raise ValueError("the albedo guide upsamples denoised lattices: use it with --denoise on")
        return False, "the samples are not denoised on a lattice"
    if mode == "on":
        return True, "asked for"
    if is_volume_scene(scene):
        return False, "a volume scene: Cycles writes a volume's emission as its albedo, no guide to texture"
    return "auto", GUIDES_FROM_THE_FRAME
