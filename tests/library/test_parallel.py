"""Threads: independent tasks side by side, in order, the same bits as one after another."""
import threading
import time

import numpy as np

from cvr.solvers.methods import auto
from cvr.solvers import masks, noise, synthetic
from cvr.solvers._numerics import parallel


def test_tasks_come_back_in_order_from_other_threads():
    threads = set()

    def square(k):
        threads.add(threading.current_thread().name)
        time.sleep(0.02 * (5 - k))  # the first ones finish last
        return k * k

    assert list(parallel.imap_tasks(square, range(5), workers=2)) == [0, 1, 4, 9, 16]
    assert threads
    assert [name for name in threads if not name.startswith("cvr-task")] == []


def test_one_worker_runs_the_tasks_here():
    names = []
    assert list(parallel.imap_tasks(lambda k: names.append(threading.current_thread().name) or k, [3, 1],
                                    workers=1)) == [3, 1]
    assert names == [threading.current_thread().name] * 2


def test_tasks_not_started_when_the_reader_stops_are_cancelled():
    started, release = [], threading.Event()

    def task(k):
        started.append(k)
        if k:
            release.wait(10)
        return k

    results = parallel.imap_tasks(task, range(12), workers=2)
    assert next(results) == 0
    results.close()
    release.set()
    list(parallel.imap_tasks(lambda k: k, range(2), workers=2))  # the pool's queue is first in, first out
    assert 1 <= len(started) <= 3  # those running when the reader stopped, not all twelve


def test_gcv_and_held_out_scores_do_not_depend_on_the_threads():
    volume = synthetic.volume_image((420, 420), seed=3)  # above 160,000 pixels: GCV's tiles; auto's 4 windows
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    noisy = volume + np.random.default_rng(1).normal(0, 0.02, volume.shape).astype(np.float32)
    values = np.moveaxis(np.where(mask[..., None], noisy, 0), -1, 0).astype(np.float32)
    weights = {workers: noise.gcv_lambda(values, mask, workers=workers) for workers in (1, 2)}
    assert weights[1] == weights[2] > noise.LAMBDA_CANDIDATES[0]

    held = mask & (np.random.default_rng(0).random(mask.shape) < 0.1)
    boxes = auto.windows(mask.shape, 160, 4)
    assert len(boxes) == 4
    for method, options in (("ss", {"lam": weights[1]}), ("hybrid", {})):
        scores = [auto.held_out_error(method, values, mask, held, boxes, options={**options, "workers": workers})
                  for workers in (1, 2)]
        assert scores[0] == scores[1] > 0


def test_row_blocks_give_the_function_s_own_result():
    """Wide frames are cut into blocks of 64 rows (3000 columns); each block sees ``halo`` rows around it."""
    from cvr.solvers.methods import ss

    rng = np.random.default_rng(4)
    c = rng.normal(size=(2, 300, 3000)).astype(np.float32)
    weights = (rng.random((300, 3000)) < 0.3).astype(np.float32)
    operator = lambda cc, ww: ss._normal_operator_local(cc, ww, np.float32(0.1))  # noqa: E731 (reach 3)
    whole = operator(c, weights)
    for workers in (1, 2):
        np.testing.assert_array_equal(parallel.map_row_slabs(operator, (c, weights), halo=ss._HALO, workers=workers),
                                      whole)  # SS's own halo
    # a halo shorter than the reach is wrong at the blocks' seams: the test can fail
    assert not np.array_equal(parallel.map_row_slabs(operator, (c, weights), halo=2, workers=1), whole)
