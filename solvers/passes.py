"""Passes of a render as named channels, and their recovery pass by pass.

Channels are named as Blender writes them: ``"ViewLayer.Combined.R"`` is
channel R of pass Combined of view layer ViewLayer.

Each pass is recovered on its own (colour channels of one pass together), so
a method never couples, say, depth with colour. Passes whose values must not be
blended (depth, object and material indices, Cryptomatte) are filled from the
nearest rendered pixel instead: an interpolated depth between a foreground and
the background (1e10) is no depth at all.
"""

from __future__ import annotations

import inspect

import numpy as np

from ._numerics import fill
from . import noise
from .recover import METHODS, method_options, recover

NEAREST_PASSES = ("Depth", "Z", "IndexOB", "IndexMA", "CryptoObject", "CryptoMaterial", "CryptoAsset", "Vector")
#: passes holding data, not colour: recovered as they are, never in the perceptual domain
DATA_PASSES = ("Normal", "Vector", "UV", "Position", "Mist", "Denoising Normal", "Denoising Depth")


def pass_groups(channels) -> dict[str, list[int]]:
    """Channel indices per pass: ``"ViewLayer.Combined.R"`` belongs to ``"ViewLayer.Combined"``."""
    groups: dict[str, list[int]] = {}
    for index, channel in enumerate(channels):
        group = channel.rsplit(".", 1)[0] if "." in channel else channel
        groups.setdefault(group, []).append(index)
    return groups


def _keeps_values(group: str) -> bool:
    name = group.rsplit(".", 1)[-1]
    return any(name.startswith(prefix) for prefix in NEAREST_PASSES)


def is_colour(channel: str) -> bool:
    """R, G or B of a pass that holds colour (Combined, light passes, AOVs), not of a data pass."""
    group, _, letter = channel.rpartition(".")
    return letter in ("R", "G", "B") and group.rsplit(".", 1)[-1] not in DATA_PASSES and not _keeps_values(group)


def colour_channels(channels) -> list[int]:
    """The indices of ``channels`` that hold colour (:func:`is_colour`): what work across frames averages."""
    return [i for i, name in enumerate(channels) if is_colour(name)]


def motion_channels(channels) -> tuple[list[int] | None, int | None]:
    """The channels of the first view layer's Vector pass (X, Y, Z, W) and of that layer's Depth: the motion
    ``solvers.temporal`` follows on surfaces. ``(None, None)`` where there is no complete Vector pass."""
    names = list(channels)
    for index, name in enumerate(names):
        if name.endswith(".Vector.X"):
            layer = name[: -len(".Vector.X")]
            wanted = [f"{layer}.Vector.{axis}" for axis in "XYZW"]
            if all(channel in names for channel in wanted):
                depth = next((names.index(f"{layer}.Depth.{c}") for c in "ZV" if f"{layer}.Depth.{c}" in names), None)
                return [names.index(channel) for channel in wanted], depth
    return None, None


def window_channels(channels) -> tuple[list[int], dict]:
    """What a frame hands to ``solvers.temporal``: ``(indices of channels, keywords)``, the indices its colour
    channels and, where it has them, its Vector and Depth passes; the keywords (``colour``, ``vectors``,
    ``depth``) say where each lies among them."""
    colour = colour_channels(channels)
    vectors, depth = motion_channels(channels)
    picked, keywords = list(colour), dict(colour=list(range(len(colour))), vectors=None, depth=None)
    if vectors is not None:
        keywords["vectors"] = list(range(len(picked), len(picked) + 4))
        picked += vectors
        if depth is not None:
            keywords["depth"] = len(picked)
            picked.append(depth)
    return picked, keywords


def recover_channels(pixels: np.ndarray, channels, mask: np.ndarray, method: str = "auto", *,
                     perceptual: bool = True, denoised: bool = False, progress=None, report=None,
                     **options) -> np.ndarray:
    """``(H, W, C)`` recovered frame of every channel of ``pixels`` (rendered where ``mask``).

    Parameters
    ----------
    pixels : (H, W, C) float array
        Every channel of a render; read only where ``mask`` is True.
    channels : sequence of str
        The ``C`` channel names, as Blender writes them (``"ViewLayer.Combined.R"``).
    mask : (H, W) bool array
        True where a pixel was rendered.
    method : str, optional
        One of :data:`solvers.METHODS`, for every pass but those filled from
        the nearest rendered pixel (:data:`NEAREST_PASSES`).
    perceptual : bool, optional
        Recover colour channels (:func:`is_colour`) in the perceptual domain;
        alpha and data passes never are.
    denoised : bool, optional
        The samples were denoised (the denoise mode's lattices): they
        interpolate, and "auto" scores its candidates on upsampling a lattice
        of them by two (``hold_out="lattice"`` of
        :func:`solvers.methods.auto.auto_recover`).
    progress : callable, optional
        ``progress(fraction)``, called as passes finish and between solver
        iterations; an exception it raises (a cancel) stops the recovery.
    report : callable, optional
        ``report(text)``, told which method "auto" chose for each pass.
    **options
        Options of ``method``.

    Returns
    -------
    (H, W, C) float32 array
        The recovered frame, channels as ``channels``.

    Notes
    -----
    Each pass is recovered on its own (module docstring). The noise-aware
    spline weight (SS's ``lam="auto"``) is used for colour only, and not at
    all for ``denoised`` samples: the others interpolate unless ``lam`` is
    given.
    """
    # denoised samples are a proper low-resolution image: auto scores the candidates on upsampling a lattice of
    # it by two (the spline on smooth volumes, the hybrid or TV at the edges of lamps and path-traced rooms;
    # docs/benchmarks/advice.md)
    lattice_choice = {"hold_out": "lattice"} if denoised and method == "auto" else {}
    out = np.empty(pixels.shape, dtype=np.float32)
    groups = list(pass_groups(channels).items())
    # the noise-aware spline weight is for noisy colour: alpha and data passes (first hits) and denoised
    # samples interpolate (GCV would choose the interpolating weight for denoised lattices anyway, at its cost)
    interpolating = ({"lam": noise.LAMBDA_CANDIDATES[0]}
                     if method in METHODS and method_options(method).get("lam") == "auto" else {})
    takes_callback = method in METHODS and "callback" in inspect.signature(METHODS[method]).parameters
    for done, (group, index) in enumerate(groups):
        if progress:
            progress(done / len(groups))
        stack = pixels[..., index]
        if _keeps_values(group):
            out[..., index] = np.moveaxis(fill.nearest_fill(np.moveaxis(stack, -1, 0), mask), 0, -1)
            continue
        extra = dict(options)
        if report and method == "auto":
            def chosen(name, errors, _group=group):
                scores = ", ".join(f"{n} {e:.3g}" for n, e in errors.items())
                report(f"auto: {name} for {_group} (held-out mean squared error: {scores})")
            extra["report"] = chosen
        if progress and takes_callback:
            # solvers iterate for tens to hundreds of steps: creep towards the next pass
            def step(iteration, *_, _done=done):
                progress((_done + 1 - 1 / (1 + 0.05 * iteration)) / len(groups))
            extra["callback"] = step
        colour = [i for i in index if perceptual and is_colour(channels[i])]
        for part, encoded in ((colour, True), ([i for i in index if i not in colour], False)):
            if part:
                out[..., part] = recover(pixels[..., part], mask, method, perceptual=encoded,
                                         **(extra if encoded and not denoised
                                            else {**interpolating, **lattice_choice, **extra}))
    if progress:
        progress(1.0)
    return out


def recover_sparse(sparse, method: str = "auto", *, progress=None, report=None, **options) -> np.ndarray:
    """:func:`recover_channels` of a sparse render or a sparse-render file (anything with ``pixels``,
    ``channels``, ``mask`` and ``undenoised``): samples that keep an undenoised copy were denoised; "auto" takes
    the method the render scored on their lattice (``lattice_method``) where it carries one. Where it
    also carries an albedo guide (``guide``, ``guide_channels``, and the samples' ``albedo``), each view
    layer's Combined colour is recovered guided by it (:func:`solvers.methods.guides.guide_combined`)."""
    denoised = sparse.undenoised is not None
    chosen = getattr(sparse, "lattice_method", None)
    if method == "auto" and denoised and chosen in METHODS:
        method = chosen  # scored on the held-out lattice when the render decided against a guide
        if report:
            report(f"auto: {chosen} for the denoised lattice (it predicted the held-out lattice best)")
    guide = getattr(sparse, "guide", None)
    if guide is None or getattr(sparse, "albedo", None) is None:
        return recover_channels(sparse.pixels, sparse.channels, sparse.mask, method, denoised=denoised,
                                progress=progress, report=report, **options)
    from .methods.guides import guide_combined, guided_layers

    layers = {group.partition(".")[0]: guide[..., index] for group, index in pass_groups(sparse.guide_channels).items()}
    # the guided colour is recovered once, guided; the other channels (alpha included) as always
    guided = {i for colour in guided_layers(sparse.channels, sparse.albedo_channels, layers).values() for i in colour}
    rest = [i for i in range(len(sparse.channels)) if i not in guided]
    recovered = np.zeros(sparse.pixels.shape, dtype=np.float32)
    if rest:
        recovered[..., rest] = recover_channels(sparse.pixels[..., rest], [sparse.channels[i] for i in rest],
                                                sparse.mask, method, denoised=denoised, progress=progress,
                                                report=report, **options)
    # the shading of denoised samples interpolates, as their colour does (the spline for "auto")
    shading_method = "ss" if method == "auto" else method
    accepted = method_options(shading_method)
    shading_options = {key: value for key, value in options.items() if key in accepted}
    if accepted.get("lam") == "auto":
        shading_options.setdefault("lam", noise.LAMBDA_CANDIDATES[0])
    done = guide_combined(recovered, sparse.pixels, sparse.channels, sparse.mask, sparse.albedo,
                          sparse.albedo_channels, layers, shading_method, **shading_options)
    if report:
        report(f"guided by the albedo: {', '.join(done) or 'no view layer had an albedo'}")
    return recovered


def combined_rgb(pixels: np.ndarray, channels, layer: str | None = None) -> np.ndarray:
    """The ``(H, W, 3)`` colour of the Combined pass of ``layer`` (default: the first layer)."""
    return pixels[..., combined_channels(channels, layer)[:3]]


def combined_channels(channels, layer: str | None = None) -> list[int]:
    """Indices of the Combined RGBA (or RGB) channels of ``layer`` (default: the first layer)."""
    for group, index in pass_groups(channels).items():
        view_layer, _, name = group.rpartition(".")
        if name == "Combined" and (layer is None or view_layer == layer):
            return index
    raise KeyError("the image has no Combined pass (channels named like ViewLayer.Combined.R)")
