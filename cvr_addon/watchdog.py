"""A watchdog outside Blender: a command that shows no sign of progress for too long is ended.

On a farm a Blender that hangs (a driver that stops answering, a deadlock) must fail its task, so that
the Manager gives the task out again. Flamenco does not see it: its Worker asks the Manager every few
seconds whether it may go on running the task, and each ask counts as the task's sign of life (Flamenco
3.9, ``MayWorkerRun``), so its task timeout catches a Worker that stopped calling, never a hung command
under a live Worker; the task stays active for ever.

The watchdog is a small process of its own (a thread would freeze with Blender). The command sends it a
byte on every sign of progress: each line it writes, and each status update of Cycles while a frame
renders (``bpy.app.handlers.render_stats``). When ``limit`` seconds pass without one it says so on
stderr, which the Worker keeps in the task's log, and ends the command with SIGKILL; the command then
exits with a failure like any other. It ends itself when the command does.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

#: what the watchdog runs: the command's process id, the limit in seconds, the pipe it reads
_WATCH = """
import os, select, signal, sys
parent, limit, pipe = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
while True:
    ready, _, _ = select.select([pipe], [], [], limit)
    if ready:
        if not os.read(pipe, 65536):
            sys.exit(0)  # the command ended
        continue
    sys.stderr.write(f"cvr: no sign of progress for {limit:g} s (--stall-limit): the command is ended so that "
                     "its task fails and can run again\\n")
    sys.stderr.flush()
    try:
        os.kill(parent, signal.SIGKILL)
    except ProcessLookupError:
        pass
    sys.exit(0)
"""

#: the name the watchdog's process carries in its arguments (what a process list shows)
MARK = "cvr-watchdog"


class _Beating:
    """A text stream that passes everything on to ``stream`` and beats on each write."""

    def __init__(self, stream, beat):
        self._stream, self._beat = stream, beat

    def write(self, text):
        self._beat()
        return self._stream.write(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _render_stats_handlers():
    try:
        import bpy
    except ImportError:
        return None
    return bpy.app.handlers.render_stats


@contextlib.contextmanager
def watching(limit: float | None):
    """While the block runs, end this process if ``limit`` seconds (None or 0: no watchdog) pass without a
    line written to stdout or stderr or a Cycles status update."""
    if not limit:
        yield None
        return
    if limit < 0:
        raise ValueError(f"--stall-limit takes seconds >= 0, got {limit:g}")
    if not sys.executable or not os.path.isfile(sys.executable):
        print(f"cvr: warning: no Python executable to run the watchdog ({sys.executable!r}); --stall-limit is "
              "not watched", file=sys.stderr)
        yield None
        return
    read, write = os.pipe()
    os.set_blocking(write, False)
    watchdog = subprocess.Popen([sys.executable, "-I", "-c", _WATCH, str(os.getpid()), str(float(limit)), str(read),
                                 MARK], pass_fds=(read,), stdin=subprocess.DEVNULL)
    os.close(read)

    def beat(*_):
        try:
            os.write(write, b".")
        except (BlockingIOError, OSError):
            pass  # the pipe is full of beats the watchdog has not read yet, or it has ended

    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Beating(sys.stdout, beat), _Beating(sys.stderr, beat)
    handlers = _render_stats_handlers()
    if handlers is not None:
        handlers.append(beat)
    try:
        yield watchdog
    finally:
        if handlers is not None and beat in handlers:
            handlers.remove(beat)  # left registered, it hangs Blender 4.5 at exit
        sys.stdout, sys.stderr = streams
        os.close(write)
        try:
            watchdog.wait(timeout=10)
        except subprocess.TimeoutExpired:
            watchdog.kill()
