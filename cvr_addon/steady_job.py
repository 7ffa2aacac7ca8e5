"""The panel's *Steady Rendered Animation*: frames rendered in full, recovered with their neighbours in a thread.

The work is :func:`.recover_window.recover_sequence_temporal`, as ``cvr recover FILES --temporal N`` does it
(numpy and OpenImageIO, no ``bpy``), so it runs off Blender's main thread while a modal operator's timer looks
at :attr:`SteadyJob.progress`. Cancelling stops it before the next frame is written; every frame is written
under a temporary name and renamed, so none is left half-written, and the renders themselves are only read.
"""

from __future__ import annotations

import re
import threading
from pathlib import Path

from ..operators.errors import RecoveryCancelled
from ..operators.jobs.frame_jobs import FINISHED, RUNNING
from .recover_window import recover_sequence_temporal


def steady_pattern(first_frame, number: int, folder=None):
    """Where the steadied frames go: ``folder`` (default ``steady/`` beside the renders) and the renders' file
    name with its frame number (``number``, that of ``first_frame``) as ``#``."""
    first_frame = Path(first_frame)
    name = first_frame.name
    digits = [m for m in re.finditer(r"\d+", name) if int(m.group()) == number]
    if not digits:
        raise ValueError(f"{name}: the frame number {number} is not in the file name")
    last = digits[-1]
    name = name[: last.start()] + "#" * len(last.group()) + name[last.end():]
    return Path(folder) / name if folder else first_frame.parent / "steady" / name


class SteadyJob:
    """``inputs`` (rendered frames, in order) recovered with ``radius`` frames on each side into ``output``
    (a ``#`` pattern), in a worker thread; :meth:`run` does it on the caller's thread."""

    def __init__(self, inputs, output, radius: int):
        self.inputs, self.output, self.radius = [Path(p) for p in inputs], output, radius
        self.written, self.skipped, self.failed = [], [], []
        self.error = None
        self._cancel = threading.Event()
        self._thread = None

    @property
    def progress(self) -> float:
        return (len(self.written) + len(self.skipped)) / max(1, len(self.inputs))

    @property
    def status(self) -> str:
        return f"{len(self.written)} of {len(self.inputs)} frames steadied"

    def _announce(self, kind, source, target, value) -> None:
        if kind == "written":
            self.written.append(target)
        elif kind == "skipped":
            self.skipped.append(target)
        if self._cancel.is_set():
            raise RecoveryCancelled

    def run(self) -> "SteadyJob":
        try:
            result = recover_sequence_temporal(self.inputs, self.output, radius=self.radius, stream=None,
                                               announce=self._announce)
            self.failed = result.failed
        except RecoveryCancelled:
            self.error = RecoveryCancelled("cancelled")
        except (OSError, ValueError) as error:  # handed to whoever reports it
            self.error = error
        return self

    def start(self) -> "SteadyJob":
        self._thread = threading.Thread(target=self.run, name="cvr-steady", daemon=True)
        self._thread.start()
        return self

    def cancel(self) -> None:
        self._cancel.set()

    def step(self) -> str:
        return RUNNING if self._thread is not None and self._thread.is_alive() else FINISHED

    def summary(self) -> str:
        """One line: what was written where, and what failed (the first reason)."""
        if self.error is not None:
            return f"Steady: {self.error}"
        text = f"Steady: {len(self.written)} frame(s) written"
        if self.written:
            text += f" to {Path(self.written[-1]).parent}"
        if self.skipped:
            text += f", {len(self.skipped)} done already (delete them to redo)"
        if self.failed:
            source, reason = self.failed[0]
            text += f"; {len(self.failed)} failed: {reason}"
        return text
