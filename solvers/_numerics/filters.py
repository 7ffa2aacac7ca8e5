"""Small neighbourhood filters on numpy arrays, for the default recovery's path.

Importing ``scipy.ndimage`` pulls in ``scipy.special`` and ``numpy.f2py``
(through its array-API layer), which costs more than some of the solves it
would serve, and every ``cvr recover`` process would pay it again. These are the few
filters recovery needs, each a handful of shifted-slice passes; the tests check
them against ``scipy.ndimage``, and that ``auto``'s path does not import it.
What needs more of it (the CS-Gradient dilation, Poisson masks, the nearest
fill, scikit-image's SSIM) imports it where it is used.
"""

from __future__ import annotations

import numpy as np

from .linops import _take as _shifted


def sliding_maximum(a: np.ndarray, radius: int, axis: int = -1) -> np.ndarray:
    """The largest value within ``radius`` along ``axis`` of each entry (the array's own values only).

    ``scipy.ndimage.maximum_filter1d(a, 2 radius + 1, axis, mode="constant", cval=-inf)``.
    """
    out = a.copy()
    n = a.shape[axis]
    for shift in range(1, min(radius, n - 1) + 1):
        later = _shifted(out, axis, shift, None)
        np.maximum(later, _shifted(a, axis, 0, n - shift), out=later)
        earlier = _shifted(out, axis, 0, n - shift)
        np.maximum(earlier, _shifted(a, axis, shift, None), out=earlier)
    return out


def square_maximum(a: np.ndarray, radius: int) -> np.ndarray:
    """The largest value of each pixel's ``(2 radius + 1)^2`` square over the last two axes, clipped at the border.

    ``scipy.ndimage.maximum_filter`` of that size on an ``(H, W)`` image (any of
    its modes but "constant": they all repeat values the square already holds).
    """
    return sliding_maximum(sliding_maximum(a, radius, -1), radius, -2)


def blur_121(a: np.ndarray, axis: int) -> np.ndarray:
    """The filter [1, 2, 1] / 4 along ``axis``, the end values repeated past the ends.

    ``scipy.ndimage.correlate1d(a, [0.25, 0.5, 0.25], axis, mode="nearest")``.
    """
    n = a.shape[axis]
    if n == 1:
        return a.copy()
    quarter = a * a.dtype.type(0.25)
    out = quarter + quarter
    later = _shifted(out, axis, 1, None)
    later += _shifted(quarter, axis, 0, n - 1)
    earlier = _shifted(out, axis, 0, n - 1)
    earlier += _shifted(quarter, axis, 1, None)
    # past each end the end value again
    _shifted(out, axis, 0, 1)[...] += _shifted(quarter, axis, 0, 1)
    _shifted(out, axis, n - 1, n)[...] += _shifted(quarter, axis, n - 1, n)
    return out
