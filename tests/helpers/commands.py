"""The ``cvr`` command of the environment running the tests, as a subprocess."""

import shutil
import subprocess
import sys
from pathlib import Path

CVR = shutil.which("cvr", path=str(Path(sys.executable).parent))


def cvr(*args, cwd=None, timeout=300):
    """Run ``cvr ARGS``; the completed process (text output captured)."""
    assert CVR, "the cvr command is not installed in this environment"
    return subprocess.run([CVR, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout)
