"""A sparse render in a second, background Blender, so the one the user works in never freezes.

The open file is saved as a copy (``save_as_mainfile(copy=True)``: unsaved
changes included, the user's file and its path untouched) into a temporary
folder; ``blender -b COPY --python background_child.py -- JOB.json`` renders
it and announces each sparse-render file it writes as a ``CVR-EVENT`` line.
A reader thread collects those lines (and keeps the whole output as a log);
the UI thread takes the events without ever waiting. Cancelling kills the
process at once and removes the temporary folder; a failure keeps the log in
the cache folder and says where.
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

from ..render.calibration import cache_folder
from ..errors import BackgroundRenderError

CHILD_SCRIPT = Path(__file__).with_name("background_child.py")
EVENT = "CVR-EVENT "
#: Blender's status line in background mode, e.g. "Fra:1 Mem:35.2M ... | Sample 16/64"
SAMPLE_LINE = re.compile(r"\| Sample (\d+)/(\d+)")



def blender_executable(preferred: str = "") -> str | None:
    """The Blender to start: ``preferred`` (the add-on's preference), ``$CVR_BLENDER``, else this Blender's
    own executable; None where there is none (``bpy`` as a Python module has no executable)."""
    import bpy

    for candidate in (preferred, os.environ.get("CVR_BLENDER", ""), bpy.app.binary_path):
        if candidate:
            return candidate
    return None


class BackgroundRender:
    """One background Blender rendering ``job`` (a dict, see background_child.py) of a saved copy."""

    def __init__(self, executable: str, job: dict, *, save_copy: Callable[[Path], None], blend_name: str):
        self.executable = executable
        self.job = dict(job)
        self.folder = Path(tempfile.mkdtemp(prefix="cvr-render-"))
        self.log_path = self.folder / "render.log"
        self.kept_log = None
        self.error_message = None
        #: how far Cycles is through the samples of the render under way (from Blender's status lines), 0..1
        self.sample_fraction = 0.0
        self._events = queue.Queue()
        self._process = None
        self._reader = None
        try:
            blend = self.folder / (blend_name or "untitled.blend")
            save_copy(blend)
            job_path = self.folder / "job.json"
            job_path.write_text(json.dumps(self.job))
            self.command = [executable, "-b", str(blend), "--python-exit-code", "1", "--python", str(CHILD_SCRIPT),
                            "--", str(job_path)]
        except BaseException:
            self.remove()
            raise

    def start(self) -> "BackgroundRender":
        env = dict(os.environ, PYTHONUNBUFFERED="1", CVR_PARENT_SYS_PATH=os.pathsep.join(sys.path))
        try:
            self._process = subprocess.Popen(
                self.command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                text=True, errors="replace", env=env, start_new_session=(os.name == "posix"))
        except OSError as error:
            self.remove()
            raise BackgroundRenderError(f"cannot start Blender {self.executable!r}: {error.strerror or error}") \
                from None
        self.started = time.perf_counter()
        self._reader = threading.Thread(target=self._read, name="cvr-background-output", daemon=True)
        self._reader.start()
        return self

    def _read(self) -> None:
        with open(self.log_path, "w", encoding="utf-8") as log:
            for line in self._process.stdout:
                log.write(line)
                log.flush()
                samples = SAMPLE_LINE.search(line)
                if samples:
                    self.sample_fraction = int(samples.group(1)) / max(1, int(samples.group(2)))
                if line.startswith(EVENT):
                    try:
                        event = json.loads(line[len(EVENT):])
                    except ValueError:
                        continue
                    if event.get("event") == "error":
                        self.error_message = event.get("message")
                    elif event.get("event") == "rendering":  # a new render: its samples count from 0
                        self.sample_fraction = 0.0
                    self._events.put(event)

    def events(self) -> list[dict]:
        """The events announced since the last call (never waits)."""
        taken = []
        while True:
            try:
                taken.append(self._events.get_nowait())
            except queue.Empty:
                return taken

    @property
    def ended(self) -> bool:
        """The process has exited and all of its output is read."""
        return (self._process is not None and self._process.poll() is not None
                and not (self._reader and self._reader.is_alive()))

    @property
    def returncode(self):
        return self._process.poll() if self._process else None

    def failure(self) -> str:
        """One line saying why the process failed, and where its log is kept."""
        self.keep_log()
        why = self.error_message
        code = self.returncode
        if not why and code is not None and code < 0:  # ended by a signal from outside, not by an error of its own
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            why = f"the background Blender was killed from outside ({name})" + (
                ", as the system does when memory runs out" if -code == getattr(signal, "SIGKILL", 9) else "")
        if not why:
            lines = [line.strip() for line in self._log_text().splitlines() if line.strip()]
            why = f"the background Blender ended with exit code {code}" + (
                f": {lines[-1][:200]}" if lines else " and printed nothing")
        return f"{why} (log: {self.kept_log})"

    def _log_text(self) -> str:
        path = self.kept_log or self.log_path
        return path.read_text(encoding="utf-8", errors="replace") if path.exists() else ""

    def keep_log(self) -> Path:
        if self.kept_log is None:
            logs = cache_folder() / "logs"
            logs.mkdir(parents=True, exist_ok=True)
            self.kept_log = logs / time.strftime("render-%Y%m%d-%H%M%S.log")
            n = 1
            while self.kept_log.exists():
                n += 1
                self.kept_log = logs / time.strftime(f"render-%Y%m%d-%H%M%S-{n}.log")
            if self.log_path.exists():
                shutil.copyfile(self.log_path, self.kept_log)
            else:
                self.kept_log.write_text("")
        return self.kept_log

    def cancel(self) -> None:
        """End the process now (it and anything it started) and remove the temporary files."""
        process = self._process
        if process is not None and process.poll() is None:
            try:
                if os.name == "posix":
                    os.killpg(process.pid, signal.SIGKILL)
                else:
                    process.kill()
            except ProcessLookupError:
                pass
            process.wait()
        self.remove()

    def remove(self) -> None:
        if self._reader is not None:
            self._reader.join(5)
        shutil.rmtree(self.folder, ignore_errors=True)
