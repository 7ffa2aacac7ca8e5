"""TV's block-wise PDHG steps against the generic solver, and the dtype of every solver's iterates."""
import numpy as np
import pytest

from cvr.solvers import linops, masks, pdhg, synthetic, tv, tv_steps


@pytest.fixture(scope="module")
def problem():
    """Hard edges, 200 rows (two thread slabs, several blocks of rows), 25% LPS."""
    image = np.moveaxis(synthetic.isosurface_image((200, 160)), -1, 0).astype(np.float32)
    mask = masks.lps_mask(image.shape[1:], 0.25)
    return np.where(mask, image, 0).astype(np.float32), mask


def generic_tv(data, mask, maxiter, *, tol=0.0, step_rule="moved"):
    """TV by :func:`pdhg.pdhg` with whole-array operators (what the block steps must reproduce): ``(x, steps)``."""
    x = tv.push_pull_fill(data, mask)
    x[:, mask] = data[:, mask]
    x, _, steps = pdhg.pdhg(
        x, np.zeros((2,) + x.shape, np.float32),
        K=lambda v, out: linops.grad(v, out), KT=lambda v, out: linops.grad_adjoint(v, out),
        prox_g=lambda v, tau: np.where(mask, data, v),
        prox_fstar=lambda v, sigma, rows: tv.project_dual_ball(v, "isotropic"),
        norm_K2=8.0, objective=lambda v: tv.tv_norm(v), tol=tol, maxiter=maxiter, step_rule=step_rule)
    return x, steps


def test_block_steps_are_the_generic_pdhg(problem):
    data, mask = problem
    blocks = tv.tv_recover(data, mask, tol=0.0, maxiter=150)
    whole, _ = generic_tv(data, mask, 150)
    assert np.abs(blocks - whole).max() < 1e-3
    assert tv.tv_norm(blocks) == pytest.approx(tv.tv_norm(whole), rel=1e-5)


def test_block_steps_do_not_depend_on_threads_or_block_size(problem, monkeypatch):
    """Halo rows are computed by two blocks; both must write the same bits."""
    data, mask = problem
    monkeypatch.setenv("CVR_THREADS", "1")
    one = tv.tv_recover(data, mask, maxiter=120)
    monkeypatch.setenv("CVR_THREADS", "2")
    monkeypatch.setattr(tv_steps, "BLOCK_PIXELS", 7 * data.shape[-1])  # blocks of 7 rows
    two = tv.tv_recover(data, mask, maxiter=120)
    assert np.array_equal(one, two)


def test_block_steps_stop_by_the_objective_rule(problem):
    data, mask = problem
    steps = []
    tv.tv_recover(data, mask, callback=lambda k, x: steps.append(k) and False)
    assert len(steps) % 25 == 0 and 25 <= len(steps) < 5000


@pytest.mark.parametrize("method, options", [("tv", {}), ("tv", {"eps": 1e-3}), ("tgv", {"maxiter": 30})])
def test_iterates_stay_float32(problem, method, options):
    """numpy 2 turns float32 arrays times NumPy float64 scalars into float64: twice the memory and time."""
    from cvr.solvers.recover import METHODS
    data, mask = problem
    dtypes = set()
    out = METHODS[method](data, mask, callback=lambda k, x: dtypes.add(x.dtype) and False, **options)
    assert dtypes == {np.dtype(np.float32)}
    assert out.dtype == np.float32


def test_steps_keep_their_product_and_take_the_ratio():
    tau, sigma = pdhg.steps_for_ratio(8.0, 0.04)
    assert tau * sigma * 8.0 == pytest.approx(0.98)
    assert tau / sigma == pytest.approx(0.04)


def test_ratio_moves_towards_how_far_the_iterates_moved():
    # a geometric mean of the measurement (1 / 100) and the ratio before (0.04)
    assert pdhg.next_ratio(0.04, 1.0, 100.0, smoothing=0.5) == pytest.approx(0.02)
    assert pdhg.next_ratio(0.04, 1.0, 100.0, smoothing=1.0) == pytest.approx(0.01)
    # nothing moved (a solved or constant image): the ratio stays
    assert pdhg.next_ratio(0.04, 0.0, 3.0) == 0.04 and pdhg.next_ratio(0.04, 3.0, 0.0) == 0.04


def test_moved_since_measures_and_catches_up():
    now = (np.arange(12, dtype=np.float32).reshape(3, 4), np.ones((2, 3), np.float32))
    then = (np.zeros((3, 4), np.float32), np.ones((2, 3), np.float32) * 3)
    expected = np.sqrt(np.sum(np.arange(12.0) ** 2) + 6 * 4.0)
    assert pdhg.moved_since(now, then) == pytest.approx(expected)
    assert all(np.array_equal(n, t) for n, t in zip(now, then))


def test_moved_rule_converges_in_fewer_steps_than_the_adaptive_one(problem):
    """The claim of :mod:`solvers.pdhg`: a lower TV norm, by the same stopping rule, in fewer steps."""
    data, mask = problem
    found = {}
    for rule in pdhg.STEP_RULES:
        x, steps = generic_tv(data, mask, 5000, tol=1e-4, step_rule=rule)
        found[rule] = steps, tv.tv_norm(x)
    assert found["moved"][0] < found["adaptive"][0]
    assert found["moved"][1] <= found["adaptive"][1]


def test_unknown_step_rule_is_refused(problem):
    data, mask = problem
    with pytest.raises(ValueError, match="step_rule"):
        pdhg.pdhg(data, np.zeros((2,) + data.shape, np.float32), K=None, KT=None, prox_g=None, prox_fstar=None,
                  norm_K2=8.0, objective=None, tol=0.0, maxiter=1, step_rule="fast")
