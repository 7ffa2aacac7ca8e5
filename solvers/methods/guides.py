"""Guided recovery: texture from a full-resolution albedo, shading from the samples.

A surface's colour is its albedo times its shading, ``y = a s``. Texture lives
in the albedo, which a cheap first-hit render gives at every pixel; the shading
(light, shadows, bounces) is what the expensive samples are for, and it is
smooth wherever the texture is not. So the samples are demodulated by their
own albedo, the shading is recovered, and the full-resolution albedo puts the
texture back:

    x = max(a_guide, f) * R( y / max(a_samples, f) )                      (per channel)

with ``R`` any recovery method of :func:`solvers.recover` and ``f`` a floor
that keeps black or missing albedo (the world, a black material) from dividing
by zero: where both albedos are below it, ``x = f R(y / f)``, the unguided
recovery for a linear ``R``. ``a_samples`` is
the albedo rendered with the samples (the same pixel filter, the same samples),
so that the demodulation divides each sample by the albedo it was shaded
with, not by the guide's value at that pixel, which comes from other samples
and so carries other noise.

Limits: an emitter's colour is written as its albedo, so the guide multiplies
it into the light; and the result is only as good as the guide, whose
anti-aliasing (its samples) sets how much texture detail comes back. Gains
per scene and per guide sample count: ``benchmarks/guides.py``
(docs/benchmarks/guides.md).
"""

from __future__ import annotations

import numpy as np

from ..recover import method_options, recover

#: albedo below which a pixel is treated as untextured (the world, black surfaces)
ALBEDO_FLOOR = 0.02


def guided_recover(values, mask, sample_albedo, guide_albedo, method: str = "ss", *, floor: float = ALBEDO_FLOOR,
                   **options) -> np.ndarray:
    """Recover colour ``values`` guided by albedo: ``max(guide, f) * R(values / max(samples' albedo, f))``.

    Parameters
    ----------
    values : (H, W, C) array
        Rendered colour, channels last; only the pixels where ``mask`` is nonzero are read.
    mask : (H, W) array
        Nonzero where the pixel was rendered.
    sample_albedo : (H, W, C) array
        The albedo rendered with the samples (read where ``mask`` is nonzero).
    guide_albedo : (H, W, C) array
        The albedo at every pixel (a full-resolution first-hit render).
    method : str, optional
        The recovery of the shading (:func:`solvers.recover`).
    floor : float, optional
        Albedo below which a pixel counts as untextured.
    **options
        Options of ``method``.

    Returns
    -------
    (H, W, C) float32 array
    """
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    sample_albedo = np.asarray(sample_albedo, dtype=np.float32)
    guide_albedo = np.asarray(guide_albedo, dtype=np.float32)
    if values.ndim != 3 or not (values.shape == sample_albedo.shape == guide_albedo.shape):
        raise ValueError(f"colour {values.shape}, the samples' albedo {sample_albedo.shape} and the guide "
                         f"{guide_albedo.shape} must be (H, W, C) arrays of one shape")
    if not floor > 0:
        raise ValueError(f"the albedo floor must be positive, got {floor}")
    floor = np.float32(floor)
    shading = values / np.maximum(np.where(mask[..., None], sample_albedo, 1), floor)
    recovered = recover(shading, mask, method, **options)
    return recovered * np.maximum(guide_albedo, floor)


def guided_layers(channels, albedo_channels, guides) -> dict:
    """``{view layer: indices of its Combined R, G, B in channels}`` for the layers that have a Combined pass,
    the samples' albedo (named in ``albedo_channels``) and a guide (a key of ``guides``)."""
    from ..passes import combined_channels, pass_groups

    sampled = {group.partition(".")[0] for group in pass_groups(albedo_channels)}
    layers = {}
    for layer in guides:
        if layer in sampled:
            try:
                layers[layer] = combined_channels(channels, layer)[:3]
            except KeyError:
                continue
    return layers


def guide_combined(recovered, pixels, channels, mask, albedo, albedo_channels, guides: dict, method: str = "ss",
                   **options) -> list:
    """Put the guided recovery of each view layer's Combined colour into ``recovered`` (``(H, W, C)``, channels
    as ``channels``), where the layer has both the samples' albedo (``albedo``, named by ``albedo_channels``:
    ``"<layer>.Denoising Albedo.R"``, ...) and a guide (``guides[layer]``, ``(H, W, 3)``). Returns the layers
    guided."""
    from ..passes import pass_groups

    sample_albedo = {group.partition(".")[0]: index for group, index in pass_groups(albedo_channels).items()}
    layers = guided_layers(channels, albedo_channels, guides)
    for layer, colour in layers.items():
        recovered[..., colour] = guided_recover(pixels[..., colour], mask, albedo[..., sample_albedo[layer][:3]],
                                                guides[layer], method, **options)
    return list(layers)


#: dB by which the guided recovery must predict held-out samples better than the unguided one before a guide
#: is rendered (below it the guide's render buys too little; docs/benchmarks/advice.md)
GUIDE_GAIN_DB = 0.3


def guide_gain(lattice, albedo, method: str = "ss", *, against=None, floor: float = ALBEDO_FLOOR,
               trim: float = 0.005, tile: int = 96, tiles: int = 4, **options) -> float:
    """How much better, in dB, an albedo guide recovers this frame than the recovery without one.

    The frame's own lattice answers it before any guide is rendered: its
    pixels ``y`` (one lattice of the frame, every pixel rendered, say denoised)
    are thinned to a lattice of half their density in each direction, ``S``,
    and the held-out rest ``H`` is recovered from ``S`` twice, by ``R`` alone
    and guided by the lattice's own albedo ``a`` (:func:`guided_recover`):

        gain = 10 log10( min_P sum_H |D(P(y_S)) - D(y)|^2 / sum_H |D(a max(a, f)^-1 R(y_S / max(a, f))) - D(y)|^2 )

    ``D`` the display transform (:func:`solvers.metrics.display_values`), the
    largest ``trim`` share of each sum's terms left out. That is the full
    frame's problem one octave down: upsampling by two from a lattice, with or
    without the albedo's texture. Where the shading is smooth wherever the
    albedo is (diffuse texture), the guide predicts better; where it is not
    (glossy reflections, metal, glass, an emitter written as its albedo) it
    predicts worse, and the gain is negative.

    Parameters
    ----------
    lattice : (h, w, C) array
        One lattice of the frame's samples, channels last (colour, ``C >= 1``).
    albedo : (h, w, C) array
        The albedo rendered with those samples.
    method : str, optional
        The recovery of the shading (:func:`solvers.recover`).
    against : sequence of str, optional
        The unguided recoveries the guide is set against, the best of them
        counting (default: ``method`` alone).
    floor : float, optional
        Albedo below which a pixel counts as untextured (:func:`guided_recover`).
    trim : float, optional
        Share of the largest held-out errors left out (a lamp's edge no model predicts).
    tile, tiles : int, optional
        Lattices above ``tiles * tile**2`` pixels are scored on ``tiles`` windows of ``tile`` pixels
        (:func:`solvers.methods.auto.windows`), so the cost does not grow with the frame.
    **options
        Options of ``method``.

    Returns
    -------
    float
        Positive: the guide helps by that many dB; negative: it hurts.
    """
    errors = lattice_errors(lattice, albedo, method, against=against, floor=floor, trim=trim, tile=tile,
                            tiles=tiles, **options)
    return 10.0 * np.log10(min(errors[name] for name in errors if name != "guided") / errors["guided"])


def lattice_errors(lattice, albedo=None, method: str = "ss", *, against=None, floor: float = ALBEDO_FLOOR,
                   trim: float = 0.005, tile: int = 96, tiles: int = 4, **options) -> dict:
    """The held-out errors :func:`guide_gain` compares: ``{name: mean squared display error}`` of each unguided
    recovery of ``against`` (default ``(method,)``) and, with ``albedo``, of the guided one (``"guided"``),
    each recovering a lattice from every other pixel of it (parameters as :func:`guide_gain`)."""
    from ..metrics import display_values
    from .auto import windows

    lattice = np.asarray(lattice, dtype=np.float32)
    if lattice.ndim != 3:
        raise ValueError(f"the lattice must be an (h, w, C) array, got {lattice.shape}")
    if albedo is not None:
        albedo = np.asarray(albedo, dtype=np.float32)
        if lattice.shape != albedo.shape:
            raise ValueError(f"the lattice {lattice.shape} and its albedo {albedo.shape} must be (h, w, C) arrays "
                             "of one shape")
    if min(lattice.shape[:2]) < 4:
        raise ValueError(f"a lattice of {lattice.shape[1]}x{lattice.shape[0]} pixels is too small to hold "
                         "samples out of")
    against = tuple(against or (method,))
    errors = {name: [] for name in against + (("guided",) if albedo is not None else ())}
    for window in windows(lattice.shape[:2], tile, tiles):
        values = lattice[window]
        kept = np.zeros(values.shape[:2], dtype=bool)
        kept[0::2, 0::2] = True
        held = ~kept
        target = display_values(values)[held]
        recovered = {name: recover(values, kept, name, **{key: value for key, value in options.items()
                                                          if key in method_options(name)}) for name in against}
        if albedo is not None:
            recovered["guided"] = guided_recover(values, kept, albedo[window], albedo[window], method, floor=floor,
                                                 **options)
        for name, image in recovered.items():
            errors[name].append(((display_values(image)[held] - target) ** 2).sum(axis=-1))

    def error(terms):
        terms = np.sort(np.concatenate(terms))
        return float(terms[:len(terms) - int(trim * len(terms))].mean()) + 1e-12

    return {name: error(terms) for name, terms in errors.items()}
