"""A compressive render of a still or of frames, advanced one step at a time by a timer.

Each :meth:`CompressiveJob.step` does a bounded piece of work on the main
thread: render the next frame's pixels (``bpy`` must render on the main
thread), or look at the recovery running in its worker thread, or write the
finished frame. A modal operator calls ``step`` on every timer event, so the UI
stays responsive while frames recover; ``cancel`` stops the recovery at its
next iteration. Frames are written under a temporary name and renamed, so a
cancel never leaves half a file; the scene's current frame is put back when
the job ends, however it ends.
"""

from __future__ import annotations

import time
from typing import Callable

from ...solvers.io.image_io import frame_path
from ..compressive_frame import CompressiveFrame
from .recovery_thread import RecoveryJob
from .temporal_window import TemporalWindow
from ..write_frames import save_sparse, sparse_path, sparse_settings, write_frame
from ..compressive_frame import render_samples

RUNNING, FINISHED, CANCELLED = "RUNNING", "FINISHED", "CANCELLED"


def write_frame_files(scene, frame: CompressiveFrame, path, *, keep_sparse: bool, method: str, options: dict,
                      render_options: dict) -> list:
    """Write a recovered frame to ``path`` (and its rendered pixels beside it if ``keep_sparse``): the paths."""
    path.parent.mkdir(parents=True, exist_ok=True)
    written = [write_frame(path, frame.recovered, frame.channels, scene)]
    if keep_sparse:
        sparse = frame.sparse
        settings = sparse_settings(scene, sparse, method=method, method_options=options, **render_options)
        written.append(save_sparse(sparse_path(path), sparse, settings))
    return written


class FrameJob:
    """What a compressive job holds: the scene, what to render and how to recover it, where frames go."""

    def __init__(self, scene, *, render_options: dict, method: str = "auto", options: dict | None = None,
                 frames=None, output=None, keep_sparse: bool = False, temporal="off",
                 on_frame: Callable[[CompressiveFrame], None] | None = None):
        from ..temporal import choose_temporal, shot_starts, still_shot, usual_step

        self.scene = scene
        self.render_options = dict(render_options)
        self.method = method
        self.options = dict(options or {})
        self.frames = list(frames) if frames is not None else [scene.frame_current]
        self.output = output
        self.keep_sparse = keep_sparse
        self.on_frame = on_frame
        self.written = []
        self._state = RUNNING
        #: frames on each side each frame is recovered with (``temporal``: auto, off or N), and why
        self.temporal, self.temporal_why = choose_temporal(temporal, self.frames, scene)
        self.cuts = shot_starts(scene, self.frames) if self.temporal else set()
        self.window = None
        if self.temporal:
            self.window = TemporalWindow(self.temporal, still=still_shot(scene, self.frames),
                                         step=usual_step(self.frames))

    def _emit(self, number: int, frame: CompressiveFrame) -> None:
        """A finished frame: written (if the job has an output) and handed to ``on_frame``."""
        if self.output:
            self.written += write_frame_files(self.scene, frame, frame_path(self.output, number),
                                              keep_sparse=self.keep_sparse, method=self.method,
                                              options=self.options, render_options=self.render_options)
        if self.on_frame:
            self.on_frame(frame)
        self.status = f"frame {number}: done"

    def _deliver(self, number: int, frame: CompressiveFrame) -> list:
        """A frame recovered alone: ``[(number, frame)]`` to write now, or (with the temporal window) those the
        window has finished."""
        if self.window is None:
            return [(number, frame)]
        if number in self.cuts:
            self.window.gap(number)
        self.window.add(number, frame)
        return self.window.poll()

    def _waiting_for_window(self, rendering_done: bool) -> bool:
        """Whether frames are still in the temporal window (closing it once the rendering is done)."""
        if self.window is None:
            return False
        if rendering_done:
            self.window.close()
        return self.window.pending

    def step(self) -> str:
        """Advance the job; returns RUNNING, FINISHED or CANCELLED (errors are raised after :meth:`_abort`)."""
        if self._state != RUNNING:
            return self._state
        try:
            return self._advance()
        except BaseException:
            self._abort()
            raise


class CompressiveJob(FrameJob):
    """Render and recover ``frames`` of ``scene`` (None: the current frame only).

    ``render_options`` go to :func:`operators.compressive_frame.render_samples` and on to
    :func:`operators.render.sparse.render_sparse` (fraction, distribution, seed, backend,
    samples, scale, denoise, guides, adaptive); ``method`` and ``options`` to the recovery.
    ``output`` (a path, ``#`` for the frame number) is written for each frame
    if given, with the rendered pixels beside it (``name.sparse.exr``) if
    ``keep_sparse``; ``on_frame(frame: CompressiveFrame)`` is called for each frame.
    """

    def __init__(self, scene, **settings):
        super().__init__(scene, **settings)
        self.original_frame = scene.frame_current
        self.status = "starting"
        self._index = 0
        self._sparse = None
        self._job = None

    @property
    def progress(self) -> float:
        """Fraction of the job done, 0..1 (a frame's render counts half, its recovery half)."""
        if self._state == FINISHED:
            return 1.0
        within = 0.0
        if self._job is not None:
            within = 0.5 + 0.5 * self._job.progress
        return (self._index + within) / max(1, len(self.frames))

    def _restore_frame(self) -> None:
        if self.scene.frame_current != self.original_frame:
            self.scene.frame_set(self.original_frame)

    def _finish(self, state: str) -> str:
        self._state = state
        self._restore_frame()
        return state

    def cancel(self) -> str:
        if self._job is not None:
            self._job.cancel()
            self._job.wait()
        self._job = None
        if self.window is not None:
            self.window.close()
        self.status = "cancelled"
        return self._finish(CANCELLED)

    def _abort(self) -> None:
        """After an error: stop the recovery, put the frame back."""
        if self._job is not None:
            self._job.cancel()
        self._finish(CANCELLED)

    def _advance(self) -> str:
        if self.window is not None:
            for number, frame in self.window.poll():
                self._emit(number, frame)
        if self._job is None:
            if self._index >= len(self.frames):
                if self._waiting_for_window(rendering_done=True):
                    self.status = "recovering the last frames with their neighbours"
                    return RUNNING
                self.status = "done"
                return self._finish(FINISHED)
            number = self.frames[self._index]
            if self.scene.frame_current != number:
                self.scene.frame_set(number)
            self.status = f"frame {number}: rendering"
            phase = {"phase": number} if self.temporal else {}
            self._sparse = render_samples(self.scene, method=self.method, options=self.options, **self.render_options,
                                          **phase)
            self._job = RecoveryJob(self._sparse, self.method, self.options).start()
            self.status = f"frame {number}: recovering with {self.method}"
            return RUNNING
        if not self._job.done:
            return RUNNING
        job, self._job = self._job, None
        if job.error is not None:
            raise job.error
        frame = CompressiveFrame(sparse=self._sparse, recovered=job.result, render_seconds=self._sparse.seconds,
                                 recovery_seconds=job.seconds)
        number = self.frames[self._index]
        for done, finished in self._deliver(number, frame):
            self._emit(done, finished)
        self._index += 1
        return RUNNING

    def run(self, poll_seconds: float = 0.05) -> str:
        """Step until the end (the blocking path: scripts, tests, the operator's execute)."""
        state = self.step()
        while state == RUNNING:
            if self._job is not None:
                self._job.wait(poll_seconds)
            elif self.window is not None and self._index >= len(self.frames):
                time.sleep(poll_seconds)  # the last frames, recovered with their neighbours
            state = self.step()
        return state
