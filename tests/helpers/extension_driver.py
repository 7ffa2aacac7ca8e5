"""Install the extension zip into a private Blender user folder and drive it headless.

Run by tests/blender/test_build_extension.py as ``python extension_driver.py ZIP OUT_DIR`` with
``BLENDER_USER_RESOURCES`` pointing at a temporary folder (it must be set
before ``bpy`` is imported, so this runs in its own process). Prints one JSON
object of facts and arrays' summaries; the test asserts on them.
"""

from __future__ import annotations

import json
import os
import sys
import time
import types
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import bpy  # noqa: E402
from blender_scenes import diff, emission_plane_scene, fingerprint  # noqa: E402

ADDON = "bl_ext.user_default.compressive_rendering"
facts = {}


class Event:
    def __init__(self, kind):
        self.type = kind
        self.value = "PRESS"


class Layout:
    """Stands in for a UILayout: checks that every property, operator and icon drawn exists."""

    icons = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())

    def __init__(self, calls):
        self.calls = calls
        self.active = self.enabled = True
        self.use_property_split = self.use_property_decorate = False

    def _child(self, *args, **kwargs):
        return Layout(self.calls)

    row = column = box = split = column_flow = grid_flow = _child

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, f"no property {name!r} on {data}"
        self._icon(kwargs)
        self.calls.append(("prop", name))

    def prop_search(self, data, name, search_data, search_name, **kwargs):
        assert name in data.bl_rna.properties and hasattr(search_data, search_name)
        self.calls.append(("prop_search", name))

    def operator(self, idname, **kwargs):
        module, _, name = idname.partition(".")
        assert hasattr(getattr(bpy.ops, module), name), f"no operator {idname}"
        self._icon(kwargs)
        self.calls.append(("operator", idname))
        return types.SimpleNamespace()  # the operator's properties, which the panel may set

    def label(self, text="", **kwargs):
        self._icon(kwargs)
        self.calls.append(("label", text))

    def separator(self, **kwargs):
        pass

    def _icon(self, kwargs):
        icon = kwargs.get("icon")
        assert icon is None or icon in self.icons, f"no icon {icon!r}"


def image_pixels(name):
    image = bpy.data.images[name]
    w, h = image.size
    flat = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(flat)
    return flat.reshape(h, w, 4)[::-1]


def drive_modal(operator_class, context, *, cancel_after=None, limit=600):
    """Run the operator's modal path with timer events, as Blender's event loop would."""
    module = sys.modules[ADDON + ".cvr_addon.operators"]
    reports = []
    namespace = {name: value for name, value in vars(operator_class).items() if callable(value)}
    namespace["report"] = lambda self, kind, text: reports.append((sorted(kind), text))
    driver = type("ModalDriver", (module._CompressiveRender,), namespace)()
    driver.write_still = False  # the still operator's property, at its default
    assert driver.begin(context)
    state, steps = {"RUNNING_MODAL"}, 0
    while state == {"RUNNING_MODAL"} and steps < limit:
        event = Event("ESC" if cancel_after is not None and steps >= cancel_after else "TIMER")
        state = driver.modal(context, event)
        steps += 1
        time.sleep(0.02)
    return sorted(state), steps, reports


def main(zip_path, out_dir):
    out_dir = Path(out_dir)
    scene = emission_plane_scene(width=40, height=30, samples=8)
    scene.frame_start, scene.frame_end = 1, 2

    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                      enable_on_install=True)
    facts["install"] = sorted(result)
    facts["enabled"] = ADDON in bpy.context.preferences.addons
    package = sys.modules[ADDON]
    facts["installed_under"] = str(Path(package.__file__).resolve())
    facts["has_scene_settings"] = hasattr(scene, "cvr")
    facts["preferences_threads"] = bpy.context.preferences.addons[ADDON].preferences.threads
    import importlib

    solvers = importlib.import_module(ADDON + ".solvers")
    site = Path(os.environ["BLENDER_USER_RESOURCES"]) / "extensions" / ".local" / "lib"
    facts["wheels_installed"] = sorted(p.name for p in site.glob("python3*/site-packages/*")
                                       if p.is_dir() and not p.name.endswith(".dist-info"))
    facts["blender"] = bpy.app.version_string
    facts["python"] = f"cp{sys.version_info.major}{sys.version_info.minor}"
    # which of the zip's wheels Blender installed: the WHEEL file's tags, and where scipy is imported from
    facts["scipy_wheel_tags"] = sorted(line.split(":", 1)[1].strip()
                                       for wheel in site.glob("python3*/site-packages/scipy-*.dist-info/WHEEL")
                                       for line in wheel.read_text().splitlines() if line.startswith("Tag:"))
    import scipy.ndimage

    facts["scipy_imported_from"] = str(Path(scipy.__file__).resolve())

    settings = scene.cvr
    settings.fraction = 0.3
    settings.method = "ss"
    # SS smooths automatically unless told a weight; the panel's choice reaches the library
    facts["smoothing_options"] = [settings.method_options()]
    settings.auto_smoothing = False
    facts["smoothing_options"].append(settings.method_options())
    settings.auto_smoothing = True
    settings.keep_sparse = True
    before = fingerprint(scene)

    # the execute path
    facts["execute"] = sorted(bpy.ops.cvr.render_compressive())
    recovered = image_pixels(f"CVR Recovered [{scene.name}]")
    sparse = image_pixels(f"CVR Sparse [{scene.name}]")
    mask = sparse[..., 3] > 0.5
    facts["mask_is_lps"] = bool(np.array_equal(mask, solvers.lps_mask(mask.shape, 0.3)))
    rgba = np.concatenate([sparse[..., :3], np.ones(mask.shape + (1,), np.float32)], axis=-1)
    direct = solvers.recover(sparse[..., :3], mask, "ss", **settings.method_options())
    facts["execute_vs_library"] = float(np.abs(direct - recovered[..., :3]).max())
    facts["fingerprint_after_execute"] = diff(before, fingerprint(scene))

    # the modal path, timer driven: in this Blender (the bpy module has no executable to start)
    bpy.data.images.remove(bpy.data.images[f"CVR Recovered [{scene.name}]"])
    state, steps, reports = drive_modal(bpy.types.CVR_OT_render_compressive, bpy.context)
    facts["modal"] = {"state": state, "steps": steps, "reports": reports}
    facts["modal_vs_execute"] = float(np.abs(image_pixels(f"CVR Recovered [{scene.name}]") - recovered).max())

    # ... and in a background Blender (the bpy-module stand-in) running the installed extension's child script
    from bpy_blender import write_wrapper

    os.environ["CVR_BLENDER"] = str(write_wrapper(out_dir))
    state, steps, reports = drive_modal(bpy.types.CVR_OT_render_compressive, bpy.context)
    del os.environ["CVR_BLENDER"]
    sparse_bg = image_pixels(f"CVR Sparse [{scene.name}]")
    mask_bg = sparse_bg[..., 3] > 0.5
    facts["background"] = {
        "state": state, "reports": reports, "mask_is_lps": bool(np.array_equal(mask_bg, mask)),
        "vs_library": float(np.abs(solvers.recover(sparse_bg[..., :3], mask_bg, "ss", **settings.method_options())
                                   - image_pixels(f"CVR Recovered [{scene.name}]")[..., :3]).max())}

    # cancel during the animation: nothing written, frame put back
    settings.output = str(out_dir / "cancelled" / "frame_####.exr")
    scene.frame_set(5)
    state, steps, reports = drive_modal(bpy.types.CVR_OT_render_compressive_animation, bpy.context,
                                        cancel_after=1)
    facts["cancel"] = {"state": state, "steps": steps, "reports": reports,
                       "frame": scene.frame_current,
                       "files": sorted(p.name for p in (out_dir / "cancelled").glob("*"))
                       if (out_dir / "cancelled").exists() else []}

    # the animation, modal, to the end
    settings.output = str(out_dir / "anim" / "frame_####.exr")
    state, steps, reports = drive_modal(bpy.types.CVR_OT_render_compressive_animation, bpy.context)
    facts["animation"] = {"state": state, "frame": scene.frame_current,
                          "files": sorted(p.name for p in (out_dir / "anim").glob("*"))}

    # Recover Image: the compositing-mask workflow on images inside Blender
    h, w = mask.shape
    image = bpy.data.images.new("Beauty", w, h, alpha=True, float_buffer=True)
    beauty = np.where(mask[..., None], rgba, 0.0).astype(np.float32)
    image.pixels.foreach_set(np.ascontiguousarray(beauty[::-1]).ravel())
    mask_image = bpy.data.images.new("Mask", w, h, alpha=True, float_buffer=True)
    mask_rgba = np.repeat(mask[..., None].astype(np.float32), 4, axis=-1)
    mask_image.pixels.foreach_set(np.ascontiguousarray(mask_rgba[::-1]).ravel())
    facts["recover_image"] = sorted(bpy.ops.cvr.recover_image(image="Beauty", mask="Mask", method="ss"))
    got = image_pixels("Beauty recovered")[..., :3]
    facts["recover_image_vs_library"] = float(np.abs(got - solvers.recover(beauty[..., :3], mask, "ss")).max())
    try:
        bpy.ops.cvr.recover_image(image="Beauty", mask="")
        facts["recover_image_without_mask"] = "no error"
    except RuntimeError as error:
        facts["recover_image_without_mask"] = str(error)
    render, output = bpy.context.scene.render, bpy.context.scene.render.filepath
    render.filepath = os.path.join(out_dir, "never-rendered", "frame_####")
    try:
        bpy.ops.cvr.steady_animation()
        facts["steady_without_renders"] = "no error"
    except RuntimeError as error:
        facts["steady_without_renders"] = str(error)
    finally:
        render.filepath = output

    # every panel draws in every state
    ui = sys.modules[ADDON + ".cvr_addon.ui"]
    calls = []
    states = 0
    preferences = bpy.context.preferences.addons["cycles"].preferences
    facts["panel_methods"] = [item.identifier for item in settings.bl_rna.properties["method"].enum_items]
    facts["options_refused"] = {}
    for method in facts["panel_methods"]:
        settings.method = method
        refused = set(settings.method_options()) - set(solvers.method_options(method)) - {"perceptual"}
        if refused:
            facts["options_refused"][method] = sorted(refused)
        for backend in ("auto", "camera", "grid", "mask"):
            for upscale, distribution, enabled, device in ((1, "lps", True, "CPU"), (2, "grid", False, "GPU")):
                settings.method, settings.backend, settings.upscale = method, backend, upscale
                settings.distribution, settings.enabled, settings.perceptual = distribution, enabled, enabled
                scene.cycles.device = device
                preferences.compute_device_type = "CUDA" if device == "GPU" else "NONE"
                for panel in ui.classes:
                    assert panel.poll(bpy.context)
                    fake = types.SimpleNamespace(layout=Layout(calls))
                    if hasattr(panel, "draw_header"):
                        panel.draw_header(fake, bpy.context)
                    panel.draw(fake, bpy.context)
                states += 1
    scene.cycles.device = "CPU"
    preferences.compute_device_type = "NONE"
    facts["panel_states"] = states
    facts["panel_labels"] = sorted({text for kind, text in calls if kind == "label"})[:40]
    facts["panel_operators"] = sorted({text for kind, text in calls if kind == "operator"})
    facts["panel_props"] = sorted({(kind, text) for kind, text in calls if kind == "prop"})

    # disable and enable again, twice; nothing left registered while disabled
    for round_ in range(2):
        bpy.ops.preferences.addon_disable(module=ADDON)
        facts[f"disabled_{round_}"] = {"scene_settings": hasattr(bpy.types.Scene, "cvr"),
                                       "operator": hasattr(bpy.types, "CVR_OT_render_compressive"),
                                       "panel": hasattr(bpy.types, "RENDER_PT_compressive")}
        bpy.ops.preferences.addon_enable(module=ADDON)
        facts[f"enabled_{round_}"] = hasattr(bpy.types.Scene, "cvr") and hasattr(bpy.types,
                                                                                "RENDER_PT_compressive")
    print("FACTS " + json.dumps(facts))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
