"""The built-in demo scene: a procedural emissive cloud, ray-marched by Cycles.

A cube filled with a Principled Volume whose density and emission come from a
noise texture: smooth, like the volume renderings the paper targets, and
heavy enough per pixel (biased ray marching, short steps) that tracing
dominates the render time.
"""

from __future__ import annotations


def emissive_volume_material(bpy, name: str):
    """A new material whose Principled Volume absorbs and emits, no scattering: ``(material, nodes, links,
    volume, coordinates)``; the volume is linked to the output, its inputs are the caller's."""
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # always on, and deprecated, from 5.0
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links
    output = nodes.new("ShaderNodeOutputMaterial")
    volume = nodes.new("ShaderNodeVolumePrincipled")
    volume.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    links.new(volume.outputs["Volume"], output.inputs["Volume"])
    return material, nodes, links, volume, nodes.new("ShaderNodeTexCoord")


def _volume_material(bpy):
    material, nodes, links, volume, coords = emissive_volume_material(bpy, "Cloud")
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 2.2
    noise.inputs["Detail"].default_value = 6.0
    noise.inputs["Roughness"].default_value = 0.55
    # fade the density towards the cube's faces so the cloud has no box edges
    distance = nodes.new("ShaderNodeVectorMath")
    distance.operation = "LENGTH"
    falloff = nodes.new("ShaderNodeMapRange")
    falloff.inputs["From Min"].default_value = 0.4
    falloff.inputs["From Max"].default_value = 1.0
    falloff.inputs["To Min"].default_value = 1.0
    falloff.inputs["To Max"].default_value = 0.0
    shape = nodes.new("ShaderNodeMath")
    shape.operation = "MULTIPLY"
    density = nodes.new("ShaderNodeMapRange")
    density.inputs["From Min"].default_value = 0.38
    density.inputs["From Max"].default_value = 0.7
    density.inputs["To Min"].default_value = 0.0
    density.inputs["To Max"].default_value = 8.0
    ramp = nodes.new("ShaderNodeValToRGB")
    stops = ramp.color_ramp.elements
    stops[0].position, stops[0].color = 0.35, (0.02, 0.08, 0.6, 1.0)
    stops[1].position, stops[1].color = 0.7, (1.0, 0.8, 0.35, 1.0)
    middle = stops.new(0.52)
    middle.color = (0.9, 0.2, 0.35, 1.0)
    links.new(coords.outputs["Object"], noise.inputs["Vector"])
    links.new(coords.outputs["Object"], distance.inputs[0])
    links.new(distance.outputs["Value"], falloff.inputs["Value"])
    links.new(noise.outputs["Fac"], shape.inputs[0])
    links.new(falloff.outputs["Result"], shape.inputs[1])
    links.new(shape.outputs["Value"], density.inputs["Value"])
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    links.new(density.outputs["Result"], volume.inputs["Density"])
    links.new(ramp.outputs["Color"], volume.inputs["Emission Color"])
    links.new(density.outputs["Result"], volume.inputs["Emission Strength"])
    return material


def build_demo_scene(*, width: int = 480, height: int = 270, samples: int = 16):
    """Replace the open file with the demo scene (factory settings first); return the scene."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = "Compressive demo"
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.volume_biased = True
    scene.cycles.volume_step_rate = 0.5
    scene.cycles.volume_max_steps = 2048
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100

    world = bpy.data.worlds.new("Night")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.004, 0.006, 0.015, 1.0)

    mesh = bpy.data.meshes.new("Cloud")
    s = 1.0
    corners = [(x, y, z) for x in (-s, s) for y in (-s, s) for z in (-s, s)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh.from_pydata(corners, [], faces)
    mesh.materials.append(_volume_material(bpy))
    cloud = bpy.data.objects.new("Cloud", mesh)
    cloud.scale = (2.2, 1.3, 1.3)
    scene.collection.objects.link(cloud)

    data = bpy.data.cameras.new("Camera")
    data.lens = 40.0
    camera = bpy.data.objects.new("Camera", data)
    camera.location = (0.0, -5.4, 0.5)
    camera.rotation_euler = (1.48, 0.0, 0.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    return scene
