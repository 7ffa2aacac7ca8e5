"""Total variation by iteratively reweighted least squares: a fast TV-like fill.

The TV model of :mod:`solvers.methods.tv`,

    min_x  sum_e |x_i - x_j|      subject to  x = y at the rendered pixels,

(``e = (i, j)`` the horizontal and vertical pixel pairs, ``|.|`` the colour-coupled
magnitude) is approached by a few rounds of its quadratic majoriser

    min_x  sum_e w_e |x_i - x_j|^2,   w_e = 1 / sqrt(|x^k_i - x^k_j|^2 + delta^2),

a weighted harmonic interpolation of the rendered pixels: an edge the previous
iterate ``x^k`` crosses gets a small weight, so the fill does not smooth across
it. ``delta`` (in the units of the values) rounds the corner of ``|.|`` at 0.

Solver: each round is a symmetric positive definite system in the unrendered
pixels only (the rendered ones are its boundary values), solved by conjugate
gradients (:mod:`solvers._numerics.cg`) with the exact Jacobi preconditioner, all channels at once with their
own steps, float32. Stopping rule: a round's CG stops when the residual fell by
``tol`` or after ``maxiter`` steps; ``rounds`` rounds are run, started from
``x0`` (default a pull-push fill). Where the holes are single pixels (most
pixels rendered) the Jacobi step is the exact solution and a round costs one step.
"""

from __future__ import annotations

import numpy as np

from . import linops
from .cg import conjugate_gradients
from .fill import push_pull_fill


def edge_weights(x: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(w_horizontal (H, W-1), w_vertical (H-1, W))`` of a ``(C, H, W)`` stack (colour-coupled)."""
    gx = x[:, :, 1:] - x[:, :, :-1]
    gy = x[:, 1:, :] - x[:, :-1, :]
    d2 = np.float32(delta * delta)
    return (1.0 / np.sqrt(np.einsum("chw,chw->hw", gx, gx) + d2)).astype(np.float32), \
        (1.0 / np.sqrt(np.einsum("chw,chw->hw", gy, gy) + d2)).astype(np.float32)


def weighted_laplacian(x: np.ndarray, wx: np.ndarray, wy: np.ndarray) -> np.ndarray:
    """The gradient of ``sum_e w_e |x_i - x_j|^2 / 2``: a weighted graph Laplacian applied to ``x``."""
    out = np.zeros_like(x)
    dx = (x[:, :, 1:] - x[:, :, :-1]) * wx
    dy = (x[:, 1:, :] - x[:, :-1, :]) * wy
    out[:, :, :-1] -= dx
    out[:, :, 1:] += dx
    out[:, :-1, :] -= dy
    out[:, 1:, :] += dy
    return out


def _solve_round(x, mask, wx, wy, tol, maxiter):
    free = (~mask).astype(np.float32)
    diagonal = np.zeros(mask.shape, np.float32)
    diagonal[:, :-1] += wx
    diagonal[:, 1:] += wx
    diagonal[:-1, :] += wy
    diagonal[1:, :] += wy
    inverse = free / np.maximum(diagonal, np.float32(1e-20))

    r = -free * weighted_laplacian(x, wx, wy)
    return conjugate_gradients(lambda p: free * weighted_laplacian(p, wx, wy), x, r,
                               reference=np.sqrt(linops.channel_dot(r, r)) + 1e-30, tol=tol, maxiter=maxiter,
                               inverse_diagonal=inverse)


def irls_tv_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    delta: float = 1e-2,
    rounds: int = 3,
    tol: float = 1e-4,
    maxiter: int = 200,
    x0: np.ndarray | None = None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True (rendered pixels kept exactly).

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values; entries outside ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    delta : float, optional
        Smoothing of the TV norm at zero, in the units of the values.
    rounds : int, optional
        Reweighting rounds.
    tol, maxiter : optional
        Each round's CG stops at relative residual ``tol`` or after ``maxiter`` steps.
    x0 : (C, H, W) array, optional
        Starting image (its edges give the first weights); default a pull-push fill.
    callback : callable, optional
        ``callback(round, x)`` after each round; returning True stops.
    """
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    start = push_pull_fill(data, mask) if x0 is None else np.asarray(x0, dtype=np.float32)
    x = np.where(mask, data, start).astype(np.float32)
    for number in range(1, rounds + 1):
        wx, wy = edge_weights(x, delta)
        x, _ = _solve_round(x, mask, wx, wy, tol, maxiter)
        if callback is not None and callback(number, x):
            break
    return x
