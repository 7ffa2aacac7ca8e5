"""TV: total-variation recovery (Sec. 3.2).

Solves

    min_x ||x||_TV   subject to   ||S x - y||_2 <= eps                   (eq. 11)

with the anisotropic norm of the paper (eq. 10),
``||x||_TV = sum |x[i, j+1] - x[i, j]| + |x[i+1, j] - x[i, j]|`` summed over
channels, or the isotropic, colour-coupled one,
``sum_ij sqrt(sum_c (dx x_c)^2 + (dy x_c)^2)`` (vectorial TV: edges are shared
by the channels, so colour edges do not split).

Default: ``norm="isotropic"``. Measured at 256x256 with LPS masks it scored
52.9 vs 49.0 dB (smooth volume, 20% kept), 65.8 vs 66.0 dB (same, 50%) and
37.2 vs 36.4 dB (isosurface, 20%): clearly better where most pixels are missing,
on a par otherwise. The anisotropic norm favours axis-aligned edges and leaves
blocky diagonals in large holes.

Solver: the primal-dual hybrid gradient method (:mod:`solvers.pdhg`), its
step sizes in the ratio of how far the primal and dual iterates move (its
``"moved"`` rule), run until the TV norm stops falling (relative decrease below
``tol`` over 25 steps: that rule, not an iteration budget, ends it; ``maxiter``
is a safety net), started from a pull-push fill. With the rendered pixels kept
exactly (``eps = 0``, the default) its steps are taken block by block of rows
(:mod:`solvers.tv_steps`): at 1920x1080 RGB 0.031-0.037 s per step. The number of
steps is the content's: 75-525 on Cycles renders at 400x300 and 960x540, 325
on the 1080p Cycles volume (12.6 s; with Goldstein's adaptive steps 100-875
and 625 steps, 33.9 s). The dual is what takes the steps: started from the
final image with a zero dual, PDHG again took all 675 steps on the 480x270
room (25 with the final dual too). Starts tried there with the earlier rule: an
IRLS TV fill with its own dual (``grad x / (|grad x|^2 + delta^2)^(1/2)``)
saved 125-325 of the 675 steps and cost more time than it saved; solving at
half and quarter size first and starting from the result (image and dual)
added 125-175 steps.
"""

from __future__ import annotations

import numpy as np

from . import data_constraint, linops
from .fill import push_pull_fill
from .pdhg import pdhg
from .tv_steps import tv_pdhg

NORMS = ("isotropic", "anisotropic")


def project_dual_ball(p: np.ndarray, norm: str, radius: float = 1.0, *, out: np.ndarray | None = None) -> np.ndarray:
    """Project dual variables ``(K, C, H, W)`` onto the ball of the dual norm; ``out`` may be ``p``."""
    if norm == "anisotropic":
        return np.clip(p, -radius, radius, out=out)
    magnitude = np.sqrt(np.einsum("kchw,kchw->hw", p, p))
    if radius != 1:
        magnitude *= 1.0 / radius
    np.maximum(magnitude, 1.0, out=magnitude)
    np.reciprocal(magnitude, out=magnitude)  # one division a pixel, then a product per component and channel
    return np.multiply(p, magnitude, out=out)


def gradient_norm(g: np.ndarray, norm: str = "isotropic") -> float:
    """The TV norm of an image given its gradient ``g`` (``(2, C, H, W)``)."""
    if norm == "anisotropic":
        return float(np.abs(g).sum(dtype=np.float64))
    return float(np.sqrt(np.einsum("kchw,kchw->hw", g, g)).sum(dtype=np.float64))


def tv_norm(x: np.ndarray, norm: str = "isotropic") -> float:
    """``||x||_TV`` of a ``(C, H, W)`` stack."""
    return gradient_norm(linops.grad(np.asarray(x, dtype=np.float32)), norm)


def tv_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    norm: str = "isotropic",
    eps: float = 0.0,
    tol: float = 1e-4,
    maxiter: int = 5000,
    x0: np.ndarray | None = None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values; entries outside ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    norm : {"isotropic", "anisotropic"}, optional
        Which TV (see the module docstring).
    eps : float, optional
        Allowed RMS deviation from each rendered value (the noise level of the
        pixels); 0 keeps them exactly.
    tol : float, optional
        Relative decrease of the TV norm over 25 steps at which the solver stops.
    maxiter : int, optional
        Safety limit on the number of iterations.
    x0 : (C, H, W) array, optional
        Starting image; default a pull-push fill.
    callback : callable, optional
        ``callback(iteration, x)`` after each step; returning True stops.
    """
    if norm not in NORMS:
        raise ValueError(f"unknown TV norm {norm!r}; choose one of {', '.join(NORMS)}")
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    project_data = data_constraint.projector(data, mask, eps)
    x = push_pull_fill(data, mask) if x0 is None else np.asarray(x0, dtype=np.float32).copy()
    x = project_data(x, x)
    if eps <= 0:
        x, _ = tv_pdhg(x, mask, project_dual=lambda v, out: project_dual_ball(v, norm, out=out),
                       gradient_norm=lambda g: gradient_norm(g, norm), tol=tol, maxiter=maxiter, callback=callback)
        return x
    x, _, _ = pdhg(
        x, np.zeros((2,) + x.shape, dtype=np.float32),
        K=linops.grad,
        KT=linops.grad_adjoint,
        prox_g=lambda v, tau: project_data(v, v),
        prox_fstar=lambda v, sigma, rows: project_dual_ball(v, norm, out=v),
        norm_K2=8.0,
        objective=lambda v: tv_norm(v, norm),
        tol=tol,
        maxiter=maxiter,
        callback=callback,
    )
    return x
