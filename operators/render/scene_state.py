"""Render from a temporary copy of the scene, so the user's scene is never edited.

:func:`render_copy` makes a linked copy of the scene (``Scene.copy()``: the
same objects, world and collections; its own render, Cycles, view layer and
output settings), a private temporary folder, and on leaving the ``with``
block (normally, on an error, on a cancel or on ``KeyboardInterrupt``) removes
the copy, every data-block handed to :meth:`RenderCopy.adopt` and the folder.
A sparse render changes the copy's settings only; the one thing a render adds
to the file, the "Render Result" image, is removed again if it was not there.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path


class RenderCopy:
    """The temporary scene of one sparse render and what to remove with it."""

    def __init__(self, scene, folder: Path):
        self.scene = scene
        self.folder = folder
        self._adopted = []

    def adopt(self, collection, datablock):
        """Remove ``datablock`` from ``collection`` (e.g. ``bpy.data.cameras``) on exit."""
        self._adopted.append((collection, datablock.name))
        return datablock

    def use_camera_copy(self):
        """Give the copy its own copy of the scene camera (object and data) and return it."""
        import bpy

        original = self.scene.camera
        camera = self.adopt(bpy.data.objects, original.copy())
        camera.data = self.adopt(bpy.data.cameras, original.data.copy())
        self.scene.collection.objects.link(camera)
        # markers would switch the render back to the original camera; unbinding one applies the others at once,
        # so all go before the copy becomes the camera
        for marker in self.scene.timeline_markers:
            marker.camera = None
        self.scene.camera = camera
        return camera

    def remove_adopted(self) -> None:
        # in the order adopted: users before what they use (an object, its camera
        # data, the data's shader text), so nothing is left pointing at freed data
        while self._adopted:
            collection, name = self._adopted.pop(0)
            block = collection.get(name)
            if block is not None:
                collection.remove(block)


@contextmanager
def render_copy(scene):
    """``with render_copy(scene) as setup:`` change ``setup.scene``; all of it is gone afterwards."""
    import bpy

    had_render_result = "Render Result" in bpy.data.images
    folder = Path(tempfile.mkdtemp(prefix=f"cvr-render-{os.getpid()}-"))
    copy = scene.copy()
    copy.name = f"{scene.name} (compressive render)"
    setup = RenderCopy(copy, folder)
    try:
        yield setup
    finally:
        try:
            # the copy first: its depsgraph still refers to the adopted data-blocks
            bpy.data.scenes.remove(copy)
            setup.remove_adopted()
            if not had_render_result and "Render Result" in bpy.data.images:
                bpy.data.images.remove(bpy.data.images["Render Result"])
        finally:
            shutil.rmtree(folder, ignore_errors=True)
