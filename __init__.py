"""Compressive Rendering for Blender.

The repository root is both the Blender extension (Blender imports this file
and calls ``register``) and the ``cvr`` Python package (``import cvr.solvers``).
Nothing here imports ``bpy`` at import time, so the recovery library and the
``cvr`` command also run where Blender is not installed.
"""


def register():
    from .cvr_addon import register as register_addon

    register_addon()


def unregister():
    from .cvr_addon import unregister as unregister_addon

    unregister_addon()
