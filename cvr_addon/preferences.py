"""Add-on preferences: recovery threads and the default output folder."""

import os

import bpy
from bpy.props import IntProperty, StringProperty

#: the extension's package ("bl_ext.user_default.compressive_rendering", or "cvr" from source)
ADDON_PACKAGE = __package__.rpartition(".")[0] or __package__


class CompressivePreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    threads: IntProperty(
        name="Recovery Threads", default=0, min=0, max=256,
        description="Threads the recovery uses (0: one per CPU core)")
    output_folder: StringProperty(
        name="Output Folder", default="//compressive", subtype="DIR_PATH",
        description="Where animation frames go when the scene's Compressive output is empty "
        "(// is the .blend file's folder)")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "threads")
        layout.prop(self, "output_folder")


def preferences(context=None):
    """The add-on's preferences, or None when it runs without being registered as an add-on."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_PACKAGE)
    return addon.preferences if addon else None


def recovery_threads(context=None) -> int:
    prefs = preferences(context)
    return prefs.threads if prefs and prefs.threads > 0 else (os.cpu_count() or 1)


def default_output(context=None) -> str:
    prefs = preferences(context)
    folder = prefs.output_folder if prefs else "//compressive"
    return os.path.join(folder or "//compressive", "frame_####.exr")
