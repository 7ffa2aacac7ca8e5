"""Blender operators: Render Compressive (still and animation), Show Result and Recover Image.

They stay thin: gather the scene's settings, hand them to ``operators``
(the library floor), report. The render operators run modally where there is
a window: a background Blender renders the pixels of a saved copy of the open
file (``operators.jobs.background_job``; or, by preference, this Blender's main
thread), recoveries run in worker threads polled by a timer, a still shows
live previews, progress shows in the status bar, Esc cancels at once. Without
a window (``blender --background``) they run to the end in ``execute``.
"""

import os
import time

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

from .. import operators as library
from ..operators.jobs.background_job import BackgroundJob, preview_stages
from ..operators.jobs.frame_jobs import RUNNING, CompressiveJob
from .. import solvers
from ..solvers.io import image_io
from ..solvers.temporal import DEFAULT_RADIUS
from . import preferences, results
from .steady_job import SteadyJob, steady_pattern
from .properties import METHOD_ITEMS

TIMER_SECONDS = 0.1


def render_options(settings) -> dict:
    if settings.upscale > 1:  # the lattice of a render at the scene's own resolution
        fraction, distribution = library.upscale_lattice(settings.upscale)
        return {"fraction": fraction, "distribution": distribution, "seed": settings.seed,
                "backend": settings.backend, "scale": settings.upscale}
    denoise, _ = settings.denoise_choice()
    options = {"fraction": settings.fraction, "distribution": "grid" if denoise else settings.distribution,
               "seed": settings.seed, "backend": settings.backend, "denoise": denoise}
    guides, _ = settings.guides_choice()
    if guides:  # True, or "auto": decided for each frame from its samples
        options.update(guides=guides, guide_samples=settings.guide_samples)
    if settings.adaptive > 0 and not denoise and settings.distribution != "grid":
        options["adaptive"] = settings.adaptive
    return options


def recovery_options(context, settings) -> dict:
    options = settings.method_options()
    if "workers" in solvers.method_options(settings.method):
        options["workers"] = preferences.recovery_threads(context)
    return options


class _TimerDriven:
    """An operator whose job a timer steps (``begin``, then ``modal``); without an event loop (scripts,
    ``--background``) it runs the job to its end (``execute``)."""

    def invoke(self, context, event):
        if context.window is None or bpy.app.background:  # no event loop to drive a modal operator
            return self.execute(context)
        if not self.begin(context):
            return {"CANCELLED"}
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}


class _CompressiveRender(_TimerDriven):
    """Shared by the still and the animation operator: a job (background or in-process), stepped by a timer."""

    bl_options = {"REGISTER"}

    def frames(self, scene):
        return None

    def temporal(self, scene):
        """A still is recovered alone; an animation as its setting says."""
        return "off" if self.frames(scene) is None else scene.cvr.temporal

    def output(self, context):
        return None

    def _callbacks(self, context) -> dict:
        scene = context.scene
        self._presented = False
        self._previews = []  # seconds after the start at which each preview was shown
        self._summary = None

        def show(image):
            if not self._presented:
                self._presented = True
                try:
                    results.present(context, image)
                except (RuntimeError, AttributeError, TypeError):  # no window to show it in: the image stays
                    pass

        def on_frame(frame):
            images = results.show_frame(scene, frame)
            self._summary = images["recovered"][results.SUMMARY]
            show(images["recovered"])

        def on_preview(frame, stage, stages):
            images = results.show_frame(scene, frame, summary=f"preview {stage + 1} of {stages}: "
                                                              f"{results.frame_summary(frame)}")
            self._previews.append(time.perf_counter() - self._started)
            show(images["recovered"])

        def on_reference(frame, reference, seconds):
            full = reference.pixels[..., solvers.combined_channels(reference.channels)]
            self._summary = results.show_comparison(scene, frame, full, seconds)

        return {"on_frame": on_frame, "on_preview": on_preview, "on_reference": on_reference}

    def make_job(self, context):
        """The in-process job: renders on this Blender's main thread (scripts, or the preference)."""
        scene = context.scene
        settings = scene.cvr
        callbacks = self._callbacks(context)
        compare = settings.compare and self.frames(scene) is None
        full = library.render_sparse(scene, 1.0, backend="mask", scale=settings.upscale) if compare else None

        def on_frame(frame):
            callbacks["on_frame"](frame)
            if full is not None:
                callbacks["on_reference"](frame, full, full.seconds)

        return CompressiveJob(
            scene, render_options=render_options(settings), method=settings.method,
            options=recovery_options(context, settings), frames=self.frames(scene), output=self.output(context),
            keep_sparse=settings.keep_sparse, temporal=self.temporal(scene), on_frame=on_frame)

    def make_background_job(self, context, executable: str):
        """The job whose pixels a background Blender renders from a copy of the open file."""
        scene = context.scene
        settings = scene.cvr
        options = render_options(settings)
        still = self.frames(scene) is None
        live = preferences.live_preview(context) and still

        def save_copy(path):
            bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True, check_existing=False)

        return BackgroundJob(
            scene, executable=executable, save_copy=save_copy,
            blend_name=os.path.basename(bpy.data.filepath) or "untitled.blend", render_options=options,
            method=settings.method, options=recovery_options(context, settings), frames=self.frames(scene),
            output=self.output(context), keep_sparse=settings.keep_sparse, compare=settings.compare and still,
            temporal=self.temporal(scene),
            stages=preview_stages(options["fraction"], options) if live else None, **self._callbacks(context))

    def execute(self, context):
        self._started = time.perf_counter()
        try:
            job = self.make_job(context)
            job.run()
        except (library.SparseRenderError, library.RenderCancelled, OSError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, self.summary(context, job))
        return {"FINISHED"}

    def begin(self, context) -> bool:
        """Start the job (and its timer where there is a window); False after reporting an error.

        The pixels render in a background Blender unless the preferences say otherwise or there is no
        Blender executable to start (``bpy`` as a Python module)."""
        self._started = time.perf_counter()
        executable = None
        if preferences.render_in_background(context):
            executable = library.blender_executable(preferences.blender_executable(context))
            if executable is None:
                self.report({"INFO"}, "No Blender executable to render in the background: rendering here")
        try:
            self._job = self.make_background_job(context, executable) if executable else self.make_job(context)
        except (library.SparseRenderError, OSError, ValueError, RuntimeError) as error:
            self.report({"ERROR"}, str(error))
            return False
        window_manager = context.window_manager
        self._timer = None
        if context.window is not None:
            self._timer = window_manager.event_timer_add(TIMER_SECONDS, window=context.window)
        window_manager.progress_begin(0, 100)
        return True

    def end(self, context) -> None:
        window_manager = context.window_manager
        if getattr(self, "_timer", None) is not None:
            window_manager.event_timer_remove(self._timer)
            self._timer = None
        window_manager.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
            self.end(context)
            self.report({"WARNING"}, "Compressive render cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            state = job.step()
        except Exception as error:  # a render or recovery failure: report it, leave nothing half-done
            self.end(context)
            self.report({"ERROR"}, f"Compressive render failed: {' '.join(str(error).split())}")
            return {"CANCELLED"}
        context.window_manager.progress_update(int(100 * job.progress))
        if context.workspace is not None:
            context.workspace.status_text_set(f"Compressive render: {job.status} ({job.progress:.0%}), Esc to cancel")
        if state == RUNNING:
            return {"RUNNING_MODAL"}
        self.end(context)
        self.report({"INFO"}, self.summary(context, job))
        return {"FINISHED"}

    def summary(self, context, job) -> str:
        if job.written:
            return f"Compressive render: wrote {len(job.written)} file(s), last {job.written[-1]}"
        return f"Compressive render: {self._summary} (image '{results.image_name(context.scene)}')"


class CVR_OT_render_compressive(_CompressiveRender, bpy.types.Operator):
    """Render a fraction of the pixels of the current frame and recover the full frame"""

    bl_idname = "cvr.render_compressive"
    bl_label = "Render Compressive"

    write_still: BoolProperty(
        name="Write Image", default=False, options={"SKIP_SAVE"},
        description="Also save the recovered frame to the scene's output path (as F12's Write Still)")

    def output(self, context):
        return context.scene.render.frame_path(frame=context.scene.frame_current) if self.write_still else None


class CVR_OT_render_compressive_animation(_CompressiveRender, bpy.types.Operator):
    """Render the scene's frame range compressively and write the recovered frames"""

    bl_idname = "cvr.render_compressive_animation"
    bl_label = "Render Compressive Animation"

    def frames(self, scene):
        return list(range(scene.frame_start, scene.frame_end + 1, max(1, scene.frame_step)))

    def output(self, context):
        pattern = context.scene.cvr.output or preferences.default_output(context)
        if "#" not in pattern:
            stem, dot, extension = pattern.rpartition(".")
            if dot and extension.lower() in ("exr", "png", "jpg", "jpeg", "tif", "tiff") and "/" not in extension:
                pattern = f"{stem}_####.{extension}"
            else:  # a folder
                pattern = os.path.join(pattern, "frame_####.exr")
        return bpy.path.abspath(pattern)


class CVR_OT_show_result(bpy.types.Operator):
    """Show this view of the scene's last compressive render where renders are shown"""

    bl_idname = "cvr.show_result"
    bl_label = "Show Compressive Result"
    bl_options = {"REGISTER"}

    view: EnumProperty(name="View", items=[("recovered", "Recovered", "The recovered frame"),
                                           ("sparse", "Sparse", "The rendered pixels (transparent elsewhere)"),
                                           ("error", "Error", "CIELUV error against the full render")])

    @classmethod
    def poll(cls, context):
        return context.scene is not None and results.scene_image(context.scene) is not None

    def execute(self, context):
        image = results.scene_image(context.scene, self.view)
        if image is None:
            self.report({"ERROR"}, f"no {self.view} image yet: " + (
                "render with Compare with Full Render on" if self.view == "error" else "render first"))
            return {"CANCELLED"}
        results.present(context, image)
        return {"FINISHED"}


class CVR_OT_recover_image(bpy.types.Operator):
    """Recover the missing pixels of an image from a mask of the rendered ones (the compositing-mask workflow)"""

    bl_idname = "cvr.recover_image"
    bl_label = "Recover Image"
    bl_options = {"REGISTER", "UNDO"}

    image: StringProperty(name="Image", description="Image in Blender holding the rendered pixels")
    image_path: StringProperty(name="Image File", subtype="FILE_PATH", description="...or an image file")
    mask: StringProperty(name="Mask", description="Image in Blender, nonzero where rendered")
    mask_path: StringProperty(name="Mask File", subtype="FILE_PATH", description="...or a mask file")
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="auto")

    def _load(self, name, path, what):
        if name:
            image = bpy.data.images.get(name)
            if image is None:
                raise ValueError(f"there is no image named {name!r}")
            if len(image.pixels) == 0:
                raise ValueError(f"image {name!r} holds no pixels")
            return results.pixels_of(image), image
        if path:
            pixels, _, _ = image_io.read_image(bpy.path.abspath(path))
            return pixels, None
        raise ValueError(f"choose the {what}: an image in Blender or a file")

    def execute(self, context):
        try:
            pixels, source = self._load(self.image, self.image_path, "image")
            mask_pixels, _ = self._load(self.mask, self.mask_path, "mask")
            mask = mask_pixels[..., : min(3, mask_pixels.shape[-1])].max(axis=-1) > 0
            if mask.shape != pixels.shape[:2]:
                raise ValueError(f"the image is {pixels.shape[1]}x{pixels.shape[0]}, the mask "
                                 f"{mask.shape[1]}x{mask.shape[0]}")
            colour = pixels[..., :3]
            recovered = solvers.recover(colour, mask, self.method)
        except (ValueError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        alpha = pixels[..., 3:4] if pixels.shape[-1] == 4 else np.ones(pixels.shape[:2] + (1,), np.float32)
        name = f"{source.name if source else 'Image'} recovered"
        image = results.image_from_pixels(name, np.concatenate([recovered, np.where(mask[..., None], alpha, 1.0)],
                                                               axis=-1))
        if source is not None and not source.is_float:
            image.colorspace_settings.name = source.colorspace_settings.name
        self.report({"INFO"}, f"Recovered {int((~mask).sum())} pixels into the image '{image.name}'")
        return {"FINISHED"}

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop_search(self, "image", bpy.data, "images")
        layout.prop(self, "image_path")
        layout.prop_search(self, "mask", bpy.data, "images")
        layout.prop(self, "mask_path")
        layout.prop(self, "method")


class CVR_OT_steady_animation(_TimerDriven, bpy.types.Operator):
    """Recover each frame of the scene's animation, rendered in full, with its neighbours along their motion
    (the Vector pass where the frames have one): a steadier sequence, written beside the renders"""

    bl_idname = "cvr.steady_animation"
    bl_label = "Steady Rendered Animation"
    bl_options = {"REGISTER"}

    radius: IntProperty(name="Frames Each Side", default=DEFAULT_RADIUS, min=1, max=4,
                        description="Neighbours on each side a frame is recovered with")
    folder: StringProperty(name="Output Folder", subtype="DIR_PATH", default="",
                           description="Where the steadied frames go (empty: a folder 'steady' beside the renders); "
                           "frames there already are kept")

    def make_job(self, context) -> SteadyJob:
        scene = context.scene
        numbers = range(scene.frame_start, scene.frame_end + 1, max(1, scene.frame_step))
        frames = [(n, scene.render.frame_path(frame=n)) for n in numbers]
        rendered = [(n, path) for n, path in frames if os.path.isfile(path)]
        if len(rendered) < 2:
            raise ValueError(f"{len(rendered)} of the animation's {len(frames)} frames are rendered at "
                             f"{os.path.dirname(frames[0][1])}: render the animation first (Render > Render "
                             "Animation)")
        first_number, first = rendered[0]
        output = steady_pattern(first, first_number, bpy.path.abspath(self.folder) if self.folder else None)
        return SteadyJob([path for _, path in rendered], output, self.radius)

    def execute(self, context):
        try:
            job = self.make_job(context).run()
        except (ValueError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"ERROR"} if job.error or job.failed else {"INFO"}, job.summary())
        return {"CANCELLED"} if job.error else {"FINISHED"}

    def begin(self, context) -> bool:
        """Start the job in its thread (and the timer where there is a window); False after reporting why not."""
        try:
            self._job = self.make_job(context).start()
        except (ValueError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return False
        self._timer = None
        if context.window is not None:
            self._timer = context.window_manager.event_timer_add(TIMER_SECONDS, window=context.window)
        context.window_manager.progress_begin(0, 100)
        return True

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
        elif event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.window_manager.progress_update(int(100 * job.progress))
        if context.workspace is not None:
            context.workspace.status_text_set(f"Steady: {job.status}, Esc to stop after the frame under way")
        if job.step() == RUNNING:
            return {"RUNNING_MODAL"}
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        self.report({"WARNING"} if job.error or job.failed else {"INFO"}, job.summary())
        return {"CANCELLED"} if job.error else {"FINISHED"}


classes = (CVR_OT_render_compressive, CVR_OT_render_compressive_animation, CVR_OT_show_result,
           CVR_OT_recover_image, CVR_OT_steady_animation)
