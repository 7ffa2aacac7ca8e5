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
from .memory import check_fits, check_recovery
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
    """The keyword options of ``method`` and their defaults.

    Parameters
    ----------
    method : str
        One of ``METHODS``; anything else raises ``ValueError``.

    Returns
    -------
    dict
        ``{option: default}`` of the options :func:`recover` accepts for
        ``method`` (the solver's callback, start image and report left out).

    Examples
    --------
    >>> from cvr import solvers
    >>> solvers.method_options("tv")["norm"]
    'isotropic'
    """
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
        The recovery method, one of ``METHODS`` (each module of
        :mod:`solvers.methods` states the model it solves):

        - ``"auto"`` (default): the candidate that best predicts held-out
          samples of this frame, recovered from its other samples; SS and
          the triharmonic first, then the hybrid, then TV, each kept only if
          clearly better (:mod:`solvers.methods.auto`).
        - ``"ss"``: the variational spline of Sec. 3.3, its weight chosen from
          the samples' noise by generalised cross-validation, fireflies
          down-weighted (:mod:`solvers.methods.ss`).
        - ``"triharmonic"``: the interpolant of least third-order energy
          ``||grad Laplace x||^2`` through every sample
          (:mod:`solvers.methods.triharmonic`).
        - ``"hybrid"``: the spline where it fits the samples, a total-variation
          fill where it cannot, near edges (:mod:`solvers.methods.hybrid`).
        - ``"tv"``: ``min ||x||_TV`` subject to the samples within ``eps``
          (Sec. 3.2), by primal-dual steps (:mod:`solvers.methods.tv`).
        - ``"cs-wavelet"``: Sen and Darabi's l1 recovery in a blurred wavelet
          basis (Sec. 3.1.2), a baseline of the paper; needs PyWavelets
          (:mod:`solvers.methods.cs_wavelet`).
        - ``"cs-gradient"``: l1 recovery of the gradient in the Fourier domain,
          then a Poisson solve (Sec. 3.1.3), a baseline of the paper; reads
          only pairs of adjacent rendered pixels
          (:mod:`solvers.methods.cs_gradient`).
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
        tolerance: exactly (up to the rounding of the perceptual round trip)
        for the triharmonic, TV and CS with ``eps=0``, and for ``auto`` on
        noise-free samples; SS and the hybrid approximate them. An image whose
        rendered pixels are constant in every channel comes back as that
        constant.

    Raises
    ------
    ValueError
        An unknown method or option, a mask that is not 2-D or not the
        image's size, or no rendered pixel. Rendered pixels holding NaN or
        Inf are treated as not rendered, with a ``RuntimeWarning``.
    TypeError
        ``values`` that are not numeric.

    Notes
    -----
    The model: ``y = S x``, ``x`` the full frame, ``S`` the sampling of the
    rendered pixels and ``y`` their values; each method estimates ``x`` from
    ``(S, y)`` [1]_. Colour is recovered in the domain of
    :mod:`solvers.perceptual` unless ``perceptual`` is False; every channel of
    ``values`` is recovered with the same method (:func:`solvers.recover_channels`
    treats the passes of a render each as they need).

    References
    ----------
    .. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
       Graphics Forum 34(3) (EuroVis 2015).

    Examples
    --------
    >>> import numpy as np
    >>> from cvr import solvers
    >>> image = solvers.synthetic.volume_image((48, 64))
    >>> mask = solvers.make_mask(image.shape[:2], 0.25)
    >>> recovered = solvers.recover(np.where(mask[..., None], image, np.nan), mask)
    >>> recovered.shape, bool(solvers.psnr(image, recovered) > 35)
    ((48, 64, 3), True)

    A single data channel, its rendered pixels kept exactly:

    >>> depth = image[..., 0]
    >>> filled = solvers.recover(depth, mask, "tv", perceptual=False)
    >>> bool(np.array_equal(filled[mask], depth[mask]))
    True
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
    check_recovery(mask.shape, stack.shape[0], method)

    # the rendered pixels, each channel's contiguous: the checks below then read M values a channel in
    # order, not the whole frame's strided (H, W, C) view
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

    Parameters
    ----------
    image : (h, w) or array with one channel axis
        The low-resolution frame.
    factor : int
        The upscaling factor, at least 1.
    channel_axis : int or None, optional
        As for :func:`recover`.

    Returns
    -------
    values : float32 array
        The frame at ``(factor h, factor w)``, channels where ``image`` has
        them; zero off the lattice.
    mask : (factor h, factor w) bool array
        The lattice, :func:`solvers.masks.grid_mask` of ``factor``: one pixel
        per ``factor x factor`` block.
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
    check_fits((h * factor, w * factor), 4 * channels + 1, f"a {factor}x upscale of {w}x{h}")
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

    Parameters
    ----------
    image : (h, w) or array with one channel axis
        The full low-resolution frame (scene-linear colour unless
        ``perceptual=False`` is passed on).
    factor : int
        The upscaling factor, at least 1.
    method : str, optional
        One of ``METHODS`` (see :func:`recover`).
    channel_axis : int or None, optional
        As for :func:`recover`.
    **options
        Passed to :func:`recover` (``perceptual`` and the method's options).

    Returns
    -------
    ndarray
        The frame at ``factor`` times the size, the layout and dtype of
        :func:`recover`'s result.

    Examples
    --------
    >>> from cvr import solvers
    >>> low = solvers.synthetic.volume_image((24, 32))
    >>> solvers.upscale(low, 2).shape
    (48, 64, 3)
    """
    image = np.asarray(image)
    if image.ndim == 3 and channel_axis is not None and int(factor) >= 1:  # before the lattice is allocated
        axis = channel_axis % 3
        h, w = (n for i, n in enumerate(image.shape) if i != axis)
        check_recovery((h * int(factor), w * int(factor)), image.shape[axis], method)
    elif image.ndim == 2 and int(factor) >= 1:
        check_recovery((image.shape[0] * int(factor), image.shape[1] * int(factor)), 1, method)
    values, mask = place_on_lattice(image, factor, channel_axis=channel_axis)
    return recover(values, mask, method, channel_axis=channel_axis, **options)
