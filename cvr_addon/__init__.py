"""The faces a person touches: Blender registration, properties, panel, preferences, the ``cvr`` command.

``register`` / ``unregister`` are the hooks Blender calls (through the
extension's top-level ``__init__.py``); ``bpy`` is imported only there, so
``cvr.cvr_addon.cli`` runs where Blender is absent.
"""

_registered = []


def _classes():
    from . import operators, preferences, properties, ui

    return (properties.CompressiveSettings, preferences.CompressivePreferences, *operators.classes, *ui.classes)


def register():
    import bpy

    from . import properties

    if _registered:  # registered already: start clean
        unregister()
    for cls in _classes():
        bpy.utils.register_class(cls)
        _registered.append(cls)
    properties.register()


def unregister():
    import bpy

    from . import properties

    if hasattr(bpy.types.Scene, "cvr"):
        properties.unregister()
    while _registered:
        bpy.utils.unregister_class(_registered.pop())
