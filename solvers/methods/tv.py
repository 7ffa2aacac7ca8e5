"""TV: total-variation recovery (Sec. 3.2).

Solves

    min_x ||x||_TV   subject to   ||S x - y||_2 <= eps                   (eq. 11)

with the anisotropic norm of the paper (eq. 10),
``||x||_TV = sum |x[i, j+1] - x[i, j]| + |x[i+1, j] - x[i, j]|`` summed over
channels, or the isotropic, colour-coupled one,
``sum_ij sqrt(sum_c (dx x_c)^2 + (dy x_c)^2)`` (vectorial TV: edges are shared
by the channels, so colour edges do not split).

Default: ``norm="isotropic"``. The anisotropic norm favours axis-aligned
edges and leaves blocky diagonals in large holes; the isotropic one does not,
which matters most where most pixels are missing.

Solver: the primal-dual hybrid gradient method (:mod:`solvers._numerics.pdhg`),
its step sizes in the ratio of how far the primal and dual iterates move (its
``"moved"`` rule), run until the TV norm stops falling (relative decrease below
``tol`` over 25 steps: that rule, not an iteration budget, ends it; ``maxiter``
is a safety net). With the rendered pixels kept exactly (``eps = 0``, the
default) the steps are taken block by block of rows
(:mod:`solvers._numerics.tv_steps`); with ``eps > 0`` by the general
:func:`solvers._numerics.pdhg.pdhg`. How many steps a frame takes depends on
its content.

Start: a pull-push fill of the rendered pixels
(:func:`solvers._numerics.fill.push_pull_fill`, feasible already), and from that
fill the dual and the first ``tau / sigma`` (:func:`dual_start`). The fill is
near the solution; the dual, of magnitude 1 wherever the solution varies, is
what takes most of the steps, so it starts at a subgradient of the TV norm of
the fill, not at zero, and the first step-size ratio follows the fill's
gradients (and with them the values' scale and the frame's size). Both shorten
the run; the stopping rule is the same. Step counts and image quality:
``benchmarks/recovery.py`` (docs/benchmarks/recovery.md).

References
----------
.. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
   Graphics Forum 34(3) (EuroVis 2015), Sec. 3.2.
.. [2] A. Chambolle and T. Pock, "A first-order primal-dual algorithm for
   convex problems with applications to imaging", J. Math. Imaging Vis. 40,
   2011.
.. [3] X. Bresson and T. F. Chan, "Fast dual minimization of the vectorial
   total variation norm and applications to color image processing", Inverse
   Problems and Imaging 2(4), 2008 (the colour-coupled norm).
"""

from __future__ import annotations

import numpy as np

from .._numerics import data_constraint, linops
from .._numerics.fill import push_pull_fill
from .._numerics.pdhg import START_RATIO, pdhg
from .._numerics.tv_steps import tv_pdhg

NORMS = ("isotropic", "anisotropic")


def pixel_magnitude(g: np.ndarray) -> np.ndarray:
    """``|g|`` at every pixel of ``(2, C, H, W)`` differences (or duals): over both directions and all channels."""
    return np.sqrt(np.einsum("kchw,kchw->hw", g, g))


def project_dual_ball(p: np.ndarray, norm: str, radius: float = 1.0, *, out: np.ndarray | None = None) -> np.ndarray:
    """Project dual variables ``(K, C, H, W)`` onto the ball of the dual norm; ``out`` may be ``p``."""
    if norm == "anisotropic":
        return np.clip(p, -radius, radius, out=out)
    magnitude = pixel_magnitude(p)
    if radius != 1:
        magnitude *= 1.0 / radius
    np.maximum(magnitude, 1.0, out=magnitude)
    np.reciprocal(magnitude, out=magnitude)  # one division a pixel, then a product per component and channel
    return np.multiply(p, magnitude, out=out)


#: gradients below this (in the values' units) count as flat: their pixels start with a dual below magnitude 1
FLAT = 1e-6


def dual_start(x: np.ndarray, norm: str = "isotropic") -> tuple[np.ndarray, float, float]:
    """Where PDHG starts from the start image ``x`` (``(C, H, W)``): its dual, ``tau / sigma``, and ``||x||_TV``.

    The dual is a subgradient of the TV norm at ``x``: ``grad x / |grad x|``
    at every pixel (the sign of each difference for the anisotropic norm; 0
    where ``x`` is flat), which is what the dual is at the solution,
    ``y* = grad x* / |grad x*|``, wherever the image varies. The ratio is the
    median of ``|grad x|`` over the pixels that vary (of each difference's
    magnitude, for the anisotropic norm, whose dual ball is one per
    difference): how far a typical pixel may still move against a dual of
    magnitude 1. It follows the values' scale (display-like or HDR) and the
    frame's size (the same picture at twice the size has half the gradient a
    pixel), which the fixed ``START_RATIO`` does not; the median, not the
    mean, because on hard edges a few pixels hold most of the sum of
    ``|grad x|`` and would push the ratio far above a typical pixel's. A flat ``x``
    keeps ``START_RATIO``. The TV norm is the sum of the same magnitudes
    (the stopping rule's first value).
    """
    g = linops.grad(np.asarray(x, dtype=np.float32))
    # the dual's own pieces: a pixel's whole gradient (isotropic), each difference alone (anisotropic)
    magnitude = pixel_magnitude(g) if norm == "isotropic" else np.abs(g)
    start_norm = float(magnitude.sum(dtype=np.float64))
    varying = magnitude[magnitude > FLAT]
    ratio = float(np.median(varying)) if varying.size else START_RATIO
    g *= np.float32(1 / FLAT)
    return project_dual_ball(g, norm, out=g), ratio, start_norm


def gradient_norm(g: np.ndarray, norm: str = "isotropic") -> float:
    """The TV norm of an image given its gradient ``g`` (``(2, C, H, W)``)."""
    if norm == "anisotropic":
        return float(np.abs(g).sum(dtype=np.float64))
    return float(pixel_magnitude(g).sum(dtype=np.float64))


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

    Returns
    -------
    (C, H, W) float32 array
        The recovered stack. With ``eps = 0`` every rendered pixel keeps its
        value exactly; otherwise each channel's rendered values lie within RMS
        ``eps`` of the data.

    Notes
    -----
    Solves ``min_x ||x||_TV  s.t.  ||S x - y||_2 <= eps sqrt(M)`` per channel
    (eq. 11 of [1]_, ``M`` the rendered pixel count) by PDHG [2]_ from a
    pull-push fill; see the module docstring for the norms, the step-size
    rule and the start. Call it through :func:`solvers.recover` (``"tv"``),
    which handles channel layout and the perceptual domain.

    References
    ----------
    .. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
       Graphics Forum 34(3), 2015.
    .. [2] A. Chambolle and T. Pock, "A first-order primal-dual algorithm for
       convex problems with applications to imaging", J. Math. Imaging Vis.
       40, 2011.

    Examples
    --------
    >>> import numpy as np
    >>> from cvr.solvers import masks, synthetic
    >>> image = np.moveaxis(synthetic.isosurface_image((48, 64)), -1, 0)
    >>> mask = masks.lps_mask((48, 64), 0.3)
    >>> x = tv_recover(np.where(mask, image, 0), mask)
    >>> x.shape, bool(np.array_equal(x[:, mask], image[:, mask]))
    ((3, 48, 64), True)
    """
    if norm not in NORMS:
        raise ValueError(f"unknown TV norm {norm!r}; choose one of {', '.join(NORMS)}")
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    project_data = data_constraint.projector(data, mask, eps)
    if x0 is None:
        x = push_pull_fill(data, mask)  # feasible already: the rendered pixels keep their values
    else:
        x = project_data(np.asarray(x0, dtype=np.float32), None)  # a new array: x0 stays the caller's
    y, ratio, start_norm = dual_start(x, norm)
    if eps <= 0:
        x, _ = tv_pdhg(x, mask, project_dual=lambda v, out: project_dual_ball(v, norm, out=out),
                       gradient_norm=lambda g: gradient_norm(g, norm), y0=y, ratio=ratio, start_norm=start_norm,
                       tol=tol, maxiter=maxiter, callback=callback)
        return x
    x, _, _ = pdhg(
        x, y,
        K=linops.grad,
        KT=linops.grad_adjoint,
        prox_g=lambda v, tau: project_data(v, v),
        prox_fstar=lambda v, sigma, rows: project_dual_ball(v, norm, out=v),
        norm_K2=8.0,
        objective=lambda v: tv_norm(v, norm),
        ratio=ratio,
        tol=tol,
        maxiter=maxiter,
        callback=callback,
    )
    return x
