"""The evaluation's Cycles scenes: the four image categories of the paper's comparison.

- smooth volume: the demo's emissive cloud (biased ray marching);
- hard-edged: opaque shapes under a sun, direct light only (an isosurface
  rendering's look: flat shading, sharp silhouettes and shadows);
- path traced: a small room lit by a ceiling panel, four diffuse bounces;
- high-frequency texture: a tilted plane with a fine checker and noise texture;
- diffuse texture (benchmarks/guides.py only): the same texture on a diffuse
  plane under a sun (texture in the albedo, light in the shading: what an
  albedo guide is for).
"""

from __future__ import annotations

import math

import bpy

from cvr.operators import demo_scene


def _base(width, height, samples):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.view_layers[0].cycles.denoising_store_passes = True  # albedo and normal for (e)
    world = bpy.data.worlds.new("World")
    scene.world = world
    return scene


def _camera(scene, location, rotation, lens=35.0):
    data = bpy.data.cameras.new("Camera")
    data.lens = lens
    camera = bpy.data.objects.new("Camera", data)
    camera.location, camera.rotation_euler = location, rotation
    scene.collection.objects.link(camera)
    scene.camera = camera


def _material(name, colour=(0.8, 0.8, 0.8), emission=None, checker=None):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    if emission is not None:
        shader = tree.nodes.new("ShaderNodeEmission")
        shader.inputs["Strength"].default_value = emission
        colour_input = shader.inputs["Color"]
    else:
        shader = tree.nodes.new("ShaderNodeBsdfDiffuse")
        colour_input = shader.inputs["Color"]
    colour_input.default_value = (*colour, 1.0)
    if checker:
        coords = tree.nodes.new("ShaderNodeTexCoord")
        check = tree.nodes.new("ShaderNodeTexChecker")
        check.inputs["Scale"].default_value = checker
        check.inputs["Color2"].default_value = (0.05, 0.05, 0.08, 1.0)
        noise = tree.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = checker * 0.7
        tree.links.new(coords.outputs["UV"], check.inputs["Vector"])
        tree.links.new(coords.outputs["UV"], noise.inputs["Vector"])
        tree.links.new(noise.outputs["Color"], check.inputs["Color1"])
        tree.links.new(check.outputs["Color"], colour_input)
    tree.links.new(shader.outputs[0], out.inputs["Surface"])
    return material


def _add(scene, name, operator, material, **kwargs):
    operator(**kwargs)
    obj = bpy.context.active_object
    obj.name = name
    obj.data.materials.append(material)
    return obj


def smooth_volume(width, height, samples):
    scene = demo_scene.build_demo_scene(width=width, height=height, samples=samples)
    scene.view_layers[0].cycles.denoising_store_passes = True
    return scene


def hard_edged(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.05, 0.05, 0.06)
    scene.cycles.max_bounces = 0  # direct light only
    _add(scene, "Ball", bpy.ops.mesh.primitive_uv_sphere_add, _material("Red", (0.8, 0.15, 0.1)),
         radius=1.0, location=(-1.1, 0.0, 1.0), segments=48, ring_count=24)
    _add(scene, "Box", bpy.ops.mesh.primitive_cube_add, _material("Blue", (0.1, 0.3, 0.8)),
         size=1.4, location=(1.2, 0.6, 0.7), rotation=(0, 0, 0.5))
    _add(scene, "Torus", bpy.ops.mesh.primitive_torus_add, _material("Yellow", (0.9, 0.75, 0.1)),
         location=(0.3, -1.6, 0.35), major_radius=0.7, minor_radius=0.25)
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, _material("Grey", (0.5, 0.5, 0.5)), size=12)
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 4.0
    sun_data.angle = 0.0
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (0.7, 0.3, 0.8)
    scene.collection.objects.link(sun)
    _camera(scene, (0.0, -7.0, 4.0), (math.radians(62), 0.0, 0.0))
    return scene


def path_traced(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.0, 0.0, 0.0)
    scene.cycles.max_bounces = 4
    scene.cycles.diffuse_bounces = 4
    white, red, green = _material("White"), _material("Red", (0.7, 0.1, 0.1)), _material("Green", (0.1, 0.6, 0.15))
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, white, size=4, location=(0, 0, 0))
    _add(scene, "Ceiling", bpy.ops.mesh.primitive_plane_add, white, size=4, location=(0, 0, 4), rotation=(math.pi, 0, 0))
    _add(scene, "Back", bpy.ops.mesh.primitive_plane_add, white, size=4, location=(0, 2, 2),
         rotation=(math.pi / 2, 0, 0))
    _add(scene, "Left", bpy.ops.mesh.primitive_plane_add, red, size=4, location=(-2, 0, 2), rotation=(0, math.pi / 2, 0))
    _add(scene, "Right", bpy.ops.mesh.primitive_plane_add, green, size=4, location=(2, 0, 2),
         rotation=(0, -math.pi / 2, 0))
    _add(scene, "Lamp", bpy.ops.mesh.primitive_plane_add, _material("Lamp", (1.0, 0.9, 0.8), emission=12.0),
         size=1.0, location=(0, 0, 3.98), rotation=(math.pi, 0, 0))
    _add(scene, "Tall", bpy.ops.mesh.primitive_cube_add, white, size=1.0, location=(-0.6, 0.6, 1.0),
         scale=(0.6, 0.6, 2.0), rotation=(0, 0, 0.3))
    _add(scene, "Short", bpy.ops.mesh.primitive_cube_add, white, size=1.0, location=(0.7, -0.4, 0.5),
         rotation=(0, 0, -0.3))
    _camera(scene, (0.0, -6.8, 2.0), (math.radians(90), 0.0, 0.0), lens=32.0)
    return scene


def high_frequency_texture(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.2, 0.22, 0.25)
    _add(scene, "Plane", bpy.ops.mesh.primitive_plane_add, _material("Texture", (1, 1, 1), emission=1.0, checker=40.0),
         size=8)
    _camera(scene, (0.0, -5.0, 2.2), (math.radians(60), 0.0, 0.0))
    return scene


def diffuse_texture(width, height, samples):
    """The texture scene's checker-and-noise plane as a diffuse surface under a sun and the sky, with a ball
    casting a shadow on it: texture in the albedo, light in the shading (two bounces)."""
    scene = _base(width, height, samples)
    scene.world.color = (0.25, 0.27, 0.3)
    scene.cycles.max_bounces = 2
    _add(scene, "Plane", bpy.ops.mesh.primitive_plane_add, _material("Texture", (1, 1, 1), checker=40.0), size=8)
    _add(scene, "Ball", bpy.ops.mesh.primitive_uv_sphere_add, _material("Red", (0.8, 0.15, 0.1)),
         radius=0.6, location=(0.5, 0.0, 0.6), segments=48, ring_count=24)
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 3.0
    sun_data.angle = math.radians(3)
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (0.6, 0.2, 0.7)
    scene.collection.objects.link(sun)
    _camera(scene, (0.0, -5.0, 2.2), (math.radians(60), 0.0, 0.0))
    return scene


def medical_volume(width, height, samples):
    """A CT-like emission-absorption volume: nested tissue shells with soft boundaries and inner structure."""
    scene = demo_scene.build_demo_scene(width=width, height=height, samples=samples)
    scene.view_layers[0].cycles.denoising_store_passes = True
    cloud = scene.objects["Cloud"]
    cloud.scale = (1.4, 1.4, 1.4)
    material, nodes, links, volume, coords = demo_scene.emissive_volume_material(bpy, "Tissue")
    squash = nodes.new("ShaderNodeVectorMath")
    squash.operation = "MULTIPLY"
    squash.inputs[1].default_value = (1.0, 1.25, 1.15)
    radius = nodes.new("ShaderNodeVectorMath")
    radius.operation = "LENGTH"
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 3.0
    noise.inputs["Detail"].default_value = 3.0
    wobble = nodes.new("ShaderNodeMath")
    wobble.operation = "MULTIPLY_ADD"
    wobble.inputs[1].default_value = 0.12
    # tissue classes by radius: ventricles, brain, skull, skin, air; each stop a soft boundary
    tissue = nodes.new("ShaderNodeValToRGB")
    classes = [(0.18, (0.05, 0.05, 0.1)), (0.24, (0.8, 0.45, 0.4)), (0.62, (0.9, 0.55, 0.5)),
               (0.66, (1.0, 0.97, 0.9)), (0.76, (1.0, 0.95, 0.85)), (0.8, (0.7, 0.4, 0.3)), (0.86, (0.0, 0.0, 0.0))]
    elements = tissue.color_ramp.elements
    elements[0].position, elements[0].color = classes[0][0], (*classes[0][1], 1.0)
    elements[1].position, elements[1].color = classes[-1][0], (*classes[-1][1], 1.0)
    for position, colour in classes[1:-1]:
        elements.new(position).color = (*colour, 1.0)
    brightness = nodes.new("ShaderNodeRGBToBW")
    density = nodes.new("ShaderNodeMath")
    density.operation = "MULTIPLY"
    density.inputs[1].default_value = 1.2
    links.new(coords.outputs["Object"], squash.inputs[0])
    links.new(squash.outputs["Vector"], radius.inputs[0])
    links.new(coords.outputs["Object"], noise.inputs["Vector"])
    links.new(noise.outputs["Fac"], wobble.inputs[0])
    links.new(radius.outputs["Value"], wobble.inputs[2])
    links.new(wobble.outputs["Value"], tissue.inputs["Fac"])
    links.new(tissue.outputs["Color"], brightness.inputs["Color"])
    links.new(brightness.outputs["Val"], density.inputs[0])
    links.new(density.outputs["Value"], volume.inputs["Density"])
    links.new(tissue.outputs["Color"], volume.inputs["Emission Color"])
    links.new(density.outputs["Value"], volume.inputs["Emission Strength"])
    cloud.data.materials.clear()
    cloud.data.materials.append(material)
    return scene


SCENES = {
    "smooth volume": smooth_volume,
    "hard-edged": hard_edged,
    "path traced": path_traced,
    "high-frequency texture": high_frequency_texture,
}

#: the recovery benchmark's Cycles renders: the evaluation's scenes and a second, CT-like volume
RECOVERY_SCENES = {
    "cloud volume": smooth_volume,
    "medical volume": medical_volume,
    "hard-edged": hard_edged,
    "path traced": path_traced,
    "high-frequency texture": high_frequency_texture,
}
