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

from ..solvers.fill import push_pull_fill
from ..solvers.passes import recover_channels
from ..solvers.sparse_file import read_sparse


#: the "method" of a first preview: the pull-push fill, instant and blurry (milliseconds at HD)
QUICK_FILL = "pull-push"


class RecoveryCancelled(Exception):
    """The job was cancelled before the recovery finished."""


class RecoveryJob:
    """``recover_channels`` of one sparse render in a worker thread."""

    def __init__(self, pixels, channels, mask, method: str = "ss", options: dict | None = None, *,
                 denoised: bool = False):
        self._arguments = (pixels, list(channels) if channels is not None else None, mask, method,
                           dict(options or {}))
        self._denoised = denoised
        self._path = None
        #: the sparse-render file read by a job made with :meth:`from_file`
        self.sparse = None
        self._cancel = threading.Event()
        self._thread = None
        self.progress = 0.0
        self.result = None
        self.error = None
        #: seconds the recovery ran (set when it ends)
        self.seconds = None

    @classmethod
    def from_file(cls, path, method: str = "ss", options: dict | None = None) -> "RecoveryJob":
        """A job that reads the sparse-render file at ``path`` in its thread too (the UI thread never waits)."""
        job = cls(None, None, None, method, options)
        job._path = path
        return job

    def _report(self, fraction: float) -> None:
        if self._cancel.is_set():
            raise RecoveryCancelled
        self.progress = fraction

    def _run(self) -> None:
        pixels, channels, mask, method, options = self._arguments
        start = time.perf_counter()
        try:
            denoised = self._denoised
            if self._path is not None:
                self.sparse = read_sparse(self._path)
                pixels, channels, mask = self.sparse.pixels, self.sparse.channels, self.sparse.mask
                denoised = self.sparse.undenoised is not None
            if method == QUICK_FILL:
                self.result = np.moveaxis(push_pull_fill(np.moveaxis(pixels, -1, 0), mask), 0, -1)
            else:
                self.result = recover_channels(pixels, channels, mask, method, denoised=denoised,
                                               progress=self._report, **options)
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
