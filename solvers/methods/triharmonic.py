"""Triharmonic interpolation: the third-order thin-plate model on the pixel grid.

Find the image that passes through every rendered pixel and has the least
third-order energy,

    min_x ||grad (Laplace x)||^2   subject to   x(k_m) = y_m for every rendered pixel m,

whose Euler-Lagrange equation is ``Laplace^3 x = 0`` off the samples (the
polyharmonic spline of order 3; ``inpaint_biharmonic`` is order 2, SS's BL2
energy is order 2 too). ``grad`` is the forward difference ``D`` (none across
the border) and ``Laplace`` the 5-point Laplacian of the image continued
linearly past its border (``x[-1] = 2 x[0] - x[1]``: no second difference
across it), so constants and linear ramps have no energy anywhere (a
reflecting border would bend the solution towards a flat one near the
border). Rendered pixels are kept exactly.

Why a third order: the second-order models flatten between samples; a
third-order energy lets the interpolant carry curvature across a hole, so it
follows smooth shading (volumes, soft light) more closely when the samples
are noise-free. Exact interpolation also keeps the noise of every sample,
where SS's smoothing spline averages it, so
:func:`solvers.methods.auto.auto_recover` scores it only on samples GCV finds
(nearly) noise-free. Comparisons with SS and ``inpaint_biharmonic``:
``benchmarks/recovery.py`` (docs/benchmarks/recovery.md).

Solver: conjugate gradients (:mod:`solvers._numerics.cg`) on the unrendered pixels, the normal operator
``Laplace^T D^T D Laplace`` applied as three difference filters (never as a
matrix), every channel at once with its own step
sizes, in float32, started from SS's interpolating spline (lam 1e-2), which
already has the low frequencies right: what is left is local, between
samples, so a few tens of steps (``maxiter``) suffice. Stopping rule:
``||r_k|| <= tol * ||r_0||`` for every channel (``r`` the residual on the
unrendered pixels), or ``maxiter``.

References: J. Duchon, "Splines minimizing rotation-invariant semi-norms in
Sobolev spaces", in Constructive Theory of Functions of Several Variables,
Springer 1977 (polyharmonic splines); X. Liu and U. R. Alim, "Compressive
Volume Rendering", Computer Graphics Forum 34(3), 2015 (the setting).
"""

from __future__ import annotations

import numpy as np

from .._numerics import linops
from .._numerics.cg import conjugate_gradients
from .._numerics.parallel import map_row_slabs
from .ss import ss_recover

#: rows each side of a slab that the operator needs (its three difference filters reach 3)
_HALO = 4


def laplacian(x: np.ndarray) -> np.ndarray:
    """The 5-point Laplacian of a ``(..., H, W)`` stack, reflecting borders: ``-D^T D`` (``D``: forward differences)."""
    out = np.zeros_like(x)
    for axis in (-2, -1):
        difference = np.diff(x, axis=axis)
        out[_cut(x.ndim, axis, None, -1)] += difference
        out[_cut(x.ndim, axis, 1, None)] -= difference
    return out


def second_differences(x: np.ndarray) -> np.ndarray:
    """``Laplace x`` with the image continued linearly past its border (no second difference across it)."""
    out = np.zeros_like(x)
    for axis in (-2, -1):
        inner = out[_cut(x.ndim, axis, 1, -1)]
        inner += x[_cut(x.ndim, axis, None, -2)]
        inner += x[_cut(x.ndim, axis, 2, None)]
        inner -= 2 * x[_cut(x.ndim, axis, 1, -1)]
    return out


def second_differences_adjoint(z: np.ndarray) -> np.ndarray:
    """The adjoint of :func:`second_differences`."""
    out = np.zeros_like(z)
    for axis in (-2, -1):
        inner = z[_cut(z.ndim, axis, 1, -1)]
        out[_cut(z.ndim, axis, None, -2)] += inner
        out[_cut(z.ndim, axis, 2, None)] += inner
        out[_cut(z.ndim, axis, 1, -1)] -= 2 * inner
    return out


def _cut(ndim: int, axis: int, start, stop) -> tuple:
    index = [slice(None)] * ndim
    index[axis] = slice(start, stop)
    return tuple(index)


def energy_operator(x: np.ndarray, workers: int | None = None) -> np.ndarray:
    """``Laplace^T D^T D Laplace x``: the gradient of half the energy ``||D Laplace x||^2`` (symmetric, PSD)."""
    def local(part):
        return second_differences_adjoint(-laplacian(second_differences(part)))
    return map_row_slabs(local, (x,), halo=_HALO, workers=workers)


def triharmonic_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    tol: float = 1e-2,
    maxiter: int = 30,
    x0: np.ndarray | None = None,
    workers: int | None = None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values; entries outside ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    tol : float, optional
        Relative residual (to the start's) at which CG stops.
    maxiter : int, optional
        Largest number of CG steps.
    x0 : (C, H, W) array, optional
        Starting image; default SS's interpolating spline.
    workers : int, optional
        Threads for the operator.
    callback : callable, optional
        Called as ``callback(iteration, relative_residual)`` after each step;
        returning True stops the solver.

    Returns
    -------
    (C, H, W) float32 array
        The interpolant; every rendered pixel keeps its value exactly.

    Notes
    -----
    Solves ``min ||D Laplace x||^2`` subject to ``x = y`` on ``mask`` (the
    module docstring gives the discretisation). Call it through
    :func:`solvers.recover` (``"triharmonic"``), which handles channel layout
    and the perceptual domain.

    Examples
    --------
    >>> import numpy as np
    >>> from cvr.solvers import masks, synthetic
    >>> image = np.moveaxis(synthetic.volume_image((48, 64)), -1, 0)
    >>> mask = masks.lps_mask((48, 64), 0.25)
    >>> x = triharmonic_recover(np.where(mask, image, 0), mask)
    >>> bool(np.array_equal(x[:, mask], image[:, mask]))
    True
    """
    values = np.ascontiguousarray(values, dtype=np.float32)  # the CG's threaded passes cut each channel's rows
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    if x0 is None:
        x0 = ss_recover(data, mask, lam=1e-2, fireflies=False, workers=workers)
    x = np.where(mask, data, np.asarray(x0, dtype=np.float32))
    free = (~mask).astype(np.float32)

    r = -energy_operator(x, workers) * free
    conjugate_gradients(lambda p: energy_operator(p, workers) * free, x, r,
                        reference=np.sqrt(linops.channel_dot(r, r)) + 1e-30, tol=tol, maxiter=maxiter,
                        callback=callback, workers=workers)
    return x
