"""TV's PDHG, each step one pass over blocks of rows.

The PDHG of :mod:`solvers._numerics.pdhg` (same steps, its ``"moved"`` step-size rule and
its stopping rule) for ``min ||x||_TV`` with the rendered pixels kept exactly
(``eps = 0``), where every operator is local: the data projection and the dual
ball act pixel by pixel, the gradient and its adjoint reach one row. So a step

    x_{k+1} = x_k - tau (1 - m) K^T y_k          (m: the mask; x_k is the data there throughout)
    y_{k+1} = P(y_k + sigma K (2 x_{k+1} - x_k))

is computed block after block of rows (``BLOCK_PIXELS`` pixels a block), each
block from its own rows plus one on either side, the blocks in threads: every
full-size array is read or written once per step, the rest happens in cache.
The halo rows are computed by both neighbouring blocks, from the same inputs,
so both write the same bits (``tests/library/test_tv_steps.py`` checks the
result against :func:`solvers._numerics.pdhg.pdhg`).

What else keeps a step cheap, each giving the same bits:

- no residuals: the ``"moved"`` step-size rule needs none;
- no read of the data: the rendered pixels of ``x_k`` already hold it;
- ``K^T y`` computed in each block from the dual rows around it (three passes)
  instead of stored: two full-size arrays fewer;
- ``sigma K (2 x_{k+1} - x_k)`` as one gradient of ``sigma (x_{k+1} + move)``
  (``move = x_{k+1} - x_k``, an image half the dual's size) instead of two
  gradients combined;
- the TV norm's gradient only at the checks, the dual ball's division as one
  reciprocal a pixel, ``-tau (1 - m)`` as one array remade at each check, and
  each step written straight into the buffer of ``x_{k+1}``;
- little Python per block, which threads cannot share (the GIL): each block's
  views are made once (:class:`BlockViews`), and a third buffer per iterate
  holds the iterates of the last check instead of copies of them.

Timings of the step: ``benchmarks/recovery.py`` (docs/benchmarks/recovery.md).
"""

from __future__ import annotations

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
    x = np.ascontiguousarray(x)  # the blocks' views join each image's rows
    height, width = x.shape[-2:]
    free = (~mask).astype(x.dtype)
    y = np.zeros((2,) + x.shape, dtype=x.dtype) if y0 is None else np.ascontiguousarray(y0, dtype=x.dtype)
    # three buffers each, for the iterate, the next one, and the one at the last check (the step-size rule
    # measures from it): a step writes into one that holds neither the iterate nor the last check's
    x_then, y_then = x, y
    buffers_x, buffers_y = [x, np.empty_like(x), np.empty_like(x)], [y, np.empty_like(y), np.empty_like(y)]
    tau, sigma = steps_for_ratio(8.0, ratio)
    # -tau (1 - m) and sigma, changed in place at the checks: the blocks' views of them stay valid
    descent = free * np.float32(-tau)
    step_size = np.array(sigma, dtype=x.dtype)
    rows_per_block = max(1, BLOCK_PIXELS // width)
    scratch, plans = {}, {}

    def block(slab, top, bottom, arrays, norm_wanted):
        """One step on rows ``[top, bottom)``; returns the TV norm of ``x_{k+1}`` there (if ``norm_wanted``)."""
        key = (top,) + tuple(map(id, arrays))
        v = plans.get(key)
        if v is None:
            if slab not in scratch:  # each slab's own rows of scratch: its blocks run one after another
                scratch[slab] = BlockScratch(x.shape[0], rows_per_block + 2, width, x.dtype)
            v = plans[key] = BlockViews(*arrays, descent, top, bottom, scratch[slab])
        # K^T y on rows [first, last) from the dual rows around them: not stored, two full-size arrays fewer
        np.subtract(v.gx_before, v.gx_after, out=v.kty_after)
        np.negative(v.gx_first, out=v.kty_first)
        np.copyto(v.kty_last, v.gx_second_last)
        if v.between is not None:
            np.subtract(v.gy_above, v.gy_here, out=v.between)
            np.add(v.kty_between, v.between, out=v.kty_between)
        if v.kty_top is not None:
            np.subtract(v.kty_top, v.gy_top, out=v.kty_top)
        if v.kty_bottom is not None:
            np.add(v.kty_bottom, v.gy_above_bottom, out=v.kty_bottom)
        move = np.multiply(v.kty, v.descent, out=v.kty)
        step = np.add(v.x, move, out=v.x_new)  # the halo rows: both blocks write the same bits
        norm = gradient_norm(linops.grad(step)[..., v.own, :]) if norm_wanted else 0.0
        # sigma K (2 x_{k+1} - x_k) as one gradient of the image, which is half the dual's size:
        # 2 x_{k+1} - x_k = x_{k+1} + move
        np.add(move, step, out=move)
        np.multiply(move, step_size, out=move)
        np.subtract(v.move_after, v.move_before, out=v.k_bar_x_flat)
        np.copyto(v.k_bar_x_last, 0)
        np.subtract(v.move_below, v.move_here, out=v.k_bar_y)
        if v.k_bar_y_bottom is not None:
            np.copyto(v.k_bar_y_bottom, 0)
        np.add(v.k_bar, v.y, out=v.k_bar)
        project_dual(v.k_bar, v.y_new)
        return norm

    def step(arrays, norm_wanted):
        def slab(lo, hi):
            return [block(lo, top, min(top + rows_per_block, hi), arrays, norm_wanted)
                    for top in range(lo, hi, rows_per_block)]

        return sum(r for part in for_row_slabs(slab, height) for r in part)

    previous = gradient_norm(linops.grad(x)) if start_norm is None else start_norm
    iteration = 0
    for iteration in range(1, maxiter + 1):
        check = iteration % check_every == 0
        x_new = next(b for b in buffers_x if b is not x and b is not x_then)
        y_new = next(b for b in buffers_y if b is not y and b is not y_then)
        current = step((x, y, x_new, y_new), check)
        x, y = x_new, y_new
        if callback is not None and callback(iteration, x):
            break
        if check:
            if converged(previous, current, tol):
                break
            previous = current
            ratio = next_ratio(ratio, distance(x, x_then), distance(y, y_then))
            tau, sigma = steps_for_ratio(8.0, ratio)
            np.multiply(free, np.float32(-tau), out=descent)
            step_size[...] = sigma
            x_then, y_then = x, y
    return x, iteration


def _joined(a: np.ndarray) -> np.ndarray:
    """``(C, h, W)`` rows as ``(C, h * W)``: a view, or an error (a copy would take the writes)."""
    joined = a.reshape(a.shape[0], -1)
    if not np.may_share_memory(joined, a):
        raise ValueError("the rows of each image must be contiguous")
    return joined


class BlockScratch:
    """A slab's block-sized arrays: ``K^T y`` (then the image's move), the dual rows, and the differences."""

    def __init__(self, channels, rows, width, dtype):
        self.image = np.empty((channels, rows, width), dtype)
        self.dual = np.empty((2, channels, rows, width), dtype)


class BlockViews:
    """The views one block's step reads and writes, made once per block and set of buffers.

    A step is some twenty numpy calls a block; building their slices at every
    step would add Python time of the order of the calls themselves, which
    threads cannot share (the GIL). Rows: the block is ``[top, bottom)``, its image rows
    ``[first, last)`` (one halo row each side), its dual rows ``[first, bottom)``.
    The operations are :func:`linops.grad_adjoint` and :func:`linops.grad`
    spelt out on these views, in the same order: the same bits.
    """

    def __init__(self, x, y, x_new, y_new, descent, top, bottom, scratch):
        channels, height, width = x.shape
        first, last = max(top - 1, 0), min(bottom + 1, height)
        rows, n = last - first, bottom - first
        self.own = slice(top - first, n)
        self.x, self.x_new, self.descent = x[:, first:last], x_new[:, first:last], descent[first:last]
        self.y, self.y_new = y[:, :, first:bottom], y_new[:, :, first:bottom]
        # K^T y = (gx[j-1] - gx[j]) + (gy[i-1] - gy[i]) on rows [first, last), over joined rows (linops says why)
        self.kty = kty = scratch.image[:, :rows]
        gx, gy = y[0, :, first:last], y[1]
        flat_gx, flat_kty = _joined(gx), _joined(kty)
        self.gx_before, self.gx_after, self.kty_after = flat_gx[:, :-1], flat_gx[:, 1:], flat_kty[:, 1:]
        self.gx_first, self.kty_first = gx[:, :, 0], kty[:, :, 0]
        # one column: it is the last, which ``grad`` makes zero, so no horizontal term at all
        self.gx_second_last = gx[:, :, -2] if width > 1 else np.zeros_like(gx[:, :, 0])
        self.kty_last = kty[:, :, -1]
        inner_top, inner_bottom = max(first, 1), min(last, height - 1)
        self.between = None
        if inner_bottom > inner_top:
            self.gy_above, self.gy_here = gy[:, inner_top - 1:inner_bottom - 1], gy[:, inner_top:inner_bottom]
            self.between = scratch.dual[0, :, :inner_bottom - inner_top]
            self.kty_between = kty[:, inner_top - first:inner_bottom - first]
        self.kty_top = kty[:, 0] if first == 0 and height > 1 else None
        self.gy_top = gy[:, 0]
        self.kty_bottom = kty[:, -1] if last == height and height > 1 else None
        self.gy_above_bottom = gy[:, height - 2]
        # sigma K (2 x_{k+1} - x_k) on the dual rows [first, bottom), from the move in ``kty``
        self.k_bar = k_bar = scratch.dual[:, :, :n]
        flat_move = flat_kty
        self.move_before, self.move_after = flat_move[:, :n * width - 1], flat_move[:, 1:n * width]
        self.k_bar_x_flat = _joined(k_bar[0])[:, :n * width - 1]
        self.k_bar_x_last = k_bar[0, :, :, -1]
        below = min(n, rows - 1)  # the last block's bottom row has no row below it: its difference is 0
        self.move_here, self.move_below, self.k_bar_y = kty[:, :below], kty[:, 1:below + 1], k_bar[1, :, :below]
        self.k_bar_y_bottom = k_bar[1, :, below:] if below < n else None
