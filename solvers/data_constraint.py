"""The data-fidelity set ``C = {x : ||S x - y||_2 <= eps}`` shared by TV and TGV.

``eps`` is given per rendered value, as the RMS deviation allowed (about the
Monte-Carlo noise of one pixel); the ball radius of channel ``c`` is
``eps * sqrt(M)``. With ``eps = 0`` the rendered pixels are kept exactly.
"""

from __future__ import annotations

import numpy as np


def project(x: np.ndarray, data: np.ndarray, mask: np.ndarray, eps: float) -> np.ndarray:
    """Euclidean projection of a ``(C, H, W)`` stack onto ``C``, channel by channel."""
    if eps <= 0:
        return np.where(mask, data, x)
    residual = np.where(mask, x - data, 0)
    radius = eps * np.sqrt(max(int(mask.sum()), 1))
    norms = np.sqrt(np.einsum("chw,chw->c", residual, residual, dtype=np.float64)).reshape(-1, 1, 1)
    shrink = np.minimum(1.0, radius / np.maximum(norms, 1e-30)).astype(x.dtype)
    return np.where(mask, data + shrink * residual, x)
