"""The farm under faults, on a real Flamenco 3.9 Manager and two real Workers (tests/helpers/flamenco_farm.py).

What a studio may lose to a fault is time; what it must never get is a half-written frame, a silently wrong
one, or a finished frame rendered again. Each case injects one fault and compares the frames with a clean
local run of the same scene (`cvr render`, one step), counts the renders in the tasks' logs, and looks for
temporary files left on the shared storage.

One Manager serves the cases here, with the Worker timeout shortened. Its timeout checker starts five
minutes after the Manager and then looks once a minute, so the cases that kill a Worker come last and their
wait overlaps the others'. The full disk has a farm of its own, whose one Worker sees a small disk, and so has
the case of a third Worker.

Each case also writes a row (fault, frames, frames lost, frames redone, seconds) to the file named by
``CVR_FARM_FAULTS_JSON`` when it is set: ``benchmarks/farm_faults.py`` runs this file that way and writes
the table of docs/benchmarks/farm_faults.md. The seconds leave out what the test holds on purpose (a
paused job while it damages files), so a fault's time lost is its seconds less a clean run of the same job.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import full_disk
from commands import cvr
from cvr.solvers.io import image_io
from cvr.solvers.io.sparse_file import read_sparse
from flamenco_farm import Farm, descendants, frames_in, job_settings, missing_binaries, save_scene

pytestmark = [pytest.mark.skipif(missing_binaries() is not None, reason=f"Flamenco: {missing_binaries()}"),
              pytest.mark.xdist_group("flamenco-faults")]  # one Manager for every case: one pytest worker

WORKERS = ("cvr-test-worker-1", "cvr-test-worker-2")
#: the Worker timeout of the Manager here: above the longest silence of a healthy Worker between its calls
WORKER_TIMEOUT_S = 20
#: the stall limit of the hung-Blender case (cvr --stall-limit): above the longest silence of a healthy task here
STALL_LIMIT_S = 20
SMALL = dict(width=48, height=27, samples=2)  # frames that render in a tenth of a second
MID = dict(width=320, height=180, samples=4)  # about half a second to render and half to recover


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    pytest.importorskip("bpy")
    farm = Farm(tmp_path_factory.mktemp("faults"), workers=2, worker_timeout=f"{WORKER_TIMEOUT_S}s")
    try:
        farm.start()
        wait_for(lambda: workers_awake(farm) == set(WORKERS), "both Workers signed on", timeout=60, every=0.2)
        yield farm
    finally:
        farm.stop()


class Scene:
    """A scene on the shared storage and its frames from clean local runs, recovered in one step."""

    def __init__(self, farm, tmp_path_factory, name, frames, size):
        self.blend = save_scene(farm.shared / f"{name}.blend", **size)
        self.frames = frames
        self.folders = tmp_path_factory
        self.name = name
        self.runs = {}

    def clean(self, last: int) -> dict:
        """Frames 1-``last`` rendered and recovered locally, as one animation (each frame with its neighbours, as
        a farm job of those frames recovers them)."""
        if last not in self.runs:
            local = self.folders.mktemp(f"clean-{self.name}-{last}")
            result = cvr("render", self.blend, "-o", local / "######.exr", "--frames", f"1-{last}", "--fraction", 0.3)
            assert result.returncode == 0, result.stderr
            self.runs[last] = {n: image_io.read_image(local / f"{n:06d}.exr")[0] for n in range(1, last + 1)}
        return self.runs[last]

    def lost(self, out, frames=None) -> list[int]:
        """The frames under ``out`` (of a job of frames 1 to the last of ``frames``) that are missing or differ
        from the clean run."""
        frames = list(frames or range(1, self.frames + 1))
        clean = self.clean(max(frames))
        lost = []
        for n in frames:
            path = out / f"{n:06d}.exr"
            if not path.exists() or np.abs(image_io.read_image(path)[0] - clean[n]).max() >= 1e-5:
                lost.append(n)
        return lost


@pytest.fixture(scope="module")
def ledger():
    """The rows of the generated table; written to ``CVR_FARM_FAULTS_JSON`` when it is set."""
    rows = []
    yield rows
    if os.environ.get("CVR_FARM_FAULTS_JSON"):
        Path(os.environ["CVR_FARM_FAULTS_JSON"]).write_text(json.dumps(rows, indent=1))


def record(ledger, fault, workload, frames, lost, logs, seconds):
    """A row of the table: ``lost`` frames (must be none), and the renders and recoveries beyond one a frame."""
    redone = sum(count - 1 for count in renders(logs).values()) + sum(count - 1 for count in recoveries(logs).values())
    ledger.append({"fault": fault, "workload": workload, "frames": frames, "lost": len(lost), "redone": redone,
                   "seconds": round(seconds, 1)})


@pytest.fixture(scope="module")
def small(farm, tmp_path_factory):
    return Scene(farm, tmp_path_factory, "small", 48, SMALL)


@pytest.fixture(scope="module")
def mid(farm, tmp_path_factory):
    return Scene(farm, tmp_path_factory, "mid", 16, MID)


def logs_of(farm, job) -> dict[str, str]:
    return {task["name"]: farm.task_log(task["id"]) for task in farm.tasks(job)}


def renders(logs) -> Counter:
    """How many times each frame was rendered, from the render tasks' logs (every run of every task)."""
    return Counter(int(n) for log in logs.values() for n in re.findall(r"> frame (\d+): rendered ", log))


def recoveries(logs) -> Counter:
    return Counter(int(n) for log in logs.values() for n in re.findall(r"/(\d+)\.exr: recovered$", log, re.M))


def runs(logs) -> dict[str, int]:
    """How many times the Manager gave each task to a Worker (its own lines: a killed Worker's may be lost)."""
    return {name: log.count("Task assigned to worker") for name, log in logs.items()}


def left_behind(out) -> list[str]:
    """Temporary files of interrupted writes under ``out``."""
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if ".partial-" in p.name)


def stamps(*folders) -> dict:
    return {p: p.stat().st_mtime_ns for folder in folders for p in folder.glob("*.exr")}


def wait_for(condition, what, timeout=300, every=0.02):
    deadline = time.monotonic() + timeout
    while True:
        found = condition()
        if found:
            return found
        if time.monotonic() > deadline:
            raise AssertionError(f"not seen within {timeout} s: {what}")
        time.sleep(every)


def workers_awake(farm):
    return {w["name"] for w in farm.call("GET", "/worker-mgt/workers")["workers"] if w["status"] == "awake"}


def test_two_workers_render_and_recover_every_frame_exactly_once(farm, small, ledger):
    out = farm.shared / "two-workers"
    start = time.monotonic()
    job = farm.submit(job_settings(small.blend, out, "1-24", 4))
    assert farm.wait(job)["status"] == "completed"
    seconds = time.monotonic() - start
    tasks = farm.tasks(job)
    logs = logs_of(farm, job)
    assert len(tasks) == 12 and set(runs(logs).values()) == {1}
    assert {t["worker"]["name"] for t in tasks} == set(WORKERS)  # both took tasks
    assert renders(logs) == Counter(range(1, 25)) and recoveries(logs) == Counter(range(1, 25))
    lost = small.lost(out, range(1, 25))
    record(ledger, "none", "small 1-24 by 4", 24, lost, logs, seconds)
    assert not lost
    assert frames_in(out / "preview", ".png") == list(range(1, 25))
    assert not left_behind(out)
    print(f"two Workers, 24 frames by 4: {seconds:.0f} s")


def test_a_damaged_sparse_file_is_named_its_neighbours_wait_and_a_rerender_finishes(farm, small, ledger):
    """Truncated, bytes flipped in the compressed pixels, values changed under an intact header: each is named
    by the recovery and none becomes a frame; the frames whose window holds one wait for it (named too). Requeueing the chunk's
    render task renders exactly the damaged frames again (a render task checks the files it would skip), and
    the recovery task then finishes the job."""
    clean_start = time.monotonic()
    clean = farm.submit(job_settings(small.blend, farm.shared / "damaged-clean", "1-6", 6))
    assert farm.wait(clean)["status"] == "completed"
    clean_seconds = time.monotonic() - clean_start
    record(ledger, "none", "small 1-6 by 6", 6, small.lost(farm.shared / "damaged-clean", range(1, 7)),
           logs_of(farm, clean), clean_seconds)

    out = farm.shared / "damaged"
    start = time.monotonic()
    job = farm.submit(job_settings(small.blend, out, "1-6", 6))
    # paused once the render task runs: the recovery waits while the files are damaged on the shared storage
    wait_for(lambda: farm.tasks(job)[0]["status"] == "active", "the render task under way", every=0.05)
    farm.set_job_status(job, "pause-requested", "damage the files")
    assert farm.wait(job, ("paused",))["status"] == "paused"
    assert [t["status"] for t in farm.tasks(job)] == ["completed", "paused"]
    seconds = time.monotonic() - start  # the render; the pause is the test's, not the fault's
    sparse = {n: out / "sparse" / f"{n:06d}.sparse.exr" for n in range(1, 7)}
    sparse[2].write_bytes(sparse[2].read_bytes()[: sparse[2].stat().st_size // 2])
    data = bytearray(sparse[3].read_bytes())
    for offset in range(len(data) - 400, len(data) - 300):  # inside the compressed pixels, not the header
        data[offset] ^= 0x5A
    sparse[3].write_bytes(bytes(data))
    pixels, names, attributes = image_io.read_image(sparse[5])
    image_io.write_image(sparse[5], pixels * 1.01, names, attributes)  # decodes, but its checksum does not match

    resumed = time.monotonic()
    farm.requeue(job, "resume")  # a paused job's requeue queues its paused tasks, not the completed ones
    assert farm.wait(job)["status"] == "failed"
    tasks = {t["name"]: t for t in farm.tasks(job)}
    log = farm.task_log(tasks["recover-1-6"]["id"]).split("going to run")[-1]
    errors = [line.split("> ", 1)[1] for line in log.splitlines() if "cvr recover: error:" in line]
    assert len(errors) == 6, log
    assert any(re.search(r"000002\.sparse\.exr: the file is damaged or truncated", e) for e in errors)
    assert any(re.search(r"000003\.sparse\.exr: the file is damaged or truncated", e) for e in errors)
    assert any(re.search(r"000005\.sparse\.exr: damaged: its pixels do not match the checksum", e) for e in errors)
    # an animation of a volume: each other frame has a damaged one within its window (two frames on each side),
    # and waits for it rather than being written for good without it
    for frame, beside in ((1, 2), (4, 3), (6, 5)):
        assert any(f"{frame:06d}.sparse.exr: not recovered: the frame beside it, {beside:06d}.sparse.exr" in e
                   for e in errors), errors
    assert frames_in(out, ".exr") == []
    kept = stamps(out)
    whole = stamps(out / "sparse")

    # as the operator would in Flamenco's web interface: the chunk's render task queued again, then the job
    farm.requeue_task(tasks["render-1-6"]["id"], "render the damaged frames again")
    farm.requeue(job, "recover them")
    assert farm.wait(job)["status"] == "completed"
    seconds += time.monotonic() - resumed
    lost = small.lost(out, range(1, 7))
    record(ledger, "3 of 6 sparse files damaged (truncated, bytes flipped, values changed)", "small 1-6 by 6", 6,
           lost, logs_of(farm, job), seconds)
    assert not lost
    assert kept == {}  # nothing was written while a damaged file was in a window
    rerun = farm.task_log(tasks["render-1-6"]["id"]).split("going to run")[-1]
    assert re.findall(r"> frame (\d+): rendered ", rerun) == ["2", "3", "5"]
    assert {p for p, t in stamps(out / "sparse").items() if whole[p] == t} == {sparse[n] for n in (1, 4, 6)}
    assert not left_behind(out)


def test_a_cancelled_job_requeued_redoes_only_what_is_missing(farm, small, ledger):
    out = farm.shared / "cancelled"
    start = time.monotonic()
    job = farm.submit(job_settings(small.blend, out, "1-48", 4))
    wait_for(lambda: len(frames_in(out, ".exr")) >= 8, "8 recovered frames", every=0.1)
    farm.cancel(job, "the test cancels")
    assert farm.wait(job, ("canceled",))["status"] == "canceled"
    seconds = time.monotonic() - start
    wait_for(lambda: not any(descendants(farm.workers[w].pid) for w in WORKERS), "the Workers' Blenders stopped",
             timeout=60, every=0.2)
    done = stamps(out, out / "sparse")
    assert 8 <= len(frames_in(out, ".exr")) < 48

    resumed = time.monotonic()
    farm.requeue(job, "resume")
    assert farm.wait(job)["status"] == "completed"
    seconds += time.monotonic() - resumed
    lost = small.lost(out, range(1, 49))
    logs = logs_of(farm, job)
    record(ledger, "job cancelled after 8 frames, then requeued", "small 1-48 by 4", 48, lost, logs, seconds)
    assert not lost
    assert {p: t for p, t in stamps(out, out / "sparse").items() if p in done} == done
    assert max(renders(logs).values()) == 1 and set(renders(logs)) == set(range(1, 49))
    assert max(recoveries(logs).values()) == 1 and set(recoveries(logs)) == set(range(1, 49))
    assert not left_behind(out)


def test_load_two_workers_48_frames(farm, small, ledger):
    """Frames per minute, peak memory per Worker's Blender, and the Manager's retries (none)."""
    out = farm.shared / "load"
    peaks = {name: 0 for name in WORKERS}
    start = time.monotonic()
    job = farm.submit(job_settings(small.blend, out, "1-48", 4))
    while farm.call("GET", f"/jobs/{job}")["status"] not in ("completed", "failed"):
        for name in WORKERS:
            for pid in descendants(farm.workers[name].pid):
                try:
                    status = open(f"/proc/{pid}/status").read()
                except OSError:
                    continue
                found = re.search(r"VmHWM:\s+(\d+) kB", status)
                if found:
                    peaks[name] = max(peaks[name], int(found.group(1)))
        time.sleep(0.05)
    seconds = time.monotonic() - start
    assert farm.call("GET", f"/jobs/{job}")["status"] == "completed"
    logs = logs_of(farm, job)
    retries = sum(count - 1 for count in runs(logs).values())
    print(f"load: 48 frames on two Workers in {seconds:.0f} s, {48 / seconds * 60:.0f} frames per minute; "
          f"peak memory of a Blender: " + ", ".join(f"{n} {p / 1024:.0f} MiB" for n, p in peaks.items())
          + f"; retries: {retries}")
    assert retries == 0
    assert all(peaks.values())  # both Workers ran Blenders
    assert renders(logs) == Counter(range(1, 49))
    lost = small.lost(out, range(1, 49))
    record(ledger, "none", "small 1-48 by 4", 48, lost, logs, seconds)
    assert not lost


def chunk_frames(task_name: str) -> list[int]:
    """The frames of a task named ``render-A-B`` or ``recover-A-B``."""
    first, last = task_name.split("-")[1:]
    return list(range(int(first), int(last) + 1))


def half_done(farm, job, prefix, folder, suffix) -> dict:
    """The first ``prefix`` task of ``job`` seen running with some of its frames in ``folder``."""
    def under_way():
        for task in farm.tasks(job):
            if task["name"].startswith(prefix) and task["status"] == "active":
                done = [n for n in chunk_frames(task["name"]) if (folder / f"{n:06d}{suffix}").exists()]
                if done:
                    return task
        return None

    return wait_for(under_way, f"a {prefix} task half done")


def frames_done(task, folder, suffix) -> dict:
    """The files of ``task``'s frames in ``folder`` now, with their mtimes; some must still be missing."""
    files = {n: folder / f"{n:06d}{suffix}" for n in chunk_frames(task["name"])}
    done = {path: path.stat().st_mtime_ns for path in files.values() if path.exists()}
    assert len(done) < len(files), "the task finished before the fault: make its frames slower"
    return done


def kill_mid_task(farm, job, prefix, folder, suffix):
    """Kill the Worker running a ``prefix`` task once some, not all, of its frames are in ``folder``.

    Returns the task, the Worker killed, the time of the kill and the files of that task's frames then."""
    task = half_done(farm, job, prefix, folder, suffix)
    victim = task["worker"]["name"]
    killed = farm.kill_worker(victim)
    killed_at = time.monotonic()
    assert len(killed) >= 2  # the Worker and the Blender it ran
    return task, victim, killed_at, frames_done(task, folder, suffix)


def cancel_if_running(farm, job) -> None:
    """Cancel ``job`` of a failed case while it still runs, so it holds no Worker from the next case."""
    if farm.call("GET", f"/jobs/{job}")["status"] not in ("completed", "failed", "canceled"):
        farm.cancel(job, "the test failed")


def finish_after_kill(farm, job, task, victim):
    """Wait for the job, and return when it completed; the killed task must have been finished by the other
    Worker. Start the victim again (after a failure too: the cases after this one need both Workers)."""
    try:
        assert farm.wait(job, timeout=600)["status"] == "completed"
        finished = time.monotonic()
        again = next(t for t in farm.tasks(job) if t["id"] == task["id"])
        assert again["worker"]["name"] != victim
    except BaseException:
        cancel_if_running(farm, job)
        raise
    finally:
        farm.start_worker(victim)
        wait_for(lambda: workers_awake(farm) == set(WORKERS), "the killed Worker back", timeout=120, every=0.5)
    return finished


def test_the_clean_run_of_the_kill_cases(farm, mid, ledger):
    out = farm.shared / "mid-clean"
    start = time.monotonic()
    job = farm.submit(job_settings(mid.blend, out, "1-16", 8))
    assert farm.wait(job)["status"] == "completed"
    seconds = time.monotonic() - start
    lost = mid.lost(out)  # its first call renders the local run: not the job's time
    record(ledger, "none", "mid 1-16 by 8", 16, lost, logs_of(farm, job), seconds)
    assert not lost


@pytest.mark.parametrize("prefix", ["render-", "recover-"])
def test_a_worker_killed_mid_task_loses_no_frame_and_redoes_none(farm, mid, prefix, ledger):
    """SIGKILL to a Worker and its Blender halfway through a task: the Manager gives the task to the other
    Worker once the first is past its timeout; the frames done before the kill are kept, not redone."""
    out = farm.shared / f"killed-{prefix.rstrip('-')}"
    start = time.monotonic()
    job = farm.submit(job_settings(mid.blend, out, "1-16", 8))
    folder, suffix = (out / "sparse", ".sparse.exr") if prefix == "render-" else (out, ".exr")
    task, victim, killed_at, done = kill_mid_task(farm, job, prefix, folder, suffix)
    finished = finish_after_kill(farm, job, task, victim)
    logs = logs_of(farm, job)
    lost = mid.lost(out)
    record(ledger, f"a Worker killed mid-{prefix.rstrip('-').replace('recover', 'recovery')} (SIGKILL, its Blender "
           f"too; Manager age at the kill {killed_at - farm.started:.0f} s)", "mid 1-16 by 8", 16, lost, logs,
           finished - start)
    assert not lost
    assert frames_in(out / "preview", ".png") == list(range(1, 17))  # every frame's preview too
    assert {path: path.stat().st_mtime_ns for path in done} == done  # no finished frame written again
    assert runs(logs)[task["name"]] == 2 and set(runs(logs).values()) <= {1, 2}
    assert max(renders(logs).values()) == 1 and max(recoveries(logs).values()) == 1
    rerun = logs[task["name"]].split("going to run")[-1]
    for path in done:  # the other Worker found them done
        n = int(path.name.split(".")[0])
        skipped = rf"> frame {n}: \S+ exists, skipped" if prefix == "render-" else rf"> Skipping existing frame \S+/{n:06d}\.exr"
        assert re.search(skipped, rerun), rerun[-3000:]
    assert not left_behind(out)
    print(f"Worker killed mid-{prefix.rstrip('-')}: {len(done)} of the task's frames kept; the job finished "
          f"{finished - killed_at:.0f} s after the kill")


def _stat(pid: int) -> list[str]:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def alive(pid: int) -> bool:
    """``pid`` is a process not yet reaped and not a zombie."""
    try:
        return _stat(pid)[0] != "Z"
    except (OSError, IndexError):
        return False


def watched_command(farm, worker) -> list[int]:
    """The processes of the command that ``worker``'s task watches (``cvr --stall-limit``: under the command the
    Worker started, a Blender started with the same command line, and its children)."""
    commands = farm.commands_of(worker)
    top = [pid for pid in commands if int(_stat(pid)[1]) not in commands]
    assert len(top) == 1 and len(commands) > 1, f"the Worker's task runs {commands}"
    return [pid for pid in commands if pid != top[0]]


def test_a_hung_blender_is_ended_by_the_stall_limit_and_run_again_and_the_job_finishes_with_no_frame_lost_or_redone(
        farm, mid, ledger):
    """SIGSTOP to the Blender of a render task halfway through: its Worker lives on and asks the Manager every
    few seconds whether it may go on, which Flamenco counts as the task's sign of life, so its task timeout
    never ends it and the job would wait for ever; and a task that failed would fail the job (Flamenco 3.9 finds
    no Worker left for it on this two-Worker farm). cvr's watcher (the job's stall limit) ends the frozen
    Blender after the limit and runs the command again, which skips the frames done: the job completes with no
    requeue, on the same Worker."""
    out = farm.shared / "hung"
    start = time.monotonic()
    job = farm.submit(job_settings(mid.blend, out, "1-16", 8, stall_limit=STALL_LIMIT_S))
    folder, suffix = out / "sparse", ".sparse.exr"
    task = half_done(farm, job, "render-", folder, suffix)
    worker = task["worker"]["name"]
    frozen = watched_command(farm, worker)
    for pid in frozen:
        os.kill(pid, signal.SIGSTOP)
    hung_at = time.monotonic()
    done = frames_done(task, folder, suffix)
    try:
        wait_for(lambda: not any(alive(pid) for pid in frozen), "the frozen Blender ended",
                 timeout=STALL_LIMIT_S + 60, every=0.5)
        ended = time.monotonic() - hung_at
        assert farm.wait(job, timeout=600)["status"] == "completed", farm.state_of(job)
        seconds = time.monotonic() - start
    except BaseException:
        cancel_if_running(farm, job)
        raise
    finally:
        for pid in frozen:  # a failed case leaves no stopped process behind
            for sig in (signal.SIGKILL, signal.SIGCONT):
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    pass
    logs = logs_of(farm, job)
    lost = mid.lost(out)
    record(ledger, f"a Blender frozen mid-render (SIGSTOP, its Worker alive; stall limit {STALL_LIMIT_S} s: ended "
           "and run again in its task)", "mid 1-16 by 8", 16, lost, logs, seconds)
    assert not lost
    log = logs[task["name"]]
    assert (f"cvr: no sign of progress for {STALL_LIMIT_S} s (--stall-limit): the command was ended and runs again "
            "(retry 1 of 1)") in log, log[-3000:]
    assert runs(logs)[task["name"]] == 1, "the task ran once, on its Worker: no requeue, no other Worker"
    assert STALL_LIMIT_S <= ended < STALL_LIMIT_S + 30, f"the frozen Blender ended {ended:.0f} s after the hang"
    assert {path: path.stat().st_mtime_ns for path in done} == done  # no finished frame written again
    assert max(renders(logs).values()) == 1 and max(recoveries(logs).values()) == 1
    assert not left_behind(out)
    print(f"Blender frozen mid-render on {worker}: ended {ended:.0f} s after the hang and run again; the job "
          f"finished with {len(done)} of the task's frames kept, no requeue")


def crash_mid_render(farm, job, out, *, watched: bool):
    """SIGKILL to the Blender of ``job``'s first render task once some, not all, of its frames are done (the
    watched child under a stall limit); the task, its Worker and the files of its frames done then."""
    task = half_done(farm, job, "render-", out / "sparse", ".sparse.exr")
    worker = task["worker"]["name"]
    blender = watched_command(farm, worker) if watched else list(farm.commands_of(worker))
    done = frames_done(task, out / "sparse", ".sparse.exr")
    for pid in blender:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return task, worker, done


def test_a_crashed_blender_fails_the_job_on_two_workers_unless_the_stall_limit_runs_it_again(farm, mid, ledger):
    """SIGKILL to the Blender of a render task halfway through (a crash; the out-of-memory killer sends the same),
    its Worker alive. With no stall limit the task fails, and Flamenco 3.9 fails the whole job there: it counts
    the Workers left to run the task without the one that failed, and fails the job if at most one is left, so on
    two Workers it fails it at once. With a limit, cvr's watcher sees the crash and runs the command again within
    the task: the job completes with no requeue, and the frames done before the crash are kept."""
    for limit in (0, STALL_LIMIT_S):
        out = farm.shared / f"crashed-{limit}"
        start = time.monotonic()
        job = farm.submit(job_settings(mid.blend, out, "1-16", 8, stall_limit=limit))
        task, _, done = crash_mid_render(farm, job, out, watched=bool(limit))
        try:
            final = farm.wait(job, timeout=600)
        except BaseException:
            cancel_if_running(farm, job)
            raise
        seconds = time.monotonic() - start
        logs = logs_of(farm, job)
        if not limit:
            assert final["status"] == "failed", farm.state_of(job)
            # the Manager's words in the task's log; the job's own reason says "too many tasks failed"
            assert "Manager will fail the entire job as there are no more workers left" in logs[task["name"]]
            requeued = time.monotonic()
            farm.requeue(job, "after the crash")  # what an operator must do without the stall limit
            assert farm.wait(job)["status"] == "completed"
            seconds += time.monotonic() - requeued  # the failed job waits for its operator: not counted
            logs = logs_of(farm, job)
        else:
            assert final["status"] == "completed", farm.state_of(job)
            assert "cvr: the command died of SIGKILL (a crash) and runs again (retry 1 of 1)" in logs[task["name"]]
            assert runs(logs)[task["name"]] == 1, "the task ran once, on its Worker: no requeue, no other Worker"
        lost = mid.lost(out)
        record(ledger, f"a Blender crashed mid-render (SIGKILL to it, its Worker alive; "
               + ("no stall limit: the job failed, then requeued)" if not limit else
                  f"stall limit {limit} s: run again in its task)"), "mid 1-16 by 8", 16, lost, logs, seconds)
        assert not lost
        assert {path: path.stat().st_mtime_ns for path in done} == done  # no finished frame written again
        assert max(renders(logs).values()) == 1 and max(recoveries(logs).values()) == 1
        assert not left_behind(out)


@pytest.fixture(scope="module")
def three_worker_farm(tmp_path_factory):
    pytest.importorskip("bpy")
    farm = Farm(tmp_path_factory.mktemp("three"), workers=3)
    try:
        farm.start()
        names = {farm.worker_name(n) for n in (1, 2, 3)}
        wait_for(lambda: workers_awake(farm) == names, "three Workers signed on", timeout=60, every=0.2)
        yield farm
    finally:
        farm.stop()


def test_with_a_third_worker_known_even_offline_a_failed_task_runs_again_on_another(three_worker_farm, mid, ledger):
    """The same crash, no stall limit, on a Manager that knows three Workers, one of them stopped (offline): the
    Manager counts it among those left, so it does not fail the job but gives the task to the other awake one,
    which skips the frames done."""
    farm = three_worker_farm
    spare = farm.worker_name(3)
    farm.workers[spare].send_signal(signal.SIGTERM)  # signs off: the Manager keeps it, offline
    farm.workers[spare].wait(timeout=30)
    wait_for(lambda: spare not in workers_awake(farm), "the third Worker offline", timeout=60, every=0.2)
    blend = save_scene(farm.shared / "mid.blend", **MID)
    out = farm.shared / "crashed"
    start = time.monotonic()
    job = farm.submit(job_settings(blend, out, "1-16", 8, stall_limit=0))
    task, worker, done = crash_mid_render(farm, job, out, watched=False)
    try:
        assert farm.wait(job, timeout=600)["status"] == "completed", farm.state_of(job)
    except BaseException:
        cancel_if_running(farm, job)
        raise
    seconds = time.monotonic() - start
    logs = logs_of(farm, job)
    lost = mid.lost(out)
    record(ledger, "a Blender crashed mid-render, no stall limit, a third Worker known (offline): run again on "
           "another Worker", "mid 1-16 by 8", 16, lost, logs, seconds)
    assert not lost
    again = next(t for t in farm.tasks(job) if t["id"] == task["id"])
    assert again["worker"]["name"] not in (worker, spare) and runs(logs)[task["name"]] == 2
    assert {path: path.stat().st_mtime_ns for path in done} == done  # no finished frame written again
    assert max(renders(logs).values()) == 1 and max(recoveries(logs).values()) == 1
    assert not left_behind(out)


@pytest.fixture(scope="module")
def small_disk_farm(tmp_path_factory):
    pytest.importorskip("bpy")
    reason = full_disk.available()
    if reason:
        pytest.skip(f"no small disk for the Worker: {reason}")
    farm = Farm(tmp_path_factory.mktemp("full-disk"), workers=1, disk_kib=512)
    try:
        yield farm.start()
    finally:
        farm.stop()


def test_a_full_shared_disk_fails_the_task_in_one_line_and_a_requeue_after_freeing_it_finishes(
        small_disk_farm, small, ledger):
    farm = small_disk_farm
    blend = save_scene(farm.shared / "small.blend", **SMALL)
    start = time.monotonic()
    clean = farm.submit(job_settings(blend, farm.shared / "clean", "1-8", 8))  # on the large disk
    assert farm.wait(clean)["status"] == "completed"
    clean_seconds = time.monotonic() - start
    record(ledger, "none (one Worker)", "small 1-8 by 8", 8, small.lost(farm.shared / "clean", range(1, 9)),
           logs_of(farm, clean), clean_seconds)
    disk = wait_for(lambda: farm.small_disk() if farm.small_disk().is_dir() else None, "the Worker's small disk",
                    timeout=30, every=0.1)
    out_inside = farm.shared / "small-disk" / "out"  # the path as the Worker sees it
    filler = disk / "filler"
    filler.write_bytes(b"\0" * (512 - 40) * 1024)  # leaves room for about three small sparse files
    start = time.monotonic()
    job = farm.submit(job_settings(blend, out_inside, "1-8", 8))
    assert farm.wait(job)["status"] == "failed"
    seconds = time.monotonic() - start
    (task,) = [t for t in farm.tasks(job) if t["name"] == "render-1-8"]
    log = farm.task_log(task["id"])
    errors = [line.split("> ", 1)[1] for line in log.splitlines() if "not written" in line]
    assert len(errors) == 1, log[-3000:]
    assert re.search(r"\.sparse\.exr: not written, the disk holding .*small-disk/out/sparse is full", errors[0])
    assert "Traceback" not in log
    out = disk / "out"
    written = frames_in(out / "sparse", ".sparse.exr")
    assert written and written == list(range(1, len(written) + 1)) and len(written) < 8
    for n in written:  # whole: each reads back and passes its checksum
        read_sparse(out / "sparse" / f"{n:06d}.sparse.exr")
    assert not left_behind(out)
    before = stamps(out / "sparse")

    filler.unlink()
    freed = time.monotonic()
    farm.requeue(job, "space freed")
    assert farm.wait(job)["status"] == "completed"
    seconds += time.monotonic() - freed
    lost = small.lost(out, range(1, 9))
    record(ledger, "the shared disk full after a few frames, then space freed", "small 1-8 by 8", 8, lost,
           logs_of(farm, job), seconds)
    assert not lost
    assert {p: t for p, t in stamps(out / "sparse").items() if p in before} == before
    assert not left_behind(out)
