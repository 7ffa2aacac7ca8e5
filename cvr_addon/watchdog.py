"""The stall limit: a command that shows no sign of progress for too long is ended and run again.

On a farm a Blender that hangs (a driver that stops answering, a deadlock) must not hold its task for
ever. Flamenco does not see it: its Worker asks the Manager every few seconds whether it may go on running
the task, and each ask counts as the task's sign of life (Flamenco 3.9, ``MayWorkerRun``), so its task
timeout catches a Worker that stopped calling, never a hung command under a live Worker. Nor may the task
simply fail: on two Workers the Manager then fails the whole job (below), and someone must requeue it.

So with ``cvr --stall-limit SECONDS`` the command runs in a process of its own, started with this process's
command line (Blender's, on a farm), and this one watches it: it holds no scene (a Blender that opened a
.blend for the command lets go of it first; the child opens it again) and cannot hang with it. The child's
output passes through the watcher, each chunk a sign of progress, and so is each Cycles status update of a
frame being rendered (``bpy.app.handlers.render_stats``: the child touches a file the watcher reads). When
``limit`` seconds pass with none, the watcher says so on stderr, which the Worker keeps in the task's log,
ends the child and its processes (SIGKILL), and starts it again, ``retries`` times at most: ``cvr render``
and ``cvr recover`` skip the frames already written, so a passing hang costs the limit and a restart. When the
retries are spent it exits with status 124 and the task fails. A child whose watcher is gone ends itself.

A Blender that crashes (a segfault, an abort, the kernel's out-of-memory killer) is run again the same way,
from the same retries: a failed task would fail the job just as a hung one would. When a task fails, Flamenco
3.9's Manager records the Worker as one that failed it, counts the Workers left to run it without those, and
fails the job if at most one is left, as if the failing Worker were still among them (``onTaskFailed`` in
``internal/manager/api_impl/worker_task_updates.go``): on two Workers the first failed task fails the job. A
command that ends with an error of its own (bad input, a damaged file, a full disk) is
not run again: it would fail the same way.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

#: the environment variable that tells the watched command (the child) where its beat file is
BEAT_FILE = "CVR_STALL_BEAT_FILE"
#: the environment variable that gives the child its watcher's process id
WATCHER = "CVR_STALL_WATCHER"
#: the exit status of a command ended by the stall limit with its retries spent (as ``timeout`` has it)
STALLED = 124
#: how often the watcher looks at the child, and the child at its watcher (seconds)
POLL_S = 0.5
#: the signals a crash ends a process with (SIGKILL: the out-of-memory killer), where the platform has them; a
#: termination asked for (SIGTERM, SIGINT: a cancelled task, Ctrl-C) is not a crash
CRASHES = {getattr(signal, name) for name in ("SIGSEGV", "SIGBUS", "SIGABRT", "SIGILL", "SIGFPE", "SIGKILL")
           if hasattr(signal, name)}
#: set once a termination was passed on to the child: whatever it then dies of is not a crash to run again for
_ENDING = threading.Event()


def watched(work, limit: float | None, retries: int = 1, *, arguments=None) -> int:
    """``work()``'s exit status, run under the stall limit: with ``limit`` seconds (None or 0: no limit, ``work``
    runs here), in a child process that is ended and run again ``retries`` times at most when it goes that long
    without a sign of progress, or runs again when it crashes (the module's docstring). ``arguments``: the
    command's own arguments, which must end this process's command line, since the child runs that again;
    ``work`` runs only in the child."""
    if os.environ.get(BEAT_FILE):
        with beating():
            return work()
    if not limit:
        return work()
    if limit < 0:
        raise ValueError(f"--stall-limit takes seconds >= 0, got {limit:g}")
    if int(retries) != retries or retries < 0:
        raise ValueError(f"--stall-retries takes a whole number >= 0, got {retries}")
    if arguments is not None and list(arguments) != sys.argv[len(sys.argv) - len(arguments):]:
        raise ValueError("--stall-limit runs the command again in a process of its own, so it takes a command "
                         "started from its own command line (cvr ..., or blender ... -- ...), not a call from a script")
    command = own_command_line()
    _let_go_of_the_scene()
    failures = []
    for attempt in range(int(retries) + 1):
        code = _run_once(command, float(limit))
        if code is None:
            what, status = f"no sign of progress for {limit:g} s (--stall-limit): the command was ended", STALLED
        elif code < 0 and -code in CRASHES and not _ENDING.is_set():
            name = signal.Signals(-code).name
            what, status = f"the command died of {name} (a crash)", 128 - code  # a shell's status for a signal
        else:
            return code
        failures.append("stalled" if code is None else "crashed")
        if attempt < retries:
            _say(f"cvr: {what} and runs again (retry {attempt + 1} of {int(retries)})")
        else:
            times = f"; it {_counted(failures)}" if attempt else ""
            _say(f"cvr: {what}{times}, so it fails (status {status}) and its task can run again")
    return status


def _counted(failures: list[str]) -> str:
    """``["stalled", "stalled"]`` -> ``"stalled 2 times"``; ``["stalled", "crashed"]`` -> ``"stalled 1 time and
    crashed 1 time"``."""
    kinds = dict.fromkeys(failures)
    return " and ".join(f"{kind} {failures.count(kind)} time{'s' if failures.count(kind) > 1 else ''}"
                        for kind in kinds)


def own_command_line() -> list[str]:
    """The command line that started this process: Blender's (``bpy.app.binary_path`` and ``sys.argv``) inside a
    Blender executable, else Python's (``sys.orig_argv``)."""
    bpy = sys.modules.get("bpy")
    binary = getattr(getattr(bpy, "app", None), "binary_path", "") if bpy is not None else ""
    if binary:
        return [binary, *sys.argv[1:]]
    return [sys.executable, *sys.orig_argv[1:]]


#: the kinds of data a scene holds that the watching Blender frees (where the release has them)
_SCENE_DATA = ("objects", "collections", "meshes", "curves", "volumes", "pointclouds", "hair_curves", "grease_pencils",
               "images", "materials", "node_groups", "textures", "worlds", "lights", "cameras", "particles", "lattices",
               "metaballs", "armatures", "actions", "movieclips", "sounds", "cache_files", "fonts")


def _let_go_of_the_scene() -> None:
    """Free what a Blender loaded for the command (in memory only; nothing is saved): the child opens the .blend
    again, and a farm node should not hold a large scene twice. Scenes, screens and the window manager stay,
    since Blender needs them."""
    bpy = sys.modules.get("bpy")
    if bpy is None or not getattr(bpy.data, "filepath", ""):
        return
    blocks = [block for kind in _SCENE_DATA for block in getattr(bpy.data, kind, ())]
    try:
        bpy.data.batch_remove(blocks)
    except (RuntimeError, TypeError, ReferenceError) as error:  # the child still runs; this one holds more memory
        _say(f"cvr: warning: the watching Blender keeps the scene in memory ({error})")


def _say(line: str) -> None:
    """A line on stderr, written straight to it so that it stays in order with the child's output."""
    _write_all(2, (line + "\n").encode())


def _write_all(fd: int, data: bytes) -> None:
    while data:
        try:
            data = data[os.write(fd, data):]
        except InterruptedError:
            continue
        except OSError:
            return  # the reader has gone (a closed terminal): the command goes on


def _run_once(command, limit: float) -> int | None:
    """Run ``command`` once under the watch; its exit status, or None when it was ended for a stall."""
    handle, beat_file = tempfile.mkstemp(prefix="cvr-beat-")
    os.close(handle)
    env = {**os.environ, BEAT_FILE: beat_file, WATCHER: str(os.getpid()), "PYTHONUNBUFFERED": "1"}
    child = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             env=env)
    last = [time.monotonic()]

    def forward(pipe, fd):
        while True:
            chunk = os.read(pipe.fileno(), 65536)
            if not chunk:
                return
            last[0] = time.monotonic()
            _write_all(fd, chunk)

    readers = [threading.Thread(target=forward, args=(pipe, fd), daemon=True)
               for pipe, fd in ((child.stdout, 1), (child.stderr, 2))]
    for reader in readers:
        reader.start()
    previous = _pass_on_termination(child)
    try:
        while True:
            try:
                code = child.wait(timeout=POLL_S)
                break
            except subprocess.TimeoutExpired:
                pass
            try:
                beaten = time.time() - os.stat(beat_file).st_mtime
            except OSError:
                beaten = float("inf")
            if min(time.monotonic() - last[0], beaten) > limit:
                _end(child)
                code = None
                break
    except KeyboardInterrupt:  # Ctrl-C reached the child too (one process group): let it finish its lines
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            _end(child)
        code = 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for reader in readers:
            reader.join(timeout=5)  # a grandchild still holding the pipes must not hold the watcher
        with contextlib.suppress(OSError):
            os.remove(beat_file)
    return code


def _pass_on_termination(child):
    """While the child runs, SIGTERM to the watcher (a cancelled task) goes on to the child; the former handler."""
    if not hasattr(signal, "SIGTERM") or threading.current_thread() is not threading.main_thread():
        return None

    def terminate(signum, frame):
        _ENDING.set()
        with contextlib.suppress(OSError):
            child.terminate()

    return signal.signal(signal.SIGTERM, terminate)


def _descendants(pid: int) -> list[int]:
    """The processes under ``pid`` (Linux's /proc; elsewhere none are found)."""
    parents = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return []
    for entry in entries:
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", "rb") as stat:
                    parents[int(entry)] = int(stat.read().rsplit(b")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    found, frontier = [], [pid]
    while frontier:
        frontier = [p for p, parent in parents.items() if parent in frontier]
        found.extend(frontier)
    return found


def _end(child) -> None:
    """SIGKILL to the child and every process under it (a frozen process cannot be asked to stop)."""
    for pid in _descendants(child.pid):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(OSError):
        child.kill()
    child.wait()


def _render_stats_handlers():
    try:
        import bpy
    except ImportError:
        return None
    return bpy.app.handlers.render_stats


def _follow_the_watcher(watcher: int) -> None:
    """End this child when its watcher is gone (a watcher killed outright cannot end it): at once on Linux
    (PR_SET_PDEATHSIG), within :data:`POLL_S` elsewhere on POSIX (a process whose parent dies gets another)."""
    if os.name != "posix":
        return
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != watcher:
        os._exit(STALLED)

    def follow():
        while os.getppid() == watcher:
            time.sleep(POLL_S)
        os._exit(STALLED)

    threading.Thread(target=follow, daemon=True, name="cvr-follow-the-watcher").start()


@contextlib.contextmanager
def beating():
    """In the watched child: each Cycles status update touches the beat file (once a second at most). The
    variables are taken out of the environment, so that the child's own processes are not taken for it."""
    beat_file = os.environ.pop(BEAT_FILE, None)
    watcher = os.environ.pop(WATCHER, None)
    if not beat_file:
        yield
        return
    if watcher and watcher.isdigit():
        _follow_the_watcher(int(watcher))
    for stream in (sys.stdout, sys.stderr):  # a pipe now: each line must reach the watcher as it is written
        with contextlib.suppress(AttributeError, ValueError):
            stream.reconfigure(line_buffering=True)
    touched = [0.0]

    def beat(*_):
        now = time.monotonic()
        if now - touched[0] >= 1.0:
            touched[0] = now
            with contextlib.suppress(OSError):
                os.utime(beat_file)

    handlers = _render_stats_handlers()
    if handlers is not None:
        handlers.append(beat)
    try:
        yield
    finally:
        if handlers is not None and beat in handlers:
            handlers.remove(beat)  # left registered, it hangs Blender 4.5 at exit
