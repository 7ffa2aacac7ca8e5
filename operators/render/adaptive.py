"""An adaptive second pass: render more pixels where a first recovery is least certain.

The paper's named future work (and what Sen and Darabi did for their
compressive renderer): after a first sparse render and its recovery, spend
the rest of the pixel budget where the recovered image changes fastest
relative to how far the nearest rendered pixel is, i.e. where the
interpolation had the least to go on:

    u(p) = |grad x(p)| * d(p),   x the first recovery (display-encoded), d the distance to a sample

and render those pixels in one more sparse render. Nothing rendered before
is rendered again, and the first pass's values are kept bit for bit.
"""

from __future__ import annotations

import time

import numpy as np

from ...solvers.passes import combined_channels
from ...solvers.recover import recover
from ...solvers.perceptual import encode
from ..errors import SparseRenderError
from .sparse import SparseRender, frame_shape, render_sparse


def uncertainty(recovered_rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``u(p)`` above for an ``(H, W, 3)`` linear recovery; zero where ``mask`` (rendered)."""
    from scipy import ndimage  # here: every ``cvr`` command imports this module (solvers._numerics.filters says why)

    display = encode(np.clip(recovered_rgb, 0.0, None)).mean(axis=-1)
    gradient = np.hypot(ndimage.sobel(display, axis=0), ndimage.sobel(display, axis=1))
    distance = ndimage.distance_transform_edt(~mask)
    return np.where(mask, 0.0, gradient * distance)


def choose_pixels(score: np.ndarray, free: np.ndarray, count: int, *, seed: int = 0) -> np.ndarray:
    """A mask of the ``count`` pixels of ``free`` with the highest ``score`` (ties broken at random)."""
    candidates = np.flatnonzero(free.ravel())
    tie_break = np.random.default_rng(seed).random(len(candidates))
    order = np.lexsort((tie_break, -score.ravel()[candidates]))
    out = np.zeros(score.size, dtype=bool)
    out[candidates[order[:count]]] = True
    return out.reshape(score.shape)


def adaptive_refine(scene, first: SparseRender, extra: float, *, method: str = "auto", options: dict | None = None,
                    backend: str = "auto", samples: int | None = None, seed: int = 0,
                    report=None) -> SparseRender:
    """Render ``extra`` (a fraction of the frame) more pixels of ``scene`` where ``first``'s recovery is least
    certain, and merge them into a copy of ``first`` (whose rendered values are kept exactly)."""
    start = time.perf_counter()
    if scene.frame_current != first.frame:
        raise SparseRenderError(f"the first pass is of frame {first.frame}, the scene is at frame "
                                f"{scene.frame_current}")
    free = int((~first.mask).sum())
    count = min(free, int(round(extra * first.mask.size)))
    if count <= 0:
        raise SparseRenderError("no pixels left to render adaptively: ask for a positive extra fraction "
                                "below what is not rendered yet")
    rgb = first.pixels[..., combined_channels(first.channels)[:3]]  # only the colour is looked at
    recovered = recover(rgb, first.mask, method, **(options or {}))
    new = choose_pixels(uncertainty(recovered, first.mask), ~first.mask, count, seed=seed)
    if report:
        report(f"adaptive pass: {count} more pixels where the first recovery is least certain")
    second = render_sparse(scene, mask=new, backend=backend, samples=samples,
                           scale=first.shape[0] // frame_shape(scene)[0], report=report)
    if list(second.channels) != list(first.channels):
        raise SparseRenderError("the view layer passes changed since the first pass")
    pixels = first.pixels.copy()
    pixels[new] = second.pixels[new]
    return SparseRender(pixels=pixels, channels=list(first.channels), mask=first.mask | new,
                        backend=second.backend, frame=first.frame, seconds=time.perf_counter() - start,
                        rendered=count, order=None, notes=first.notes + second.notes)

