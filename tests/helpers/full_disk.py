"""Run shell commands with a small filesystem of their own, to see what a full disk does.

The filesystem is a tmpfs of ``SIZE_KIB`` mounted at ``MOUNT`` inside a new user and mount
namespace (``unshare -rm``), so no root is needed and nothing outside sees it; it is gone when
the command ends. Writes beyond its size fail with ENOSPC, as on a full shared disk.
"""

import shutil
import subprocess


def available() -> str | None:
    """None where a private tmpfs can be mounted here, else the reason it cannot."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                           capture_output=True, text=True)
    return None if probe.returncode == 0 else f"user namespaces cannot mount a tmpfs: {probe.stderr.strip()}"


def run(size_kib: int, mount, script: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """Run the shell ``script`` with a ``size_kib`` tmpfs mounted at ``mount`` (an existing empty folder)."""
    return subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size={int(size_kib)}k tmpfs '{mount}' "
                           f"&& {script}"], capture_output=True, text=True, timeout=timeout)

