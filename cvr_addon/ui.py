"""Properties > Render > Compressive Rendering, laid out as Cycles lays out its own panels."""

from __future__ import annotations

import bpy

from .. import operators as library
from . import results
from .operators import (CVR_OT_recover_image, CVR_OT_render_compressive, CVR_OT_render_compressive_animation,
                        CVR_OT_show_result, CVR_OT_steady_animation)

RESULT_VIEWS = (("recovered", "IMAGE_RGB"), ("sparse", "IMAGE_ALPHA"), ("error", "IMAGE_ZDEPTH"))


def camera_backend_problem(scene) -> str | None:
    """Why the sparse camera cannot render this scene, or None."""
    try:
        library.choose_backend(scene, "camera", None, verify=False)  # a panel must not render
    except library.SparseRenderError as error:
        return str(error)
    return None


class CompressivePanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {"CYCLES"}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


def settings_layout(layout, context):
    """A panel's layout in Cycles' property-split style, greyed out while disabled, and the settings."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    settings = context.scene.cvr
    layout.active = settings.enabled
    return layout, settings


class RENDER_PT_compressive(CompressivePanel, bpy.types.Panel):
    bl_label = "Compressive Rendering"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.cvr, "enabled", text="")

    def draw(self, context):
        layout, settings = settings_layout(self.layout, context)
        column = layout.column()
        column.active = settings.upscale == 1
        column.prop(settings, "fraction")
        column.prop(settings, "distribution")
        layout.prop(settings, "method")
        layout.prop(settings, "denoise")
        denoise, why = settings.denoise_choice()
        if settings.denoise == "auto":
            for i, line in enumerate(_wrap(f"{'On' if denoise else 'Off'}: {why}", 48)):
                layout.label(text=line, icon="INFO" if i == 0 else "NONE")
        column = layout.column()
        column.active = denoise
        column.prop(settings, "guides")
        guides, why = settings.guides_choice()
        if guides:
            column.prop(settings, "guide_samples")
        if denoise and settings.guides != "off":
            state = "decided per frame" if guides == "auto" else "on" if guides else "off"
            for i, line in enumerate(_wrap(f"Guide {state}: {why}", 48)):
                column.label(text=line, icon="INFO" if i == 0 else "NONE")
        row = layout.row(align=True)
        row.operator(CVR_OT_render_compressive.bl_idname, icon="RENDER_STILL")
        row.operator(CVR_OT_render_compressive_animation.bl_idname, text="Animation", icon="RENDER_ANIMATION")
        draw_result(layout, context.scene)
        layout.operator(CVR_OT_recover_image.bl_idname, icon="IMAGE_DATA")
        layout.operator(CVR_OT_steady_animation.bl_idname, icon="RENDER_ANIMATION")


def draw_result(layout, scene) -> None:
    """The last render's views, one click apart, and its figures."""
    image = results.scene_image(scene)
    if image is None:
        return
    row = layout.row(align=True)
    for view, icon in RESULT_VIEWS:
        button = row.row(align=True)
        button.enabled = results.scene_image(scene, view) is not None
        button.operator(CVR_OT_show_result.bl_idname, text=view.title(), icon=icon).view = view
    for line in _wrap(image.get(results.SUMMARY, ""), 48):
        layout.label(text=line)


class RENDER_PT_compressive_pixels(CompressivePanel, bpy.types.Panel):
    bl_label = "Pixels"
    bl_parent_id = "RENDER_PT_compressive"

    def draw(self, context):
        layout, settings = settings_layout(self.layout, context)
        layout.prop(settings, "seed")
        row = layout.row()
        row.active = settings.distribution != "grid" and not settings.denoise_choice()[0]
        row.prop(settings, "adaptive")
        layout.prop(settings, "backend")
        problem = camera_backend_problem(context.scene)
        if problem and settings.backend in ("auto", "camera"):
            box = layout.box()
            box.label(text="Sparse camera unavailable:", icon="ERROR" if settings.backend == "camera" else "INFO")
            for line in _wrap(problem, 48):
                box.label(text=line)
        if settings.distribution == "grid" or settings.upscale > 1:
            layout.label(text="Grid: frame size must divide by the lattice factor", icon="INFO")


class RENDER_PT_compressive_recovery(CompressivePanel, bpy.types.Panel):
    bl_label = "Recovery"
    bl_parent_id = "RENDER_PT_compressive"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout, settings = settings_layout(self.layout, context)
        if settings.smooths_automatically:
            layout.prop(settings, "auto_smoothing")
        if settings.takes_smoothing:
            row = layout.row()
            row.active = not (settings.smooths_automatically and settings.auto_smoothing)
            row.prop(settings, "smoothing")
        elif settings.takes_tolerance:
            layout.prop(settings, "tolerance")
        layout.prop(settings, "perceptual")
        if settings.method in ("cs-wavelet", "cs-gradient"):
            layout.label(text="A paper baseline: far slower than the other methods", icon="TIME")


class RENDER_PT_compressive_output(CompressivePanel, bpy.types.Panel):
    bl_label = "Output"
    bl_parent_id = "RENDER_PT_compressive"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout, settings = settings_layout(self.layout, context)
        layout.prop(settings, "upscale")
        layout.prop(settings, "temporal")
        radius, why = settings.temporal_choice()
        for line in _wrap(f"Animation: {f'{radius} frames each side' if radius else 'each frame alone'}: {why}", 48):
            layout.label(text=line)
        layout.prop(settings, "keep_sparse")
        layout.prop(settings, "compare")
        layout.prop(settings, "output")


def _wrap(text: str, width: int) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + ([line] if line else [])


classes = (RENDER_PT_compressive, RENDER_PT_compressive_pixels, RENDER_PT_compressive_recovery,
           RENDER_PT_compressive_output)
