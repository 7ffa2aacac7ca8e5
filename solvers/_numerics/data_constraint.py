"""The data-fidelity set ``C = {x : ||S x - y||_2 <= eps}`` used by TV and CS-Wavelet.

``eps`` is given per rendered value, as the RMS deviation allowed (about the
Monte-Carlo noise of one pixel); the ball radius of channel ``c`` is
``eps * sqrt(M)``. With ``eps = 0`` the rendered pixels are kept exactly.
"""

from __future__ import annotations

import numpy as np

from .parallel import for_row_slabs


def projector(data: np.ndarray, mask: np.ndarray, eps: float):
    """``project(x, out=None)``: the Euclidean projection of a ``(C, H, W)`` stack onto ``C``, channel by
    channel, into ``out`` (which may be ``x``), set up once for one ``data``/``mask``/``eps``.

    ``data`` is zero outside ``mask``. With ``eps = 0`` it is ``x (1 - m) + data``
    (``m``: the mask), row slabs in threads: the step solvers take every iteration.
    """
    if eps <= 0:
        free = (~np.asarray(mask, dtype=bool)).astype(data.dtype)

        def project_exact(x, out=None):
            out = np.empty_like(x) if out is None else out

            def rows(lo, hi):
                np.multiply(x[..., lo:hi, :], free[lo:hi], out=out[..., lo:hi, :])
                out[..., lo:hi, :] += data[..., lo:hi, :]

            for_row_slabs(rows, x.shape[-2])
            return out

        return project_exact
    radius = eps * np.sqrt(max(int(np.count_nonzero(mask)), 1))

    def project_ball(x, out=None):
        residual = np.where(mask, x - data, 0)
        norms = np.sqrt(np.einsum("chw,chw->c", residual, residual, dtype=np.float64)).reshape(-1, 1, 1)
        shrink = np.minimum(1.0, radius / np.maximum(norms, 1e-30)).astype(x.dtype)
        if out is None:
            out = x.copy()
        elif out is not x:
            np.copyto(out, x)
        np.copyto(out, data + shrink * residual, where=mask)
        return out

    return project_ball
