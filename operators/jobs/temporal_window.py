"""An animation's frames recovered with their neighbours while the job goes on (``solvers.temporal``).

Each frame, once recovered alone, is handed in (:meth:`TemporalWindow.add`); a worker thread recovers it again
with the frames on each side as soon as they are there (``solvers.temporal.temporal_stream_passes``), and
:meth:`TemporalWindow.poll` hands back, without waiting, the frames finished since the last call, in order.
The job's main thread (Blender's interface) never waits for it.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import replace

import numpy as np

from ...solvers.temporal import temporal_stream_passes

_END = object()


class TemporalWindow:
    """``radius`` frames on each side; ``still``: nothing moves on screen (the motion is 0, not estimated);
    ``step``: frames of the animation between two frames handed in (a Vector pass is followed only at 1)."""

    def __init__(self, radius: int, *, still: bool = False, step: int = 1):
        self.radius, self.step = radius, step
        self._waiting = {}  # number -> CompressiveFrame recovered alone
        self._in, self._out = queue.Queue(), queue.Queue()
        self._shape = []
        self.finished = self.closed = False
        motion = self._no_motion if still else None
        self._thread = threading.Thread(target=self._run, args=(motion,), name="cvr-temporal", daemon=True)
        self._thread.start()

    def _no_motion(self, a, b):
        return np.zeros((2, *self._shape[0]), dtype=np.float32)

    def _run(self, motion):
        try:
            for number, result in temporal_stream_passes(iter(self._in.get, _END), radius=self.radius,
                                                         motion=motion, step=self.step):
                self._out.put((number, result))
        except Exception as error:  # handed to the job's thread
            self._out.put((None, error))
        self._out.put((None, _END))

    def add(self, number: int, frame) -> None:
        """``frame`` (a CompressiveFrame), frame ``number`` recovered alone."""
        self._waiting[number] = frame
        self._shape[:] = [frame.sparse.mask.shape]
        self._in.put((number, frame.recovered, frame.channels, frame.sparse.mask))

    def gap(self, number: int) -> None:
        """No window reaches across here (a cut before ``number``, or a frame that is not rendered)."""
        self._in.put((number, None, None, None))

    def close(self) -> None:
        """No more frames: the last ones are finished with the side they have (again: nothing)."""
        if not self.closed:
            self.closed = True
            self._in.put(_END)

    @property
    def pending(self) -> bool:
        return not self.finished

    def poll(self) -> list:
        """``[(number, CompressiveFrame)]`` finished since the last call: the colour recovered with the neighbours,
        the note in ``sparse.notes``, the window's time added to ``recovery_seconds``."""
        done = []
        while True:
            try:
                number, result = self._out.get_nowait()
            except queue.Empty:
                return done
            if result is _END:
                self.finished = True
                return done
            if isinstance(result, Exception):
                raise result
            frame = self._waiting.pop(number)
            sparse = replace(frame.sparse, notes=list(frame.sparse.notes) + [result.note])
            done.append((number, replace(frame, sparse=sparse, recovered=result.image,
                                         recovery_seconds=frame.recovery_seconds + result.seconds)))
