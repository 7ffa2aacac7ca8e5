"""Run a local image operator on horizontal slabs in threads.

The recovery operators are local (each output pixel depends on a few rows
around it), and numpy and scipy.ndimage release the GIL in their loops, so
splitting the rows into overlapping slabs and computing them in threads gives
the same result, bit for bit, in about 1/workers of the time.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

#: rows below which one thread is faster than several
_MIN_ROWS_PER_SLAB = 64


def default_workers() -> int:
    """Threads used when a caller does not say: ``CVR_THREADS`` or the CPU count."""
    try:
        return max(1, int(os.environ.get("CVR_THREADS", "")))
    except ValueError:
        return max(1, os.cpu_count() or 1)


@lru_cache(maxsize=8)
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="cvr-slab")


def map_row_slabs(function, arrays, *, halo: int, workers: int | None = None) -> np.ndarray:
    """``function(*arrays)`` computed slab by slab; arrays share their last two axes.

    ``function`` must map arrays shaped ``(..., h, W)`` to one shaped
    ``(..., h, W)`` and be local: each output row may depend only on input rows
    at most ``halo`` away (border effects of a slab included).
    """
    workers = default_workers() if workers is None else max(1, int(workers))
    height = arrays[0].shape[-2]
    slabs = min(workers, height // _MIN_ROWS_PER_SLAB)
    if slabs <= 1:
        return function(*arrays)
    bounds = np.linspace(0, height, slabs + 1).astype(int)

    def run(k):
        start, stop = bounds[k], bounds[k + 1]
        lo, hi = max(0, start - halo), min(height, stop + halo)
        part = function(*(a[..., lo:hi, :] for a in arrays))
        return part[..., start - lo: start - lo + (stop - start), :]

    parts = list(_pool(workers).map(run, range(slabs)))
    return np.concatenate(parts, axis=-2)
