"""The albedo guide: a cheap full-resolution render of what the surfaces' texture is.

Cycles renders the frame at every pixel with no diffuse bounce and its
denoising passes stored (glossy and transmission bounces are kept: Cycles
follows a mirror or glass to the surface it shows when it writes the albedo
of the samples themselves, and the guide must be the same quantity); the
"Denoising Albedo" pass of each view layer is the guide of
:func:`solvers.methods.guides.guided_recover`. Its cost is charged to the
frame. Samples: the guide is only as good as its anti-aliasing, so texture
detail needs more than a few samples per pixel; and with no bounce a sample
still costs a camera ray, the first hit's shading and its light samples, so a
guide costs about as much as a low-sample full render. Gains and costs per
sample count: ``benchmarks/guides.py`` (docs/benchmarks/guides.md).

Whether a frame gains from a guide is read from the frame before the guide
is rendered (:func:`guide_decision`): its denoised lattice is recovered from a
sparser lattice of itself, with and without its own albedo, and the guide is
rendered only where the guided recovery predicts the held-out pixels better
by ``GUIDE_GAIN_DB`` than the unguided method ``auto`` picks for the lattice
(:func:`guide_decision`); where none is rendered, that method recovers the frame.
"""

from __future__ import annotations

import time

import numpy as np

from ...solvers.methods.auto import choose_on_lattice
from ...solvers.noise import LAMBDA_CANDIDATES
from ...solvers.methods.guides import GUIDE_GAIN_DB, guided_layers, lattice_errors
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
        report(f"rendering the albedo guide ({samples} samples, no diffuse bounce)")
    with render_copy(scene) as setup:
        copy = setup.scene
        copy.cycles.samples = int(samples)
        # no diffuse bounce (the first diffuse hit is the albedo); glossy and transmission bounces kept, as
        # Cycles follows them to the diffuse surface they show when it writes the samples' own albedo
        copy.cycles.diffuse_bounces = 0
        copy.cycles.volume_bounces = 0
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


#: the unguided recoveries a guide must beat besides auto's choice (display values; the triharmonic left out:
#: on a denoised lattice it is never far from the spline)
GUIDE_AGAINST = ("ss", "hybrid", "tv")


def guide_decision(pixels, channels, albedo, albedo_channels, lattice) -> tuple[bool, str, str | None]:
    """``(render the guide?, why, the best unguided method)`` for a frame of denoised samples on ``lattice`` (a
    ``solvers.masks.Lattice``): ``pixels`` and ``albedo`` full-frame, named by ``channels`` and
    ``albedo_channels``. Each view layer's Combined colour is scored on the lattice's first shift
    (:func:`solvers.methods.guides.lattice_errors`: the guided recovery against the unguided ones of
    ``GUIDE_AGAINST`` and the method ``auto`` chooses for the lattice,
    ``solvers.methods.auto.choose_on_lattice``), the layers' errors summed. That method is the third value: the
    frame is recovered with it where no guide is rendered."""
    sample_albedo = {group.partition(".")[0]: index for group, index in pass_groups(albedo_channels).items()}
    layers = guided_layers(channels, albedo_channels, sample_albedo)
    if lattice is None or not layers:
        return False, "no albedo rendered with the samples to score a guide with", None
    row, column = lattice.offsets[0]
    on_lattice = np.s_[row::lattice.factor, column::lattice.factor]
    errors: dict[str, float] = {}
    colours = {layer: (pixels[on_lattice][..., colour], albedo[on_lattice][..., sample_albedo[layer][:3]])
               for layer, colour in layers.items()}
    try:
        # the method auto would recover the unguided frame with, as it chooses it (solvers.recover_sparse)
        best, _ = choose_on_lattice(next(iter(colours.values()))[0])
        # the guide must beat each of them in display values, where auto's own walk scores in the perceptual
        # domain: a choice it makes there (TV at a lamp's edge) can be far from the best unguided frame on screen
        against = tuple(dict.fromkeys((best,) + GUIDE_AGAINST))
        for colour, colour_albedo in colours.values():
            # denoised samples: the spline interpolates (as recover_sparse recovers them), no weight to choose
            found = lattice_errors(colour, colour_albedo, against=against, lam=LAMBDA_CANDIDATES[0])
            for name, error in found.items():
                errors[name] = errors.get(name, 0.0) + error
    except ValueError as error:  # a frame too small to hold samples out of
        return False, str(error), None
    rival = min(against, key=errors.get)
    gain = float(10.0 * np.log10(errors[rival] / errors["guided"]))
    if gain >= GUIDE_GAIN_DB:
        return True, (f"held-out samples: the guided recovery predicts them {gain:.1f} dB better than any "
                      "unguided one"), best
    if gain >= 0:
        return False, (f"held-out samples: the guided recovery predicts them only {gain:.1f} dB better than "
                       f"{rival} unguided, less than the guide's render is worth; recovered with {best}"), best
    return False, (f"held-out samples: the guided recovery predicts them {-gain:.1f} dB worse than {rival} "
                   f"unguided; recovered with {best}"), best
