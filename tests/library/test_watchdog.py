"""The stall limit (cvr_addon.watchdog): a command silent for too long is ended; one that keeps talking is not."""

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from commands import cvr
from cvr.cvr_addon.watchdog import MARK, watching


#: the stall limit of these cases: ten times the gap between the lines of a command that keeps talking, so a
#: busy machine does not end it
LIMIT = 5.0


def run_watched(body: str, limit: float, timeout: float = 60):
    """``body`` run under ``watching(limit)`` in a Python of its own; the finished process and its seconds."""
    script = "import sys, time\nfrom cvr.cvr_addon.watchdog import watching\nwith watching(%r):\n%s\n" \
             "print('finished', flush=True)\n" % (limit, textwrap.indent(textwrap.dedent(body), "    "))
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout)
    return done, time.monotonic() - start


def watchdogs_running() -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and MARK.encode() in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
        except OSError:
            pass
    return found


def test_a_command_that_stops_talking_is_ended_with_a_line_saying_why():
    before = set(watchdogs_running())
    done, seconds = run_watched("""
        for i in range(4):
            print("frame", i, flush=True)
            time.sleep(0.5)
        time.sleep(120)  # hung
    """, limit=LIMIT)
    assert done.returncode == -signal.SIGKILL, (done.returncode, done.stderr)
    assert done.stdout.count("frame ") == 4 and "finished" not in done.stdout
    assert f"cvr: no sign of progress for {LIMIT:g} s (--stall-limit)" in done.stderr
    assert LIMIT + 1.5 < seconds < 60, "ended on the limit, counted from the last line"
    time.sleep(0.5)
    assert set(watchdogs_running()) <= before, "the watchdog ends with the command it ended"


def test_a_command_that_keeps_talking_longer_than_the_limit_runs_to_its_end_and_leaves_no_watchdog():
    before = set(watchdogs_running())
    done, seconds = run_watched("""
        for i in range(20):
            print("line", i, file=sys.stderr if i % 2 else sys.stdout, flush=True)  # either stream is a sign
            time.sleep(0.5)
    """, limit=LIMIT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("finished") and seconds > 2 * LIMIT
    assert "no sign of progress" not in done.stderr
    time.sleep(0.5)
    assert set(watchdogs_running()) <= before


def test_without_a_limit_no_watchdog_runs():
    with watching(0) as watchdog:
        assert watchdog is None
    with pytest.raises(ValueError, match="seconds >= 0"):
        with watching(-1):
            pass


def test_the_cvr_command_takes_the_stall_limit_before_its_command(tmp_path):
    result = cvr("--stall-limit", "30", "mask", "--size", "8x6", "--fraction", 0.5, "-o", tmp_path / "m.png")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "m.png").is_file()
    bad = cvr("--stall-limit", "soon", "mask", "--size", "8x6", "--fraction", 0.5, "-o", tmp_path / "n.png")
    assert bad.returncode == 2 and "--stall-limit: seconds, got 'soon'" in bad.stderr
