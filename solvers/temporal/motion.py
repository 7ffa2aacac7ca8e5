"""Motion between two frames, from the images themselves.

For each pixel ``p`` of frame ``t`` the flow ``f(p)`` is where it lies in frame ``s``:
``I_t(p) ~= I_s(p + f(p))``. It is the iterative Lucas-Kanade estimate (coarse to fine,
``skimage.registration.optical_flow_ilk``) of the frames' display luminance, computed at half
resolution and interpolated back: the per-frame recoveries it is computed on are smooth at the
pixel scale, so half resolution loses no accuracy and costs a quarter (Hanika et al., JCGT 2021,
align frames without motion vectors the same way, by block matching).
"""

from __future__ import annotations

import numpy as np

from ..metrics import display_values

#: the Lucas-Kanade window's radius, in half-resolution pixels
FLOW_RADIUS = 5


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


def estimate_flow(frame: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``(2, H, W)`` flow (rows, columns) from ``frame`` to ``other``, both ``(H, W)`` luminance images."""
    from scipy import ndimage
    from skimage.registration import optical_flow_ilk

    frame, other = np.asarray(frame, dtype=np.float32), np.asarray(other, dtype=np.float32)
    if frame.shape != other.shape or frame.ndim != 2:
        raise ValueError(f"flow needs two (H, W) images of one shape, got {frame.shape} and {other.shape}")
    h, w = frame.shape
    if min(h, w) < 8:
        return optical_flow_ilk(frame, other, radius=FLOW_RADIUS).astype(np.float32)
    half = optical_flow_ilk(_half(frame), _half(other), radius=FLOW_RADIUS).astype(np.float32) * 2.0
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
