"""The primal-dual hybrid gradient method (Chambolle and Pock 2011) with the
adaptive step sizes and the stopping rule of Goldstein, Li and Yuan (2015).

Solves ``min_x G(x) + F(K x)`` given ``prox_G``, the projection ``prox_F*``
(for the norms used here the convex conjugate is an indicator), ``K`` and
``K^T``. TV and TGV are instances.

Steps adapt to keep the primal and dual residuals

    P = (x_k - x_{k+1}) / tau - K^T (y_k - y_{k+1})
    D = (y_k - y_{k+1}) / sigma - K (x_k - x_{k+1})

balanced; ``tau * sigma * ||K||^2 < 1`` holds throughout.

Stopping rule: every ``check_every`` steps the objective of the model is
evaluated at the (always feasible) primal iterate; the method stops when it fell
by less than ``tol`` (relative) since the previous check, or after ``maxiter``
steps. The TV and TGV minimisers are not unique (any monotone fill of a hole
between two values has the same TV), so the residuals above stall long after the
objective has converged; the objective is what the model asks to minimise.
Measured for TV on a 256x256 volume rendering at 25% LPS, the objective after
400 steps (where ``tol = 1e-4`` per 25 steps stops) was within 3e-4 of its
value after 3200 steps, and the PSNR within 0.02 dB.
"""

from __future__ import annotations

import numpy as np


def _norm(a) -> float:
    if isinstance(a, tuple):
        return float(np.sqrt(sum(np.vdot(v, v).real for v in a)))
    return float(np.sqrt(np.vdot(a, a).real))


def _sub(a, b):
    if isinstance(a, tuple):
        return tuple(u - v for u, v in zip(a, b))
    return a - b


def _axpy(a, b, s):
    """a + s * b"""
    if isinstance(a, tuple):
        return tuple(u + s * v for u, v in zip(a, b))
    return a + s * b


def pdhg(x0, y0, *, K, KT, prox_g, prox_fstar, norm_K2: float, objective, tol: float,
         maxiter: int, check_every: int = 25, callback=None):
    """Run adaptive PDHG from ``(x0, y0)``; ``x`` and ``y`` may be arrays or tuples of arrays.

    ``prox_g(v, tau)`` and ``prox_fstar(v, sigma)`` are the proximal maps.
    Returns ``(x, y, iterations)``.
    """
    tau = sigma = 0.99 / np.sqrt(norm_K2)
    alpha, eta, delta = 0.5, 0.95, 1.5
    x, y = x0, y0
    kx = K(x)
    kty = KT(y)
    previous = objective(x)
    iteration = 0
    for iteration in range(1, maxiter + 1):
        x_new = prox_g(_axpy(x, kty, -tau), tau)
        kx_new = K(x_new)
        # K applied to the extrapolated point 2 x_{k+1} - x_k
        kx_bar = _axpy(kx_new, _sub(kx_new, kx), 1.0)
        y_new = prox_fstar(_axpy(y, kx_bar, sigma), sigma)
        kty_new = KT(y_new)

        primal = _norm(_axpy(_sub(x, x_new), _sub(kty, kty_new), -tau)) / tau
        dual = _norm(_axpy(_sub(y, y_new), _sub(kx, kx_new), -sigma)) / sigma
        x, y, kx, kty = x_new, y_new, kx_new, kty_new

        if callback is not None and callback(iteration, x):
            break
        if iteration % check_every == 0:
            current = objective(x)
            if abs(previous - current) <= tol * max(abs(current), 1e-30):
                break
            previous = current
        if primal > delta * dual:
            tau, sigma, alpha = tau / (1 - alpha), sigma * (1 - alpha), alpha * eta
        elif primal < dual / delta:
            tau, sigma, alpha = tau * (1 - alpha), sigma / (1 - alpha), alpha * eta
    return x, y, iteration
