"""Conjugate gradients on ``(C, H, W)`` stacks: every channel its own system, solved side by side.

The spline (:mod:`solvers.methods.ss`), the triharmonic interpolation
(:mod:`solvers.methods.triharmonic`) and the IRLS TV fill (:mod:`solvers._numerics.irls_tv`)
each solve a symmetric positive definite system ``A x = b`` per channel,
with ``A`` applied matrix-free to the whole stack. This is the
(Jacobi-preconditioned) method of Hestenes and Stiefel,

    alpha = (r . z) / (p . A p),   x += alpha p,   r -= alpha A p,   z = M^-1 r,
    beta = (r' . z') / (r . z),    p = z' + beta p,

with its step sizes per channel. Stopping rule: ``||r_c|| <= tol * reference_c``
for every channel ``c`` (a channel that reaches it stops moving), or after
``maxiter`` steps.

Cost: the vector updates of a step are one threaded pass over pieces of each
channel that stay in cache (:func:`solvers._numerics.parallel.map_pieces`), instead of
seven whole-stack passes. The inner products are in float64, summed piece by
piece in a fixed order, so the number of threads does not change them.
Channels of at most ``WHOLE_UP_TO`` pixels (auto's windows) are updated whole,
their inner products summed pairwise in float32
(:func:`solvers._numerics.linops.channel_dot`): cut into pieces, their calls
would cost more than the work.

Reference: M. R. Hestenes and E. Stiefel, "Methods of conjugate gradients for
solving linear systems", J. Res. Natl. Bur. Stand. 49(6), 1952.
"""

from __future__ import annotations

import numpy as np

from . import linops
from .parallel import map_pieces


def conjugate_gradients(apply, x, r, *, reference, tol: float, maxiter: int, inverse_diagonal=None,
                        callback=None, workers: int | None = None) -> tuple[np.ndarray, int]:
    """Improve ``x`` (in place) towards ``A x = b`` from its residual ``r = b - A x`` (overwritten).

    ``apply(p)`` returns ``A p``; ``reference`` (``(C, 1, 1)``) is what each
    channel's residual norm is measured against; ``inverse_diagonal`` (``(H, W)``,
    the same for every channel) the Jacobi preconditioner, None for none.
    ``callback(iteration, worst)`` after each step, ``worst`` the largest
    relative residual; returning True stops. Returns ``(x, iterations)``.
    """
    z = r if inverse_diagonal is None else inverse_diagonal * r  # without a preconditioner z is r itself
    p = z.copy()
    rz = linops.channel_dot(r, z)
    iteration = 0
    for iteration in range(1, maxiter + 1):
        ap = apply(p)
        curvature = linops.channel_dot(p, ap)
        alpha = np.where(curvature > 0, rz / np.where(curvature > 0, curvature, 1), 0).astype(np.float32)
        rr, rz_new = _descend(x, r, z, p, ap, inverse_diagonal, alpha, workers)
        relative = np.sqrt(rr) / reference
        worst = float(relative.max())
        if callback is not None and callback(iteration, worst):
            break
        if worst <= tol:
            break
        active = relative > tol
        beta = np.where(active & (rz > 0), rz_new / np.where(rz > 0, rz, 1), 0).astype(np.float32)
        _next_direction(p, z, beta, active, workers)
        rz = rz_new
    return x, iteration


#: channels up to this many pixels are updated whole: their pieces would be too few to share out, and the
#: calls per piece cost more than the work (auto's 192x192 windows)
WHOLE_UP_TO = 1 << 16


def _descend(x, r, z, p, ap, inverse_diagonal, alpha, workers):
    """In place per channel: ``x += alpha p``, ``r -= alpha ap``, ``z = M^-1 r``; the channels'
    ``(r . r, r . z)``, each ``(C, 1, 1)``."""
    if x[0].size <= WHOLE_UP_TO:
        scaled = p * alpha
        x += scaled
        np.multiply(ap, alpha, out=scaled)
        r -= scaled
        if inverse_diagonal is not None:
            np.multiply(inverse_diagonal, r, out=z)
        return linops.channel_dot(r, r), linops.channel_dot(r, z)
    sums = np.zeros((2, len(x), 1, 1))
    for channel in range(len(x)):
        step = alpha[channel, 0, 0]

        def piece(xx, rr, zz, pp, aa, *diagonal):
            scaled = pp * step
            xx += scaled
            np.multiply(aa, step, out=scaled)
            rr -= scaled
            if diagonal:
                np.multiply(diagonal[0], rr, out=zz)
            rr, zz = rr.ravel(), zz.ravel()  # views of the pieces (copies of a strided window's rows)
            return np.einsum("i,i->", rr, rr, dtype=np.float64), np.einsum("i,i->", rr, zz, dtype=np.float64)

        arrays = (x[channel], r[channel], z[channel], p[channel], ap[channel])
        if inverse_diagonal is not None:
            arrays += (inverse_diagonal,)
        sums[:, channel, 0, 0] = np.sum(map_pieces(piece, arrays, workers=workers), axis=0)
    return sums[0], sums[1]


def _next_direction(p, z, beta, active, workers):
    """``p = z + beta p`` in place per channel; 0 for the channels no longer ``active``."""
    if p[0].size <= WHOLE_UP_TO:
        p *= np.where(active, beta, np.float32(0))
        p += np.where(active, z, np.float32(0))
        return
    for channel in range(len(p)):
        if not active[channel, 0, 0]:
            p[channel] = 0
            continue
        weight = beta[channel, 0, 0]

        def piece(pp, zz):
            pp *= weight
            pp += zz

        map_pieces(piece, (p[channel], z[channel]), workers=workers)
