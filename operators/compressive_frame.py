"""One compressive frame: render the chosen pixels, recover every pass."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..solvers.passes import recover_sparse
from .render.adaptive import adaptive_refine
from .errors import SparseRenderError
from .render.guides import GUIDE_SAMPLES
from .render.sparse import SparseRender, render_sparse, upscale_lattice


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


def render_samples(scene, fraction: float, *, adaptive: float = 0.0, method: str = "auto",
                   options: dict | None = None, report: Callable[[str], None] | None = None,
                   **render_options) -> SparseRender:
    """:func:`render_sparse` of ``fraction``, of which an ``adaptive`` share (0 to 0.9) is placed by a second
    pass where a first recovery (by ``method``) is least certain (:mod:`operators.render.adaptive`)."""
    if not adaptive:
        return render_sparse(scene, fraction, report=report, **render_options)
    if not 0.0 < adaptive <= 0.9:
        raise SparseRenderError(f"the adaptive share of the pixels must be in (0, 0.9], got {adaptive}")
    if render_options.get("distribution") == "grid" or render_options.get("denoise"):
        raise SparseRenderError("an adaptive pass adds pixels off the lattice: use it with lps, random or "
                                "poisson, without denoising the samples")
    first = render_sparse(scene, fraction * (1.0 - adaptive), report=report, **render_options)
    both = adaptive_refine(scene, first, fraction - first.count / first.mask.size, method=method,
                           options=options, backend=render_options.get("backend", "auto"),
                           samples=render_options.get("samples"), seed=render_options.get("seed", 0),
                           report=report)
    both.seconds += first.seconds  # the two renders and the first recovery between them
    return both


def render_compressive(scene, *, fraction: float | None = 0.25, distribution: str = "lps", seed: int = 0,
                       method: str = "auto", options: dict | None = None, backend: str = "auto",
                       samples: int | None = None, scale: int = 1, denoise: bool = False, adaptive: float = 0.0,
                       guides: bool | str = False, guide_samples: int = GUIDE_SAMPLES, phase: int | None = None,
                       report: Callable[[str], None] | None = None) -> CompressiveFrame:
    """Render a fraction of the scene's current frame and recover the full (or upscaled) frame.

    With ``scale > 1`` and no ``fraction``, the lattice of a render at the
    scene's own resolution is rendered (``distribution="grid"``) and upscaled. With ``denoise`` the
    samples (a lattice) are denoised before they are recovered (:func:`render_sparse`); with ``adaptive``
    that share of the pixels is placed by a second pass (:func:`render_samples`). With ``guides`` (denoised
    samples only) a full-resolution albedo guide of ``guide_samples`` is rendered too and each view layer's
    colour is recovered guided by it (``solvers.recover_sparse``); its time counts as render time. ``phase``
    (a frame of an animation): the pixel set moves with it (:func:`render_sparse`).
    """
    if scale > 1 and fraction is None:
        fraction, distribution = upscale_lattice(scale)
    sparse = render_samples(scene, fraction, adaptive=adaptive, method=method, options=options, report=report,
                            distribution=distribution, seed=seed, backend=backend, samples=samples, scale=scale,
                            denoise=denoise, guides=guides, guide_samples=guide_samples, phase=phase)
    if report:
        report(f"recovering {len(sparse.channels)} channels with {method}")
    start = time.perf_counter()
    recovered = recover_sparse(sparse, method, report=report, **(options or {}))
    return CompressiveFrame(sparse=sparse, recovered=recovered, render_seconds=sparse.seconds,
                            recovery_seconds=time.perf_counter() - start)
