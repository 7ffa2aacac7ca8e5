"""The stall limit (cvr_addon.watchdog): a command silent for too long is ended and run again, and so is one that
crashes; one that keeps talking, or whose Cycles render keeps reporting, is not, nor one that fails with an error
of its own or is cancelled; a watcher killed outright leaves no command behind."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from commands import cvr
from cvr.cvr_addon.watchdog import STALLED, watched

#: the stall limit of these cases: ten times the gap between the lines of a command that keeps talking, so a
#: busy machine does not end it
LIMIT = 5.0
#: how long a process may take to be gone after its end was seen
POLL = 1.0


def script(folder: Path, body: str, limit: float = LIMIT, retries: int = 1) -> Path:
    """A Python script whose ``work()`` runs ``body`` under ``watched(work, limit, retries)``."""
    path = folder / "command.py"
    path.write_text("import os, sys, time\nfrom pathlib import Path\nfrom cvr.cvr_addon.watchdog import watched\n\n"
                    "def work():\n%s\n    return 0\n\nsys.exit(watched(work, %r, %r))\n"
                    % (textwrap.indent(textwrap.dedent(body), "    "), limit, retries))
    return path


def run(path: Path, timeout: float = 90):
    start = time.monotonic()
    done = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=timeout,
                          cwd=path.parent)
    return done, time.monotonic() - start


def processes_running(path: Path) -> list[int]:
    """The processes whose command line names ``path``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and str(path).encode() in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
        except OSError:
            pass
    return found


def test_a_command_that_stalls_each_time_is_ended_after_its_retries_with_lines_saying_why(tmp_path):
    path = script(tmp_path, """
        for i in range(3):
            print("frame", i, flush=True)
            time.sleep(0.5)
        time.sleep(120)  # hung
    """, retries=1)
    done, seconds = run(path)
    assert done.returncode == STALLED, (done.returncode, done.stderr)
    assert done.stdout.count("frame 0") == 2 and done.stdout.count("frame ") == 6, "both runs' lines came through"
    assert f"cvr: no sign of progress for {LIMIT:g} s (--stall-limit): the command was ended and runs again " \
           "(retry 1 of 1)" in done.stderr
    assert "it stalled 2 times, so it fails (status 124)" in done.stderr
    assert 2 * LIMIT < seconds < 80, "each run ended on the limit, counted from its last line"
    time.sleep(POLL)
    assert processes_running(path) == [], "no stalled run is left behind"


def test_a_command_that_stalls_once_runs_again_and_finishes(tmp_path):
    path = script(tmp_path, """
        marker = Path("ran-once")
        print("start", flush=True)
        if not marker.exists():
            marker.touch()
            time.sleep(120)  # hung the first time only
        print("done", flush=True)
        return 3
    """, retries=2)
    done, seconds = run(path)
    assert done.returncode == 3, done.stderr  # the second run's own status
    assert re.findall(r"^(start|done)$", done.stdout, re.M) == ["start", "start", "done"]
    assert "(retry 1 of 2)" in done.stderr and "retry 2" not in done.stderr
    assert LIMIT < seconds < 60


def test_a_command_that_crashes_once_runs_again_and_finishes(tmp_path):
    """SIGKILL, as the out-of-memory killer sends it: the command runs again, within the same retries."""
    path = script(tmp_path, """
        marker = Path("ran-once")
        print("start", flush=True)
        if not marker.exists():
            marker.touch()
            os.kill(os.getpid(), 9)  # a crash the first time only
        print("done", flush=True)
        return 3
    """, limit=60)
    done, seconds = run(path)
    assert done.returncode == 3, done.stderr  # the second run's own status
    assert re.findall(r"^(start|done)$", done.stdout, re.M) == ["start", "start", "done"]
    assert "cvr: the command died of SIGKILL (a crash) and runs again (retry 1 of 1)" in done.stderr
    assert seconds < 30, "a crash is run again at once, not after the stall limit"


def test_a_command_that_crashes_each_time_fails_with_a_shells_status_after_its_retries(tmp_path):
    path = script(tmp_path, """
        print("start", flush=True)
        os.abort()
    """, limit=60, retries=2)
    done, _ = run(path)
    assert done.returncode == 128 + signal.SIGABRT, done.stderr
    assert done.stdout.count("start") == 3
    assert "the command died of SIGABRT (a crash); it crashed 3 times, so it fails (status 134)" in done.stderr


def test_a_command_that_stalls_then_crashes_counts_both_against_its_retries(tmp_path):
    path = script(tmp_path, """
        marker = Path("ran-once")
        print("start", flush=True)
        if not marker.exists():
            marker.touch()
            time.sleep(120)  # hung the first time
        os.abort()  # a crash the second
    """)
    done, _ = run(path)
    assert done.returncode == 134, done.stderr
    assert done.stdout.count("start") == 2
    assert "it stalled 1 time and crashed 1 time, so it fails (status 134)" in done.stderr


def test_a_command_that_fails_with_an_error_of_its_own_or_is_cancelled_is_not_run_again(tmp_path):
    """An error status would come back the same (bad input, a damaged file); a SIGTERM to the watcher (a task
    cancelled) goes on to the command, which then ends for good, whatever it ends with."""
    path = script(tmp_path, """
        print("start", flush=True)
        sys.exit(2)
    """, limit=60)
    done, _ = run(path)
    assert done.returncode == 2 and done.stdout.count("start") == 1 and "runs again" not in done.stderr

    path = script(tmp_path, """
        import signal
        signal.signal(signal.SIGTERM, lambda *_: os.abort())  # a Blender that crashes as it is ended
        print("start", flush=True)
        time.sleep(120)
    """, limit=60)
    watcher = subprocess.Popen([sys.executable, str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in watcher.stdout:  # Blender's own lines may come first (bpy imported beside the suite)
            if line.strip() == "start":
                break
        watcher.send_signal(signal.SIGTERM)
        out, err = watcher.communicate(timeout=30)
    finally:
        if watcher.poll() is None:
            watcher.kill()
    assert "start" not in out and "runs again" not in err, err  # one run: its line was read above
    assert watcher.returncode != 0
    time.sleep(POLL)
    assert processes_running(path) == []


def test_a_command_that_keeps_talking_longer_than_the_limit_runs_to_its_end(tmp_path):
    path = script(tmp_path, """
        for i in range(20):
            print("line", i, file=sys.stderr if i % 2 else sys.stdout, flush=True)  # either stream is a sign
            time.sleep(0.5)
    """)
    done, seconds = run(path)
    assert done.returncode == 0, done.stderr
    assert re.findall(r"^line \d+$", done.stdout, re.M)[:2] == ["line 0", "line 2"] and "line 19" in done.stderr
    assert seconds > 2 * LIMIT and "no sign of progress" not in done.stderr


def test_a_silent_render_that_reports_its_status_runs_to_its_end(tmp_path):
    """Cycles' status updates (``render_stats``) are signs of progress: called here as Cycles calls them, with no
    line written for longer than the limit."""
    pytest.importorskip("bpy")
    path = script(tmp_path, """
        import bpy
        for i in range(24):
            for handler in list(bpy.app.handlers.render_stats):
                handler("Fra:1 | Sample 1/16")
            time.sleep(0.5)
        print("rendered", flush=True)
    """)
    done, seconds = run(path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("rendered") and seconds > 2 * LIMIT
    assert "no sign of progress" not in done.stderr


def test_a_watcher_killed_outright_takes_its_command_with_it(tmp_path):
    path = script(tmp_path, """
        while True:
            print("working", flush=True)
            time.sleep(0.2)
    """, limit=60)
    watcher = subprocess.Popen([sys.executable, str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while len(processes_running(path)) < 2:  # the watcher and its command
            assert time.monotonic() < deadline, "the command did not start"
            time.sleep(0.1)
        watcher.kill()
        watcher.wait()
        deadline = time.monotonic() + 10
        while processes_running(path):
            assert time.monotonic() < deadline, f"the command outlived its watcher: {processes_running(path)}"
            time.sleep(0.1)
    finally:
        for pid in processes_running(path):
            os.kill(pid, signal.SIGKILL)


def test_without_a_limit_the_work_runs_here_and_a_script_call_with_one_is_refused():
    assert watched(lambda: 7, 0) == 7
    with pytest.raises(ValueError, match="seconds >= 0"):
        watched(lambda: 0, -1)
    with pytest.raises(ValueError, match="not a call from a script"):
        watched(lambda: 0, 5, arguments=["--stall-limit", "5", "mask", "--no-such-command-line"])


def test_the_cvr_command_takes_the_stall_limit_and_retries_before_its_command(tmp_path):
    result = cvr("--stall-limit", "30", "--stall-retries", "2", "mask", "--size", "8x6", "--fraction", 0.5,
                 "-o", tmp_path / "m.png")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "m.png").is_file() and "24 of 48 pixels" in result.stdout  # the child's output came through
    bad = cvr("--stall-limit", "soon", "mask", "--size", "8x6", "--fraction", 0.5, "-o", tmp_path / "n.png")
    assert bad.returncode == 2 and "--stall-limit: seconds, got 'soon'" in bad.stderr
    bad = cvr("--stall-limit", "30", "--stall-retries", "-1", "mask", "--size", "8x6", "--fraction", 0.5,
              "-o", tmp_path / "n.png")
    assert bad.returncode == 2 and "--stall-retries: a whole number >= 0, got -1" in bad.stderr
    failed = cvr("--stall-limit", "30", "mask", "--size", "8x6", "--fraction", 2, "-o", tmp_path / "n.png")
    assert failed.returncode == 2 and "fraction" in failed.stderr  # the child's failure is the command's
