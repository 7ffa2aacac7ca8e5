"""SS: the variational spline of Sec. 3.3 (after Xu, Alvarado and Entezari 2012).

Find the spline ``f = sum_k c_k beta3(. - k)`` that minimises

    lambda ||f||^2_BL2 + sum_m (f(k_m) - y_m)^2                       (eq. 14)

with ``||f||^2_BL2 = <f_xx, f_xx> + 2 <f_xy, f_xy> + <f_yy, f_yy>`` (eq. 13).

Discretisation: the cubic B-spline basis itself (``x = B c``, ``B`` the
separable filter [1, 4, 1] / 6) with the *exact* BL2 Gram ``H3`` of ``beta3``
(see :func:`solvers._numerics.linops.bl2_gram`), which leads to the normal equations

    (B^T S^T W S B + lambda H3) c = B^T S^T W y,      x = B c.

(The paper's interpolating basis ``beta_I = beta3 - beta3'' / 6`` has no finite
BL2 Gram, since ``beta3'''`` jumps, so its second derivatives hold Dirac
impulses.) Constants and linear functions have zero BL2 energy, so a
linear ramp is reproduced exactly, up to the image border.

Noise-aware (the default): rendered samples carry Monte-Carlo noise, so the
data term is weighted, ``sum_m w_m (f(k_m) - y_m)^2`` (``W = diag(w)`` in the
normal equations above), and ``lambda`` is chosen from the samples by
generalised cross-validation; ``w_m`` are firefly weights where the spline
smooths (:mod:`solvers.noise`). A given ``lam`` (1e-2 interpolates) restores
the paper's spline.

Solver: conjugate gradients (:mod:`solvers._numerics.cg`) with ``H3`` and ``B`` applied as short separable
filters (never as matrices), a Jacobi preconditioner (the diagonal is exact and
cheap), every channel at once with its own step sizes, in float32, started from
a pull-push fill of the rendered pixels. Stopping rule: the preconditioned CG
stops when ``||r_k|| <= tol * ||b||`` for every channel (``r`` the residual of
the normal equations, ``b`` the right-hand side), or after ``maxiter`` steps.
"""

from __future__ import annotations

import numpy as np

from .._numerics import linops
from .. import noise
from .._numerics.fill import push_pull_fill
from .._numerics.cg import conjugate_gradients
from .._numerics.parallel import map_row_slabs


#: rows each side of a block that the normal operator needs: its reach is 3 (the ends it computes for a block's
#: edge rows are right 3 rows in; tested), one more for safety; a wider halo only adds work
_HALO = 4


def _normal_operator_local(c, mask_f, lam):
    out = linops.bspline_synthesis_adjoint(mask_f * linops.bspline_synthesis(c))
    out += lam * linops.bl2_gram(c)
    return out


def _normal_operator(mask_f: np.ndarray, lam: float, workers):
    lam = np.float32(lam)

    def apply(c):
        return map_row_slabs(lambda cc, mm: _normal_operator_local(cc, mm, lam), (c, mask_f),
                             halo=_HALO, workers=workers)
    return apply


def ss_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    lam: float | str = "auto",
    fireflies: bool | str = "auto",
    tol: float = 1e-4,
    maxiter: int = 1000,
    weights: np.ndarray | None = None,
    x0: np.ndarray | None = None,
    workers: int | None = None,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values : (C, H, W) float array
        Rendered values; entries outside ``mask`` are ignored.
    mask : (H, W) bool array
        True where a pixel was rendered.
    lam : float or "auto", optional
        Weight of the BL2 energy (``lambda`` of eq. 14). Small values interpolate
        the rendered pixels (the paper's 1e-2); larger
        values smooth Monte-Carlo noise. "auto" (default): chosen from the
        samples by generalised cross-validation (:func:`solvers.noise.gcv_lambda`),
        1e-2 for noise-free samples.
    fireflies : bool or "auto", optional
        Down-weight samples far brighter than the rendered pixels around them
        (:func:`solvers.noise.firefly_weights`), so that one bright Monte-Carlo
        sample does not become a blob. "auto" (default): where the spline
        smooths (``lam`` above 1e-2, chosen or given); with noise-free samples
        a bright one is detail.
    tol : float, optional
        Relative residual of the normal equations at which CG stops.
    maxiter : int, optional
        Largest number of CG steps.
    weights : (H, W) float array, optional
        Confidence of each rendered pixel, the ``w_m`` of
        ``sum_m w_m (f(k_m) - y_m)^2`` (default 1 everywhere). Noise-aware
        recovery (:mod:`solvers.noise`) lowers it for samples that disagree
        with their neighbourhood.
    x0 : (C, H, W) array, optional
        Starting image; default a pull-push fill.
    workers : int, optional
        Threads for the filters (default: ``CVR_THREADS`` or the CPU count).
    callback : callable, optional
        Called as ``callback(iteration, relative_residual)`` after each step;
        returning True stops the solver.

    Returns
    -------
    (C, H, W) float32 array
        The spline's samples ``x = B c`` at every pixel. Rendered pixels are
        approximated, not kept: the larger ``lam``, the further the spline may
        pass from them.

    Notes
    -----
    Solves the normal equations ``(B^T S^T W S B + lam H3) c = B^T S^T W y``
    of eq. 14 of [1]_ by Jacobi-preconditioned conjugate gradients; the module
    docstring gives the discretisation and the noise-aware defaults. Call it
    through :func:`solvers.recover` (``"ss"``), which handles channel layout
    and the perceptual domain.

    References
    ----------
    .. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
       Graphics Forum 34(3), 2015, Sec. 3.3.
    .. [2] X. Xu, A. S. Alvarado and A. Entezari, "Reconstruction of irregularly
       sampled volumetric data in efficient box spline spaces", IEEE Trans.
       Medical Imaging 31(7), 2012.
    .. [3] P. Craven and G. Wahba, "Smoothing noisy data with spline functions",
       Numerische Mathematik 31, 1979 (generalised cross-validation).

    Examples
    --------
    >>> import numpy as np
    >>> from cvr import solvers
    >>> from cvr.solvers import masks, synthetic
    >>> image = np.moveaxis(synthetic.volume_image((48, 64)), -1, 0)
    >>> mask = masks.lps_mask((48, 64), 0.25)
    >>> x = ss_recover(np.where(mask, image, 0), mask)
    >>> x.shape, bool(solvers.psnr(image, x) > 35)
    ((3, 48, 64), True)
    """
    values = np.ascontiguousarray(values, dtype=np.float32)  # threaded passes cut flat pieces of each channel
    mask = np.asarray(mask, dtype=bool)
    if isinstance(lam, str):
        if lam != "auto":
            raise ValueError(f"lam must be a number or 'auto', got {lam!r}")
        lam = noise.gcv_lambda(values, mask, weights=weights, workers=workers)
    if fireflies == "auto":
        # a spline set to smooth noise; with noise-free samples a bright one is detail
        fireflies = lam > noise.LAMBDA_CANDIDATES[0]
    if fireflies:
        found = noise.firefly_weights(values, mask, workers=workers)
        weights = found if weights is None else np.asarray(weights, dtype=np.float32) * found
    mask_f = mask.astype(np.float32)
    if weights is not None:
        mask_f *= np.asarray(weights, dtype=np.float32)
    data = np.where(mask, values, np.float32(0))
    apply = _normal_operator(mask_f, lam, workers)

    b = linops.bspline_synthesis_adjoint(mask_f * data)
    start = push_pull_fill(data, mask) if x0 is None else np.asarray(x0, dtype=np.float32)
    # c ~ B^-1 x0 to first order: (2 I - B) x0
    c = 2 * start - linops.bspline_synthesis(start)

    diagonal = linops.bspline_data_diagonal(mask_f) + lam * linops.bl2_gram_diagonal(mask.shape)
    inv_diag = (1.0 / np.maximum(diagonal, 1e-12)).astype(np.float32)

    b_norm = np.sqrt(linops.channel_dot(b, b)) + 1e-30
    conjugate_gradients(apply, c, b - apply(c), reference=b_norm, tol=tol, maxiter=maxiter,
                        inverse_diagonal=inv_diag, callback=callback, workers=workers)
    return linops.bspline_synthesis(c)
