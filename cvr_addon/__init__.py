"""The faces a person touches: Blender registration and the ``cvr`` command.

The Blender panel, properties and operators arrive with the extension issue;
``register`` / ``unregister`` are the hooks Blender calls.
"""

_registered = []


def register():
    _registered.clear()


def unregister():
    _registered.clear()
