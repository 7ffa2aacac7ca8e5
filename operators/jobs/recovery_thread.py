"""Long work off Blender's main thread: the recovery of a sparse render as a cancellable job.

The render itself must run on the main thread (``bpy`` is not thread-safe);
the recovery is numpy and scipy, which release the GIL, so it runs in a worker
thread while the UI stays responsive. The UI thread polls :attr:`progress` and
:attr:`done` (a modal operator's timer) and may :meth:`cancel`: the worker
stops at its next solver iteration and the job ends with no result.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from ...solvers._numerics.fill import push_pull_fill
from ...solvers.passes import recover_sparse
from ...solvers.io.sparse_file import read_sparse
from ..errors import RecoveryCancelled


#: the "method" of a first preview: the pull-push fill, instant and blurry (one pass per pyramid level)
QUICK_FILL = "pull-push"



class RecoveryJob:
    """``recover_sparse`` of one sparse render (or sparse-render file) in a worker thread."""

    def __init__(self, sparse, method: str = "auto", options: dict | None = None):
        self._method, self._options = method, dict(options or {})
        self._path = None
        #: what is recovered: the sparse render, or the file read by a job made with :meth:`from_file`
        self.sparse = sparse
        self._cancel = threading.Event()
        self._thread = None
        self.progress = 0.0
        self.result = None
        self.error = None
        #: seconds the recovery ran (set when it ends)
        self.seconds = None

    @classmethod
    def from_file(cls, path, method: str = "auto", options: dict | None = None) -> "RecoveryJob":
        """A job that reads the sparse-render file at ``path`` in its thread too (the UI thread never waits)."""
        job = cls(None, method, options)
        job._path = path
        return job

    def _report(self, fraction: float) -> None:
        if self._cancel.is_set():
            raise RecoveryCancelled
        self.progress = fraction

    def _run(self) -> None:
        start = time.perf_counter()
        try:
            if self._path is not None:
                self.sparse = read_sparse(self._path)
            if self._method == QUICK_FILL:
                self.result = np.moveaxis(push_pull_fill(np.moveaxis(self.sparse.pixels, -1, 0),
                                                         self.sparse.mask), 0, -1)
            else:
                self.result = recover_sparse(self.sparse, self._method, progress=self._report, **self._options)
        except RecoveryCancelled:
            self.error = RecoveryCancelled("cancelled")
        except Exception as error:  # handed to the UI thread, which reports it
            self.error = error
        self.seconds = time.perf_counter() - start

    def start(self) -> "RecoveryJob":
        self._thread = threading.Thread(target=self._run, name="cvr-recovery", daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    @property
    def done(self) -> bool:
        return self._thread is not None and not self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout)
        return self.done
