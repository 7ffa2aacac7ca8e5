"""A compressive render whose pixels a background Blender renders: what the panel's buttons run.

It has the face of :class:`operators.jobs.frame_jobs.CompressiveJob` (``step``, ``cancel``,
``progress``, ``status``, ``written``, ``on_frame``) so one modal operator
drives either. Each :meth:`step` only looks and hands on: it takes the
background Blender's events (:mod:`operators.jobs.background_blender`), starts a recovery thread for
each sparse-render file announced (the file is read in that thread too), and
calls back with what has finished; it never waits, so Blender's interface
stays responsive for the whole render.

A still with the LPS distribution renders in stages (a preview of a few
percent of the pixels, then a refinement, then the rest): each stage's file
is recovered as a preview (``on_preview``; the first by the instant pull-push
fill, the next by the chosen method), newer stages supersede previews still
recovering; the last stage is the frame (``on_frame``). With
``compare`` the background Blender also renders the full frame, and
``on_reference`` gets it with the two render times.
"""

from __future__ import annotations

import threading
from typing import Callable

from ...solvers.io.sparse_file import read_sparse
from ..errors import BackgroundRenderError
from .background_blender import BackgroundRender
from ..compressive_frame import CompressiveFrame
from .recovery_thread import QUICK_FILL, RecoveryJob
from ..render.sparse import SparseRender, frame_shape
from .frame_jobs import CANCELLED, FINISHED, RUNNING, FrameJob

#: fractions of the frame's pixels rendered as live-preview stages before the rest of a still
PREVIEW_STAGES = (0.01, 0.04)


def preview_stages(fraction: float, render_options: dict, stages=PREVIEW_STAGES) -> list[float]:
    """The fractions a still renders at in turn: the preview stages below ``fraction``, then ``fraction``.

    Only LPS at the scene's resolution is progressive (each stage continues the same ordering)."""
    if render_options.get("distribution") != "lps" or render_options.get("scale", 1) != 1:
        return [fraction]
    return [f for f in stages if f < fraction / 2] + [fraction]


class _FileRead:
    """A sparse-render file read in a thread (the full render of a comparison)."""

    def __init__(self, path):
        self.result = self.error = None
        self._thread = threading.Thread(target=self._run, args=(path,), name="cvr-read", daemon=True)
        self._thread.start()

    def _run(self, path):
        try:
            self.result = read_sparse(path)
        except Exception as error:  # handed to the UI thread
            self.error = error

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()


class BackgroundJob(FrameJob):
    """Render ``frames`` of ``scene`` (None: the current frame) in a background Blender, recover them here.

    ``save_copy(path)`` writes the open file to ``path`` (the caller's ``bpy.ops.wm.save_as_mainfile``
    with ``copy=True``); ``stages``: the fractions of a still's stages (:func:`preview_stages`); the other
    settings are those of :class:`operators.jobs.frame_jobs.FrameJob`.
    """

    def __init__(self, scene, *, executable: str, save_copy: Callable, blend_name: str, compare: bool = False,
                 stages=None, on_preview: Callable[[CompressiveFrame, int, int], None] | None = None,
                 on_reference: Callable[[CompressiveFrame, SparseRender, float], None] | None = None, **settings):
        super().__init__(scene, **settings)
        self.compare = compare
        self.on_preview, self.on_reference = on_preview, on_reference
        self.stages = list(stages or [self.render_options["fraction"]])
        #: the background Blender's peak resident memory, when it has said
        self.background_memory_mib = None
        self.status = "starting a background Blender"
        h, w = frame_shape(scene)
        scale = self.render_options.get("scale", 1)
        self._frame_pixels = h * w * scale * scale
        self._seconds = {}  # frame -> render seconds of its sparse stages
        self._finals = []  # sparse events of last stages, waiting for their recovery
        self._final = None  # (event, job)
        self._preview = None  # (event, job)
        self._recovered = {}  # frame -> CompressiveFrame, kept until its reference arrives
        self._references = []  # (frame, seconds, _FileRead)
        self._frames_done = 0
        self._rendered = 0  # pixels the background Blender has rendered of the current frame
        self._target = 0  # ... once the render under way is done
        job = {"scene": scene.name, "frames": self.frames, "render_options": self.render_options,
               "stages": self.stages, "compare": compare, "method": self.method, "method_options": self.options,
               "temporal": self.temporal}
        self.process = BackgroundRender(executable, job, save_copy=save_copy, blend_name=blend_name).start()

    @property
    def progress(self) -> float:
        if self._state == FINISHED:
            return 1.0
        work = self.render_options["fraction"] * self._frame_pixels + (self._frame_pixels if self.compare else 0)
        # within a render, Blender's own sample count (a real Blender prints it in background mode)
        under_way = max(0, self._target - self._rendered) * self.process.sample_fraction
        within = 0.9 * min(1.0, (self._rendered + under_way) / work)
        if self._final is not None:
            within = max(within, 0.9 + 0.1 * self._final[1].progress)
        return min(1.0, (self._frames_done + within) / len(self.frames))

    def cancel(self) -> str:
        self.process.cancel()
        if self.window is not None:
            self.window.close()
        for running in (self._final, self._preview):
            if running is not None:
                running[1].cancel()
        self._final = self._preview = None
        self.status = "cancelled"
        self._state = CANCELLED
        return CANCELLED

    def _abort(self) -> None:
        self.cancel()

    def _take(self, event: dict) -> None:
        kind, number = event["event"], event.get("frame")
        if kind == "rendering":
            self._target = (self._rendered + self._frame_pixels if event["stage"] == "full"
                            else round(event["fraction"] * self._frame_pixels))
            if event["stage"] == "full":
                self.status = f"frame {number}: rendering the full frame to compare"
            elif event["stage"] == 0:
                self._rendered = 0
                self.status = f"frame {number}: rendering {event['fraction']:.0%} of the pixels"
            else:
                self.status = f"frame {number}: rendering up to {event['fraction']:.0%} of the pixels"
        elif kind == "sparse":
            self._rendered = event["count"]
            self._seconds[number] = self._seconds.get(number, 0.0) + event["seconds"]
            if event["stage"] == event["stages"] - 1:
                self._finals.append(event)
                if self._preview is not None and self._preview[0]["frame"] == number:
                    self._preview[1].cancel()
                    self._preview = None
            elif self.on_preview is not None:
                if self._preview is not None:  # superseded by a newer stage
                    self._preview[1].cancel()
                method = QUICK_FILL if event["stage"] == 0 else self.method  # the first preview at once
                self._preview = (event, RecoveryJob.from_file(event["path"], method, self.options).start())
        elif kind == "done":
            self.background_memory_mib = event.get("peak_memory_mib")
        elif kind == "full":
            self._rendered += self._frame_pixels
            self._references.append((number, event["seconds"], _FileRead(event["path"])))

    def _frame(self, event: dict, job: RecoveryJob) -> CompressiveFrame:
        sparse = job.sparse
        render = SparseRender(pixels=sparse.pixels, channels=list(sparse.channels), mask=sparse.mask,
                              backend=event["backend"], frame=event["frame"],
                              seconds=self._seconds.get(event["frame"], event["seconds"]),
                              rendered=event["count"], notes=list(event.get("notes") or []),
                              undenoised=sparse.undenoised, undenoised_channels=list(sparse.undenoised_channels),
                              albedo=sparse.albedo, albedo_channels=list(sparse.albedo_channels),
                              guide=sparse.guide, guide_channels=list(sparse.guide_channels),
                              lattice_method=sparse.lattice_method)
        return CompressiveFrame(sparse=render, recovered=job.result, render_seconds=render.seconds,
                                recovery_seconds=job.seconds)

    def _emit(self, number: int, frame: CompressiveFrame) -> None:
        super()._emit(number, frame)
        if self.compare:
            self._recovered[number] = frame
        self._frames_done += 1

    def _advance(self) -> str:
        for event in self.process.events():
            self._take(event)
        if self.window is not None:
            for number, frame in self.window.poll():
                self._emit(number, frame)
        if self._preview is not None and self._preview[1].done:
            event, job = self._preview
            self._preview = None
            if job.error is None:
                self.on_preview(self._frame(event, job), event["stage"], event["stages"])
        if self._final is not None and self._final[1].done:
            (event, job), self._final = self._final, None
            if job.error is not None:
                raise job.error
            for number, frame in self._deliver(event["frame"], self._frame(event, job)):
                self._emit(number, frame)
            self._rendered = 0
        if self._final is None and self._finals:
            event = self._finals.pop(0)
            self._final = (event, RecoveryJob.from_file(event["path"], self.method, self.options).start())
            self.status = f"frame {event['frame']}: recovering with {self.method}"
        for entry in list(self._references):
            number, seconds, read = entry
            if read.done and number in self._recovered:
                self._references.remove(entry)
                if read.error is not None:
                    raise read.error
                full = read.result
                reference = SparseRender(pixels=full.pixels, channels=list(full.channels), mask=full.mask,
                                         backend="mask", frame=number, seconds=seconds, rendered=full.mask.size)
                if self.on_reference:
                    self.on_reference(self._recovered.pop(number), reference, seconds)
        if self.process.ended:
            if self.process.returncode != 0:
                raise BackgroundRenderError(self.process.failure())
            if self._final is None and not self._finals and not self._references \
                    and not self._waiting_for_window(rendering_done=True):
                if self._preview is not None:
                    self._preview[1].cancel()
                    self._preview = None
                self.process.remove()
                self.status = "done"
                self._state = FINISHED
                return FINISHED
        return RUNNING
