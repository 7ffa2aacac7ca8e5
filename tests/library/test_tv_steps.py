"""TV's block-wise PDHG steps against the generic solver, and the dtype of every solver's iterates."""
import numpy as np
import pytest

from cvr.solvers._numerics import linops, pdhg, tv_steps
from cvr.solvers import masks, synthetic
from cvr.solvers.methods import tv


@pytest.fixture(scope="module")
def problem():
    """Hard edges, 200 rows (two thread slabs, several blocks of rows), 25% LPS."""
    image = np.moveaxis(synthetic.isosurface_image((200, 160)), -1, 0).astype(np.float32)
    mask = masks.lps_mask(image.shape[1:], 0.25)
    return np.where(mask, image, 0).astype(np.float32), mask


def generic_tv(data, mask, maxiter, *, tol=0.0, step_rule="moved", start_from_fill=True, objective=None,
               check_every=25):
    """TV by :func:`pdhg.pdhg` with whole-array operators (what the block steps must reproduce): ``(x, steps)``.

    ``start_from_fill``: the dual and ratio of :func:`tv.dual_start` (TV's), else a zero dual at ``START_RATIO``.
    ``objective``: what the stopping rule evaluates (default the TV norm).
    """
    x = tv.push_pull_fill(data, mask)
    x[:, mask] = data[:, mask]
    y, ratio, _ = tv.dual_start(x) if start_from_fill else (np.zeros((2,) + x.shape, np.float32), pdhg.START_RATIO, 0)
    x, _, steps = pdhg.pdhg(
        x, y, ratio=ratio,
        K=lambda v, out: linops.grad(v, out), KT=lambda v, out: linops.grad_adjoint(v, out),
        prox_g=lambda v, tau: np.where(mask, data, v),
        prox_fstar=lambda v, sigma, rows: tv.project_dual_ball(v, "isotropic"),
        norm_K2=8.0, objective=objective or (lambda v: tv.tv_norm(v)), tol=tol, maxiter=maxiter,
        step_rule=step_rule, check_every=check_every)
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


#: TV's checks of its stopping rule: "relative decrease below ``tol`` over 25 steps" (solvers/methods/tv.py)
CHECK_EVERY = 25


def relative_decreases(values) -> list:
    """What the stopping rule measures at each check: ``|previous - current| / |current|``."""
    return [abs(before - after) / abs(after) for before, after in zip(values, values[1:])]


def assert_stopped_at_the_first_settled_check(values, tol):
    """``values``: the objective at the start and at each check. The last check's decrease is within ``tol``,
    every earlier one's was not (else the method would have stopped there)."""
    decreases = relative_decreases(values)
    assert decreases, "no check was made"
    assert decreases[-1] <= tol, f"stopped at a check whose decrease was {decreases[-1]:.3g} > tol {tol:g}"
    for check, decrease in enumerate(decreases[:-1], start=1):
        assert decrease > tol, f"check {check} had settled already ({decrease:.3g} <= {tol:g}) but it went on"


@pytest.mark.parametrize("tol", [1e-3, 1e-4])
def test_block_steps_stop_at_the_first_check_where_the_tv_norm_settled(problem, tol):
    """The stopping rule of :mod:`solvers._numerics.pdhg`, as the block steps run it: every 25 steps the TV norm
    of the iterate, against the check before (the start's norm before the first). Measured here: 125 steps at
    ``tol = 1e-3`` (decreases 3.6e-4 at the last check, at least 1.1e-3 before it), 200 at 1e-4 (7.7e-5; at
    least 1.04e-4)."""
    data, mask = problem
    start = tv.tv_norm(tv.push_pull_fill(data, mask))  # where TV starts (its dual_start's norm, the same bits)
    steps, norms = [], [start]

    def watch(k, x):
        steps.append(k)
        if k % CHECK_EVERY == 0:
            norms.append(tv.tv_norm(x))
        return False

    out = tv.tv_recover(data, mask, tol=tol, maxiter=5000, callback=watch)
    assert steps == list(range(1, len(steps) + 1))
    assert len(steps) % CHECK_EVERY == 0  # it stopped at a check,
    assert len(steps) < 5000  # by the rule, not the safety net
    assert len(norms) == len(steps) // CHECK_EVERY + 1
    assert tv.tv_norm(out) == pytest.approx(norms[-1], rel=1e-12)  # the iterate returned is the one checked
    assert_stopped_at_the_first_settled_check(norms, tol)


@pytest.mark.parametrize("check_every", [25, 10])
def test_generic_pdhg_stops_at_the_first_check_where_the_objective_settled(problem, check_every):
    """The same rule in :func:`pdhg.pdhg` (TV with ``eps > 0``, the CS methods), which evaluates ``objective``
    once at the start and once every ``check_every`` steps. Measured at ``tol = 1e-4``: 200 steps (25 a check)
    and 160 (10 a check)."""
    data, mask = problem
    seen = []

    def objective(v):
        seen.append(tv.tv_norm(v))
        return seen[-1]

    x, steps = generic_tv(data, mask, 5000, tol=1e-4, objective=objective, check_every=check_every)
    assert steps < 5000
    assert steps == check_every * (len(seen) - 1)  # the start, then one evaluation a check
    assert tv.tv_norm(x) == seen[-1]  # at the iterate returned
    assert_stopped_at_the_first_settled_check(seen, 1e-4)


def test_a_tighter_tolerance_takes_more_steps_and_ends_nearer_the_minimum(problem):
    """TV's minimisers are not unique, so "nearer" is in the objective: the TV norm above that of a long run
    (900 steps, no stopping rule). Measured: 125, 200 and 450 steps at 1e-3, 1e-4, 1e-5, the TV norm above the
    long run's by 0.40, 0.21 and 0.030 (of 561)."""
    data, mask = problem
    minimum = tv.tv_norm(tv.tv_recover(data, mask, tol=0.0, maxiter=900))
    steps, excess = [], []
    for tol in (1e-3, 1e-4, 1e-5):
        count = []
        out = tv.tv_recover(data, mask, tol=tol, callback=lambda k, x: count.append(k) and False)
        steps.append(len(count))
        excess.append(tv.tv_norm(out) - minimum)
    assert steps[0] < steps[1] < steps[2] < 900
    assert excess[0] > excess[1] > excess[2] > 0
    assert excess[0] > 3 * excess[2]  # not by a rounding error


@pytest.mark.parametrize("method, options", [("tv", {}), ("tv", {"eps": 1e-3})])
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
    assert pdhg.next_ratio(0.04, 0.0, 3.0) == 0.04
    assert pdhg.next_ratio(0.04, 3.0, 0.0) == 0.04


def test_moved_since_measures_and_catches_up():
    now = (np.arange(12, dtype=np.float32).reshape(3, 4), np.ones((2, 3), np.float32))
    then = (np.zeros((3, 4), np.float32), np.ones((2, 3), np.float32) * 3)
    expected = np.sqrt(np.sum(np.arange(12.0) ** 2) + 6 * 4.0)
    assert pdhg.moved_since(now, then) == pytest.approx(expected)
    for k, (n, t) in enumerate(zip(now, then)):
        np.testing.assert_array_equal(t, n, err_msg=f"part {k}")


def test_moved_rule_converges_in_fewer_steps_than_the_adaptive_one(problem):
    """The claim of :mod:`solvers._numerics.pdhg`: a lower TV norm, by the same stopping rule, in fewer steps."""
    data, mask = problem
    found = {}
    for rule in pdhg.STEP_RULES:
        x, steps = generic_tv(data, mask, 5000, tol=1e-4, step_rule=rule, start_from_fill=False)
        found[rule] = steps, tv.tv_norm(x)
    assert found["moved"][0] < found["adaptive"][0]
    assert found["moved"][1] <= found["adaptive"][1]


def test_unknown_step_rule_is_refused(problem):
    data, mask = problem
    with pytest.raises(ValueError, match="step_rule"):
        pdhg.pdhg(data, np.zeros((2,) + data.shape, np.float32), K=None, KT=None, prox_g=None, prox_fstar=None,
                  norm_K2=8.0, objective=None, tol=0.0, maxiter=1, step_rule="fast")


@pytest.mark.parametrize("norm", tv.NORMS)
def test_dual_start_is_a_subgradient_of_the_tv_norm_of_the_fill(problem, norm):
    """In the dual ball, and ``<y, grad x> = ||x||_TV``: what the dual is at the solution, taken at the start."""
    data, mask = problem
    x = tv.push_pull_fill(data, mask)
    y, _, start_norm = tv.dual_start(x, norm)
    assert start_norm == tv.tv_norm(x, norm)  # the stopping rule's first value, the same bits
    g = linops.grad(x)
    magnitude = np.sqrt(np.einsum("kchw,kchw->hw", y, y)) if norm == "isotropic" else np.abs(y)
    assert magnitude.max() <= 1 + 1e-6
    assert float(np.sum(y.astype(np.float64) * g)) == pytest.approx(tv.tv_norm(x, norm), rel=1e-5)
    flat = ~g.any(axis=(0, 1))
    assert flat.any()  # the isosurface's empty background:
    assert not y[..., flat].any()  # no direction there


def test_start_ratio_follows_the_values_scale_and_the_frame_size():
    small, large = (np.moveaxis(synthetic.volume_image(shape, seed=1), -1, 0).astype(np.float32)
                    for shape in ((100, 80), (200, 160)))
    ratio = tv.dual_start(small)[1]
    assert tv.dual_start(4 * small)[1] == pytest.approx(4 * ratio, rel=1e-3)  # (4 x: a few more pixels vary)
    assert tv.dual_start(large)[1] == pytest.approx(ratio / 2, rel=0.1)  # the same picture, twice the size
    assert tv.dual_start(np.ones((3, 20, 30), np.float32))[1] == pdhg.START_RATIO  # flat: nothing to measure


@pytest.mark.parametrize("image", ["volume", "isosurface"])
def test_the_start_from_the_fill_saves_steps_for_the_same_tv_norm(image, monkeypatch):
    picture = (synthetic.volume_image((240, 200), seed=1) if image == "volume"
               else synthetic.isosurface_image((200, 160)))
    x = np.moveaxis(picture, -1, 0).astype(np.float32)
    mask = masks.lps_mask(x.shape[1:], 0.25)
    data = np.where(mask, x, 0).astype(np.float32)
    found = {}
    for start in ("fill", "zero"):
        if start == "zero":
            monkeypatch.setattr(tv, "dual_start", lambda x, norm="isotropic": (
                np.zeros((2,) + x.shape, np.float32), pdhg.START_RATIO, tv.tv_norm(x, norm)))
        steps = []
        out = tv.tv_recover(data, mask, callback=lambda k, _x: steps.append(k) and False)
        found[start] = len(steps), tv.tv_norm(out)
    assert found["fill"][0] < found["zero"][0]
    assert found["fill"][1] == pytest.approx(found["zero"][1], rel=1e-3)


@pytest.mark.parametrize("shape", [(1, 9), (9, 1), (2, 5), (3, 4), (17, 2), (40, 13)])
def test_block_steps_are_the_generic_pdhg_on_small_and_thin_frames(shape, monkeypatch):
    """One row, one column, frames thinner than a block's halo: every edge case of the blocks' views."""
    monkeypatch.setattr(tv_steps, "BLOCK_PIXELS", 3 * shape[1])  # blocks of 3 rows
    image = np.random.default_rng(sum(shape)).random((3,) + shape, dtype=np.float32)
    mask = np.random.default_rng(1).random(shape) < 0.4
    mask.flat[0] = True
    data = np.where(mask, image, 0).astype(np.float32)
    blocks = tv.tv_recover(data, mask, tol=0.0, maxiter=60)
    whole, _ = generic_tv(data, mask, 60)
    np.testing.assert_allclose(blocks, whole, atol=1e-5)


def test_block_steps_are_the_whole_array_steps_bit_for_bit(problem, monkeypatch):
    """The blocks' views spell out ``linops.grad_adjoint`` and ``linops.grad`` in their order: the same bits."""
    data, mask = problem
    monkeypatch.setattr(tv_steps, "BLOCK_PIXELS", 9 * data.shape[-1])  # blocks of 9 rows, the last one shorter
    x = tv.push_pull_fill(data, mask)
    y, ratio, _ = tv.dual_start(x)
    tau, sigma = pdhg.steps_for_ratio(8.0, ratio)
    descent = (~mask).astype(np.float32) * np.float32(-tau)
    x_ref, y_ref = x.copy(), y.copy()
    for _ in range(3):
        move = linops.grad_adjoint(y_ref) * descent
        x_next = x_ref + move
        move = (move + x_next) * np.float32(sigma)
        y_ref = tv.project_dual_ball(linops.grad(move) + y_ref, "isotropic")
        x_ref = x_next
    blocks, _ = tv_steps.tv_pdhg(x.copy(), mask, project_dual=lambda v, out: tv.project_dual_ball(v, "isotropic", out=out),
                                 gradient_norm=tv.gradient_norm, tol=0.0, maxiter=3, y0=y.copy(), ratio=ratio,
                                 check_every=1000)
    np.testing.assert_array_equal(blocks, x_ref)


def test_a_given_start_is_made_feasible_and_left_as_the_caller_had_it(problem):
    data, mask = problem
    start = np.random.default_rng(3).random(data.shape, dtype=np.float32)
    kept = start.copy()
    out = tv.tv_recover(data, mask, x0=start)
    np.testing.assert_array_equal(start, kept)
    np.testing.assert_array_equal(out[:, mask], data[:, mask])  # the rendered pixels exactly, from any start
    assert tv.tv_norm(out) == pytest.approx(tv.tv_norm(tv.tv_recover(data, mask)), rel=2e-2)
