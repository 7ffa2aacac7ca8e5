"""Error measures of Sec. 4: PSNR, SSIM and the CIELUV colour difference.

Images are scene-linear arrays ``(H, W)`` or ``(H, W, C)`` (channels last);
colour measures use the first three channels as linear Rec. 709 / sRGB RGB.
"""

from __future__ import annotations

import numpy as np

#: linear Rec. 709 RGB -> CIE XYZ (D65)
_RGB_TO_XYZ = np.array([
    [0.4124564, 0.3575761, 0.1804375],
    [0.2126729, 0.7151522, 0.0721750],
    [0.0193339, 0.1191920, 0.9503041],
])

#: the paper's error-image range: Delta E in [0, 20] maps to black..white
DELTA_E_WHITE = 20.0


def _pair(reference, candidate):
    reference = np.asarray(reference, dtype=np.float64)
    candidate = np.asarray(candidate, dtype=np.float64)
    if reference.shape != candidate.shape:
        raise ValueError(f"images differ in shape: {reference.shape} vs {candidate.shape}")
    return reference, candidate


def display_values(linear, *, gamma: float = 2.2) -> np.ndarray:
    """What a display shows of linear values: clipped to [0, 1] and gamma-encoded."""
    return np.clip(linear, 0.0, 1.0) ** (1.0 / gamma)


def display_psnr(reference, candidate, *, gamma: float = 2.2) -> float:
    """PSNR of what a display shows (:func:`display_values`, peak 1)."""
    reference, candidate = _pair(reference, candidate)
    return psnr(display_values(reference, gamma=gamma), display_values(candidate, gamma=gamma))


def psnr(reference, candidate, *, data_range: float = 1.0) -> float:
    """Peak signal-to-noise ratio in dB, ``10 log10(data_range^2 / MSE)``.

    Parameters
    ----------
    reference, candidate : array_like
        Images of one shape (any number of channels), compared as float64.
    data_range : float, optional
        The peak value (1 for display-referred values).

    Returns
    -------
    float
        The PSNR in dB over every value; ``inf`` for identical images.

    Raises
    ------
    ValueError
        The images differ in shape.

    Examples
    --------
    >>> import numpy as np
    >>> from cvr import solvers
    >>> solvers.psnr(np.zeros((4, 4)), np.full((4, 4), 0.1))
    20.0
    """
    reference, candidate = _pair(reference, candidate)
    mse = float(np.mean((reference - candidate) ** 2))
    if mse == 0:
        return float("inf")
    return float(10.0 * np.log10(data_range ** 2 / mse))


def ssim(reference, candidate, *, data_range: float = 1.0) -> float:
    """Mean structural similarity (scikit-image), over channels for colour images."""
    from skimage.metrics import structural_similarity  # here: it imports scipy.ndimage (solvers._numerics.filters)

    reference, candidate = _pair(reference, candidate)
    channel_axis = -1 if reference.ndim == 3 else None
    return float(structural_similarity(reference, candidate, data_range=data_range, channel_axis=channel_axis))


def linear_rgb_to_luv(rgb) -> np.ndarray:
    """CIE L*u*v* of linear RGB (white = 1); greyscale is taken as R = G = B."""
    from skimage.color import xyz2luv  # here, as structural_similarity

    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.ndim == 2:
        rgb = np.repeat(rgb[..., None], 3, axis=-1)
    elif rgb.shape[-1] == 1:
        rgb = np.repeat(rgb, 3, axis=-1)
    elif rgb.shape[-1] < 3:
        raise ValueError("a colour difference needs 1 or at least 3 channels")
    xyz = np.clip(rgb[..., :3], 0, None) @ _RGB_TO_XYZ.T
    return xyz2luv(xyz)


def delta_e_luv(reference, candidate) -> np.ndarray:
    """Per-pixel CIELUV colour difference ``||Luv(ref) - Luv(cand)||``."""
    reference, candidate = _pair(reference, candidate)
    return np.linalg.norm(linear_rgb_to_luv(reference) - linear_rgb_to_luv(candidate), axis=-1)


def error_image(reference, candidate) -> np.ndarray:
    """The paper's error image: Delta E in [0, 20] mapped linearly to black..white, ``(H, W)`` in [0, 1]."""
    return np.clip(delta_e_luv(reference, candidate) / DELTA_E_WHITE, 0.0, 1.0)


def evaluate(reference, candidate, *, data_range: float = 1.0) -> dict:
    """``{"psnr", "ssim", "delta_e_luv_mean"}`` of a candidate against a reference."""
    return {
        "psnr": psnr(reference, candidate, data_range=data_range),
        "ssim": ssim(reference, candidate, data_range=data_range),
        "delta_e_luv_mean": float(delta_e_luv(reference, candidate).mean()),
    }
