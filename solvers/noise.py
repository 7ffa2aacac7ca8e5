"""Noise-aware recovery: how far to trust each rendered sample.

Rendered samples carry Monte-Carlo noise; the paper's samples (volume ray
casting) did not. Two estimates, both from the samples alone:

- :func:`gcv_lambda` -- the spline weight ``lambda`` of SS (eq. 14) chosen by
  generalised cross-validation (Craven and Wahba 1979): with ``A(lambda)`` the
  hat matrix mapping the samples ``y`` to the spline's values at the samples,

      GCV(lambda) = n ||(I - A) y||^2 / (n - tr A)^2,

  minimised over a few candidate weights; ``tr A`` by Hutchinson's estimate
  ``z^T A z`` with one Rademacher probe ``z``, solved as one more channel of the
  same spline system. Noisy samples get a larger weight (the spline smooths).
  Of the weights whose GCV is within ``tolerance`` of the minimum, the smallest
  is taken: GCV is flat near its minimum and a spline that smooths too much
  blurs detail. Every candidate is tried: GCV's curve is not unimodal here,
  so stopping where it first rises can keep the smallest weight for strongly
  noisy samples. GCV
  is known to over-smooth noise-free data (there the spline's own misfit is
  all it sees): where its noise estimate ``sigma^2 = ||(I - A) y||^2 / (n - tr A)``
  is below ``noise_floor`` (a quarter of an 8-bit display step), or there are
  fewer than ``MIN_SAMPLES`` samples, the smallest candidate is taken and the
  spline interpolates.
- :func:`firefly_weights` -- a sample brighter than every rendered pixel around
  it (a *firefly*: one path that found a light) gets the Cauchy weight
  ``1 / (1 + (z / k)^2)``, with ``z = (y - max) / (max - min + floor)`` over the
  rendered pixels of its 5x5 neighbourhood. Detail keeps its weight where the
  neighbourhood itself varies (a large range: texture, or noise as strong as
  the sample's); one bright sample on a smooth background loses it, instead of
  becoming a 5x5 blob of the spline. A firefly's energy is real light, so
  down-weighting it trades some linear-light accuracy for a cleaner picture.

Their effect on noisy and on converged Cycles renders: ``benchmarks/recovery.py``
(docs/benchmarks/recovery.md).

References: P. Craven and G. Wahba, "Smoothing noisy data with spline
functions", Numerische Mathematik 31, 1979; M. F. Hutchinson, "A stochastic
estimator of the trace of the influence matrix for Laplacian smoothing
splines", Communications in Statistics - Simulation and Computation 18(3),
1989.
"""

from __future__ import annotations

import numpy as np

from ._numerics.filters import sliding_maximum
from ._numerics.parallel import imap_tasks, map_row_slabs

#: candidate spline weights, the smallest the default of noise-free recovery
LAMBDA_CANDIDATES = (1e-2, 3e-2, 1e-1, 3e-1, 1.0)

#: fewest samples from which GCV tells noise from detail; fewer: the smallest weight
MIN_SAMPLES = 2048

#: largest image (pixels) on which GCV runs whole; larger ones use a mosaic of tiles
_GCV_PIXELS = 160_000
_TILE = 128


def _tiles(*images: np.ndarray, pixels: int = _GCV_PIXELS, tile: int = _TILE) -> list:
    """The same mosaic of tiles spread over the frame of each ``(H, W)`` image: the images if they are small.

    The seams between tiles are misfit the spline cannot follow, which GCV
    reads as noise, so on a large frame the mosaic's estimate leans towards
    more smoothing than tiles fitted apart would choose. That is kept
    deliberately: on large smooth frames, whose converged renders still carry
    some noise, that smoothing does no harm, and with it ``auto`` settles on
    the spline without scoring the costlier candidates.
    """
    h, w = images[0].shape
    if h * w <= pixels or h < tile or w < tile:
        return list(images)
    per_side = max(1, int(np.sqrt(pixels) // tile))
    rows = np.linspace(0, h - tile, per_side).astype(int)
    cols = np.linspace(0, w - tile, per_side).astype(int)
    return [np.block([[image[r:r + tile, c:c + tile] for c in cols] for r in rows]) for image in images]


def gcv_lambda(values: np.ndarray, mask: np.ndarray, *, candidates=LAMBDA_CANDIDATES, tolerance: float = 0.01,
               noise_floor: float = 1e-3, weights: np.ndarray | None = None, seed: int = 0, tol: float = 1e-3,
               workers: int | None = None) -> float:
    """The SS spline weight for these samples, by generalised cross-validation.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values (in the domain the spline works in); entries outside
        ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    candidates : sequence of float, optional
        Weights tried, in increasing order.
    tolerance : float, optional
        Relative GCV excess over the minimum still accepted for a smaller weight.
    noise_floor : float, optional
        Noise level (RMS, in the values' units; the default is a quarter of an
        8-bit display step) below which the samples count as noise-free and
        the smallest weight is taken. The level is the square root of GCV's estimate
        ``||(I - A) y||^2 / (n - tr A)`` at the chosen weight.
    weights : (H, W) float array, optional
        Per-sample confidence, as in :func:`solvers.methods.ss.ss_recover`.
    seed : int, optional
        Of the trace probe.
    tol : float, optional
        Stopping tolerance of each trial spline (:func:`solvers.methods.ss.ss_recover`).
    workers : int, optional
        Threads: the trial splines are solved side by side, each on one.

    Returns
    -------
    float
        One of ``candidates``; the first where there are fewer than
        ``MIN_SAMPLES`` samples (too few to tell noise from detail).

    Notes
    -----
    Minimises ``GCV(lambda) = n ||(I - A) y||^2 / (n - tr A)^2`` over
    ``candidates`` on the samples' brightness (Craven and Wahba 1979), ``tr A``
    by one Rademacher probe (Hutchinson 1989); frames above ``_GCV_PIXELS``
    pixels are scored on a mosaic of tiles. The module docstring gives the
    rules for ties and for noise-free samples.
    """
    from .methods.ss import ss_recover

    mask = np.asarray(mask, dtype=bool)
    # the weight is chosen on the brightness: one channel, like the image's noise
    brightness = np.asarray(values, dtype=np.float32).mean(axis=0)
    if weights is None:
        brightness, mask_t = _tiles(brightness, mask)
        weights_t = None
    else:
        brightness, mask_t, weights_t = _tiles(brightness, mask, np.asarray(weights, dtype=np.float32))
    n = int(mask_t.sum())
    if n < MIN_SAMPLES:
        return float(candidates[0])
    probe = np.where(mask_t, np.random.default_rng(seed).choice(np.float32([-1, 1]), size=mask_t.shape), 0)
    stack = np.stack([np.where(mask_t, brightness, 0), probe.astype(np.float32)])
    scores, noise_levels = [], []

    def trial(lam):
        return ss_recover(stack, mask_t, lam=lam, weights=weights_t, tol=tol, workers=1, fireflies=False)

    for fit in imap_tasks(trial, candidates, workers=workers):
        residual = (fit[:-1] - stack[:-1])[:, mask_t]
        if weights_t is not None:
            residual = residual * np.sqrt(weights_t[mask_t])
        trace = float(np.dot(probe[mask_t], fit[-1][mask_t]))
        squares = float(np.sum(residual.astype(np.float64) ** 2))
        scores.append(n * squares / max(n - trace, 1.0) ** 2)
        noise_levels.append(np.sqrt(squares / max(n - trace, 1.0)))
    best = min(scores)
    chosen = next(k for k, score in enumerate(scores) if score <= best * (1 + tolerance))
    if noise_levels[chosen] < noise_floor:
        # GCV smooths even noise-free samples a little (the spline's own misfit looks like noise): below
        # what a display shows, interpolate
        chosen = 0
    return float(candidates[chosen])


def firefly_weights(values: np.ndarray, mask: np.ndarray, *, threshold: float = 1.0, floor: float = 1e-2,
                    radius: int = 2, workers: int | None = None) -> np.ndarray:
    """Per-sample confidence: low for samples far brighter than their neighbourhood.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values (display-like ones: the ``floor`` is in their units).
    mask : (H, W) bool array
        True where a pixel was rendered.
    threshold : float, optional
        The Cauchy scale ``k``: a sample brighter than the brightest of its
        neighbours by ``k`` times their range keeps half its weight.
    floor : float, optional
        Added to the neighbours' range, so that a flat neighbourhood does not
        make every slightly brighter sample an outlier.
    radius : int, optional
        Half-size of the square neighbourhood, in pixels.
    workers : int, optional
        Threads (default: ``CVR_THREADS`` or the CPU count).

    Returns
    -------
    (H, W) float32 array
        In (0, 1] at rendered pixels, 1 elsewhere.
    """
    brightness = np.asarray(values, dtype=np.float32).mean(axis=0)
    mask = np.asarray(mask, dtype=bool)
    # local (the square around each pixel): row slabs in threads, the same bits as one pass
    return map_row_slabs(lambda b, m: _firefly_weights(b, m, threshold, floor, radius), (brightness, mask),
                         halo=radius, workers=workers)


def _firefly_weights(brightness, mask, threshold, floor, radius):
    brightest = ring_maximum(np.where(mask, brightness, -np.inf), radius)
    darkest = -ring_maximum(np.where(mask, -brightness, -np.inf), radius)
    judged = mask & np.isfinite(brightest)
    excess = np.where(judged, brightness - brightest, 0)
    spread = np.where(judged, brightest - darkest, 0) + np.float32(floor)
    ratio = np.maximum(excess, 0) / spread / np.float32(threshold)
    return (1 / (1 + ratio * ratio)).astype(np.float32)


def ring_maximum(a: np.ndarray, radius: int) -> np.ndarray:
    """The largest of the other pixels of each pixel's ``(2 radius + 1)^2`` square of an ``(H, W)`` image
    (-inf past the border).

    The square without its centre is the rows above and below (a row maximum,
    then shifted rows) and the centre row's pixels left and right (shifted
    columns): a few passes where a 2-D footprint filter takes 25 reads a pixel
    (exactly ``ndimage.maximum_filter`` with that footprint, in fewer passes).
    """
    height, width = a.shape
    rows = sliding_maximum(a, radius, axis=-1)
    out = np.full_like(a, -np.inf)
    for shift in range(1, radius + 1):
        if shift < height:
            np.maximum(out[shift:], rows[:-shift], out=out[shift:])
            np.maximum(out[:-shift], rows[shift:], out=out[:-shift])
        if shift < width:
            np.maximum(out[:, shift:], a[:, :-shift], out=out[:, shift:])
            np.maximum(out[:, :-shift], a[:, shift:], out=out[:, :-shift])
    return out
