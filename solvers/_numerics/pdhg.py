"""The primal-dual hybrid gradient method (Chambolle and Pock 2011): two rules for
its step sizes (one of them Goldstein, Li and Yuan's, 2015), and a stopping rule
on the objective.

Solves ``min_x G(x) + F(K x)`` given ``prox_G``, the projection ``prox_F*``
(for the norms used here the convex conjugate is an indicator), ``K`` and
``K^T``. TV with a noise tolerance (:mod:`solvers.methods.tv`), CS-Wavelet
(:mod:`solvers.methods.cs_wavelet`) and CS-Gradient's Fourier l1 problems
(:mod:`solvers.methods.cs_gradient`) are instances; TV with the rendered pixels
kept exactly takes the same steps blocked (:mod:`solvers._numerics.tv_steps`).

Two rules set the step sizes, both with ``tau * sigma * ||K||^2 = 0.98``:

- ``"adaptive"`` (Goldstein, Li and Yuan; the comparison): the steps adapt to keep the
  primal and dual residuals

      P = (x_k - x_{k+1}) / tau - K^T (y_k - y_{k+1})
      D = (y_k - y_{k+1}) / sigma - K (x_k - x_{k+1})

  balanced, by a factor that shrinks with every change.
- ``"moved"`` (the default): at every check the ratio ``tau / sigma`` moves towards
  how far the iterates went since the last one, ``||x_k - x_{k-25}|| /
  ||y_k - y_{k-25}||`` (a geometric mean of that and the ratio before, weight
  ``RATIO_SMOOTHING``), from a given ratio (``START_RATIO`` unless told: TV
  starts from its fill's, :func:`solvers.methods.tv.dual_start`). Why: PDHG's error bound after
  ``N`` steps, ``(||x_0 - x*||^2 / tau + ||y_0 - y*||^2 / sigma) / N``, is
  smallest for ``tau / sigma = ||x_0 - x*|| / ||y_0 - y*||`` (at a fixed
  ``tau sigma``), which the distances moved estimate. For TV the
  primal starts near its solution (a pull-push fill) and the dual far from it
  (``y* = grad x* / |grad x*|``, of magnitude 1 wherever the image varies), so
  the dual must take the longer steps. PDLP (Applegate et al. 2021) sets its
  "primal weight" so that ``tau / sigma`` is the squared ratio of the
  distances moved. The plain ratio, the bound's, is used here: the squared
  one, like a ratio fixed small, drives TV to a lower TV norm in fewer steps
  but to another of its minimisers (they are not unique), one farther from
  the image. The ratio is updated at the checks
  only, where the distances moved are long enough to say which way to go.
  Step counts of the two rules: ``benchmarks/recovery.py``
  (docs/benchmarks/recovery.md).

Stopping rule: every ``check_every`` steps the objective of the model is
evaluated at the (always feasible) primal iterate; the method stops when it fell
by less than ``tol`` (relative) since the previous check, or after ``maxiter``
steps. TV's minimisers are not unique (any monotone fill of a hole between two
values has the same TV), so the residuals above stall long after the objective
has converged; the objective is what the model asks to minimise.

Cost: every step works in place on buffers made once, in the dtype of the
iterates (step sizes are Python floats, which numpy 2 does not let promote
float32 arrays to float64); elementwise passes run in threads on pieces that
stay in cache.

References: A. Chambolle and T. Pock, "A first-order primal-dual algorithm for
convex problems with applications to imaging", J. Math. Imaging Vis. 40, 2011;
T. Goldstein, M. Li and X. Yuan, "Adaptive primal-dual splitting methods for
statistical learning and image processing", NeurIPS 2015; D. Applegate et al.,
"Practical large-scale linear programming using primal-dual hybrid gradient",
NeurIPS 2021.
"""

from __future__ import annotations

import numpy as np

from .parallel import for_row_slabs, map_pieces

#: dual values per slab of the dual step: few enough for a slab's three passes to share the cache, many
#: enough that numpy's cost per call stays small against the work
_DUAL_SLAB = 1 << 20


def _parts(a) -> tuple:
    return a if isinstance(a, tuple) else (a,)


def _like(a):
    if isinstance(a, tuple):
        return tuple(np.empty_like(v) for v in a)
    return np.empty_like(a)


def _copy(a):
    if isinstance(a, tuple):
        return tuple(v.copy() for v in a)
    return a.copy()


def _residual_norm(old, new, op_old, op_new, step) -> float:
    """``||(old - new) - step (op_old - op_new)|| / step``."""
    def piece(o, n, po, pn):
        r = pn - po
        r *= step
        r += o
        r -= n
        return float(np.vdot(r, r).real)

    total = sum(sum(map_pieces(piece, parts)) for parts in zip(_parts(old), _parts(new), _parts(op_old),
                                                                   _parts(op_new)))
    return float(np.sqrt(total)) / step


def _descend(x, kty, tau, out):
    """``out = x - tau K^T y``"""
    def piece(a, b, o):
        np.multiply(b, -tau, out=o)
        o += a

    for parts in zip(_parts(x), _parts(kty), _parts(out)):
        map_pieces(piece, parts)


def _dual_step(y, kx_new, kx, sigma, prox_fstar, out, residual: bool = True) -> float:
    """``out = prox_F*(y + sigma K (2 x_{k+1} - x_k))``; returns the dual residual ``||D||`` (0 unless ``residual``).

    Done on row slabs small enough to stay in cache, in threads: the three
    passes over the dual variable (step, projection, residual) cost the memory
    traffic of one. ``prox_fstar`` must therefore act on each pixel alone; it
    is told which rows (``rows``, an index of the dual's last two axes) it sees.
    """
    single = not isinstance(y, tuple)
    ys, kns, ks, outs = _parts(y), _parts(kx_new), _parts(kx), _parts(out)
    height = ys[0].shape[-2]
    rows_per_slab = max(1, _DUAL_SLAB // max(1, sum(p.size for p in ys) // height))

    def slab(lo, hi):
        total = 0.0
        for top in range(lo, hi, rows_per_slab):
            rows = (Ellipsis, slice(top, min(top + rows_per_slab, hi)), slice(None))
            for a, kn, k, o in zip(ys, kns, ks, outs):
                np.subtract(kn[rows], k[rows], out=o[rows])
                o[rows] += kn[rows]
                o[rows] *= sigma
                o[rows] += a[rows]
            step = tuple(o[rows] for o in outs)
            projected = _parts(prox_fstar(step[0] if single else step, sigma, rows))
            for a, kn, k, o, stepped, p in zip(ys, kns, ks, outs, step, projected):
                if p is not stepped:
                    o[rows] = p
                if not residual:
                    continue
                r = k[rows] - kn[rows]
                r *= -sigma
                r += a[rows]
                r -= o[rows]
                total += float(np.vdot(r, r).real)
        return total

    return float(np.sqrt(sum(for_row_slabs(slab, height)))) / sigma


#: Goldstein, Li and Yuan's constants: first adaptivity, its decay, the residual ratio that triggers a change
ALPHA, ETA, DELTA = 0.5, 0.95, 1.5


def initial_steps(norm_K2: float) -> tuple[float, float, float]:
    """``(tau, sigma, alpha)`` to start from: equal steps with ``tau sigma ||K||^2 = 0.98``."""
    step = 0.99 / float(np.sqrt(norm_K2))
    return step, step, ALPHA


def adapt_steps(tau: float, sigma: float, alpha: float, primal: float, dual: float) -> tuple[float, float, float]:
    """The next ``(tau, sigma, alpha)``: shift weight to the larger residual, by a shrinking factor."""
    if primal > DELTA * dual:
        return tau / (1 - alpha), sigma * (1 - alpha), alpha * ETA
    if primal < dual / DELTA:
        return tau * (1 - alpha), sigma / (1 - alpha), alpha * ETA
    return tau, sigma, alpha


#: ``tau / sigma`` where the ``"moved"`` rule starts (the equal steps' ratio is 1)
START_RATIO = 0.04
#: weight of the newest measurement in the ``"moved"`` rule's ratio (the rest: the ratio before it)
RATIO_SMOOTHING = 0.5


def steps_for_ratio(norm_K2: float, ratio: float) -> tuple[float, float]:
    """``(tau, sigma)`` with ``tau / sigma = ratio`` and ``tau sigma ||K||^2 = 0.98``."""
    product = 0.98 / norm_K2
    return float(np.sqrt(product * ratio)), float(np.sqrt(product / ratio))


def next_ratio(ratio: float, primal_moved: float, dual_moved: float, smoothing: float = RATIO_SMOOTHING) -> float:
    """The ``"moved"`` rule: ``tau / sigma`` towards ``primal_moved / dual_moved`` (kept where either is 0)."""
    if not (primal_moved > 0 and dual_moved > 0):
        return ratio
    return float(np.exp(smoothing * np.log(primal_moved / dual_moved) + (1 - smoothing) * np.log(ratio)))


def _squared_distance(p, q) -> float:
    difference = p - q
    return float(np.vdot(difference, difference).real)


def distance(a, b) -> float:
    """``||a - b||`` of arrays or tuples of arrays, in threaded pieces, neither written."""
    return float(np.sqrt(sum(sum(map_pieces(_squared_distance, pair)) for pair in zip(_parts(a), _parts(b)))))


def moved_since(now, then) -> float:
    """``||now - then||`` (arrays or tuples of arrays), then ``then`` set to ``now``."""
    def piece(n, t):
        moved = _squared_distance(n, t)
        t[...] = n  # while the piece is in cache
        return moved

    return float(np.sqrt(sum(sum(map_pieces(piece, pair)) for pair in zip(_parts(now), _parts(then)))))


def converged(previous: float, current: float, tol: float) -> bool:
    """The stopping rule: the objective fell by at most ``tol`` (relative) since the last check."""
    return abs(previous - current) <= tol * max(abs(current), 1e-30)


STEP_RULES = ("adaptive", "moved")


def pdhg(x0, y0, *, K, KT, prox_g, prox_fstar, norm_K2: float, objective, tol: float,
         maxiter: int, check_every: int = 25, step_rule: str = "moved", ratio: float = START_RATIO, callback=None):
    """Run PDHG from ``(x0, y0)``; ``x`` and ``y`` may be arrays or tuples of arrays.

    ``K(x, out)`` and ``KT(y, out)`` return the operator applied to their
    argument, written into ``out`` (arrays shaped like their result, owned by
    this function) or not. ``prox_g(v, tau)`` and ``prox_fstar(v, sigma, rows)``
    are the proximal maps; they may overwrite ``v``. ``prox_fstar`` acts on each
    dual value alone and is given row slabs: ``v`` is ``y[rows]``. ``step_rule``
    is one of ``STEP_RULES`` (see the module docstring), ``ratio`` the ``"moved"``
    rule's first ``tau / sigma``. ``callback(k, x)`` sees the
    iterate only during the call. Returns ``(x, y, iterations)``.
    """
    if step_rule not in STEP_RULES:
        raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
    adaptive = step_rule == "adaptive"
    if adaptive:
        tau, sigma, alpha = initial_steps(norm_K2)
    else:
        tau, sigma = steps_for_ratio(norm_K2, ratio)
        x_then, y_then = _copy(x0), _copy(y0)
    x, y = x0, y0
    kx = K(x, None)
    kty = KT(y, None)
    # the other half of each pair: written by the next step while the current one is read
    x_next, y_next, kx_next, kty_next = _like(x), _like(y), _like(kx), _like(kty)
    previous = objective(x)
    iteration = 0
    for iteration in range(1, maxiter + 1):
        # x_{k+1} = prox_G(x_k - tau K^T y_k)
        _descend(x, kty, tau, x_next)
        x_new = prox_g(x_next, tau)
        kx_new = K(x_new, kx_next)
        # y_{k+1} = prox_F*(y_k + sigma K (2 x_{k+1} - x_k))
        dual = _dual_step(y, kx_new, kx, sigma, prox_fstar, y_next, residual=adaptive)
        y_new = y_next
        kty_new = KT(y_new, kty_next)
        primal = _residual_norm(x, x_new, kty, kty_new, tau) if adaptive else 0.0  # only the adaptive rule reads them
        # the arrays of step k become the buffers of step k + 2
        x_next, y_next, kx_next, kty_next = x, y, kx, kty
        x, y, kx, kty = x_new, y_new, kx_new, kty_new

        if callback is not None and callback(iteration, x):
            break
        if iteration % check_every == 0:
            current = objective(x)
            if converged(previous, current, tol):
                break
            previous = current
            if not adaptive:
                ratio = next_ratio(ratio, moved_since(x, x_then), moved_since(y, y_then))
                tau, sigma = steps_for_ratio(norm_K2, ratio)
        if adaptive:
            tau, sigma, alpha = adapt_steps(tau, sigma, alpha, primal, dual)
    return x, y, iteration
