"""Every operator against its adjoint (dot test) and the fast filters against their definitions."""
import numpy as np
import pytest

from cvr.solvers._numerics import linops


def dot(a, b):
    return float(np.vdot(a, b).real)


@pytest.mark.parametrize("shape", [(2, 7, 9), (1, 1, 5), (3, 16, 33), (1, 40, 2)])
def test_adjoint_pairs(rng, shape):
    x = rng.standard_normal(shape)
    g = rng.standard_normal((2,) + shape)
    assert dot(linops.grad(x), g) == pytest.approx(dot(x, linops.grad_adjoint(g)), abs=1e-9)
    y = rng.standard_normal(shape)
    assert dot(linops.bspline_synthesis_reference(x), y) == pytest.approx(
        dot(x, linops.bspline_synthesis_adjoint_reference(y)), abs=1e-9)


@pytest.mark.parametrize("shape", [(2, 5, 7), (1, 13, 17), (3, 40, 33), (1, 1, 9), (2, 30, 3),
                                   (2, 14, 13), (1, 3, 14), (3, 20, 250)])
def test_fast_filters_match_definitions(rng, shape):
    """Rows at least 13 wide take the flat-row path (whose row ends are recomputed), shorter ones a dense matrix."""
    c = rng.standard_normal(shape).astype(np.float32)
    c64 = c.astype(np.float64)
    np.testing.assert_allclose(linops.bspline_synthesis(c), linops.bspline_synthesis_reference(c64), atol=1e-5)
    np.testing.assert_allclose(linops.bspline_synthesis_adjoint(c), linops.bspline_synthesis_adjoint_reference(c64),
                               atol=1e-5)
    np.testing.assert_allclose(linops.bl2_gram(c), linops.bl2_gram_reference(c64), atol=1e-5)


def test_bl2_gram_is_the_paper_filter_in_the_interior():
    """In the interior H3 is a2 (x) a0 + 2 a1 (x) a1 + a0 (x) a2 (METHODS.md)."""
    a0 = np.array([1, 120, 1191, 2416, 1191, 120, 1]) / 5040
    a1 = np.array([-1, -24, -15, 80, -15, -24, -1]) / 120
    a2 = np.array([1, 0, -9, 16, -9, 0, 1]) / 6
    kernel = np.outer(a0, a2) + 2 * np.outer(a1, a1) + np.outer(a2, a0)
    impulse = np.zeros((1, 21, 21))
    impulse[0, 10, 10] = 1
    response = linops.bl2_gram_reference(impulse)[0, 7:14, 7:14]
    np.testing.assert_allclose(response, kernel, atol=1e-12)


def test_linear_functions_have_zero_bl2_energy_up_to_the_border():
    i, j = np.mgrid[0:12, 0:15]
    ramp = (0.3 * i - 0.7 * j + 2.0)[None]
    assert np.abs(linops.bl2_gram(ramp.astype(np.float32))).max() < 1e-5
    np.testing.assert_allclose(linops.bspline_synthesis_reference(ramp), ramp, atol=1e-12)
    # a quadratic has energy
    assert np.abs(linops.bl2_gram_reference((i * i)[None].astype(float))).max() > 0.1


def test_diagonals_are_exact(rng):
    shape = (7, 9)
    n = shape[0] * shape[1]
    mask = (rng.random(shape) < 0.3).astype(float)
    h_cols, b_cols = [], []
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1
        e = e.reshape(1, *shape)
        h_cols.append(linops.bl2_gram_reference(e).ravel())
        b_cols.append(linops.bspline_synthesis_adjoint_reference(mask * linops.bspline_synthesis_reference(e)).ravel())
    np.testing.assert_allclose(np.diag(np.array(h_cols).T), linops.bl2_gram_diagonal(shape).ravel(), atol=1e-12)
    np.testing.assert_allclose(np.diag(np.array(b_cols).T), linops.bspline_data_diagonal(mask).ravel(), atol=1e-12)


@pytest.mark.parametrize("shape", [(3, 34, 200), (1, 1, 5), (2, 7, 1), (1, 5, 2), (2, 3, 7, 9)])
def test_gradients_over_joined_rows_are_the_row_by_row_ones(rng, shape):
    """Contiguous rows are differenced as one long row, then the row ends put right: the same bits as the
    row-by-row passes that non-contiguous arrays take, whole or in row ranges."""
    def strided(a):  # the same values, every other element of a wider array
        wide = np.zeros(a.shape[:-1] + (2 * a.shape[-1],), dtype=a.dtype)
        wide[..., ::2] = a
        return wide[..., ::2]

    x = rng.standard_normal(shape).astype(np.float32)
    g = rng.standard_normal((2,) + shape).astype(np.float32)
    np.testing.assert_array_equal(linops.grad(x), linops.grad(strided(x)))
    np.testing.assert_array_equal(linops.grad_adjoint(g), linops.grad_adjoint(strided(g)))
    half = shape[-2] // 2
    by_rows, adjoint_by_rows = np.empty_like(g), np.empty_like(x)
    for rows in ((0, half), (half, shape[-2])):
        linops.grad(x, out=by_rows, rows=rows)
        linops.grad_adjoint(g, out=adjoint_by_rows, rows=rows)
    np.testing.assert_array_equal(by_rows, linops.grad(x))
    np.testing.assert_array_equal(adjoint_by_rows, linops.grad_adjoint(strided(g)))
