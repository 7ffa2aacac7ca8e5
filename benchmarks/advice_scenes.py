"""The advice benchmark's scenes: surfaces of different kinds, lit in different ways.

With the evaluation's own (``paper_scenes``): the path-traced room (diffuse, lit
by an emitting mesh), the diffuse texture (sun) and the smooth volume, these
make the scene set of ``benchmarks/advice.py``:

- glossy: a glossy and a diffuse ball on a floor, lit by an area lamp (a Light
  object: no material emits);
- metallic: metal balls and a torus on a checkered floor they reflect, an area
  lamp and a grey sky;
- glass: a glass ball and a glass block on a checkered floor under a sun;
- emissive: neon bars whose materials emit and light a dark floor and a ball
  (no Light objects);
- volume in a room: the path-traced room with a scattering fog block in it;
- fine geometry: a lattice of thin rods before a wall, sun-lit (edges finer
  than the lattice's spacing).
"""

from __future__ import annotations

import math

import bpy

from paper_scenes import _add, _base, _camera, _material, diffuse_texture, path_traced, smooth_volume


def _principled(name, colour, *, roughness=0.5, metallic=0.0, transmission=0.0, emission=0.0, checker=None):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    shader = tree.nodes.new("ShaderNodeBsdfPrincipled")
    shader.inputs["Base Color"].default_value = (*colour, 1.0)
    shader.inputs["Roughness"].default_value = roughness
    shader.inputs["Metallic"].default_value = metallic
    shader.inputs["Transmission Weight"].default_value = transmission
    if emission:
        shader.inputs["Emission Color"].default_value = (*colour, 1.0)
        shader.inputs["Emission Strength"].default_value = emission
    if checker:
        coords = tree.nodes.new("ShaderNodeTexCoord")
        check = tree.nodes.new("ShaderNodeTexChecker")
        check.inputs["Scale"].default_value = checker
        check.inputs["Color1"].default_value = (*colour, 1.0)
        check.inputs["Color2"].default_value = (0.06, 0.06, 0.08, 1.0)
        tree.links.new(coords.outputs["UV"], check.inputs["Vector"])
        tree.links.new(check.outputs["Color"], shader.inputs["Base Color"])
    tree.links.new(shader.outputs[0], out.inputs["Surface"])
    return material


def _light(scene, kind, energy, location=(0, 0, 0), rotation=(0, 0, 0), size=None):
    data = bpy.data.lights.new(kind.title(), kind)
    data.energy = energy
    if size is not None:
        data.size = size
    light = bpy.data.objects.new(kind.title(), data)
    light.location, light.rotation_euler = location, rotation
    scene.collection.objects.link(light)
    return light


def _smooth(obj):
    for polygon in obj.data.polygons:
        polygon.use_smooth = True
    return obj


def _ball(scene, name, material, location, radius=0.7):
    return _smooth(_add(scene, name, bpy.ops.mesh.primitive_uv_sphere_add, material, radius=radius,
                        location=location, segments=64, ring_count=32))


def _floor_and_wall(scene, floor, wall, wall_y):
    """A diffuse floor and, ``wall_y`` behind the origin, a diffuse wall facing the camera."""
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, _material("Floor", floor), size=14)
    _add(scene, "Wall", bpy.ops.mesh.primitive_plane_add, _material("Wall", wall), size=14, location=(0, wall_y, 0),
         rotation=(math.pi / 2, 0, 0))


def glossy(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.03, 0.03, 0.035)
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, _principled("Floor", (0.5, 0.5, 0.5)), size=14)
    _ball(scene, "Glossy", _principled("Glossy", (0.7, 0.1, 0.1), roughness=0.08), (-0.9, 0.0, 0.7))
    _ball(scene, "Diffuse", _principled("Diffuse", (0.2, 0.4, 0.8), roughness=0.9), (0.9, 0.4, 0.7))
    _ball(scene, "Shiny", _principled("Shiny", (0.85, 0.85, 0.8), roughness=0.02), (0.2, -1.2, 0.4), radius=0.4)
    _light(scene, "AREA", 150.0, (1.5, -2.0, 4.0), (math.radians(30), math.radians(20), 0.0), size=1.5)
    _camera(scene, (0.0, -6.5, 3.0), (math.radians(68), 0.0, 0.0))
    return scene


def metallic(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.3, 0.3, 0.33)
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, _principled("Floor", (0.8, 0.8, 0.8), checker=12.0),
         size=14)
    _ball(scene, "Gold", _principled("Gold", (1.0, 0.75, 0.3), roughness=0.15, metallic=1.0), (-1.0, 0.2, 0.7))
    _ball(scene, "Copper", _principled("Copper", (0.95, 0.55, 0.4), roughness=0.35, metallic=1.0), (1.0, 0.5, 0.7))
    _smooth(_add(scene, "Torus", bpy.ops.mesh.primitive_torus_add,
                 _principled("Steel", (0.8, 0.8, 0.82), roughness=0.05, metallic=1.0),
                 location=(0.1, -1.3, 0.3), major_radius=0.6, minor_radius=0.22))
    _light(scene, "AREA", 400.0, (-2.0, -2.0, 4.0), (math.radians(35), math.radians(-25), 0.0), size=2.0)
    _camera(scene, (0.0, -6.5, 3.0), (math.radians(68), 0.0, 0.0))
    return scene


def glass(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.35, 0.38, 0.42)
    scene.cycles.max_bounces = 8
    scene.cycles.transmission_bounces = 8
    scene.cycles.caustics_reflective = False
    scene.cycles.caustics_refractive = False
    _add(scene, "Floor", bpy.ops.mesh.primitive_plane_add, _principled("Floor", (0.85, 0.8, 0.7), checker=16.0),
         size=14)
    _ball(scene, "Glass", _principled("Glass", (1.0, 1.0, 1.0), roughness=0.0, transmission=1.0), (-0.7, 0.0, 0.8),
          radius=0.8)
    _add(scene, "Block", bpy.ops.mesh.primitive_cube_add,
         _principled("Tinted", (0.6, 0.9, 0.7), roughness=0.05, transmission=1.0),
         size=1.0, location=(1.1, 0.3, 0.5), rotation=(0, 0, 0.6))
    _light(scene, "SUN", 3.0, rotation=(0.6, 0.2, 0.7))
    _camera(scene, (0.0, -6.0, 2.6), (math.radians(70), 0.0, 0.0))
    return scene


def emissive(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.0, 0.0, 0.0)
    scene.cycles.max_bounces = 3
    _floor_and_wall(scene, (0.5, 0.5, 0.5), (0.6, 0.6, 0.6), 3.0)
    _ball(scene, "Ball", _material("Ball", (0.8, 0.8, 0.8)), (0.0, 0.3, 0.7))
    for i, (colour, x) in enumerate((((1.0, 0.2, 0.5), -2.0), ((0.2, 0.6, 1.0), 0.0), ((1.0, 0.7, 0.2), 2.0))):
        _add(scene, f"Neon{i}", bpy.ops.mesh.primitive_cube_add, _material(f"Neon{i}", colour, emission=30.0),
             size=1.0, location=(x, 2.6, 1.8 - 0.4 * (i % 2)), scale=(0.7, 0.05, 0.05), rotation=(0, 0.3 * (i - 1), 0))
    _camera(scene, (0.0, -5.5, 2.2), (math.radians(78), 0.0, 0.0))
    return scene


def volume_in_room(width, height, samples):
    scene = path_traced(width, height, samples)
    fog = bpy.data.materials.new("Fog")
    if bpy.app.version < (5, 0, 0):
        fog.use_nodes = True
    tree = fog.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    volume = tree.nodes.new("ShaderNodeVolumePrincipled")
    volume.inputs["Density"].default_value = 2.5
    volume.inputs["Color"].default_value = (0.9, 0.9, 0.95, 1.0)
    tree.links.new(volume.outputs["Volume"], out.inputs["Volume"])
    _add(scene, "Fog", bpy.ops.mesh.primitive_cube_add, fog, size=1.0, location=(0.2, 0.2, 1.4), scale=(1.2, 0.9, 1.0))
    scene.cycles.volume_bounces = 1
    return scene


def _rods(name, columns, rows, spacing, thickness, height):
    vertices, faces = [], []
    for i in range(columns):
        for j in range(rows):
            x, y = (i - (columns - 1) / 2) * spacing, (j - (rows - 1) / 2) * spacing * 1.3
            base = len(vertices)
            for dz in (0.0, height):
                for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                    vertices.append((x + dx * thickness, y + dy * thickness, dz))
            faces += [(base, base + 1, base + 2, base + 3), (base + 4, base + 7, base + 6, base + 5)]
            faces += [(base + k, base + (k + 1) % 4, base + 4 + (k + 1) % 4, base + 4 + k) for k in range(4)]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], faces)
    return mesh


def fine_geometry(width, height, samples):
    scene = _base(width, height, samples)
    scene.world.color = (0.25, 0.27, 0.3)
    scene.cycles.max_bounces = 2
    _floor_and_wall(scene, (0.5, 0.45, 0.4), (0.7, 0.7, 0.75), 2.5)
    rods = bpy.data.objects.new("Rods", _rods("Rods", 24, 4, 0.22, 0.012, 2.2))
    rods.data.materials.append(_material("Rods", (0.8, 0.3, 0.1)))
    scene.collection.objects.link(rods)
    _light(scene, "SUN", 3.0, rotation=(0.5, -0.3, 0.9))
    _camera(scene, (0.0, -6.0, 1.6), (math.radians(85), 0.0, 0.0))
    return scene


#: name: (builder, reference samples)
SCENES = {
    "glossy": (glossy, 1024),
    "metallic": (metallic, 1024),
    "glass": (glass, 1024),
    "diffuse texture": (diffuse_texture, 512),
    "emissive": (emissive, 1024),
    "path traced": (path_traced, 1024),
    "volume in a room": (volume_in_room, 1024),
    "fine geometry": (fine_geometry, 512),
    "smooth volume": (smooth_volume, 256),
}
