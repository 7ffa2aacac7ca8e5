"""The perceptual domain: recover colour where people look at it.

A recovery method minimises an error in the values it is given. Given
scene-linear values, it spends its effort on the bright parts (an error of 0.01
at 5.0 is as costly as one at 0.02), where a display hides it, and ringing
across a bright edge spills into the dark side, where a display shows it. So
colour passes are recovered from display-like values and decoded afterwards:

    x_hat = T^-1( recover( T(y) ) )

with ``T`` the sRGB encoding curve extended to every real number as an odd,
monotone function,

    T(x) = 12.92 x                          for |x| <= 0.0031308
    T(x) = sign(x) (1.055 |x|^(1/2.4) - 0.055)   otherwise,

which is what a display applies to values in [0, 1]. It is exactly invertible
(``T^-1`` is the sRGB decoding, extended the same way), finite-sloped through
zero (so zero and negative values, e.g. from a denoiser, pass unharmed), and
unbounded above: HDR values above 1 are compressed like ``x^(1/2.4)``, as a
view transform compresses highlights, not clipped. Data passes (depth,
normals, vectors, indices) are never transformed: their values are not seen.

The gain per scene, against recovering scene-linear values:
``benchmarks/recovery.py`` (docs/benchmarks/recovery.md).
"""

from __future__ import annotations

import numpy as np

from ._numerics.parallel import map_pieces

_LINEAR_TOE = 0.0031308
_ENCODED_TOE = 12.92 * _LINEAR_TOE


def _encode_piece(x: np.ndarray, out: np.ndarray) -> None:
    magnitude = np.abs(x)
    curve = np.float32(1.055) * np.power(np.maximum(magnitude, _LINEAR_TOE), np.float32(1 / 2.4)) - np.float32(0.055)
    out[...] = np.where(magnitude <= _LINEAR_TOE, np.float32(12.92) * x, np.sign(x) * curve)


def _decode_piece(t: np.ndarray, out: np.ndarray) -> None:
    magnitude = np.abs(t)
    curve = np.power((np.maximum(magnitude, _ENCODED_TOE) + np.float32(0.055)) / np.float32(1.055), np.float32(2.4))
    out[...] = np.where(magnitude <= _ENCODED_TOE, t / np.float32(12.92), np.sign(t) * curve)


def _transfer(piece, x) -> np.ndarray:
    # pieces in threads: the power function is most of the work of an encode or decode
    x = np.asarray(x, dtype=np.float32)
    out = np.empty_like(x, order="C")
    map_pieces(piece, (x, out))
    return out


def encode(x: np.ndarray) -> np.ndarray:
    """``T(x)``: scene-linear values to display-like values (float32, same shape).

    Parameters
    ----------
    x : array_like
        Scene-linear values, any shape and sign (HDR values above 1 included).

    Returns
    -------
    float32 array
        ``T(x)``, the extended sRGB encoding of the module docstring; 1 stays
        1, values above 1 are compressed, not clipped. :func:`decode` inverts it.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.float32([0.0, 0.18, 1.0, 4.0])
    >>> np.round(encode(x), 3)
    array([0.   , 0.461, 1.   , 1.825], dtype=float32)
    >>> bool(np.allclose(decode(encode(x)), x))
    True
    """
    return _transfer(_encode_piece, x)


def decode(t: np.ndarray) -> np.ndarray:
    """``T^-1(t)``: display-like values back to scene-linear values (float32, same shape).

    The exact inverse of :func:`encode` (up to float32 rounding), for any real ``t``.
    """
    return _transfer(_decode_piece, t)
