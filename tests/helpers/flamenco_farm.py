"""A real Flamenco farm on the loopback interface: the Manager and a Worker from ../shared/tools/flamenco.

The Manager runs in a temporary folder holding a copy of its executable, a
``scripts/`` folder with the project's job type and a configuration whose
``blender`` variable is ``bpy-blender``, a script that runs tests/helpers/bpy_blender.py
(the bpy module behind Blender's command line) with this Python. Each Worker runs
in its own folder with ``HOME`` in a temporary folder of its own (its credentials).
All are stopped by their own process ids; a Worker can also be killed as a machine
dies (SIGKILL to it and everything it started) and started again.

A Worker started with ``disk_kib`` runs in a private user and mount namespace
(``unshare -rm``) where a tmpfs of that size is mounted over ``shared/small-disk``:
that Worker alone sees the small disk, and the test reads and changes it through
``/proc/<pid>/root`` (``Farm.small_disk``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

from bpy_blender import write_wrapper

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BINARIES = ROOT.parent / "shared" / "tools" / "flamenco"
JOB_TYPE = "compressive-render"


def missing_binaries() -> str | None:
    """Why the farm cannot start here, or None."""
    for name in ("flamenco-manager", "flamenco-worker"):
        if not (BINARIES / name).is_file():
            return f"no {name} in {BINARIES}"
    if sys.platform != "linux":
        return "the Flamenco binaries for the tests are Linux x86-64 builds"
    return None


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class FlamencoError(RuntimeError):
    pass


class Farm:
    """A Manager and ``workers`` Workers; ``worker_timeout`` is how long the Manager waits for a silent Worker
    before it gives the Worker's task to another (its timeout checker starts 5 minutes after the Manager)."""

    def __init__(self, folder: Path, workers: int = 1, worker_timeout: str = "1m0s", disk_kib: int | None = None):
        self.folder = folder
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}/api/v3"
        self.processes = []
        self.shared = folder / "shared"
        self.worker_count = workers
        self.worker_timeout = worker_timeout
        self.disk_kib = disk_kib
        self.workers = {}  # name -> the Worker's process
        self.started = None

    # -- the farm --------------------------------------------------------------------------------

    def start(self) -> "Farm":
        manager = self.folder / "manager"
        for path in (manager / "scripts", self.shared):
            path.mkdir(parents=True)
        # a copy: the Manager looks for scripts/ beside its own (resolved) executable
        shutil.copy(BINARIES / "flamenco-manager", manager / "flamenco-manager")
        (manager / "flamenco-manager").chmod(0o755)
        for script in (ROOT / "flamenco").glob("*.js"):
            shutil.copy(script, manager / "scripts")
        blender = write_wrapper(self.folder)
        (manager / "flamenco-manager.yaml").write_text(f"""_meta:
  version: 3
manager_name: cvr-test
database: flamenco-manager.sqlite
listen: 127.0.0.1:{self.port}
autodiscoverable: false
local_manager_storage_path: ./flamenco-manager-storage
shared_storage_path: {self.shared}
shaman:
  enabled: false
task_timeout: 10m0s
worker_timeout: {self.worker_timeout}
blocklist_threshold: 3
task_fail_after_softfail_count: 3
variables:
  blender:
    values:
      - platform: linux
        value: {blender}
  blenderArgs:
    values:
      - platform: all
        value: -b -y
""")
        self.started = time.monotonic()
        self._spawn(manager, "flamenco-manager", dict(os.environ))
        deadline = time.monotonic() + 60
        while True:
            try:
                self.call("GET", "/version")
                break
            except (urllib.error.URLError, ConnectionError, FlamencoError):
                if time.monotonic() > deadline:
                    raise FlamencoError("the Manager did not answer within 60 s: " + self.log("manager")[-2000:])
                time.sleep(0.3)
        for number in range(1, self.worker_count + 1):
            self.start_worker(self.worker_name(number))
        return self

    def worker_name(self, number: int) -> str:
        return "cvr-test-worker" if self.worker_count == 1 else f"cvr-test-worker-{number}"

    def start_worker(self, name: str) -> None:
        """Start the Worker ``name`` (again, after a kill: the same folder and credentials)."""
        worker, home = self.folder / name, self.folder / f"{name}-home"
        if not worker.exists():
            for path in (worker, home):
                path.mkdir(parents=True)
            shutil.copy(BINARIES / "flamenco-worker", worker / "flamenco-worker")
            (worker / "flamenco-worker").chmod(0o755)
            (worker / "flamenco-worker.yaml").write_text(f"""worker_name: {name}
manager_url: http://127.0.0.1:{self.port}/
task_types: [blender, ffmpeg, file-management, misc]
restart_exit_code: 0
""")
        command = [str(worker / "flamenco-worker")]
        if self.disk_kib is not None:
            disk = self.shared / "small-disk"
            disk.mkdir(exist_ok=True)
            command = ["unshare", "-rm", "sh", "-c",
                       f"mount -t tmpfs -o size={int(self.disk_kib)}k tmpfs '{disk}' && exec '{command[0]}'"]
        self.workers[name] = self._spawn(worker, name, dict(os.environ, HOME=str(home)), command)

    def kill_worker(self, name: str) -> list[int]:
        """SIGKILL the Worker ``name`` and every process it started, as when its machine dies; their ids."""
        process = self.workers[name]
        victims = [process.pid, *descendants(process.pid)]
        for pid in victims:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait()
        return victims

    def commands_of(self, name: str) -> dict[int, str]:
        """The processes the Worker ``name`` runs for its task, id -> command line (Blender and its children)."""
        found = {}
        for pid in descendants(self.workers[name].pid):
            try:
                found[pid] = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                pass  # ended meanwhile
        return found

    def small_disk(self) -> Path:
        """The small disk as its Worker sees it (``shared/small-disk`` in the Worker's mount namespace)."""
        (process,) = self.workers.values()  # unshare and sh exec the Worker: the same process, in the namespace
        return Path(f"/proc/{process.pid}/root") / str(self.shared / "small-disk").lstrip("/")

    def _spawn(self, folder: Path, name: str, env: dict, command=None):
        log = open(self.folder / f"{name}.log", "ab")
        process = subprocess.Popen(command or [str(folder / name)], cwd=folder, env=env, stdout=log,
                                   stderr=subprocess.STDOUT, start_new_session=True)
        self.processes.append((process, log))
        return process

    def log(self, which: str) -> str:
        """The output of the Manager (``"manager"``), of the one Worker (``"worker"``) or of the Worker named."""
        name = {"manager": "flamenco-manager", "worker": self.worker_name(1)}.get(which, which)
        path = self.folder / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def stop(self) -> None:
        for process, log in reversed(self.processes):
            if process.poll() is None and process in self.workers.values():
                for pid in descendants(process.pid):  # a Blender still running a task
                    try:
                        os.kill(pid, signal.SIGTERM)
                    except ProcessLookupError:
                        pass
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
                try:
                    process.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
            log.close()
        self.processes.clear()

    # -- the API ----------------------------------------------------------------------------------

    def call(self, method: str, path: str, body=None):
        data = json.dumps(body).encode() if body is not None else None
        request = urllib.request.Request(self.base + path, method=method, data=data,
                                         headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(request, timeout=30) as response:
                text = response.read()
                return json.loads(text) if text else None
        except urllib.error.HTTPError as error:
            text = error.read().decode(errors="replace")
            try:
                text = json.loads(text).get("message", text)
            except ValueError:
                pass
            raise FlamencoError(f"{method} {path}: {error.code} {text}") from None

    def job(self, settings: dict, name="test job", job_type=JOB_TYPE) -> dict:
        etag = self.call("GET", f"/jobs/type/{job_type}")["etag"]
        return {"name": name, "type": job_type, "type_etag": etag, "priority": 50, "settings": settings,
                "metadata": {}, "submitter_platform": "linux", "initial_status": "queued"}

    def check(self, settings: dict, job_type=JOB_TYPE) -> None:
        """Compile the job without queueing it; FlamencoError with the job type's message if it refuses."""
        self.call("POST", "/jobs/check", self.job(settings, job_type=job_type))

    def submit(self, settings: dict, name="test job", job_type=JOB_TYPE) -> str:
        return self.call("POST", "/jobs", self.job(settings, name, job_type))["id"]

    def tasks(self, job_id: str) -> list[dict]:
        summaries = self.call("GET", f"/jobs/{job_id}/tasks")["tasks"]
        return [self.call("GET", f"/tasks/{t['id']}") for t in sorted(summaries, key=lambda t: t["index_in_job"])]

    def task_log(self, task_id: str) -> str:
        """The whole log of a task, every run of it (the Manager serves it as a file)."""
        info = self.call("GET", f"/tasks/{task_id}/log")
        if not info:
            return ""
        with urllib.request.urlopen(f"http://127.0.0.1:{self.port}{info['url']}", timeout=30) as response:
            return response.read().decode(errors="replace")

    def wait(self, job_id: str, statuses=("completed", "failed"), timeout=600) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            job = self.call("GET", f"/jobs/{job_id}")
            if job["status"] in statuses:
                return job
            if time.monotonic() > deadline:
                raise FlamencoError(f"job {job_id} is still {job['status']} after {timeout} s\n"
                                    + self.state_of(job_id))
            time.sleep(1.0)

    def state_of(self, job_id: str, tail: int = 2500) -> str:
        """What a stuck job's failure should show: its tasks (status, Worker, last update) and the end of every
        log of the farm."""
        lines = [f"task {t['name']}: {t['status']} on {(t.get('worker') or {}).get('name')}, updated "
                 f"{t.get('updated')}, activity {t.get('activity')!r}" for t in self.tasks(job_id)]
        names = ["manager", *(self.worker_name(n) for n in range(1, self.worker_count + 1))]
        for name in names:
            text = re.sub(r"\x1b\[[0-9;]*m", "", self.log(name))
            lines.append(f"--- the end of the {name} log:\n{text[-tail:]}")
        return "\n".join(lines)

    def set_job_status(self, job_id: str, status: str, reason: str) -> None:
        self.call("POST", f"/jobs/{job_id}/setstatus", {"status": status, "reason": reason})

    def requeue(self, job_id: str, reason: str) -> None:
        self.set_job_status(job_id, "requeueing", reason)

    def requeue_task(self, task_id: str, reason: str) -> None:
        """Queue one task again, as the web interface's Requeue button does; return once the Manager has."""
        self.call("POST", f"/tasks/{task_id}/setstatus", {"status": "queued", "reason": reason})
        deadline = time.monotonic() + 30
        while self.call("GET", f"/tasks/{task_id}")["status"] in ("completed", "failed"):
            if time.monotonic() > deadline:
                raise FlamencoError(f"task {task_id} was not queued again within 30 s")
            time.sleep(0.05)

    def cancel(self, job_id: str, reason: str) -> None:
        self.set_job_status(job_id, "cancel-requested", reason)


def descendants(pid: int) -> list[int]:
    """The ids of every living process below ``pid`` (children first), read from /proc."""
    children = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    found, queue = [], [pid]
    while queue:
        for child in children.get(queue.pop(0), []):
            found.append(child)
            queue.append(child)
    return found


def save_scene(path, width=48, height=27, samples=2, broken_frame=None):
    """The demo volume (frames 1-50); with ``broken_frame``, a timeline marker there binds an Empty as camera."""
    import bpy

    from cvr.operators import demo_scene

    scene = demo_scene.build_demo_scene(width=width, height=height, samples=samples)
    scene.frame_start, scene.frame_end = 1, 50
    if broken_frame is not None:
        camera = scene.camera
        empty = bpy.data.objects.new("Not a camera", None)
        scene.collection.objects.link(empty)
        for frame, target in ((1, camera), (broken_frame, empty), (broken_frame + 1, camera)):
            scene.timeline_markers.new(f"F_{frame}", frame=frame).camera = target
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def job_settings(blend, out, frames, chunk, **extra):
    """The job type's settings for ``frames`` of ``blend`` by ``chunk``, written under ``out`` (30%, LPS, auto)."""
    return {"frames": frames, "chunk_size": chunk, "fraction": 0.30000001192092896, "distribution": "lps",
            "method": "auto", "backend": "auto", "samples": 0,
            "addon_module": "bl_ext.user_default.compressive_rendering", "render_output_root": str(out),
            "add_path_components": 0, "render_output_path": str(out / "######"), "blendfile": str(blend), **extra}


def frames_in(folder, suffix):
    """The frame numbers of the files ``NNNNNN<suffix>`` in ``folder`` (not the temporary files of writes)."""
    return sorted(int(p.name.split(".")[0]) for p in Path(folder).glob(f"[0-9]*{suffix}")
                  if p.is_file() and p.name.split(".")[0].isdigit())
