"""Add-on preferences: where the pixels render, recovery threads and the default output folder."""

import os

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

#: the extension's package ("bl_ext.user_default.compressive_rendering", or "cvr" from source)
ADDON_PACKAGE = __package__.rpartition(".")[0] or __package__


class CompressivePreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    render_in_background: BoolProperty(
        name="Render in a Background Blender", default=True,
        description="The panel's renders run in a second Blender on a saved copy of the open file, so this "
        "one stays responsive (costs that Blender's start-up and memory); off: render in this Blender, "
        "which freezes while the pixels render")
    blender_executable: StringProperty(
        name="Blender Executable", default="", subtype="FILE_PATH",
        description="The Blender that renders in the background (empty: this Blender)")
    live_preview: BoolProperty(
        name="Live Preview", default=True,
        description="A still renders in stages (a few percent of its pixels, then the rest) and shows a "
        "recovery after each; each stage adds a render's set-up time")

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
        layout.prop(self, "render_in_background")
        row = layout.row()
        row.active = self.render_in_background
        row.prop(self, "blender_executable")
        layout.prop(self, "live_preview")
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


def render_in_background(context=None) -> bool:
    prefs = preferences(context)
    return prefs.render_in_background if prefs else True


def blender_executable(context=None) -> str:
    prefs = preferences(context)
    return bpy.path.abspath(prefs.blender_executable) if prefs and prefs.blender_executable else ""


def live_preview(context=None) -> bool:
    prefs = preferences(context)
    return prefs.live_preview if prefs else True
