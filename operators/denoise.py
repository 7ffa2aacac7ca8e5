"""OpenImageDenoise on any image, through Blender's compositor (its Denoise node).

Cycles denoises only while it renders; a recovered frame needs denoising
afterwards. A temporary scene whose compositor holds the image (and optional
albedo and normal guides) in a Denoise node is rendered once; the scene, its
node tree, the images and the temporary folder are removed afterwards.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from ..solvers.io import image_io


def _image(bpy, name, pixels):
    h, w = pixels.shape[:2]
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., : pixels.shape[-1]] = pixels[..., :4]
    image = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
    return image


def denoise(rgb: np.ndarray, albedo: np.ndarray | None = None, normal: np.ndarray | None = None) -> np.ndarray:
    """``(H, W, 3)`` denoised ``rgb`` (linear), guided by ``albedo`` and ``normal`` when given."""
    import bpy

    h, w = rgb.shape[:2]
    # what the render itself adds to the file: the Render Result and (4.5's compositor) the Viewer Node image
    made_by_render = [name for name in ("Render Result", "Viewer Node") if name not in bpy.data.images]
    folder = Path(tempfile.mkdtemp(prefix="cvr-denoise-"))
    scene = bpy.data.scenes.new("cvr denoise")
    group = None
    images = []
    try:
        scene.render.resolution_x, scene.render.resolution_y = w, h
        scene.render.resolution_percentage = 100
        scene.render.use_compositing = True
        if hasattr(scene, "compositing_node_group"):  # Blender 5.0 and later: a compositor node group
            tree = group = bpy.data.node_groups.new("cvr denoise", "CompositorNodeTree")
            scene.compositing_node_group = tree
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
            output = tree.nodes.new("NodeGroupOutput")
        else:  # Blender 4.5: the scene's own node tree and a Composite node
            scene.use_nodes = True
            tree = scene.node_tree
            tree.nodes.clear()
            output = tree.nodes.new("CompositorNodeComposite")
        node = tree.nodes.new("CompositorNodeDenoise")
        for socket, pixels in (("Image", rgb), ("Albedo", albedo), ("Normal", normal)):
            if pixels is None:
                continue
            images.append(_image(bpy, f"cvr denoise {socket}", np.asarray(pixels, dtype=np.float32)))
            source = tree.nodes.new("CompositorNodeImage")
            source.image = images[-1]
            tree.links.new(source.outputs["Image"], node.inputs[socket])
        tree.links.new(node.outputs[0], output.inputs[0])
        settings = scene.render.image_settings
        settings.file_format = "OPEN_EXR"
        settings.color_depth = "32"
        path = folder / "denoised.exr"
        scene.render.filepath = str(path)
        scene.render.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=scene.name)
        pixels, _, _ = image_io.read_image(path)
        return pixels[..., :3].copy()
    finally:
        bpy.data.scenes.remove(scene)
        if group is not None:
            bpy.data.node_groups.remove(group)
        for image in images:
            bpy.data.images.remove(image)
        for name in made_by_render:
            if name in bpy.data.images:
                bpy.data.images.remove(bpy.data.images[name])
        shutil.rmtree(folder, ignore_errors=True)
