"""The public recovery entry points: :func:`recover` and :func:`upscale`.

They validate the input, move channels to the front (every method works on
``(C, H, W)`` stacks), ignore whatever the unrendered pixels hold (NaN
included), and dispatch to the method's module.
"""

from __future__ import annotations

import inspect
import warnings

import numpy as np

from .methods.auto import auto_recover
from .methods.cs_gradient import cs_gradient_recover
from .methods.cs_wavelet import cs_wavelet_recover
from .methods.hybrid import hybrid_recover
from .masks import grid_mask
from .perceptual import decode, encode
from .methods.ss import ss_recover
from .methods.triharmonic import triharmonic_recover
from .methods.tv import tv_recover

METHODS = {
    "ss": ss_recover,
    "auto": auto_recover,
    "triharmonic": triharmonic_recover,
    "hybrid": hybrid_recover,
    "tv": tv_recover,
    "cs-wavelet": cs_wavelet_recover,
    "cs-gradient": cs_gradient_recover,
}


def method_options(method: str) -> dict:
    """The keyword options of ``method`` and their defaults."""
    function = _method(method)
    return {
        name: p.default
        for name, p in inspect.signature(function).parameters.items()
        if p.kind is p.KEYWORD_ONLY and name not in ("callback", "x0", "report")
    }


def _method(method: str):
    try:
        return METHODS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}") from None


def recover(values, mask, method: str = "auto", *, channel_axis: int | None = -1, perceptual: bool = True,
            **options) -> np.ndarray:
    """Recover the missing pixels of an image from the rendered ones.

    Parameters
    ----------
    values : (H, W) or array with one channel axis
        The image; only the pixels where ``mask`` is nonzero are read.
        Whatever the others hold (zeros, garbage, NaN) has no effect.
    mask : (H, W) array
        Nonzero where the pixel was rendered.
    method : {"auto", "ss", "triharmonic", "hybrid", "tv", "cs-wavelet", "cs-gradient"}, optional
        The recovery method (see each module for the model it solves; "auto"
        chooses among SS, hybrid and TV by cross-validation on the samples).
    channel_axis : int or None, optional
        Axis of ``values`` holding the channels (RGB, RGBA, any number of
        passes); None for a single-channel ``(H, W)`` image. Ignored for 2-D
        ``values``.
    perceptual : bool, optional
        The values are scene-linear colour: recover them in the display-like
        domain of :mod:`solvers.perceptual` and decode the result (default).
        False for data (depth, normals, vectors) and for values already
        display-encoded. Method tolerances (``eps``) are then in that domain.
    **options
        Keyword options of the method (``method_options(method)`` lists them).

    Returns
    -------
    ndarray
        The recovered image, same shape as ``values``; float32, or float64 for
        float64 input. Rendered pixels keep their values within the method's
        tolerance (exactly for TV/CS with ``eps=0``).
    """
    function = _method(method)
    allowed = method_options(method)
    accepted = set(inspect.signature(function).parameters) - {"values", "mask"}
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise ValueError(f"method {method!r} has no option {', '.join(map(repr, unknown))}; "
                         f"its options: {', '.join(allowed)}")
    values = np.asarray(values)
    if not np.issubdtype(values.dtype, np.number):
        raise TypeError(f"values must be numeric, got {values.dtype}")
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D (H, W), got shape {mask.shape}")
    mask = mask.astype(bool)

    if values.ndim == 2:
        stack = values[None]
        restore = lambda out: out[0]  # noqa: E731
    elif values.ndim == 3 and channel_axis is not None:
        axis = channel_axis % 3
        stack = np.moveaxis(values, axis, 0)
        restore = lambda out: np.moveaxis(out, 0, axis)  # noqa: E731
    else:
        raise ValueError(f"values must be (H, W) or have one channel axis, got shape {values.shape} "
                         f"with channel_axis={channel_axis}")
    if stack.shape[1:] != mask.shape:
        raise ValueError(f"image is {stack.shape[2]} x {stack.shape[1]} but the mask is "
                         f"{mask.shape[1]} x {mask.shape[0]}")

    # the rendered pixels, each channel's contiguous: the checks below then take 1 ms at 1080p RGB, where
    # on the whole frame's strided (H, W, C) view they took 90 ms
    rendered = np.ascontiguousarray(stack[:, mask])
    finite = np.isfinite(rendered).all(axis=0)
    if not finite.all():
        warnings.warn(f"{finite.size - int(np.count_nonzero(finite))} rendered pixels hold NaN or Inf; "
                      "treating them as not rendered", RuntimeWarning, stacklevel=2)
        mask[mask] = finite  # ``mask`` is this function's own copy
        rendered = rendered[:, finite]
    if not mask.any():
        raise ValueError("the mask is empty: no rendered pixel to recover from")

    out_dtype = np.float64 if values.dtype == np.float64 else np.float32
    if np.array_equal(rendered.min(axis=1), rendered.max(axis=1)):
        # every channel constant where rendered (the alpha of an opaque film): every model keeps constants
        constant = np.broadcast_to(rendered[:, :1, None].astype(out_dtype), stack.shape)
        return np.ascontiguousarray(restore(constant))
    samples = rendered.astype(np.float32)  # finite: the mask holds no NaN or Inf
    if perceptual:
        samples = encode(samples)  # only the rendered pixels: the others are ignored
    # channels first in memory too (``stack`` is a view of an (H, W, C) image): the solvers' threaded passes
    # go over each channel's contiguous rows
    clean = np.zeros(stack.shape, dtype=np.float32)
    clean[:, mask] = samples
    recovered = np.asarray(function(clean, mask, **options), dtype=np.float32)
    if perceptual:
        recovered = decode(recovered)
    return np.ascontiguousarray(restore(recovered.astype(out_dtype, copy=False)))


def place_on_lattice(image, factor: int, *, channel_axis: int | None = -1):
    """Put a low-resolution frame on the lattice of one ``factor`` times larger.

    Returns ``(values, mask)`` at the high resolution, the layout of
    :func:`solvers.masks.grid_mask`.
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"upscale factor must be a positive integer, got {factor}")
    image = np.asarray(image)
    if image.ndim == 2:
        stack = image[None]
        axis = None
    elif image.ndim == 3 and channel_axis is not None:
        axis = channel_axis % 3
        stack = np.moveaxis(image, axis, 0)
    else:
        raise ValueError(f"image must be (H, W) or have one channel axis, got shape {image.shape}")
    channels, h, w = stack.shape
    high = np.zeros((channels, h * factor, w * factor), dtype=np.float32)
    mask = grid_mask((h * factor, w * factor), factor)
    high[:, mask] = stack.reshape(channels, -1)
    values = high[0] if axis is None else np.moveaxis(high, 0, axis)
    return values, mask


def upscale(image, factor: int, method: str = "auto", *, channel_axis: int | None = -1, **options) -> np.ndarray:
    """Upscale a full low-resolution frame by an integer ``factor`` (Sec. 4.5).

    The low-resolution pixels are placed on the lattice of the high-resolution
    grid (:func:`solvers.masks.grid_mask`, so ``factor = 2`` leaves 75% of the
    pixels missing) and the rest are recovered with ``method``.
    """
    values, mask = place_on_lattice(image, factor, channel_axis=channel_axis)
    return recover(values, mask, method, channel_axis=channel_axis, **options)
