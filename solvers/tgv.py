"""TGV: second-order total generalized variation (Bredies, Kunisch, Pock 2010),
beyond the paper.

Solves

    min_{x, w}  alpha1 ||grad x - w||_1 + alpha0 ||E w||_1
    subject to  ||S x - y||_2 <= eps

where ``E w`` is the symmetrised gradient of the vector field ``w``. Where the
image is smooth, ``w`` follows its gradient and only the change of slope costs
(no staircasing on ramps); at an edge ``w`` lets go and the jump costs like TV.
Both norms are isotropic and colour-coupled (see :mod:`solvers.tv`).

``huber`` > 0 replaces the second-order norm by its Huber smoothing (quadratic
below ``huber``, linear above): small curvature is then penalised like the
spline energy of SS, large curvature like TGV. Measured at 256x256 with LPS masks it
scored 69.4 vs 65.9 dB (smooth volume, 20% kept) and 80.9 vs 77.1 dB (50%) over
plain TGV, and 37.26 vs 37.30 dB on the hard-edged isosurface: a gain on smooth
images at no cost on edges. The
default ``huber=0.02`` is in units of pixel-value change per pixel squared.

Solver: PDHG (:mod:`solvers.pdhg`, its ``"moved"`` step sizes) on ``(x, w)``, stopped by its
objective rule at ``tol`` (relative decrease over 25 steps); started from the SS solution (a convex
problem, so the start changes the time, not the minimiser). The step rule took 675 and 650
steps on the 400x300 Cycles cloud and hard edges at 20% (Goldstein's adaptive steps: 1200 and
775), the display PSNR the same to 0.001 dB.
"""

from __future__ import annotations

import numpy as np

from . import data_constraint, linops
from .pdhg import pdhg
from .ss import ss_recover
from .tv import project_dual_ball

# E w is stored as (e_xx, e_yy, sqrt(2) e_xy), so that its Euclidean norm is the
# Frobenius norm of the symmetric tensor and PDHG can pair it plainly.
_OFF_DIAGONAL = np.array([1.0, 1.0, np.sqrt(2.0)], dtype=np.float32).reshape(3, 1, 1, 1)


def _sym_grad(w):
    return linops.sym_grad(w) * _OFF_DIAGONAL


def _sym_grad_adjoint(q):
    # linops.sym_grad_adjoint(e) is E^T diag(1, 1, 2) e, and diag(1, 1, sqrt 2) = diag(1, 1, 2) / _OFF_DIAGONAL
    return linops.sym_grad_adjoint(q / _OFF_DIAGONAL)


def tgv_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    alpha: tuple[float, float] = (1.0, 2.0),
    huber: float = 0.02,
    eps: float = 0.0,
    tol: float = 1e-4,
    maxiter: int = 5000,
    x0: np.ndarray | None = None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values, mask
        As for :func:`solvers.tv.tv_recover`.
    alpha : (float, float), optional
        ``(alpha1, alpha0)``: weights of the first- and second-order terms. With
        exact data only their ratio matters; 2 is the usual choice.
    huber : float, optional
        Huber threshold of the second-order term; 0 gives plain TGV.
    eps, tol, maxiter, callback
        As for :func:`solvers.tv.tv_recover`.
    x0 : (C, H, W) array, optional
        Starting image; default the SS recovery.
    """
    alpha1, alpha0 = (float(a) for a in alpha)
    if alpha1 <= 0 or alpha0 <= 0:
        raise ValueError(f"TGV weights must be positive, got {alpha}")
    if huber < 0:
        raise ValueError(f"huber must be >= 0, got {huber}")
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, np.float32(0))
    x = ss_recover(data, mask, lam=1e-2, fireflies=False) if x0 is None else np.asarray(x0, dtype=np.float32).copy()
    project_data = data_constraint.projector(data, mask, eps)
    x = project_data(x, x)
    w = linops.grad(x)
    p = np.zeros_like(w)
    q = np.zeros((3,) + x.shape, dtype=np.float32)

    def huber_norm(v, threshold):
        magnitude = np.sqrt((v.astype(np.float64) ** 2).sum(axis=(0, 1)))
        if threshold <= 0:
            return float(magnitude.sum())
        return float(np.where(magnitude <= threshold, magnitude ** 2 / (2 * threshold),
                              magnitude - threshold / 2).sum())

    def objective(primal):
        xx, ww = primal
        return alpha1 * huber_norm(linops.grad(xx) - ww, 0) + alpha0 * huber_norm(_sym_grad(ww), huber)

    def K(primal, out):
        xx, ww = primal
        p_out = linops.grad(xx, None if out is None else out[0])
        p_out -= ww
        return p_out, _sym_grad(ww)

    def KT(dual, out):
        pp, qq = dual
        return linops.grad_adjoint(pp, None if out is None else out[0]), _sym_grad_adjoint(qq) - pp

    def prox_g(primal, tau):
        xx, ww = primal
        return project_data(xx, xx), ww

    def prox_fstar(dual, sigma, rows):
        pp, qq = dual
        if huber > 0:
            # conjugate of the Huber function: a ball plus a quadratic term
            qq *= 1.0 / (1.0 + sigma * huber / alpha0)
        return (project_dual_ball(pp, "isotropic", alpha1, out=pp),
                project_dual_ball(qq, "isotropic", alpha0, out=qq))

    (x, _), _, _ = pdhg(
        (x, w), (p, q),
        K=K, KT=KT, prox_g=prox_g, prox_fstar=prox_fstar,
        norm_K2=12.0, objective=objective, tol=tol, maxiter=maxiter,
        callback=None if callback is None else (lambda k, primal: callback(k, primal[0])),
    )
    return x
