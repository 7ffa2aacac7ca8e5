"""Cycles' Vector pass as the motion of ``solvers.temporal``: its convention (which way, which axis, in which
pixels) checked on this Blender line against where the camera projects a moving object, for the full frame and
for a lattice from the grid back-end (a low-resolution render, whose vectors count its own pixels)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import emission_plane_scene  # noqa: E402
from cvr import operators  # noqa: E402
from cvr.solvers.temporal.motion import vector_flows  # noqa: E402

WIDTH, HEIGHT = 48, 36


def moving_tile_scene():
    """A camera looking straight down at a small floor (static) and a tile above it that moves right and down the
    picture each frame; past the floor's edge the rays meet only the world."""
    from bpy_extras.object_utils import world_to_camera_view

    scene = emission_plane_scene(WIDTH, HEIGHT, samples=1)
    floor = scene.objects["Plane"]
    floor.scale = (0.2, 0.2, 1.0)
    scene.camera.location, scene.camera.rotation_euler = (0.0, 0.0, 5.0), (0.0, 0.0, 0.0)
    mesh = bpy.data.meshes.new("Tile")
    mesh.from_pydata([(-0.3, -0.3, 0), (0.3, -0.3, 0), (0.3, 0.3, 0), (-0.3, 0.3, 0)], [], [(0, 1, 2, 3)])
    tile = bpy.data.objects.new("Tile", mesh)
    scene.collection.objects.link(tile)
    for frame, x, y in ((1, -0.1, 0.1), (2, 0.0, 0.02), (3, 0.12, -0.06)):
        tile.location = (x, y, 1.0)
        tile.keyframe_insert("location", frame=frame)
    for layer in scene.view_layers:
        layer.use_pass_vector, layer.use_pass_z = True, True
    scene.render.use_motion_blur = False

    def where(frame):  # (row from the top, column) of the tile's centre, in pixel units
        scene.frame_set(frame)
        point = world_to_camera_view(scene, scene.camera, tile.matrix_world.translation)
        return np.array([(1.0 - point.y) * HEIGHT, point.x * WIDTH])

    centres = {frame: where(frame) for frame in (1, 2, 3)}
    scene.frame_set(2)
    return scene, centres


@pytest.fixture(scope="module")
def tile():
    return moving_tile_scene()


@pytest.mark.parametrize("backend", ["mask", "grid"])
def test_the_vector_pass_gives_where_each_pixel_was_and_will_be(tile, backend):
    scene, centres = tile
    if backend == "grid":
        sparse = operators.render_sparse(scene, 0.25, distribution="grid", backend="grid")
    else:
        sparse = operators.render_sparse(scene, 1.0, backend="mask")
    names = list(sparse.channels)
    vector = sparse.pixels[..., [names.index(f"ViewLayer.Vector.{c}") for c in "XYZW"]]
    depth = sparse.pixels[..., names.index("ViewLayer.Depth.Z")]
    previous, following = vector_flows(vector, sparse.mask, depth)

    from scipy import ndimage

    known = depth[sparse.mask]
    tile_depth, floor_depth = known.min(), np.median(known[known < 1e9])
    nearest = ndimage.distance_transform_edt(~sparse.mask, return_distances=False, return_indices=True)
    filled = depth[nearest[0], nearest[1]]
    on_tile = ndimage.binary_erosion(np.abs(filled - tile_depth) < 0.01, iterations=2)
    on_floor = ndimage.binary_erosion(np.abs(filled - floor_depth) < 0.01, iterations=2)
    assert on_tile.sum() > 20 and on_floor.sum() > 20 and tile_depth < floor_depth - 0.5
    for flow, other in ((previous, 1), (following, 3)):
        expected = centres[other] - centres[2]
        assert np.abs(expected).max() > 1.0, "the tile must move on screen"
        moved = flow[:, on_tile]
        assert np.allclose(moved, expected[:, None], atol=0.15), (backend, other, moved.mean(axis=1), expected)
        assert np.abs(flow[:, on_floor]).max() < 0.05, "the floor holds still"
    world = ndimage.binary_erosion(filled >= 1e9, iterations=2)
    assert world.sum() > 20 and np.isnan(previous[:, world]).all() and np.isnan(following[:, world]).all()
