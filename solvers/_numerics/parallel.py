"""Run a local image operator on horizontal slabs in threads.

The recovery operators are local (each output pixel depends on a few rows
around it), and numpy releases the GIL in its loops, so
splitting the rows into overlapping slabs and computing them in threads gives
the same result, bit for bit, with every core at work.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

#: fewest rows a thread's slab gets: below it, starting the threads costs more than they share out
_MIN_ROWS_PER_SLAB = 64


@lru_cache(maxsize=1)
def _cpu_count() -> int:
    return max(1, os.cpu_count() or 1)  # a system call: small solves ask thousands of times


def default_workers() -> int:
    """Threads used when a caller does not say: ``CVR_THREADS`` or the CPU count."""
    try:
        return max(1, int(os.environ.get("CVR_THREADS", "")))
    except ValueError:
        return _cpu_count()


@lru_cache(maxsize=8)
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="cvr-slab")


@lru_cache(maxsize=8)
def _task_pool(workers: int) -> ThreadPoolExecutor:
    # apart from the slabs' pool: a task may run slabs of its own
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="cvr-task")


def imap_tasks(function, items, *, workers: int | None = None):
    """Yield ``function(item)`` for each of ``items``, in order, computed up to ``workers`` at a time.

    For independent solves (GCV's trial splines, auto's windows), each run
    single-threaded inside: two such solves keep two cores busier than one
    solve's slabs, whose elementwise steps run on one thread, and give the
    same bits. Tasks not yet started when the
    caller stops reading are cancelled. ``function`` must not itself call
    :func:`imap_tasks` (the tasks would wait for each other).
    """
    workers = default_workers() if workers is None else max(1, int(workers))
    items = list(items)
    if workers == 1 or len(items) < 2:
        yield from map(function, items)
        return
    futures = [_task_pool(workers).submit(function, item) for item in items]
    try:
        for future in futures:
            yield future.result()
    finally:
        for future in futures:
            future.cancel()


#: pixels a channel in a block of :func:`map_row_slabs` (96 rows at 1920 columns)
_BLOCK_PIXELS = 96 * 1920


def map_row_slabs(function, arrays, *, halo: int, workers: int | None = None) -> np.ndarray:
    """``function(*arrays)`` computed block by block of rows, the blocks in threads; arrays share their last two axes.

    ``function`` must map arrays shaped ``(..., h, W)`` to one shaped and typed
    like the first of them and be local: each output row may depend only on input rows
    at most ``halo`` away (border effects of a block included). Each thread
    takes a slab of rows and goes through it in blocks of about
    ``_BLOCK_PIXELS`` pixels a channel, whose arrays stay in cache between the
    function's passes (memory traffic rather than arithmetic is what such
    filters wait on), with the same bits as one call on the whole array.
    """
    height, width = arrays[0].shape[-2:]
    rows_per_block = max(_MIN_ROWS_PER_SLAB, _BLOCK_PIXELS // max(1, width))
    out = np.empty_like(arrays[0])

    def run(start, stop):
        for top in range(start, stop, rows_per_block):
            bottom = min(top + rows_per_block, stop)
            lo, hi = max(0, top - halo), min(height, bottom + halo)
            part = function(*(a[..., lo:hi, :] for a in arrays))
            out[..., top:bottom, :] = part[..., top - lo: bottom - lo, :]

    for_row_slabs(run, height, workers=workers)
    return out


def for_row_slabs(function, height: int, *, workers: int | None = None) -> list:
    """``function(lo, hi)`` for row slabs ``[lo, hi)`` covering ``range(height)``, in threads.

    For operators that write their rows of a shared output in place. Returns
    the results in slab order. ``function`` must not itself call into this
    module's threads (the slabs would wait for each other).
    """
    workers = default_workers() if workers is None else max(1, int(workers))
    slabs = max(1, min(workers, height // _MIN_ROWS_PER_SLAB))
    bounds = np.linspace(0, height, slabs + 1).astype(int)
    if slabs == 1:
        return [function(0, height)]
    return list(_pool(workers).map(lambda k: function(bounds[k], bounds[k + 1]), range(slabs)))


#: elements per piece of an elementwise step: a few pieces of each operand fit a core's L2 cache
_PIECE = 1 << 16


def map_pieces(function, arrays, *, workers: int | None = None) -> list:
    """``function(*pieces)`` over matching pieces of equally shaped arrays, in threads.

    For elementwise work: the arrays are cut into flat pieces small enough to
    stay in cache while ``function`` makes several passes over them (in place
    on an output among ``arrays``); each thread takes one contiguous range of
    pieces. Returns the results of all the calls, in order. Arrays that are not
    C-contiguous (their flat pieces would be copies) are processed whole.
    """
    if not all(a.flags.c_contiguous and a.shape == arrays[0].shape for a in arrays):
        return [function(*arrays)]
    flats = [a.reshape(-1) for a in arrays]
    size = flats[0].size
    workers = default_workers() if workers is None else max(1, int(workers))
    workers = min(workers, max(1, size // (4 * _PIECE)))
    bounds = [size * k // workers for k in range(workers + 1)]

    def run(k):
        start, stop = bounds[k], bounds[k + 1]
        return [function(*(f[s: min(s + _PIECE, stop)] for f in flats)) for s in range(start, stop, _PIECE)]

    if workers == 1:
        return run(0)
    return [r for part in _pool(workers).map(run, range(workers)) for r in part]
