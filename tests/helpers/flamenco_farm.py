"""A real Flamenco farm on the loopback interface: the Manager and a Worker from ../shared/tools/flamenco.

The Manager runs in a temporary folder holding a copy of its executable, a
``scripts/`` folder with the project's job type and a configuration whose
``blender`` variable is ``bpy-blender``, a script that runs tests/helpers/bpy_blender.py
(the bpy module behind Blender's command line) with this Python. The Worker runs
in its own folder with ``HOME`` in a temporary folder. Both are stopped by their
own process ids.
"""

from __future__ import annotations

import json
import os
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
    def __init__(self, folder: Path):
        self.folder = folder
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}/api/v3"
        self.processes = []
        self.shared = folder / "shared"

    # -- the farm --------------------------------------------------------------------------------

    def start(self) -> "Farm":
        manager, worker, home = (self.folder / name for name in ("manager", "worker", "home"))
        for path in (manager / "scripts", worker, home, self.shared):
            path.mkdir(parents=True)
        for name, where in (("flamenco-manager", manager), ("flamenco-worker", worker)):
            # a copy: the Manager looks for scripts/ beside its own (resolved) executable
            shutil.copy(BINARIES / name, where / name)
            (where / name).chmod(0o755)
        shutil.copy(ROOT / "flamenco" / "compressive_render.js", manager / "scripts")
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
worker_timeout: 1m0s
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
        (worker / "flamenco-worker.yaml").write_text(f"""worker_name: cvr-test-worker
manager_url: http://127.0.0.1:{self.port}/
task_types: [blender, ffmpeg, file-management, misc]
restart_exit_code: 0
""")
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
        self._spawn(worker, "flamenco-worker", dict(os.environ, HOME=str(home)))
        return self

    def _spawn(self, folder: Path, name: str, env: dict) -> None:
        log = open(self.folder / f"{name}.log", "wb")
        process = subprocess.Popen([str(folder / name)], cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT,
                                   start_new_session=True)
        self.processes.append((process, log))

    def log(self, which: str) -> str:
        path = self.folder / f"flamenco-{which}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def stop(self) -> None:
        for process, log in reversed(self.processes):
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

    def job(self, settings: dict, name="test job") -> dict:
        etag = self.call("GET", f"/jobs/type/{JOB_TYPE}")["etag"]
        return {"name": name, "type": JOB_TYPE, "type_etag": etag, "priority": 50, "settings": settings,
                "metadata": {}, "submitter_platform": "linux", "initial_status": "queued"}

    def check(self, settings: dict) -> None:
        """Compile the job without queueing it; FlamencoError with the job type's message if it refuses."""
        self.call("POST", "/jobs/check", self.job(settings))

    def submit(self, settings: dict, name="test job") -> str:
        return self.call("POST", "/jobs", self.job(settings, name))["id"]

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
                raise FlamencoError(f"job {job_id} is still {job['status']} after {timeout} s; worker log: "
                                    + self.log("worker")[-3000:])
            time.sleep(1.0)

    def requeue(self, job_id: str, reason: str) -> None:
        self.call("POST", f"/jobs/{job_id}/setstatus", {"status": "requeueing", "reason": reason})
