"""The batch entry: the ``cvr`` command inside Blender.

    blender -b scene.blend --python cvr_batch.py -- render -o //out/frame_####.exr --frames 1-100
    blender -b --python-expr "from bl_ext.user_default.compressive_rendering.cvr_addon import batch; batch.main()" -- recover "out/frame_####.sparse.exr"

The arguments after ``--`` are those of ``cvr`` (``render`` without SCENE
renders the .blend Blender has open). With the ``bpy`` module the same thing
is ``cvr render scene.blend ...``: same code, same arguments. A failure ends
Blender with a non-zero exit status (as ``--python-exit-code`` would).
"""

from __future__ import annotations

import sys

from .cli import main as cli_main


def arguments_after_separator(argv) -> list[str]:
    argv = list(argv)
    return argv[argv.index("--") + 1:] if "--" in argv else []


def main(argv=None) -> int:
    args = arguments_after_separator(sys.argv) if argv is None else list(argv)
    if not args:
        args = ["--help"]
    code = cli_main(args)
    if code:
        sys.exit(code)  # Blender ends with this status
    return code
