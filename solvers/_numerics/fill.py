"""Cheap fills of the missing pixels: starting points for the iterative solvers
and the "nearest neighbour" baseline.

- :func:`push_pull_fill` -- the pull-push pyramid of Gortler et al. (1996):
  averages of the rendered pixels in ever larger blocks fill the holes, every
  hole from the finest level that has a sample near it. O(N), and smooth enough
  that CG on the spline system starts with the low frequencies already right.
- :func:`nearest_fill` -- each missing pixel takes the value of the nearest
  rendered one (Euclidean distance transform).
"""

from __future__ import annotations

import numpy as np

from .linops import _take


def _downsample_sum(a: np.ndarray) -> np.ndarray:
    """2 x 2 block sums over the last two axes (odd sizes padded with zeros)."""
    h, w = a.shape[-2:]
    ph, pw = h % 2, w % 2
    if ph or pw:
        pad = [(0, 0)] * (a.ndim - 2) + [(0, ph), (0, pw)]
        a = np.pad(a, pad)
    return a[..., 0::2, 0::2] + a[..., 1::2, 0::2] + a[..., 0::2, 1::2] + a[..., 1::2, 1::2]


def _double(a: np.ndarray, n: int, axis: int) -> np.ndarray:
    """Each value of ``a`` twice along ``axis``, cut to ``n``, then ``filters.blur_121`` there, from ``a`` itself.

    The blur of a repeated value ``q_i = a_i / 4`` is ``(2 q_i + q_{i-1}) + q_i``
    at the even places and ``(2 q_i + q_i) + q_{i+1}`` at the odd ones (the
    end values repeated past the ends), summed in ``blur_121``'s order:
    the same bits, without making the repeated array.
    """
    if n == 1:
        return _take(a, axis, 0, 1).copy()
    m = a.shape[axis]
    evens, odds = (n + 1) // 2, n // 2
    shape = list(a.shape)
    shape[axis] = n
    out = np.empty(shape, dtype=a.dtype)
    index = [slice(None)] * a.ndim
    index[axis] = slice(0, None, 2)
    even = out[tuple(index)]
    index[axis] = slice(1, None, 2)
    odd = out[tuple(index)]
    q = a * a.dtype.type(0.25)
    twice = q + q
    np.add(_take(twice, axis, 0, 1), _take(q, axis, 0, 1), out=_take(even, axis, 0, 1))
    np.add(_take(twice, axis, 1, evens), _take(q, axis, 0, evens - 1), out=_take(even, axis, 1, None))
    even += _take(q, axis, 0, evens)
    np.add(_take(twice, axis, 0, odds), _take(q, axis, 0, odds), out=odd)
    inner = min(odds, m - 1)
    _take(odd, axis, 0, inner)[...] += _take(q, axis, 1, inner + 1)
    if odds > inner:
        _take(odd, axis, inner, odds)[...] += _take(q, axis, m - 1, m)
    return out


def _upsample(a: np.ndarray, shape) -> np.ndarray:
    """Double the last two axes (bilinear-like: repeat, then a [1, 2, 1] / 4 blur)."""
    return _double(_double(a, shape[1], -1), shape[0], -2)


def push_pull_fill(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Fill ``values`` (``(C, H, W)``) outside ``mask`` (``(H, W)``) by pull-push.

    Rendered pixels keep their values exactly.
    """
    weight = mask.astype(values.dtype)
    level_values = [values * weight]
    level_weights = [weight]
    while min(level_weights[-1].shape) > 1 and not np.all(level_weights[-1] > 0):
        level_values.append(_downsample_sum(level_values[-1]))
        level_weights.append(_downsample_sum(level_weights[-1]))
    v, wgt = level_values[-1], level_weights[-1]
    coarse = np.where(wgt > 0, v / np.maximum(wgt, 1e-12), v.sum(axis=(-2, -1), keepdims=True) / max(wgt.sum(), 1e-12))
    for v, wgt in zip(reversed(level_values[1:-1]), reversed(level_weights[1:-1])):
        up = _upsample(coarse, wgt.shape)
        confidence = np.minimum(wgt, 1.0)
        coarse = np.where(wgt > 0, v / np.maximum(wgt, 1e-12), 0) * confidence + (1 - confidence) * up
    if len(level_values) > 1:
        # the finest level's weights are the mask itself: the blend above is the rendered value or ``up``
        coarse = _upsample(coarse, mask.shape)
    return np.where(mask, values, coarse).astype(values.dtype, copy=False)


def nearest_fill(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each missing pixel copies its nearest rendered pixel (``(C, H, W)`` stack)."""
    from scipy import ndimage  # here: solvers._numerics.filters says why

    _, (iy, ix) = ndimage.distance_transform_edt(~mask, return_indices=True)
    return values[..., iy, ix]
