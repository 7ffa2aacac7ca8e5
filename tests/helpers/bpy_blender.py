"""Stands in for the ``blender`` executable in tests: the bpy module with Blender's command line.

Understands what the farm commands use: ``-b``/``--background``, ``-y``,
``--factory-startup``, a .blend file to open, ``--python-exit-code N``,
``--python FILE`` / ``--python-expr EXPR``, and ``--`` before the script's own
arguments. The extension's module name (``bl_ext.user_default.compressive_rendering``)
is mapped onto the ``cvr`` package installed here: the same code the zip holds.
It is not Blender; it lets the tests execute the exact commands a job emits.
"""

import runpy
import sys
import types
from pathlib import Path


def write_wrapper(folder) -> Path:
    """An executable ``folder/bpy-blender`` that runs this stand-in with this Python."""
    path = Path(folder) / "bpy-blender"
    path.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{Path(__file__).resolve()}" "$@"\n')
    path.chmod(0o755)
    return path


def main(argv):
    import bpy

    try:
        import cvr
    except ImportError:  # a Python with the extension only (its own folder name), not the cvr package
        cvr = None
    if cvr is not None:
        package = types.ModuleType("bl_ext")
        repository = types.ModuleType("bl_ext.user_default")
        repository.compressive_rendering = cvr
        package.user_default = repository
        sys.modules.update({"bl_ext": package, "bl_ext.user_default": repository,
                            "bl_ext.user_default.compressive_rendering": cvr})

    args = list(argv)
    tail = args[args.index("--"):] if "--" in args else []
    head = args[: len(args) - len(tail)]
    exit_code = 0
    i = 0
    while i < len(head):
        arg = head[i]
        if arg in ("-b", "--background", "-y", "--enable-autoexec", "--factory-startup"):
            i += 1
        elif arg == "--python-exit-code":
            exit_code = int(head[i + 1])
            i += 2
        elif arg in ("--python", "--python-expr"):
            sys.argv = ["blender", *head, *tail]
            try:
                if arg == "--python":
                    runpy.run_path(head[i + 1], run_name="__main__")
                else:
                    exec(compile(head[i + 1], "<python-expr>", "exec"), {"__name__": "__main__"})
            except SystemExit as stop:
                return stop.code if isinstance(stop.code, int) else 1
            except Exception as error:  # Blender prints the traceback and goes on, or exits with --python-exit-code
                print(f"shim: {type(error).__name__}: {error}", file=sys.stderr)
                if exit_code:
                    return exit_code
            i += 2
        elif arg.endswith(".blend"):
            bpy.ops.wm.open_mainfile(filepath=arg, load_ui=False)
            i += 1
        else:
            print(f"shim: unsupported Blender argument {arg!r}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
