"""Deterministic, noise-free test images made by volume rendering analytic fields.

They stand in for converged renders where a test or benchmark needs a
reference without Monte-Carlo noise:

- :func:`volume_image` -- emission-absorption ray marching of a cloud of
  Gaussian blobs through a colour transfer function (a smooth DVR image).
- :func:`isosurface_image` -- a shaded isosurface of the same field over a
  flat background: smooth shading, hard silhouettes, flat regions.
"""

from __future__ import annotations

import numpy as np


def _blobs(seed: int):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-0.55, 0.55, size=(14, 3))
    widths = rng.uniform(0.10, 0.28, size=14)
    weights = rng.uniform(0.5, 1.0, size=14)
    return centres, widths, weights


def _blob_slice(xs: np.ndarray, ys: np.ndarray, z: float, seed: int) -> np.ndarray:
    """The field on the plane ``z`` over the grid ``ys x xs``.

    Each Gaussian blob is separable, so a slice is a product of two small matrices.
    """
    centres, widths, weights = _blobs(seed)
    inv = 1.0 / (2 * widths ** 2)
    gx = np.exp(-((xs[None, :] - centres[:, 0:1]) ** 2) * inv[:, None])
    gy = np.exp(-((ys[None, :] - centres[:, 1:2]) ** 2) * inv[:, None])
    gz = weights * np.exp(-((z - centres[:, 2]) ** 2) * inv)
    blobs = (gy.T * gz) @ gx
    return blobs * (1.0 + _turbulence(xs, ys, z, seed))


def _turbulence(xs: np.ndarray, ys: np.ndarray, z: float, seed: int) -> np.ndarray:
    """A sum of plane waves with a 1/f spectrum (separable as complex exponentials)."""
    rng = np.random.default_rng(seed + 1000)
    count = 24
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    frequency = 2 * np.pi * rng.uniform(2.0, 14.0, size=count)
    amplitude = 0.9 / (frequency / (2 * np.pi)) ** 0.9 / np.sqrt(count)
    k = directions * frequency[:, None]
    phase = rng.uniform(0, 2 * np.pi, size=count)
    ex = np.exp(1j * np.outer(k[:, 0], xs))
    ey = np.exp(1j * np.outer(k[:, 1], ys))
    ez = amplitude * np.exp(1j * (k[:, 2] * z + phase))
    return ((ey.T * ez) @ ex).imag


def _blob_field(points: np.ndarray, seed: int) -> np.ndarray:
    centres, widths, weights = _blobs(seed)
    field = np.zeros(points.shape[:-1])
    for c, s, a in zip(centres, widths, weights):
        d2 = ((points - c) ** 2).sum(axis=-1)
        field += a * np.exp(-d2 / (2 * s * s))
    return field


def _transfer(density: np.ndarray):
    """Colour and extinction of a density value (a three-stop colour ramp)."""
    t = np.clip((density - 0.2) / 1.2, 0.0, 1.0)[..., None]
    low = np.array([1.0, 0.35, 0.08])
    mid = np.array([1.0, 0.9, 0.6])
    high = np.array([0.2, 0.5, 1.0])
    colour = np.where(t < 0.5, (1 - 2 * t) * low + 2 * t * mid, (2 - 2 * t) * mid + (2 * t - 1) * high)
    extinction = 2.2 * np.clip(density - 0.25, 0.0, None) ** 1.5
    return colour, extinction


def volume_image(shape=(256, 256), *, seed: int = 1, steps: int = 96) -> np.ndarray:
    """Emission-absorption rendering of a smooth density, ``(H, W, 3)`` float32 in [0, 1]."""
    h, w = shape
    aspect = w / h
    ys = np.linspace(0.75, -0.75, h)
    xs = np.linspace(-0.75 * aspect, 0.75 * aspect, w)
    zs = np.linspace(-1.0, 1.0, steps)
    dz = zs[1] - zs[0]
    radiance = np.zeros((h, w, 3))
    transmittance = np.ones((h, w, 1))
    for z in zs:
        colour, extinction = _transfer(_blob_slice(xs, ys, z, seed))
        alpha = 1.0 - np.exp(-extinction * dz)[..., None]
        radiance += transmittance * alpha * colour
        transmittance *= 1.0 - alpha
    background = np.array([0.05, 0.05, 0.08])
    return np.clip(radiance + transmittance * background, 0, 1).astype(np.float32)


def isosurface_image(shape=(256, 256), *, seed: int = 1, level: float = 0.6) -> np.ndarray:
    """Lambert-shaded isosurface over a flat background, ``(H, W, 3)`` float32 in [0, 1]."""
    h, w = shape
    aspect = w / h
    ys = np.linspace(0.75, -0.75, h)
    xs = np.linspace(-0.75 * aspect, 0.75 * aspect, w)
    zs = np.linspace(1.0, -1.0, 160)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    depth = np.full((h, w), np.nan)
    previous = None
    for z in zs:
        field = _blob_slice(xs, ys, z, seed)
        if previous is not None:
            crossing = np.isnan(depth) & (previous < level) & (field >= level)
            frac = (level - previous) / np.maximum(field - previous, 1e-12)
            depth = np.where(crossing, z + (1 - frac) * (zs[1] - zs[0]) * -1, depth)
        previous = field
    hit = ~np.isnan(depth)
    points = np.stack([xx, yy, np.where(hit, depth, 0.0)], axis=-1)
    eps = 1e-3
    normal = np.stack(
        [
            _blob_field(points + np.array([eps, 0, 0]), seed) - _blob_field(points - np.array([eps, 0, 0]), seed),
            _blob_field(points + np.array([0, eps, 0]), seed) - _blob_field(points - np.array([0, eps, 0]), seed),
            _blob_field(points + np.array([0, 0, eps]), seed) - _blob_field(points - np.array([0, 0, eps]), seed),
        ],
        axis=-1,
    )
    normal = -normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    light = np.array([0.4, 0.6, 0.7])
    light /= np.linalg.norm(light)
    shade = np.clip((normal * light).sum(axis=-1), 0, 1)[..., None]
    albedo = np.array([0.9, 0.75, 0.35])
    surface = 0.1 + 0.85 * shade * albedo
    background = np.array([0.12, 0.14, 0.2])
    return np.where(hit[..., None], surface, background).clip(0, 1).astype(np.float32)
