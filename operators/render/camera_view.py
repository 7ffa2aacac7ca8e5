"""What the scene camera sees: its view plane in Cycles' camera space.

Blender's ``Camera.view_frame(scene=...)`` already folds in the sensor size and
fit, the lens, the shift, the orthographic scale and the render and pixel
aspect ratios; Cycles' camera space is Blender's camera space with z flipped
(looking down +z). A perspective camera's plane is taken at z = 1, an
orthographic one's at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import UnsupportedCamera



@dataclass(frozen=True)
class ViewPlane:
    orthographic: bool
    left: float
    right: float
    bottom: float
    top: float
    clip_start: float
    depth_of_field: bool
    #: Cycles' custom-camera aperture radius times this is the camera's own
    aperture_scale: float

    def shader_parameters(self) -> dict:
        return {
            "orthographic": int(self.orthographic),
            "frame_left": self.left,
            "frame_right": self.right,
            "frame_bottom": self.bottom,
            "frame_top": self.top,
            "clip_start": self.clip_start,
            "depth_of_field": int(self.depth_of_field),
            "aperture_scale": self.aperture_scale,
        }


def scene_camera(scene):
    camera = scene.camera
    if camera is None:
        raise UnsupportedCamera(f"scene {scene.name!r} has no camera: add one and set it as the scene camera "
                                "(Scene properties > Camera)")
    if camera.type != "CAMERA":
        raise UnsupportedCamera(f"the scene camera {camera.name!r} (frame {scene.frame_current}) is an object of "
                                f"type {camera.type}, not a camera: check Scene properties > Camera and the "
                                "timeline markers bound to cameras")
    return camera


def view_plane(scene) -> ViewPlane:
    """The view plane of ``scene``'s camera at the current frame and render size."""
    camera = scene_camera(scene)
    data = camera.data
    if data.type not in ("PERSP", "ORTHO"):
        kind = {"PANO": "panoramic", "CUSTOM": "custom (OSL)"}.get(data.type, data.type)
        raise UnsupportedCamera(f"camera {camera.name!r} is {kind}: the sparse camera reproduces perspective "
                                "and orthographic cameras only; use the 'mask' back-end for this one")
    corners = data.view_frame(scene=scene)
    xs = [c.x for c in corners]
    ys = [c.y for c in corners]
    orthographic = data.type == "ORTHO"
    depth = 1.0 if orthographic else -corners[0].z
    return ViewPlane(
        orthographic=orthographic,
        left=min(xs) / depth,
        right=max(xs) / depth,
        bottom=min(ys) / depth,
        top=max(ys) / depth,
        clip_start=data.clip_start,
        depth_of_field=bool(data.dof.use_dof),
        # Cycles' aperture radius: focal length / (2 f-number) for perspective
        # cameras, 1 / (2 f-number) for orthographic and custom ones
        aperture_scale=1.0 if orthographic else data.lens * 1e-3,
    )
