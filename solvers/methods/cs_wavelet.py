"""CS-Wavelet: Sen and Darabi's blurred-wavelet l1 recovery (2011; Sec. 3.1.2).

The image is modelled as ``x = Phi^-1 W^-1 z`` with ``W`` an orthonormal
wavelet transform and ``Phi`` a Gaussian blur defined in the Fourier domain,
``Phi(k) = exp(-|k|^2 / (2 blur^2))`` (``k`` in cycles per image, ``blur = 20``
as in the paper; lower means more blur): the blurred image is sparse in
wavelets, and point samples are incoherent with the blurred basis. The paper
solves ``min ||z||_1  s.t.  ||S Phi^-1 W^-1 z - y||_2 <= eps``; here the l1 norm
covers the detail coefficients (the coarsest approximation band, the local
means, is not sparse and is left free).

Because ``Phi`` and ``W`` are invertible, that synthesis problem is the same
as the analysis problem ``min_x ||W Phi x||_1  s.t.  ||S x - y||_2 <= eps``
(substitute ``z = W Phi x``), whose operator has norm 1 instead of
``max 1 / Phi``; ``Phi`` is floored (``floor``) so that the problem stays well
posed; it is solved by the same PDHG as TV
(:mod:`solvers._numerics.pdhg`, its default step rule), stopped when the l1 objective stops falling (relative
decrease below ``tol`` over 25 steps) or after ``maxiter`` steps. The image is
padded at its bottom and right to a multiple of ``2**level`` with pixels that
count as not rendered.
"""

from __future__ import annotations

import numpy as np

from .._numerics import data_constraint
from .._numerics.fill import push_pull_fill
from .._numerics.pdhg import pdhg


def _gaussian_spectrum(shape, blur: float, floor: float) -> np.ndarray:
    ky = np.fft.fftfreq(shape[0]) * shape[0]
    kx = np.fft.rfftfreq(shape[1]) * shape[1]
    return np.maximum(np.exp(-(ky[:, None] ** 2 + kx[None, :] ** 2) / (2.0 * blur ** 2)), floor)


def cs_wavelet_recover(
    values: np.ndarray,
    mask: np.ndarray,
    *,
    blur: float = 20.0,
    wavelet: str = "db4",
    level: int = 4,
    floor: float = 0.2,
    eps: float = 0.0,
    tol: float = 1e-4,
    maxiter: int = 1500,
    callback=None,
) -> np.ndarray:
    """Recover a ``(C, H, W)`` stack from the pixels where ``mask`` is True.

    Parameters
    ----------
    values, mask
        As for :func:`solvers.methods.tv.tv_recover`.
    blur : float, optional
        Standard deviation of the Gaussian ``Phi`` in the Fourier domain, in
        cycles per image.
    wavelet : str, optional
        An orthogonal PyWavelets wavelet.
    level : int, optional
        Decomposition levels.
    floor : float, optional
        Lower bound of ``Phi``. Without it the frequencies that ``Phi`` all but
        removes cost nothing in the objective, the problem is ill-posed and the
        minimiser is arbitrary there; the floor bounds ``Phi^-1`` by ``1 / floor``.
    eps, tol, maxiter, callback
        As for :func:`solvers.methods.tv.tv_recover`.

    Returns
    -------
    (C, H, W) float32 array
        The recovered stack; with ``eps = 0`` the rendered pixels keep their
        values.

    Raises
    ------
    ImportError
        PyWavelets is not installed.
    ValueError
        ``wavelet`` is not orthogonal.

    Notes
    -----
    A baseline of [1]_ (Sec. 3.1.2), after [2]_; call it through
    :func:`solvers.recover` (``"cs-wavelet"``).

    References
    ----------
    .. [1] X. Liu and U. R. Alim, "Compressive Volume Rendering", Computer
       Graphics Forum 34(3), 2015.
    .. [2] P. Sen and S. Darabi, "Compressive rendering: a rendering application
       of compressed sensing", IEEE Trans. Visualization and Computer Graphics
       17(4), 2011.
    """
    try:
        import pywt  # not on every platform Blender runs on (no wheel for Windows on ARM)
    except ImportError:
        raise ImportError("CS-Wavelet needs the PyWavelets package, which is not installed here; "
                          "use another method") from None
    if pywt.Wavelet(wavelet).orthogonal is False:
        raise ValueError(f"wavelet {wavelet!r} is not orthogonal")
    values = np.asarray(values, dtype=np.float32)
    mask = np.asarray(mask, dtype=bool)
    channels, h, w = values.shape
    step = 2 ** level
    ph, pw = (-h) % step, (-w) % step
    data = np.pad(np.where(mask, values, 0).astype(np.float64), ((0, 0), (0, ph), (0, pw)))
    known = np.pad(mask, ((0, ph), (0, pw)))
    spectrum = _gaussian_spectrum(known.shape, blur, floor)

    def blur_op(x):
        return np.fft.irfft2(np.fft.rfft2(x, norm="ortho") * spectrum, s=x.shape[-2:], norm="ortho")

    slices = None

    def K(x, out=None):
        nonlocal slices
        coefficients = pywt.wavedec2(blur_op(x), wavelet, mode="periodization", level=level, axes=(-2, -1))
        array, slices = pywt.coeffs_to_array(coefficients, axes=(-2, -1))
        return array

    def KT(z, out=None):
        coefficients = pywt.array_to_coeffs(z, slices, output_format="wavedec2")
        return blur_op(pywt.waverec2(coefficients, wavelet, mode="periodization", axes=(-2, -1)))

    start = push_pull_fill(data, known).astype(np.float64)
    dual = np.zeros_like(K(start))
    # the coarsest approximation band holds the local means, which sparsity
    # should not pull towards zero: only detail coefficients are penalised
    weight = np.ones(dual.shape)
    weight[slices[0]] = 0.0
    project_data = data_constraint.projector(data, known, eps)
    x, _, _ = pdhg(
        start, dual,
        K=K, KT=KT,
        prox_g=lambda v, tau: project_data(v, v),
        prox_fstar=lambda v, sigma, rows: np.clip(v, -weight[rows], weight[rows], out=v),
        norm_K2=1.0,
        objective=lambda v: float(np.abs(weight * K(v)).sum()),
        tol=tol, maxiter=maxiter, callback=callback,
    )
    return x[:, :h, :w].astype(np.float32)
