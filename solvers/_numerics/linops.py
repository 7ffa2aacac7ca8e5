"""Linear operators shared by the recovery methods.

Every operator works on stacks of images shaped ``(C, H, W)`` (axis -2 is the
image row, ``y``; axis -1 the column, ``x``) and comes with its exact adjoint,
so that each method can be written as the paper writes it. The adjoint pairs
are checked by dot tests in ``tests/library/test_linops.py``.

Contents
--------
- finite differences: forward gradient with Neumann boundary and its adjoint
  (``grad``/``grad_adjoint``);
- "valid" correlations with short kernels and their adjoints (full
  convolutions), the building blocks of the B-spline operators;
- the cubic B-spline synthesis filter ``B`` and the exact Beppo-Levi (BL2)
  Gram ``H3`` of the cubic B-spline basis, used by SS.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

# ---------------------------------------------------------------------------
# helpers along one axis


def _take(a: np.ndarray, axis: int, start: int, stop: int | None) -> np.ndarray:
    index = [slice(None)] * a.ndim
    index[axis] = slice(start, stop)
    return a[tuple(index)]


def correlate_valid(a: np.ndarray, taps, axis: int) -> np.ndarray:
    """``out[k] = sum_t taps[t] * a[k + t]``; the output is ``len(taps) - 1`` shorter."""
    n_out = a.shape[axis] - len(taps) + 1
    out = None
    for t, tap in enumerate(taps):
        if tap == 0:
            continue
        piece = _take(a, axis, t, t + n_out)
        if out is None:
            out = piece * a.dtype.type(tap)
        else:
            out += a.dtype.type(tap) * piece
    return out


def correlate_valid_adjoint(d: np.ndarray, taps, axis: int) -> np.ndarray:
    """Adjoint of :func:`correlate_valid` (a full convolution)."""
    shape = list(d.shape)
    n_out = shape[axis]
    shape[axis] = n_out + len(taps) - 1
    out = np.zeros(shape, dtype=d.dtype)
    for t, tap in enumerate(taps):
        if tap == 0:
            continue
        view = _take(out, axis, t, t + n_out)
        view += d.dtype.type(tap) * d
    return out


def correlate_same(a: np.ndarray, taps, axis: int) -> np.ndarray:
    """Centred correlation with zeros outside the array (a Toeplitz section).

    For a symmetric kernel this operator is self-adjoint.
    """
    half = len(taps) // 2
    out = a * a.dtype.type(taps[half])
    n = a.shape[axis]
    for t, tap in enumerate(taps):
        shift = t - half
        if shift == 0 or tap == 0 or abs(shift) >= n:
            continue
        if shift > 0:
            _take(out, axis, 0, n - shift)[...] += a.dtype.type(tap) * _take(a, axis, shift, None)
        else:
            _take(out, axis, -shift, None)[...] += a.dtype.type(tap) * _take(a, axis, 0, n + shift)
    return out


def channel_dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Inner product of each channel of two ``(C, H, W)`` stacks, in float64, shaped ``(C, 1, 1)``.

    The step sizes of the conjugate-gradient solvers, one per channel. Channels
    of at most ``SMALL_DOT`` pixels are summed pairwise in their own dtype
    (relative error ~1e-7 in float32, for less work than a float64 sum: the
    conjugate-gradient steps on auto's small windows call this often).
    """
    if u[0].size <= SMALL_DOT:
        return np.multiply(u, v).reshape(len(u), -1).sum(axis=1).astype(np.float64).reshape(-1, 1, 1)
    return np.einsum("chw,chw->c", u, v, dtype=np.float64).reshape(-1, 1, 1)


#: channel size (pixels) up to which :func:`channel_dot` sums pairwise in the arrays' dtype
SMALL_DOT = 1 << 16


# ---------------------------------------------------------------------------
# gradient and its adjoint (minus the divergence)

def _rows_joined(a: np.ndarray):
    """``a`` (``(..., h, W)``) as ``(..., h * W)``, a view, where each image's rows are contiguous; else None.

    Differences along rows then run over one long contiguous row per image,
    one numpy call instead of one per row (the same bits; TV's blocked steps
    rely on it), with the row ends put right after.
    """
    if a.ndim < 2 or a.strides[-1] != a.itemsize or a.strides[-2] != a.shape[-1] * a.itemsize:
        return None
    return a.reshape(a.shape[:-2] + (-1,))


def grad(x: np.ndarray, out: np.ndarray | None = None, rows: tuple[int, int] | None = None) -> np.ndarray:
    """Forward differences with Neumann boundary: returns ``(2, *x.shape)``.

    Component 0 is the horizontal difference ``x[i, j+1] - x[i, j]``, component
    1 the vertical one; both are zero on the last column/row. ``out``, if
    given, receives the result; ``rows = (lo, hi)`` computes only those rows of
    it (threads can then share one ``out``).
    """
    if out is None:
        out = np.empty((2,) + x.shape, dtype=x.dtype)
    height = x.shape[-2]
    lo, hi = (0, height) if rows is None else rows
    inner = min(hi, height - 1)
    flat_x, flat_out = _rows_joined(x[..., lo:hi, :]), _rows_joined(out[0][..., lo:hi, :])
    if flat_x is not None and flat_out is not None:
        # the rows as one long row: each row's last difference takes the next row's first value, then is zeroed
        np.subtract(flat_x[..., 1:], flat_x[..., :-1], out=flat_out[..., :-1])
    else:
        np.subtract(x[..., lo:hi, 1:], x[..., lo:hi, :-1], out=out[0][..., lo:hi, :-1])
    out[0][..., lo:hi, -1] = 0
    np.subtract(x[..., lo + 1:inner + 1, :], x[..., lo:inner, :], out=out[1][..., lo:inner, :])
    out[1][..., inner:hi, :] = 0
    return out


def grad_adjoint(g: np.ndarray, out: np.ndarray | None = None, rows: tuple[int, int] | None = None) -> np.ndarray:
    """Adjoint of :func:`grad` (minus the discrete divergence); ``out`` and ``rows`` as there.

    Each value is ``(gx[j-1] - gx[j]) + (gy[i-1] - gy[i])``, the terms past the
    image's edges and ``grad``'s zero last column and row left out: three
    passes over the rows (the horizontal differences, the vertical ones, their
    sum) instead of four, one a term.
    """
    gx, gy = g[0], g[1]
    if out is None:
        out = np.empty(gx.shape, dtype=g.dtype)
    height, width = gx.shape[-2:]
    lo, hi = (0, height) if rows is None else rows
    o = out[..., lo:hi, :]
    flat_o, flat_g = _rows_joined(o), _rows_joined(gx[..., lo:hi, :])
    if flat_o is not None and flat_g is not None and width > 1:
        # the rows as one long row; then the two columns where a row's neighbour came in put right:
        # the first has no left neighbour, and ``gx``'s last column is no input (``grad`` makes it zero)
        np.subtract(flat_g[..., :-1], flat_g[..., 1:], out=flat_o[..., 1:])
        np.negative(gx[..., lo:hi, 0], out=o[..., :, 0])
        o[..., :, -1] = gx[..., lo:hi, -2]
    else:
        np.negative(gx[..., lo:hi, :], out=o)
        o[..., :, -1] = 0
        o[..., :, 1:] += gx[..., lo:hi, :-1]
    # rows with both vertical terms, then the first and last rows of the image, which have one
    top, bottom = max(lo, 1), min(hi, height - 1)
    if bottom > top:
        o[..., top - lo:bottom - lo, :] += np.subtract(gy[..., top - 1:bottom - 1, :], gy[..., top:bottom, :])
    if lo == 0 and height > 1:
        o[..., 0, :] -= gy[..., 0, :]
    if hi == height and height > 1:
        o[..., -1, :] += gy[..., height - 2, :]
    return out


# ---------------------------------------------------------------------------
# cubic B-spline operators

#: samples of the cubic B-spline at the integers: x = B c
BSPLINE3 = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
#: Gram sequences <beta_k, beta_k(. - m)> = beta_{2k+1}(m) for k = 1, 2, 3
GRAM1 = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
GRAM2 = tuple(v / 120.0 for v in (1.0, 26.0, 66.0, 26.0, 1.0))
GRAM3 = tuple(v / 5040.0 for v in (1.0, 120.0, 1191.0, 2416.0, 1191.0, 120.0, 1.0))
FIRST_DIFFERENCE = (-1.0, 1.0)
SECOND_DIFFERENCE = (1.0, -2.0, 1.0)


def _odd_pad(c: np.ndarray, axis: int) -> np.ndarray:
    """Point-reflect one sample at both ends: ``c[-1] = 2 c[0] - c[1]``.

    Linear functions extend linearly, so ``B`` reproduces them exactly up to
    the image border.
    """
    n = c.shape[axis]
    first = _take(c, axis, 0, 1)
    last = _take(c, axis, n - 1, n)
    if n > 1:
        before = 2 * first - _take(c, axis, 1, 2)
        after = 2 * last - _take(c, axis, n - 2, n - 1)
    else:
        before, after = first, last
    return np.concatenate([before, c, after], axis=axis)


def _odd_pad_adjoint(p: np.ndarray, axis: int) -> np.ndarray:
    n = p.shape[axis] - 2
    out = _take(p, axis, 1, n + 1).copy()
    before = _take(p, axis, 0, 1)
    after = _take(p, axis, n + 1, n + 2)
    if n > 1:
        _take(out, axis, 0, 1)[...] += 2 * before
        _take(out, axis, 1, 2)[...] -= before
        _take(out, axis, n - 1, n)[...] += 2 * after
        _take(out, axis, n - 2, n - 1)[...] -= after
    else:
        out += before + after
    return out


def bspline_synthesis_reference(c: np.ndarray) -> np.ndarray:
    """``x = B c``: samples at the pixel centres of the cubic spline with
    coefficients ``c`` (separable filter [1, 4, 1] / 6, point-reflected ends)."""
    for axis in (-1, -2):
        c = correlate_valid(_odd_pad(c, axis), BSPLINE3, axis)
    return c


def bspline_synthesis_adjoint_reference(x: np.ndarray) -> np.ndarray:
    """``B^T x``, the exact adjoint of :func:`bspline_synthesis_reference`."""
    for axis in (-2, -1):
        x = _odd_pad_adjoint(correlate_valid_adjoint(x, BSPLINE3, axis), axis)
    return x


def difference_gram(v: np.ndarray, diff, gram, axis: int) -> np.ndarray:
    """``D^T G D v`` along ``axis``: a "valid" difference ``D``, then the Gram
    section ``G``, then ``D^T``; zero where the axis is too short for ``D``."""
    if v.shape[axis] < len(diff):
        return np.zeros_like(v)
    d = correlate_same(correlate_valid(v, diff, axis), gram, axis)
    return correlate_valid_adjoint(d, diff, axis)


def bl2_gram_reference(c: np.ndarray) -> np.ndarray:
    """``H3 c``: the Beppo-Levi energy ``||f||^2_BL2`` of ``f = sum c_k beta3(. - k)``
    as a quadratic form, ``c^T H3 c``.

    ``f_xx = sum (D2x c) beta1 (x) beta3``, so ``<f_xx, f_xx>`` is
    ``(D2x c)^T (G1 (x) G3) (D2x c)`` with the Gram sequences ``G_k`` of
    ``beta_k``; likewise ``f_xy`` (first differences, ``G2 (x) G2``) and ``f_yy``.
    Differences are taken where they are defined ("valid") and Gram matrices are
    Toeplitz sections, so ``H3`` is symmetric positive semidefinite with exactly
    the constant and linear functions as its null space, also at the border. In
    the interior it is the convolution ``a2 (x) a0 + 2 a1 (x) a1 + a0 (x) a2``.
    """
    out = correlate_same(difference_gram(c, SECOND_DIFFERENCE, GRAM1, -1), GRAM3, -2)
    out += correlate_same(difference_gram(c, SECOND_DIFFERENCE, GRAM1, -2), GRAM3, -1)
    out += 2 * difference_gram(difference_gram(c, FIRST_DIFFERENCE, GRAM2, -1), FIRST_DIFFERENCE, GRAM2, -2)
    return out


def _diagonal_by_probing(apply, n: int, bandwidth: int) -> np.ndarray:
    """Diagonal of a banded linear operator on length-``n`` vectors.

    Applies it to combs whose teeth are further apart than the band, so each
    tooth's response at its own position is one diagonal entry.
    """
    spacing = min(n, 2 * bandwidth + 1)
    combs = np.zeros((spacing, n))
    for offset in range(spacing):
        combs[offset, offset::spacing] = 1.0
    response = apply(combs)
    return (response * combs).sum(axis=0)


def _diag_of_1d_terms(n: int):
    """Diagonals of the three 1-D factors of ``H3``: ``D2^T G1 D2``, ``D1^T G2 D1``, ``G3``."""
    return (
        _diagonal_by_probing(lambda v: difference_gram(v, SECOND_DIFFERENCE, GRAM1, -1), n, 4),
        _diagonal_by_probing(lambda v: difference_gram(v, FIRST_DIFFERENCE, GRAM2, -1), n, 4),
        _diagonal_by_probing(lambda v: correlate_same(v, GRAM3, -1), n, 4),
    )


def bl2_gram_diagonal(shape) -> np.ndarray:
    """The diagonal of :func:`bl2_gram` for an ``(H, W)`` grid (float64)."""
    h, w = shape
    d2y, d1y, g3y = _diag_of_1d_terms(h)
    d2x, d1x, g3x = _diag_of_1d_terms(w)
    return np.outer(g3y, d2x) + 2 * np.outer(d1y, d1x) + np.outer(d2y, g3x)


def bspline_data_diagonal(weights: np.ndarray) -> np.ndarray:
    """The diagonal of ``B^T diag(weights) B`` for an ``(H, W)`` weight image.

    ``B = By (x) Bx`` is separable, so the squared entries are too:
    ``diag = (By o By)^T w (Bx o Bx)``.
    """
    # B along one axis is the filter [1, 4, 1] / 6 with the first and last rows
    # equal to identity rows (the point reflection makes them so).
    def apply_squared_adjoint(a, axis):
        n = a.shape[axis]
        k = np.array(BSPLINE3) ** 2
        if n == 1:
            return a.copy()
        padded = correlate_valid_adjoint(_take(a, axis, 1, n - 1), k, axis)
        _take(padded, axis, 0, 1)[...] += _take(a, axis, 0, 1)
        _take(padded, axis, n - 1, n)[...] += _take(a, axis, n - 1, n)
        return padded

    return apply_squared_adjoint(apply_squared_adjoint(weights.astype(np.float64), 0), 1)


# ---------------------------------------------------------------------------
# fast separable application
#
# Each 1-D factor above is a Toeplitz (convolution) matrix except in a 3 x 3
# block at either end. The fast path applies the convolution by shifted slices
# (of the flat array along rows, of row blocks down columns) and then puts the
# ends right. The references above define the operators; the tests check the
# fast path against them.

_CORNER = 3
_SMALL = 4 * _CORNER


def _dense_1d(apply_1d, n: int) -> np.ndarray:
    eye = np.eye(n)
    return np.stack([apply_1d(eye[k][None, None, :])[0, 0] for k in range(n)], axis=1)


_REFERENCE_1D = {
    "B": lambda v: correlate_valid(_odd_pad(v, -1), BSPLINE3, -1),
    "A0": lambda v: correlate_same(v, GRAM3, -1),
    "A1": lambda v: difference_gram(v, FIRST_DIFFERENCE, GRAM2, -1),
    "A2": lambda v: difference_gram(v, SECOND_DIFFERENCE, GRAM1, -1),
}


@lru_cache(maxsize=64)
def _axis_operator(name: str, n: int, transpose: bool):
    """``(taps, top, bottom, dense, first, last)`` of a 1-D factor on a length-``n`` axis.

    ``dense`` (short axes only) is the whole matrix; otherwise ``taps`` its
    band, ``top`` and ``bottom`` the corrections of its corners (for columns),
    and ``first`` and ``last`` map the first and last few inputs to the same
    number of outputs, exactly (for rows).
    """
    if n <= _SMALL:
        dense = _dense_1d(_REFERENCE_1D[name], n)
        return None, None, None, (dense.T if transpose else dense).astype(np.float32), None, None
    size = _SMALL + 4
    dense = _dense_1d(_REFERENCE_1D[name], size)
    if transpose:
        dense = dense.T
    half = size // 2
    row = dense[half]
    band = np.flatnonzero(np.abs(row) > 0)
    reach = int(max(abs(band - half)))
    taps = row[half - reach: half + reach + 1]
    assert np.allclose(taps, taps[::-1])  # the row and column passes add mirrored taps' inputs first
    toeplitz = sum(t * np.eye(size, k=k - reach) for k, t in enumerate(taps))
    correction = dense - toeplitz
    top = correction[:_CORNER, :_CORNER].astype(np.float32)
    bottom = correction[-_CORNER:, -_CORNER:].astype(np.float32)
    assert np.allclose(correction[_CORNER:-_CORNER], 0) and np.allclose(correction[:, _CORNER:-_CORNER], 0)
    # rows: the first and last ``ends`` outputs, exactly (Toeplitz part and corner), from ``ends + reach`` inputs
    ends = max(_CORNER, reach)
    first = dense[:ends, : ends + reach].T.astype(np.float32)
    last = dense[-ends:, -(ends + reach):].T.astype(np.float32)
    return taps.astype(np.float32), top, bottom, None, first, last


def _correlate_rows(a: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """Correlation along axis -1 with symmetric ``taps``, right except in the first and last
    ``len(taps) // 2`` columns.

    The flat array is filtered as one long row: contiguous passes, pairs of
    taps added before they are weighted (every factor here is symmetric:
    :func:`_axis_operator` checks). A row's ends then hold its
    neighbours' values; :func:`apply_axis` overwrites them. Unlike
    ``scipy.ndimage.correlate1d``, which filters row by row in float64, it
    makes one call per tap pair over the whole block, in the arrays' dtype.
    """
    half = len(taps) // 2
    flat = np.ascontiguousarray(a).reshape(-1)
    size = flat.size
    out = flat * taps[half]
    pair = np.empty(size - 2, dtype=a.dtype)
    for s in range(1, half + 1):
        tap = taps[half + s]
        if tap == 0:
            continue
        inner = pair[: size - 2 * s]
        np.add(flat[2 * s:], flat[: size - 2 * s], out=inner)
        inner *= tap
        out[s: size - s] += inner
    return out.reshape(a.shape)


def _correlate_columns(a: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """Centred correlation down axis -2 with zero padding, by shifted row blocks."""
    half = len(taps) // 2
    n = a.shape[-2]
    if np.array_equal(taps, taps[::-1]) and n > 2 * half:
        return _correlate_columns_symmetric(a, taps)
    out = a * taps[half]
    scratch = np.empty_like(a)
    for k, tap in enumerate(taps):
        s = k - half
        if s == 0 or tap == 0:
            continue
        if s > 0:
            buf = np.multiply(a[..., s:, :], tap, out=scratch[..., : n - s, :])
            out[..., : n - s, :] += buf
        else:
            buf = np.multiply(a[..., : n + s, :], tap, out=scratch[..., : n + s, :])
            out[..., -s:, :] += buf
    return out


def _correlate_columns_symmetric(a: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """:func:`_correlate_columns` for symmetric taps (every factor here): the two rows ``s`` away are added
    before they are weighted, one multiplication per pair of taps instead of one per tap."""
    half = len(taps) // 2
    n = a.shape[-2]
    out = a * taps[half]
    pair = np.empty_like(a[..., : n - 2, :])
    for s in range(1, half + 1):
        tap = taps[half + s]
        if tap == 0:
            continue
        inner = pair[..., : n - 2 * s, :]
        np.add(a[..., 2 * s:, :], a[..., : n - 2 * s, :], out=inner)
        inner *= tap
        out[..., s: n - s, :] += inner
        # the first and last s rows have one neighbour s away
        edge = np.multiply(a[..., s: 2 * s, :], tap, out=pair[..., :s, :])
        out[..., :s, :] += edge
        edge = np.multiply(a[..., n - 2 * s: n - s, :], tap, out=pair[..., :s, :])
        out[..., n - s:, :] += edge
    return out


def apply_axis(name: str, a: np.ndarray, axis: int, *, transpose: bool = False) -> np.ndarray:
    """Apply the 1-D factor ``name`` (``B``, ``A0``, ``A1``, ``A2``) along ``axis`` (-1 or -2)."""
    n = a.shape[axis]
    taps, top, bottom, dense, first, last = _axis_operator(name, n, transpose)
    if dense is not None:
        moved = np.moveaxis(a, axis, -1)
        return np.moveaxis(moved @ dense.astype(a.dtype).T, -1, axis)
    if axis == -1:
        out = _correlate_rows(a, taps.astype(a.dtype))
        ends, inputs = first.shape[1], first.shape[0]
        out[..., :ends] = a[..., :inputs] @ first.astype(a.dtype)
        out[..., -ends:] = a[..., -inputs:] @ last.astype(a.dtype)
    else:
        out = _correlate_columns(a, taps.astype(a.dtype))
        out[..., :_CORNER, :] += np.einsum("ij,...jw->...iw", top.astype(a.dtype), a[..., :_CORNER, :])
        out[..., -_CORNER:, :] += np.einsum("ij,...jw->...iw", bottom.astype(a.dtype), a[..., -_CORNER:, :])
    return out


def bspline_synthesis(c: np.ndarray) -> np.ndarray:
    """``x = B c``: samples at the pixel centres of the cubic spline with
    coefficients ``c`` (separable filter [1, 4, 1] / 6, point-reflected ends)."""
    return apply_axis("B", apply_axis("B", c, -2), -1)


def bspline_synthesis_adjoint(x: np.ndarray) -> np.ndarray:
    """``B^T x``, the exact adjoint of :func:`bspline_synthesis`."""
    return apply_axis("B", apply_axis("B", x, -1, transpose=True), -2, transpose=True)


def bl2_gram(c: np.ndarray) -> np.ndarray:
    """``H3 c`` (see :func:`bl2_gram_reference` for its definition), as six
    separable passes: ``H3 = A2x A0y + 2 A1x A1y + A0x A2y`` where ``A0`` is the
    Gram section of ``beta3`` and ``A1 = D1^T G2 D1``, ``A2 = D2^T G1 D2``."""
    out = apply_axis("A2", apply_axis("A0", c, -2), -1)
    out += 2 * apply_axis("A1", apply_axis("A1", c, -2), -1)
    out += apply_axis("A0", apply_axis("A2", c, -2), -1)
    return out
