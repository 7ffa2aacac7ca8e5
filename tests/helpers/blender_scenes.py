"""Tiny Cycles scenes for the rendering tests, and a fingerprint of a scene's state."""

from __future__ import annotations

import math
import warnings


def _cycles_scene(width, height, samples):
    """A fresh, empty Cycles scene (CPU, no denoising, no adaptive sampling) with a camera; returns both."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    return scene, camera


def _plane_with_material(scene, name, size):
    """A square plane of half-width ``size`` in the scene, with a new material of empty node tree (and its
    output node): ``(tree, output)``."""
    import bpy

    mesh = bpy.data.meshes.new("Plane")
    mesh.from_pydata([(-size, -size, 0), (size, -size, 0), (size, size, 0), (-size, size, 0)], [], [(0, 1, 2, 3)])
    scene.collection.objects.link(bpy.data.objects.new("Plane", mesh))
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    mesh.materials.append(material)
    tree = material.node_tree
    tree.nodes.clear()
    return tree, tree.nodes.new("ShaderNodeOutputMaterial")


def emission_plane_scene(width=48, height=36, samples=8):
    """A fresh scene: an emissive plane whose colour varies with x and y (and a checker), seen from above."""
    scene, camera = _cycles_scene(width, height, samples)
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 1.0
    camera.location = (0.3, -0.2, 5.0)
    camera.rotation_euler = (0.1, -0.05, 0.2)
    tree, out = _plane_with_material(scene, "Pattern", 6.0)
    emission = tree.nodes.new("ShaderNodeEmission")
    coords = tree.nodes.new("ShaderNodeTexCoord")
    separate = tree.nodes.new("ShaderNodeSeparateXYZ")
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 1.5
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(coords.outputs["Object"], separate.inputs[0])
    tree.links.new(coords.outputs["Object"], checker.inputs["Vector"])
    tree.links.new(separate.outputs[0], combine.inputs[0])
    tree.links.new(separate.outputs[1], combine.inputs[1])
    tree.links.new(checker.outputs["Fac"], combine.inputs[2])
    tree.links.new(combine.outputs[0], emission.inputs["Color"])
    tree.links.new(emission.outputs[0], out.inputs["Surface"])
    return scene


def diffuse_checker_scene(width=96, height=54, samples=4):
    """A fresh scene: a diffuse plane with a checker in its colour under a sun and a grey sky, seen at a
    slant (texture in the albedo, light in the shading)."""
    import bpy

    scene, camera = _cycles_scene(width, height, samples)
    scene.cycles.max_bounces = 2
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.25, 0.27, 0.3)
    camera.location, camera.rotation_euler = (0.0, -5.0, 2.2), (1.05, 0.0, 0.0)
    tree, out = _plane_with_material(scene, "Checker", 4.0)
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    coords = tree.nodes.new("ShaderNodeTexCoord")
    checker = tree.nodes.new("ShaderNodeTexChecker")
    checker.inputs["Scale"].default_value = 2.0
    checker.inputs["Color1"].default_value = (0.8, 0.7, 0.5, 1.0)
    checker.inputs["Color2"].default_value = (0.05, 0.05, 0.08, 1.0)
    tree.links.new(coords.outputs["Object"], checker.inputs["Vector"])
    tree.links.new(checker.outputs["Color"], diffuse.inputs["Color"])
    tree.links.new(diffuse.outputs[0], out.inputs["Surface"])
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.2, 0.7)
    scene.collection.objects.link(sun)
    return scene


def glossy_balls_scene(width=96, height=54, samples=4):
    """A fresh scene: a glossy and a diffuse ball on a grey floor under an area lamp (a Light object), no
    texture: reflections and highlights, shading that does not follow the albedo."""
    import bpy

    scene, camera = _cycles_scene(width, height, samples)
    scene.cycles.max_bounces = 4
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.03, 0.03, 0.035)
    camera.location, camera.rotation_euler = (0.0, -6.5, 3.0), (1.19, 0.0, 0.0)
    tree, out = _plane_with_material(scene, "Floor", 14.0)
    floor = tree.nodes.new("ShaderNodeBsdfDiffuse")
    floor.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    tree.links.new(floor.outputs[0], out.inputs["Surface"])
    for name, colour, roughness, location in (("Glossy", (0.7, 0.1, 0.1), 0.05, (-0.9, 0.0, 0.7)),
                                              ("Shiny", (0.2, 0.4, 0.8), 0.15, (0.9, 0.4, 0.7))):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.7, location=location, segments=48, ring_count=24)
        ball = bpy.context.active_object
        ball.name = name
        for polygon in ball.data.polygons:
            polygon.use_smooth = True
        material = bpy.data.materials.new(name)
        if bpy.app.version < (5, 0, 0):
            material.use_nodes = True
        principled = material.node_tree.nodes.get("Principled BSDF")
        principled.inputs["Base Color"].default_value = (*colour, 1.0)
        principled.inputs["Roughness"].default_value = roughness
        ball.data.materials.append(material)
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "AREA"))
    lamp.data.energy, lamp.data.size = 150.0, 1.5
    lamp.location, lamp.rotation_euler = (1.5, -2.0, 4.0), (0.52, 0.35, 0.0)
    scene.collection.objects.link(lamp)
    return scene


def save_moving_camera_blend(path, width=40, height=30, samples=8):
    """The emission-plane scene, Depth pass on, camera moving over frames 1-3, saved to ``path`` (a copy)."""
    import bpy

    scene = emission_plane_scene(width=width, height=height, samples=samples)
    scene.view_layers[0].use_pass_z = True
    scene.frame_start, scene.frame_end = 1, 3
    camera = scene.camera
    camera.keyframe_insert("location", frame=1)
    camera.location.x += 1.0
    camera.keyframe_insert("location", frame=3)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def render_checker_animation_in_full(folder, frames, samples, *, vector=True, truck=0.5):
    """The checker floor under a camera that trucks ``truck`` across it over ``frames``, rendered by Blender
    itself as an artist would: 32-bit multilayer EXRs (Combined, Depth and, with ``vector``, Vector), motion
    blur off. The scene and its frame files."""
    from pathlib import Path

    import bpy

    scene = diffuse_checker_scene(width=64, height=36, samples=samples)
    camera = scene.camera
    camera.keyframe_insert("location", frame=frames[0])
    camera.location.x += truck
    camera.keyframe_insert("location", frame=frames[-1])
    scene.frame_start, scene.frame_end = frames[0], frames[-1]
    layer = scene.view_layers[0]
    layer.use_pass_z, layer.use_pass_vector = True, vector
    scene.render.use_motion_blur = False
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.0 and later
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format, settings.color_depth = "OPEN_EXR_MULTILAYER", "32"
    scene.render.filepath = str(Path(folder) / "frame_")
    assert "FINISHED" in bpy.ops.render.render(animation=True, scene=scene.name)
    return scene, [Path(scene.render.frame_path(frame=n)) for n in frames]


def _value(v):
    if hasattr(v, "name") and hasattr(v, "bl_rna") and hasattr(v, "users"):
        return ("ID", type(v).__name__, v.name)
    if hasattr(v, "__len__") and not isinstance(v, str):
        try:
            return tuple(round(x, 6) if isinstance(x, float) else x for x in v)
        except TypeError:
            return repr(v)
    return round(v, 6) if isinstance(v, float) else v


def _struct_state(struct, depth=0, seen=None):
    seen = set() if seen is None else seen
    if struct is None or struct.as_pointer() in seen or depth > 3:
        return None
    seen.add(struct.as_pointer())
    state = {}
    for prop in struct.bl_rna.properties:
        name = prop.identifier
        if name in ("rna_type", "depsgraph", "tag"):  # evaluation state and a scratch flag, not settings
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                value = getattr(struct, name)
        except Exception:
            continue
        if prop.type == "POINTER":
            if value is None:
                state[name] = None
            elif hasattr(value, "users"):  # an ID: record which one, not its insides
                state[name] = _value(value)
            else:
                state[name] = _struct_state(value, depth + 1, seen)
        elif prop.type == "COLLECTION":
            state[name] = len(value)
        else:
            state[name] = _value(value)
    try:
        keys = list(struct.keys())
    except TypeError:  # this type holds no ID properties
        keys = []
    if keys:
        state["__idprops__"] = {k: repr(struct[k]) for k in keys}
    return state


def fingerprint(scene) -> dict:
    """Everything a sparse render could touch: scene, render, Cycles, view layers, camera, data-block names."""
    import bpy

    camera = scene.camera
    state = {
        "scene": _struct_state(scene),
        "render": _struct_state(scene.render),
        "image_settings": _struct_state(scene.render.image_settings),
        "cycles": _struct_state(scene.cycles),
        "view_settings": _struct_state(scene.view_settings),
        "view_layers": [_struct_state(layer) for layer in scene.view_layers],
        "camera_object": _struct_state(camera) if camera else None,
        "camera_data": _struct_state(camera.data) if camera else None,
        "camera_custom": _struct_state(camera.data.cycles_custom) if camera else None,
        "objects": sorted(o.name for o in scene.objects),
    }
    for kind in ("texts", "cameras", "objects", "images", "meshes", "materials", "node_groups", "worlds"):
        state[kind] = sorted(block.name for block in getattr(bpy.data, kind))
    return state


def diff(before: dict, after: dict, path="") -> list[str]:
    """Human-readable differences between two fingerprints."""
    if isinstance(before, dict) and isinstance(after, dict):
        out = []
        for key in sorted(set(before) | set(after), key=str):
            out += diff(before.get(key, "<absent>"), after.get(key, "<absent>"), f"{path}.{key}")
        return out
    if isinstance(before, list) and isinstance(after, list) and len(before) == len(after):
        out = []
        for i, (a, b) in enumerate(zip(before, after)):
            out += diff(a, b, f"{path}[{i}]")
        return out
    return [] if before == after else [f"{path}: {before!r} -> {after!r}"]


def pinhole_fov(scene) -> float:
    return math.degrees(scene.camera.data.angle)


def eevee_engine() -> str:
    """EEVEE's engine id in this Blender: ``BLENDER_EEVEE_NEXT`` in 4.2-4.5, ``BLENDER_EEVEE`` in 5.x."""
    import bpy

    engines = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE" if "BLENDER_EEVEE" in engines else "BLENDER_EEVEE_NEXT"
