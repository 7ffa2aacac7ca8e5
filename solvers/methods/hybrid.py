"""Hybrid: the spline where the samples are smooth, a TV fill where they are not.

SS (:mod:`solvers.methods.ss`) is the best model of smooth images (volumes) and TV the
best of piecewise-smooth ones (silhouettes, shadows, path-traced light), each
clearly on the other's ground (docs/benchmarks/recovery.md). Where a spline cannot
follow the samples, it says so itself: its fit residual ``|x_SS - y|`` at the
rendered pixels is tiny on smooth content and large next to edges. So

    x = (1 - a) x_SS + a x_TV,    a = min(1, max_{N(p)} |x_SS - y| / s),

with ``N(p)`` the ``(2 radius + 1)^2`` neighbourhood of the pixel, ``s`` the
``residual_scale`` (in the units of the values: display-like ones by default)
and ``x_TV`` the IRLS total-variation fill of :mod:`solvers._numerics.irls_tv` started
from ``x_SS``. Smooth regions keep the spline (``a = 0``), edges get the TV fill
with the rendered pixels exact (``a = 1``), with a soft transition between.

Stopping rules: those of the two solvers (SS's CG tolerance, the IRLS rounds).
"""

from __future__ import annotations

import numpy as np

from .._numerics.filters import square_maximum
from .._numerics.irls_tv import irls_tv_recover
from .ss import ss_recover


def hybrid_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    lam: float = 1e-2,
    residual_scale: float = 1e-2,
    radius: int = 2,
    delta: float = 1e-2,
    rounds: int = 3,
    tol: float = 1e-4,
    maxiter: int = 1000,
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
    lam : float, optional
        SS's spline weight (:func:`solvers.methods.ss.ss_recover`).
    residual_scale : float, optional
        Spline residual at which the TV fill takes over completely.
    radius : int, optional
        Reach of a large residual, in pixels.
    delta, rounds : optional
        Of the TV fill (:func:`solvers._numerics.irls_tv.irls_tv_recover`).
    tol, maxiter : optional
        Relative residual and step limit of each conjugate-gradient solve (the spline's, each TV round's).
    workers : int, optional
        Threads for SS's filters.
    callback : callable, optional
        ``callback(step)`` after the spline and after each TV round; returning True stops.

    Returns
    -------
    (C, H, W) float32 array
        ``(1 - a) x_SS + a x_TV`` (module docstring); the spline alone where
        it fits every sample within ``residual_scale``.

    Notes
    -----
    Call it through :func:`solvers.recover` (``"hybrid"``), which handles
    channel layout and the perceptual domain (``residual_scale`` is in that
    domain's units there).

    Examples
    --------
    >>> import numpy as np
    >>> from cvr.solvers import masks, synthetic
    >>> image = np.moveaxis(synthetic.isosurface_image((48, 64)), -1, 0)
    >>> mask = masks.lps_mask((48, 64), 0.3)
    >>> hybrid_recover(np.where(mask, image, 0), mask).shape
    (3, 48, 64)
    """
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    smooth = ss_recover(data, mask, lam=lam, fireflies=False, tol=tol, maxiter=maxiter, workers=workers)
    if callback is not None and callback(0):
        return smooth
    residual = np.where(mask, np.sqrt(np.einsum("chw,chw->hw", smooth - data, smooth - data)), np.float32(0))
    share = np.clip(square_maximum(residual, radius) / np.float32(residual_scale), 0, 1)
    if not share.any():
        return smooth
    sharp = irls_tv_recover(data, mask, delta=delta, rounds=rounds, tol=tol, maxiter=maxiter, x0=smooth,
                            callback=None if callback is None else (lambda k, _x: callback(k)))
    share = share[None].astype(np.float32)
    return (1 - share) * smooth + share * sharp
