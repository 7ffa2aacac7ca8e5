"""CS-Gradient: Fourier-domain l1 recovery of the image gradient, then a Poisson
solve (Sec. 3.1.3).

1. The horizontal and vertical differences ``x1 = x[i, j+1] - x[i, j]`` and
   ``x2 = x[i+1, j] - x[i, j]`` are measured where both pixels were rendered
   (the method needs each sample's neighbours: :func:`gradient_sampling_mask`
   builds such masks, and a benchmark must count those pixels in the cost).
2. Each component is recovered by ``min ||F x_k||_1  s.t.  S_k x_k = y_k``
   (``F`` the unitary 2-D DFT, a partial-Fourier system incoherent with point
   samples), solved by PDHG (:mod:`solvers._numerics.pdhg`, its default step rule) until the l1
   objective stops falling (relative decrease below ``tol`` over 25 steps).
3. The image is integrated by the Poisson equation ``laplace(x) = div(x1, x2)``
   on the missing pixels with Dirichlet values at the rendered ones (Perez et
   al. 2003; Neumann at the frame border), solved by conjugate gradients to a
   relative residual of ``1e-6``.
"""

from __future__ import annotations

import numpy as np

from .._numerics import linops
from .._numerics.fill import push_pull_fill
from .._numerics.pdhg import pdhg


def gradient_sampling_mask(locations: np.ndarray) -> np.ndarray:
    """Each sample location plus its right and lower neighbours (what the method renders)."""
    from scipy import ndimage  # not at the top: solvers._numerics.filters says why

    locations = np.asarray(locations, dtype=bool)
    structure = np.zeros((3, 3), dtype=bool)
    structure[1, 1] = structure[1, 2] = structure[2, 1] = True  # the pixel, its right and lower neighbours
    return ndimage.binary_dilation(locations, structure=structure)


def _fourier_l1(samples: np.ndarray, known: np.ndarray, tol: float, maxiter: int) -> np.ndarray:
    """``min ||F v||_1  s.t.  v = samples on known`` for a ``(C, H, W)`` stack."""
    def K(v, out=None):
        return np.fft.fft2(v, norm="ortho")

    def KT(z, out=None):
        return np.fft.ifft2(z, norm="ortho").real

    def project_unit_modulus(z, sigma, rows):
        return z / np.maximum(1.0, np.abs(z))

    start = np.where(known, samples, 0.0)
    v, _, _ = pdhg(
        start, np.zeros(start.shape, dtype=np.complex128),
        K=K, KT=KT,
        prox_g=lambda v, tau: np.where(known, samples, v),
        prox_fstar=project_unit_modulus,
        norm_K2=1.0,
        objective=lambda v: float(np.abs(K(v)).sum()),
        tol=tol, maxiter=maxiter,
    )
    return v


def poisson_integrate(gradient: np.ndarray, values: np.ndarray, mask: np.ndarray, *,
                      rtol: float = 1e-6, maxiter: int = 2000) -> np.ndarray:
    """Least-squares integration: ``min ||grad x - g||^2`` with ``x = values`` on ``mask``.

    Its normal equations on the missing pixels are the Poisson equation
    ``grad^T grad x = grad^T g`` with Dirichlet data at the rendered pixels.
    """
    free = (~mask).astype(np.float64)
    fixed = np.where(mask, values, 0.0)

    def A(v):
        return free * linops.grad_adjoint(linops.grad(free * v))

    b = free * linops.grad_adjoint(gradient - linops.grad(fixed))
    x = free * push_pull_fill(values, mask)
    r = b - A(x)
    p = r.copy()
    rr = float(np.vdot(r, r))
    b_norm = np.sqrt(float(np.vdot(b, b))) + 1e-30
    for _ in range(maxiter):
        if np.sqrt(rr) <= rtol * b_norm:
            break
        ap = A(p)
        alpha = rr / max(float(np.vdot(p, ap)), 1e-300)
        x += alpha * p
        r -= alpha * ap
        rr_new = float(np.vdot(r, r))
        p = r + (rr_new / rr) * p
        rr = rr_new
    return fixed + free * x


def cs_gradient_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    tol: float = 1e-4,
    maxiter: int = 1500,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values, mask
        As for :func:`solvers.methods.tv.tv_recover`. Only pairs of horizontally or
        vertically adjacent rendered pixels carry gradient information.
    tol, maxiter
        Stopping rule of the Fourier l1 recoveries.

    Returns
    -------
    (C, H, W) float32 array
        The integrated image; the rendered pixels keep their values (they are
        the Poisson solve's Dirichlet data).

    Notes
    -----
    A baseline of [1]_ (Sec. 3.1.3); call it through :func:`solvers.recover`
    (``"cs-gradient"``). Render masks for it with
    :func:`gradient_sampling_mask`.

    References
    ----------
    .. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
       Graphics Forum 34(3), 2015.
    .. [2] P. Perez, M. Gangnet and A. Blake, "Poisson image editing", ACM
       Trans. Graphics 22(3) (SIGGRAPH 2003).
    """
    values = np.asarray(values, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    data = np.where(mask, values, 0.0)
    measured = linops.grad(data)
    known_x = np.zeros_like(mask)
    known_x[:, :-1] = mask[:, :-1] & mask[:, 1:]
    known_y = np.zeros_like(mask)
    known_y[:-1, :] = mask[:-1, :] & mask[1:, :]
    gradient = np.stack([
        _fourier_l1(measured[0], known_x, tol, maxiter) if known_x.any() else np.zeros_like(data),
        _fourier_l1(measured[1], known_y, tol, maxiter) if known_y.any() else np.zeros_like(data),
    ])
    # forward differences are zero across the last column / row by definition
    gradient[0][..., :, -1] = 0
    gradient[1][..., -1, :] = 0
    return poisson_integrate(gradient, data, mask).astype(np.float32)
