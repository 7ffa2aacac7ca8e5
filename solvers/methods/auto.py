"""Auto: the method chosen for the frame by cross-validation on its own samples.

No one model wins everywhere on Cycles renders (docs/benchmarks/recovery.md):
SS and the spline + TV ``hybrid`` on smooth volumes with noisy samples, the
triharmonic interpolation on noise-free ones, TV on hard edges and
path-traced light, the hybrid or the triharmonic on fine texture. Which of them a frame needs can be read from the
frame: hold out a share ``h`` of the rendered pixels, recover the frame from
the others with each candidate ``M``, and keep the one that predicts the
held-out values best,

    M* = argmin_M  sum_{p in H} |M(y restricted to S \\ H)(p) - y(p)|^2,

``H`` the held-out pixels, ``S`` the rendered ones, the sum leaving out the
largest ``trim`` share of its terms (default 0.5%): holding a sample out can
take the only sample of a thin structure (a lamp's edge, a highlight), which
no model then predicts, and a handful of such terms would otherwise decide
the whole sum. Noise in ``y``
adds the same expected amount to every candidate's error, so the ranking is
that of the error against the noise-free image (the idea behind SS's own GCV
weight). SS's weight is chosen once, from all the samples, so that the spline
scored is the one that recovers the frame. The chosen method then recovers the
frame from all its samples.

One thing the held-out error does not see: an exact interpolator keeps the
noise of every rendered pixel, where SS smooths it, and yet it can predict
held-out noisy samples better than SS does while recovering a worse frame. So
exact interpolators are scored only where GCV's weight is at most
``EXACT_UP_TO`` (converged samples, and noisy ones whose noise is below GCV's
floor); noisier samples get a larger weight. The other way round, where the
samples count as noise-free (the weight at most ``EXACT_UP_TO``), every
rendered pixel keeps its value whichever method was chosen: SS's small weight
would otherwise leave its spline slightly off samples that are right.

Cost: the choice runs every candidate once, on the whole frame up to
``tiles * tile**2`` pixels and on ``tiles`` windows of ``tile x tile`` pixels
spread over larger frames (centred in the cells of a grid: corners are often
empty background), so what the scoring costs does not grow with the frame's
size; the windows are scored side by side, each on one thread. Candidates
are scored a level at a time, cheapest first (SS and the triharmonic side by
side), and each level must beat the best before it by ``tie`` (relative; by
default 5% of the error) to be kept; the first that does not ends the walk,
so a smooth frame never pays for TV. How often the choice is the best method,
and what it costs: ``benchmarks/recovery.py`` (docs/benchmarks/recovery.md).
"""

from __future__ import annotations

import numpy as np

from .. import masks, noise
from .._numerics.parallel import imap_tasks

#: candidates in order of cost, a level at a time (a tuple: alternatives scored side by side); a later
#: one is kept only if it predicts clearly better
CANDIDATES = (("ss", "triharmonic"), "hybrid", "tv")

#: candidates that keep every rendered value as it is, noise and all: scored only on samples that SS's
#: weight (GCV's) smooths at most by ``EXACT_UP_TO``
EXACT_INTERPOLATORS = ("triharmonic",)
EXACT_UP_TO = 3e-2


def windows(shape, tile: int, tiles: int) -> list[tuple[slice, slice]]:
    """The whole frame if it has at most ``tiles * tile**2`` pixels, else ``tiles`` windows on a grid."""
    height, width = shape
    if height * width <= tiles * tile * tile:
        return [(slice(0, height), slice(0, width))]
    across = int(np.ceil(np.sqrt(tiles)))
    down = int(np.ceil(tiles / across))
    tile_h, tile_w = min(tile, height), min(tile, width)
    # centred in the cells of a down x across grid: corners are often empty background
    rows = np.clip(((np.arange(down) + 0.5) * height / down - tile_h / 2).astype(int), 0, height - tile_h)
    columns = np.clip(((np.arange(across) + 0.5) * width / across - tile_w / 2).astype(int), 0, width - tile_w)
    return [(slice(y, y + tile_h), slice(x, x + tile_w)) for y in rows for x in columns][:tiles]


def held_out_error(method: str, values, mask, held, boxes, *, options: dict | None = None, trim: float = 0.0,
                   callback=None) -> float | None:
    """Mean squared error of ``method`` at the ``held`` pixels, recovered from the others, over ``boxes``.

    The largest ``trim`` share of the pixels' errors is left out of the mean.
    ``callback()`` is called after each window; returning True stops the scoring, and None is returned.
    """
    from ..recover import METHODS  # the registry imports this module

    options = dict(options or {})
    workers = options.get("workers")
    if "workers" in options:
        options["workers"] = 1  # the windows are solved side by side, each on one thread

    def window_errors(window):
        window_held = held[window]
        kept = mask[window] & ~window_held
        if not window_held.any() or not kept.any():
            return None
        target = values[(slice(None),) + window]
        difference = (METHODS[method](target, kept, **options) - target)[:, window_held]
        return np.einsum("cn,cn->n", difference, difference, dtype=np.float64)

    errors = []
    for found in imap_tasks(window_errors, boxes, workers=workers):
        if found is not None:
            errors.append(found)
        if callback is not None and callback():
            return None
    if not errors:
        return 0.0
    errors = np.sort(np.concatenate(errors))
    return float(errors[:len(errors) - int(trim * len(errors))].mean())


def _levels(candidates) -> list[tuple[str, ...]]:
    return [level if isinstance(level, tuple) else (level,) for level in candidates]


def candidate_names(candidates=CANDIDATES) -> list[str]:
    """The methods named in ``candidates``, levels flattened, cheapest first."""
    return [name for level in _levels(candidates) for name in level]


def choose_method(score, candidates=CANDIDATES, tie: float = 0.05) -> tuple[str, dict[str, float]]:
    """Walk ``candidates`` cheapest first; each must beat the best so far by ``tie`` (relative) to be kept.

    ``score(name)`` gives a candidate's held-out error (None to stop). A level
    of ``candidates`` is a name or a tuple of alternatives of about the same
    cost, all scored, the lowest error the level's. The walk ends at the first
    level that does not pay for its cost: on a smooth frame SS or the
    triharmonic is kept and TV never scored. Returns the choice and the errors
    scored, or the first candidate and the errors when ``score`` stopped.
    """
    errors: dict[str, float] = {}
    best = None
    for level in _levels(candidates):
        level_best = None
        for name in level:
            error = score(name)
            if error is None:
                return _levels(candidates)[0][0], errors
            errors[name] = error
            if level_best is None or error < errors[level_best]:
                level_best = name
        if best is None or errors[level_best] < errors[best] * (1 - tie):
            best = level_best
        else:
            break
    return best, errors


def _walk(values, mask, candidates, *, lam, tie, trim, tile, tiles, workers, callback, held=None):
    """``(method, errors, options per candidate)`` of :func:`choose_method` over ``candidates`` scored on
    ``held`` (with ``mask``), or, with ``mask`` None, on a complete lattice ``values`` thinned to every other
    pixel in both directions, the rest held out."""
    if mask is None:
        mask = np.ones(values.shape[1:], dtype=bool)
        held = np.ones(mask.shape, dtype=bool)
        held[0::2, 0::2] = False
    if lam != "auto" and lam > EXACT_UP_TO:
        # noisy samples (the spline smooths them): an exact interpolator would keep the noise
        smoothing = tuple(kept for kept in (tuple(name for name in level if name not in EXACT_INTERPOLATORS)
                                            for level in _levels(candidates)) if kept)
        candidates = smoothing or candidates
    options = {"ss": {"lam": lam, "workers": workers}, "hybrid": {"workers": workers},
               "triharmonic": {"workers": workers}}
    boxes = windows(mask.shape, tile, tiles)

    def score(name):
        return held_out_error(name, values, mask, held, boxes, options=options.get(name), trim=trim,
                              callback=None if callback is None else lambda: callback(0))

    # stopped while scoring: the cheapest candidate, which the same callback will stop in turn
    method, errors = choose_method(score, candidates, tie)
    return method, errors, options


def choose_on_lattice(lattice, *, candidates: tuple = CANDIDATES, lam: float = noise.LAMBDA_CANDIDATES[0],
                      perceptual: bool = True, tie: float = 0.05, trim: float = 0.005, tile: int = 96,
                      tiles: int = 4, workers: int | None = None) -> tuple[str, dict[str, float]]:
    """The method ``auto`` recovers denoised lattice samples with, chosen from one lattice of them.

    ``lattice`` is ``(h, w, C)``, every pixel rendered (one lattice of the
    frame's samples, channels last); the candidates are scored as
    ``auto_recover(..., hold_out="lattice")`` scores them, on recovering it
    from every other pixel of it (in the domain of :mod:`solvers.perceptual`
    for colour, ``perceptual``). Returns the choice and the errors scored.
    """
    from .. import perceptual as domain

    values = np.moveaxis(np.asarray(lattice, dtype=np.float32), -1, 0)
    if perceptual:
        values = domain.encode(values)
    method, errors, _ = _walk(values, None, candidates, lam=lam, tie=tie, trim=trim, tile=tile, tiles=tiles,
                              workers=workers, callback=None)
    return method, errors


def auto_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    candidates: tuple = CANDIDATES,
    lam: float | str = "auto",
    held_fraction: float = 0.1,
    tile: int = 192,
    tiles: int = 4,
    tie: float = 0.05,
    trim: float = 0.005,
    seed: int = 0,
    hold_out: str = "random",
    workers: int | None = None,
    report=None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack with the candidate that predicts held-out samples best.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values; entries outside ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    candidates : tuple, optional
        Methods to choose from, cheapest first (names of :func:`solvers.recover`;
        a tuple of names: alternatives of about the same cost, see :func:`choose_method`).
        Exact interpolators (``EXACT_INTERPOLATORS``) are left out where the
        samples are noisy (SS's weight ``lam`` above ``EXACT_UP_TO``); below
        it every rendered pixel keeps its value in the result.
    lam : float or "auto", optional
        SS's spline weight (:func:`solvers.methods.ss.ss_recover`), when SS is a candidate.
    held_fraction : float, optional
        Share of the rendered pixels held out to score the candidates.
    tile, tiles : int, optional
        Frames above ``tiles * tile**2`` pixels are scored on ``tiles`` windows of ``tile`` pixels.
    tie : float, optional
        Relative error by which a costlier candidate must beat the cheaper ones (:func:`choose_method`).
    trim : float, optional
        Share of the largest held-out errors left out of each candidate's score (:func:`held_out_error`).
    seed : int, optional
        Of the held-out draw (the same frame always gets the same choice).
    hold_out : {"random", "lattice"}, optional
        ``"random"``: a random ``held_fraction`` of the rendered pixels.
        ``"lattice"``, for samples on a lattice (denoised at its resolution): the
        frame's problem one octave down, as :func:`solvers.methods.guides.guide_gain`
        poses it: one complete lattice of the samples (``solvers.masks.lattice_in``)
        is thinned to every other pixel in both directions and the rest of it is
        held out, so each candidate is scored on the upsampling by two it is asked
        for (on ``tiles`` windows of ``tile`` lattice pixels). Random where the mask
        holds no lattice.
    workers : int, optional
        Threads for the spline's filters (SS and the hybrid).
    report : callable, optional
        ``report(method, errors)`` with the choice and every candidate's held-out error.
    callback : callable, optional
        Called as ``callback(step)``; passed to the chosen method's recovery
        (which calls it with its own arguments) and called with 0 while scoring.
        Returning True stops.

    Returns
    -------
    (C, H, W) float32 array
        The chosen method's recovery from all the samples. Where the samples
        count as noise-free (SS's weight at most ``EXACT_UP_TO``) every
        rendered pixel keeps its value.

    Notes
    -----
    The choice is a cross-validation on the frame itself (the module
    docstring gives the criterion): the same frame, samples and ``seed``
    always give the same choice. Call it through :func:`solvers.recover`
    (``"auto"``, the default method).

    Examples
    --------
    >>> import numpy as np
    >>> from cvr.solvers import masks, synthetic
    >>> image = np.moveaxis(synthetic.volume_image((48, 64)), -1, 0)
    >>> mask = masks.lps_mask((48, 64), 0.25)
    >>> chosen = []
    >>> x = auto_recover(np.where(mask, image, 0), mask, report=lambda method, errors: chosen.append(method))
    >>> chosen[0] in ("ss", "triharmonic"), x.shape
    (True, (3, 48, 64))
    """
    from ..recover import METHODS

    names = candidate_names(candidates)
    unknown = [name for name in names if name not in METHODS or name == "auto"]
    if unknown or not names:
        raise ValueError(f"candidates must name recovery methods other than auto, got {candidates!r}")
    if not 0 < held_fraction < 1:
        raise ValueError(f"held_fraction must be between 0 and 1, got {held_fraction}")
    if not 0 <= trim < 1:
        raise ValueError(f"trim must be at least 0 and below 1, got {trim}")
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    if lam == "auto" and ("ss" in names or any(name in EXACT_INTERPOLATORS for name in names)):
        # chosen once from all the samples: scored on fewer, GCV could choose another weight than the final SS's
        lam = noise.gcv_lambda(values, mask, workers=workers)
    if hold_out not in ("random", "lattice"):
        raise ValueError(f"hold_out must be 'random' or 'lattice', got {hold_out!r}")
    lattice = masks.lattice_in(mask) if hold_out == "lattice" else None
    if lattice is not None:
        factor, row, column = lattice
        method, errors, options = _walk(values[:, row::factor, column::factor], None, candidates, lam=lam, tie=tie,
                                        trim=trim, tile=tile // 2, tiles=tiles, workers=workers, callback=callback)
    else:
        method, errors, options = _walk(values, mask, candidates, lam=lam, tie=tie, trim=trim, tile=tile,
                                        tiles=tiles, workers=workers, callback=callback,
                                        held=mask & (np.random.default_rng(seed).random(mask.shape) < held_fraction))
    if report is not None:
        report(method, errors)
    extra = {"callback": callback} if callback is not None else {}
    recovered = METHODS[method](values, mask, **options.get(method, {}), **extra)
    if lam != "auto" and lam <= EXACT_UP_TO:
        # samples judged (nearly) noise-free, as for the exact interpolators: the rendered values stand
        recovered = np.where(mask, values, recovered)
    return recovered
