"""TV's PDHG, each step one pass over blocks of rows.

The PDHG of :mod:`solvers.pdhg` (same steps, its ``"moved"`` step-size rule and
its stopping rule) for ``min ||x||_TV`` with the rendered pixels kept exactly
(``eps = 0``), where every operator is local: the data projection and the dual
ball act pixel by pixel, the gradient and its adjoint reach one row. So a step

    x_{k+1} = x_k - tau (1 - m) K^T y_k          (m: the mask; x_k is the data there throughout)
    y_{k+1} = P(y_k + sigma K (2 x_{k+1} - x_k))

is computed block after block of
rows (32 at 1920 columns), each block from its own rows plus one on either side, in threads: every
full-size array is read or written once per step, the rest happens in cache. The
halo rows are computed by both neighbouring blocks, from the same inputs, so both
write the same bits (tested).

Measured at 1920x1080 RGB, 25% LPS, on this project's two-core machine:
0.037-0.042 s per step against 0.078-0.084 s for :func:`solvers.pdhg.pdhg`
with in-place operators (``benchmarks/recovery.py`` prints both; 0.55 s
before that, when numpy 2 promoted the steps to float64); blocks of 16 rows
were faster than 64 or 135. What made the step cheaper: no residuals (the
step-size rule needs none: 0.054 -> 0.039 s), and no read of the data (the
rendered pixels already hold it; ~6%, the same bits). ``K^T y`` is computed
from the dual rows in each block instead of being stored: the same time, two
full-size arrays less. On the AMD EPYC machine of a later session: 47.8 ->
39.2 ms a step (the same 325 steps, TV norm and PSNR on the 1080p Cycles
volume) from taking ``sigma K (2 x_{k+1} - x_k)`` as one gradient of
``sigma (x_{k+1} + move)`` (``move = x_{k+1} - x_k``, the image half the dual's
size) instead of two gradients combined, the TV norm's gradient only at the
checks, and the dual ball's division as one reciprocal a pixel; then 40.2 ->
34.1 ms with blocks of 32 rows instead of 16 (medians of six, interleaved; 24
rows 37.1, 48 rows 35.6); then 30.7 -> 27.8 ms from ``-tau (1 - m)`` as one
array remade at each check and the step written straight into ``x_{k+1}``; in a
third session 29.1 -> 24.7 ms (whole runs) from ``linops.grad`` and
``grad_adjoint`` taking each image's rows as one long row.
"""

from __future__ import annotations

import threading

import numpy as np

from . import linops
from .parallel import for_row_slabs
from .pdhg import START_RATIO, converged, distance, next_ratio, steps_for_ratio

#: pixels per block of rows (32 rows at 1920 columns: a block's arrays stay in a core's cache); on
#: narrow frames the blocks get more rows, so that numpy's per-call cost stays small against the work
BLOCK_PIXELS = 32 * 1920


def tv_pdhg(x, mask, *, project_dual, gradient_norm, tol: float, maxiter: int, y0=None, ratio: float = START_RATIO,
            start_norm: float | None = None, check_every: int = 25, callback=None):
    """Run the steps from a feasible ``x`` (``(C, H, W)``, equal to the data on ``mask``, where it stays).

    ``project_dual(v, out)`` projects ``(2, C, h, W)`` dual values onto the
    dual ball of the TV norm, into ``out``; ``gradient_norm(g)`` is the TV norm of the
    rows whose gradient is ``g``. ``y0`` (``(2, C, H, W)``, in the ball; default 0)
    is the dual to start from and ``ratio`` the first ``tau / sigma``;
    ``start_norm`` is the TV norm of ``x``, if known. ``x`` and ``y0`` are taken
    over as buffers. Returns ``(x, iterations)``.
    """
    channels, height, width = x.shape
    free = (~mask).astype(x.dtype)
    y = np.zeros((2,) + x.shape, dtype=x.dtype) if y0 is None else np.asarray(y0, dtype=x.dtype)
    # three buffers each, for the iterate, the next one, and the one at the last check (the step-size rule
    # measures from it): a step writes into one that holds neither the iterate nor the last check's
    x_then, y_then = x, y
    buffers_x, buffers_y = [x, np.empty_like(x), np.empty_like(x)], [y, np.empty_like(y), np.empty_like(y)]
    tau, sigma = steps_for_ratio(8.0, ratio)
    descent = free * np.float32(-tau)  # -tau (1 - m): one product a pixel in the step, remade when tau changes
    rows_per_block = max(1, BLOCK_PIXELS // width)
    scratch = threading.local()  # each thread's block-sized arrays, made once

    def block(x, y, x_new, y_new, top, bottom, norm_wanted):
        """One step on rows ``[top, bottom)``; returns the TV norm of ``x_{k+1}`` there (if ``norm_wanted``)."""
        if not hasattr(scratch, "dual"):
            scratch.image = np.empty((channels, rows_per_block + 2, width), x.dtype)
            scratch.dual = np.empty((2, channels, rows_per_block + 2, width), x.dtype)
        first, last = max(top - 1, 0), min(bottom + 1, height)
        rows = (Ellipsis, slice(first, last), slice(None))
        # K^T y on rows [first, last) from the dual rows around them: not stored, two full-size arrays fewer
        kty = linops.grad_adjoint_rows(y, first, last, scratch.image[:, :last - first], work=scratch.dual)
        move = np.multiply(kty, descent[first:last], out=kty)
        step = np.add(x[rows], move, out=x_new[rows])  # the halo rows: both blocks write the same bits
        # dual rows [first, bottom): the row above the block feeds its K^T
        dual_rows = (Ellipsis, slice(first, bottom), slice(None))
        n = bottom - first
        norm = gradient_norm(linops.grad(step)[..., top - first:n, :]) if norm_wanted else 0.0
        # sigma K (2 x_{k+1} - x_k) as one gradient of the image, which is half the dual's size:
        # 2 x_{k+1} - x_k = x_{k+1} + move
        move += step
        move *= sigma
        k_bar = linops.grad(move, out=scratch.dual[:, :, :last - first])[..., :n, :]
        k_bar += y[dual_rows]
        project_dual(k_bar, y_new[dual_rows])
        return norm

    def step(x, y, x_new, y_new, norm_wanted):
        def slab(lo, hi):
            return [block(x, y, x_new, y_new, top, min(top + rows_per_block, hi), norm_wanted)
                    for top in range(lo, hi, rows_per_block)]

        return sum(r for part in for_row_slabs(slab, height) for r in part)

    previous = gradient_norm(linops.grad(x)) if start_norm is None else start_norm
    iteration = 0
    for iteration in range(1, maxiter + 1):
        check = iteration % check_every == 0
        x_new = next(b for b in buffers_x if b is not x and b is not x_then)
        y_new = next(b for b in buffers_y if b is not y and b is not y_then)
        current = step(x, y, x_new, y_new, check)
        x, y = x_new, y_new
        if callback is not None and callback(iteration, x):
            break
        if check:
            if converged(previous, current, tol):
                break
            previous = current
            ratio = next_ratio(ratio, distance(x, x_then), distance(y, y_then))
            tau, sigma = steps_for_ratio(8.0, ratio)
            descent = free * np.float32(-tau)
            x_then, y_then = x, y
    return x, iteration
