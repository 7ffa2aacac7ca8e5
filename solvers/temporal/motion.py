"""Motion between two frames: from the renderer's motion vectors where it wrote them, else from the images.

For each pixel ``p`` of frame ``t`` the flow ``f(p)`` is where it lies in frame ``s``:
``I_t(p) ~= I_s(p + f(p))``.

- :func:`vector_flows`: Cycles' Vector pass, exact for surfaces (each pixel's own surface point, its
  object's and the camera's motion), nothing for volumes and the world.
- :func:`estimate_flow`: the iterative Lucas-Kanade estimate (coarse to fine, as
  ``skimage.registration.optical_flow_ilk`` computes it) of the frames' display luminance, computed at half
  resolution and interpolated back: the per-frame recoveries it is computed on are smooth at the
  pixel scale, so half resolution loses no accuracy and costs a quarter (Hanika et al., JCGT 2021,
  align frames without motion vectors the same way, by block matching).
"""

from __future__ import annotations

import numpy as np

from ..metrics import display_values

#: the Lucas-Kanade window's radius, in half-resolution pixels
FLOW_RADIUS = 5
#: a depth at or beyond this is no surface (Cycles writes 1e10 where a ray meets only volumes and the world)
NO_SURFACE = 1e9


def luminance(image: np.ndarray, *, channel_axis: int | None = -1) -> np.ndarray:
    """The display luminance (mean of the first three channels, gamma-encoded) flow is computed on."""
    image = np.asarray(image, dtype=np.float32)
    if channel_axis is None:
        return display_values(image).astype(np.float32)
    image = np.moveaxis(image, channel_axis, -1)[..., :3]
    return display_values(image).mean(axis=-1).astype(np.float32)


def _half(image: np.ndarray) -> np.ndarray:
    h, w = image.shape
    h2, w2 = max(h // 2, 1), max(w // 2, 1)
    if h < 2 or w < 2:
        return image
    return image[: 2 * h2, : 2 * w2].reshape(h2, 2, w2, 2).mean(axis=(1, 3))


def _lucas_kanade(reference: np.ndarray, moving: np.ndarray, flow: np.ndarray, radius: int, warps: int = 10):
    """One pyramid level of iterative Lucas-Kanade from ``flow`` on: ``warps`` times, ``moving`` is warped along the
    flow and the flow solved again from the 2 x 2 normal equations summed over a ``(2 radius + 1)^2`` window
    (``skimage.registration.optical_flow_ilk``'s ``_ilk``, the systems solved in closed form, not one by one)."""
    from scipy import ndimage

    size = 2 * radius + 1

    def window(values):
        return ndimage.uniform_filter(values, size=size, mode="mirror")

    rows, cols = np.meshgrid(*(np.arange(n, dtype=np.float32) for n in reference.shape), indexing="ij", sparse=True)
    for _ in range(warps):
        warped = ndimage.map_coordinates(moving, [rows + flow[0], cols + flow[1]], order=1, mode="nearest")
        dr, dc = np.gradient(warped)
        error = dr * flow[0] + dc * flow[1] + reference - warped
        a, b, c = window(dr * dr), window(dr * dc), window(dc * dc)
        e, f = window(dr * error), window(dc * error)
        determinant = a * c - b * b
        solvable = np.abs(determinant) >= 1e-14  # a flat window tells nothing: no motion there
        safe = np.where(solvable, determinant, 1.0)
        flow = np.stack([np.where(solvable, (c * e - b * f) / safe, 0.0),
                         np.where(solvable, (a * f - b * e) / safe, 0.0)]).astype(np.float32)
    return flow


def _lucas_kanade_pyramid(reference: np.ndarray, moving: np.ndarray, radius: int) -> np.ndarray:
    """Coarse to fine, as ``skimage.registration.optical_flow_ilk``: halved (Gaussian pyramid) while the smaller side
    exceeds 32 pixels, at most 10 levels; each level starts from the coarser one's flow, scaled up."""
    from scipy import ndimage
    from skimage.transform import pyramid_reduce

    levels = [(reference, moving)]
    while len(levels) < 10 and min(levels[-1][0].shape) > 2 * 16:
        levels.append(tuple(pyramid_reduce(image, 2, channel_axis=None).astype(np.float32) for image in levels[-1]))
    levels.reverse()
    flow = np.zeros((2, *levels[0][0].shape), dtype=np.float32)
    for number, (level_reference, level_moving) in enumerate(levels):
        if number:
            scale = [n / o for n, o in zip(level_reference.shape, flow.shape[1:])]
            flow = (ndimage.zoom(flow, [1] + scale, order=0, mode="nearest", prefilter=False)
                    * np.array(scale, dtype=np.float32)[:, None, None])
        flow = _lucas_kanade(level_reference, level_moving, flow, radius)
    return flow


def estimate_flow(frame: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``(2, H, W)`` flow (rows, columns) from ``frame`` to ``other``, both ``(H, W)`` luminance images."""
    from scipy import ndimage

    frame, other = np.asarray(frame, dtype=np.float32), np.asarray(other, dtype=np.float32)
    if frame.shape != other.shape or frame.ndim != 2:
        raise ValueError(f"flow needs two (H, W) images of one shape, got {frame.shape} and {other.shape}")
    h, w = frame.shape
    if min(h, w) < 8:
        return _lucas_kanade_pyramid(frame, other, FLOW_RADIUS)
    half = _lucas_kanade_pyramid(_half(frame), _half(other), FLOW_RADIUS) * 2.0
    # half-resolution pixel i covers full pixels 2i, 2i + 1: its centre is at 2i + 1/2
    rows = (np.arange(h, dtype=np.float32) - 0.5) / 2.0
    cols = (np.arange(w, dtype=np.float32) - 0.5) / 2.0
    grid = np.meshgrid(rows, cols, indexing="ij")
    return np.stack([ndimage.map_coordinates(part, grid, order=1, mode="nearest") for part in half])


def warp(image: np.ndarray, flow: np.ndarray, *, channel_axis: int | None = -1) -> np.ndarray:
    """``image`` (frame ``s``) resampled at ``p + flow(p)``: frame ``s`` seen from frame ``t`` (bilinear; outside
    the frame the nearest edge pixel, which the caller's rejection must judge)."""
    from scipy import ndimage

    image = np.asarray(image, dtype=np.float32)
    h, w = flow.shape[1:]
    rows, cols = np.mgrid[:h, :w].astype(np.float32)
    coords = [rows + flow[0], cols + flow[1]]
    if channel_axis is None:
        return ndimage.map_coordinates(image, coords, order=1, mode="nearest")
    image = np.moveaxis(image, channel_axis, -1)
    out = np.stack([ndimage.map_coordinates(image[..., c], coords, order=1, mode="nearest")
                    for c in range(image.shape[-1])], axis=-1)
    return np.moveaxis(out, -1, channel_axis)


def inside(flow: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: where ``p + flow(p)`` lies inside the frame (elsewhere the other frame never saw it)."""
    h, w = flow.shape[1:]
    rows, cols = np.mgrid[:h, :w].astype(np.float32)
    r, c = rows + flow[0], cols + flow[1]
    return (r > -0.5) & (r < h - 0.5) & (c > -0.5) & (c < w - 0.5)


def compose_flows(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The flow ``t -> u`` from ``first`` (``t -> s``) and ``second`` (``s -> u``):
    ``f(p) = first(p) + second(p + first(p))``."""
    return first + warp(second, first, channel_axis=0)


def vector_flows(vector: np.ndarray, rendered: np.ndarray | None = None, depth: np.ndarray | None = None):
    """``(to the previous frame, to the next frame)``, two ``(2, H, W)`` flows, from a Cycles Vector pass.

    Parameters
    ----------
    vector : (H, W, 4) array
        The pass as Cycles writes it, rows from the top: ``X, Y`` the motion to the previous frame, ``Z, W``
        from the next, in pixels, ``y`` up: a pixel at ``(row, col)`` was at ``(row - Y, col + X)`` one frame
        earlier and is at ``(row + W, col - Z)`` one frame later (checked on every Blender line by the tests).
    rendered : (H, W) bool array, optional
        The pixels that hold the pass as rendered; every other pixel takes its nearest rendered pixel's motion
        (an interpolation between a moving edge and what lies behind it would move neither).
    depth : (H, W) array, optional
        The Depth pass: where it is :data:`NO_SURFACE` or more, the ray met no surface, Cycles' 0 there is not a
        motion, and the flows are NaN (unknown: the caller estimates them).
    """
    from scipy import ndimage

    vector = np.asarray(vector, dtype=np.float32)
    if vector.ndim != 3 or vector.shape[-1] != 4:
        raise ValueError(f"a Vector pass is (H, W, 4), got {vector.shape}")
    unknown = ~np.isfinite(vector).all(axis=-1)
    if depth is not None:
        unknown |= ~(np.asarray(depth) < NO_SURFACE)
    if rendered is not None and not np.all(rendered):
        rendered = np.asarray(rendered, dtype=bool)
        if not rendered.any():
            raise ValueError("no pixel holds the Vector pass as rendered")
        nearest = ndimage.distance_transform_edt(~rendered, return_distances=False, return_indices=True)
        vector, unknown = vector[nearest[0], nearest[1]], unknown[nearest[0], nearest[1]]
    x, y, z, w = np.moveaxis(vector, -1, 0)
    previous, following = np.stack([-y, x]), np.stack([w, -z])
    previous[:, unknown] = np.nan
    following[:, unknown] = np.nan
    return previous, following
