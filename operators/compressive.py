"""One compressive frame: render the chosen pixels, recover every pass."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..solvers.passes import recover_channels
from .sparse import SparseRender, render_sparse, upscale_lattice


@dataclass
class CompressiveFrame:
    sparse: SparseRender
    #: (H, W, C) recovered frame, channels as ``sparse.channels``
    recovered: np.ndarray
    render_seconds: float
    recovery_seconds: float

    @property
    def channels(self):
        return self.sparse.channels


def render_compressive(scene, *, fraction: float | None = 0.25, distribution: str = "lps", seed: int = 0,
                       method: str = "ss", options: dict | None = None, backend: str = "auto",
                       samples: int | None = None, scale: int = 1, denoise: bool = False,
                       report: Callable[[str], None] | None = None) -> CompressiveFrame:
    """Render a fraction of the scene's current frame and recover the full (or upscaled) frame.

    With ``scale > 1`` and no ``fraction``, the lattice of a render at the
    scene's own resolution is rendered (``distribution="grid"``) and upscaled. With ``denoise`` the
    samples (a lattice) are denoised before they are recovered (:func:`render_sparse`).
    """
    if scale > 1 and fraction is None:
        fraction, distribution = upscale_lattice(scale)
    sparse = render_sparse(scene, fraction, distribution=distribution, seed=seed, backend=backend,
                           samples=samples, scale=scale, denoise=denoise, report=report)
    if report:
        report(f"recovering {len(sparse.channels)} channels with {method}")
    start = time.perf_counter()
    recovered = recover_channels(sparse.pixels, sparse.channels, sparse.mask, method, **(options or {}))
    return CompressiveFrame(sparse=sparse, recovered=recovered, render_seconds=sparse.seconds,
                            recovery_seconds=time.perf_counter() - start)
