"""Conjugate gradients on channel stacks: each channel's system solved, with or without a preconditioner."""
import numpy as np
import pytest

from cvr.solvers._numerics import linops
from cvr.solvers._numerics.cg import conjugate_gradients


def _system(shape=(3, 40, 300), seed=0):
    """A x = b with A = diag(d) + a 5-point Laplacian (SPD), a different scale per channel."""
    rng = np.random.default_rng(seed)
    d = (10.0 ** rng.uniform(-1, 3, shape[1:])).astype(np.float32)  # a diagonal that varies: Jacobi pays

    def apply(x):
        out = d * x
        for axis in (-2, -1):
            difference = np.diff(x, axis=axis)
            cut = [slice(None)] * x.ndim
            cut[axis] = slice(None, -1)
            out[tuple(cut)] -= difference
            cut[axis] = slice(1, None)
            out[tuple(cut)] += difference
        return out

    b = rng.normal(size=shape).astype(np.float32) * np.float32([[[1]], [[1e3]], [[1e-3]]])[: shape[0]]
    return apply, b, (1 / (d + 4)).astype(np.float32)


@pytest.mark.parametrize("preconditioned", [False, True])
def test_each_channel_is_solved(preconditioned):
    apply, b, inverse = _system()
    x = np.zeros_like(b)
    steps = []
    conjugate_gradients(apply, x, b.copy(), reference=np.sqrt(linops.channel_dot(b, b)), tol=1e-6, maxiter=500,
                        inverse_diagonal=inverse if preconditioned else None,
                        callback=lambda k, worst: steps.append(worst) and False)
    residual = np.sqrt(linops.channel_dot(b - apply(x), b - apply(x)) / linops.channel_dot(b, b))
    assert residual.max() < 1e-5  # float32 arithmetic; each channel against its own scale
    assert steps[-1] <= 1e-6 < steps[0]


def test_the_preconditioner_saves_steps():
    apply, b, inverse = _system()
    counts = [conjugate_gradients(apply, np.zeros_like(b), b.copy(), reference=np.sqrt(linops.channel_dot(b, b)),
                                  tol=1e-5, maxiter=500, inverse_diagonal=diagonal)[1]
              for diagonal in (None, inverse)]
    assert counts[1] < counts[0]


def test_a_solved_channel_does_not_move_and_the_callback_stops():
    apply, b, inverse = _system()
    start = np.random.default_rng(1).normal(size=b.shape).astype(np.float32)
    b[0] = apply(start)[0]  # channel 0 starts at its solution
    x = start.copy()
    conjugate_gradients(apply, x, b - apply(x), reference=np.sqrt(linops.channel_dot(b, b)), tol=1e-6,
                        maxiter=500, inverse_diagonal=inverse)
    np.testing.assert_array_equal(x[0], start[0])
    assert not np.allclose(x[1:], start[1:])
    stopped = start.copy()
    _, steps = conjugate_gradients(apply, stopped, b - apply(stopped), reference=np.sqrt(linops.channel_dot(b, b)),
                                   tol=1e-6, maxiter=500, callback=lambda k, worst: True)
    assert steps == 1


def test_threads_give_the_same_bits():
    """Pieces of 65536 values, two threads above four pieces a channel: the same sums in the same order."""
    apply, b, inverse = _system((2, 512, 600))
    results = []
    for workers in (1, 2):
        x = np.zeros_like(b)
        conjugate_gradients(apply, x, b.copy(), reference=np.sqrt(linops.channel_dot(b, b)), tol=1e-5,
                            maxiter=60, inverse_diagonal=inverse, workers=workers)
        results.append(x)
    np.testing.assert_array_equal(results[0], results[1])


@pytest.mark.parametrize("preconditioned", [False, True])
def test_small_channels_updated_whole_reach_the_same_solution(monkeypatch, preconditioned):
    """Channels of up to WHOLE_UP_TO pixels take whole-stack updates with float32 pairwise dots; the
    piece-by-piece path (float64 sums) is what they replaced."""
    from cvr.solvers._numerics import cg

    apply, b, inverse = _system((3, 40, 300))
    assert b[0].size <= cg.WHOLE_UP_TO
    results = {}
    for whole in (cg.WHOLE_UP_TO, 0):
        monkeypatch.setattr(cg, "WHOLE_UP_TO", whole)
        monkeypatch.setattr(linops, "SMALL_DOT", whole)
        x = np.zeros_like(b)
        _, steps = conjugate_gradients(apply, x, b.copy(), reference=np.sqrt(linops.channel_dot(b, b)), tol=1e-6,
                                       maxiter=500, inverse_diagonal=inverse if preconditioned else None)
        results[whole > 0] = (x, steps)
    (whole, whole_steps), (pieces, piece_steps) = results[True], results[False]
    assert abs(whole_steps - piece_steps) <= 2
    scale = np.abs(pieces).max(axis=(1, 2), keepdims=True)
    assert (np.abs(whole - pieces) / scale).max() < 1e-5


def test_small_channel_dots_are_accurate():
    rng = np.random.default_rng(2)
    u, v = rng.normal(size=(2, 3, 192, 192)).astype(np.float32) * np.float32([[[1]], [[1e4]], [[1e-4]]])
    assert u[0].size <= linops.SMALL_DOT
    exact = np.einsum("chw,chw->c", u.astype(np.float64), v.astype(np.float64)).reshape(-1, 1, 1)
    np.testing.assert_allclose(linops.channel_dot(u, v), exact, rtol=1e-5)
    np.testing.assert_allclose(linops.channel_dot(u, u), np.einsum("chw,chw->c", u.astype(np.float64),
                                                                   u.astype(np.float64)).reshape(-1, 1, 1), rtol=1e-6)
