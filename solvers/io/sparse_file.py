"""The sparse-render file: everything a recovery needs, in one multilayer EXR per frame.

Channels: every rendered pass under Blender's names (``ViewLayer.Combined.R``,
``ViewLayer.Depth.Z``, ...), zero where not rendered, and the mask as
``Mask.V`` (1 = rendered). Samples that were denoised before recovery keep
their values as rendered under ``Undenoised.`` + the name (not recovered), and
their albedo under ``Albedo.`` + the name; a full-resolution albedo guide
(``cvr render --guides``) is stored under ``Guide.`` + the name. Header attributes ``cvr/...``: the format tag, the
frame, the resolution, the camera and scene, the pixel selection (fraction,
distribution, seed, back-end, scale, samples) and the recovery to run (method
and its options), each value as JSON text, and ``cvr/pixels_digest``, a checksum
of the stored values that :func:`read_sparse` verifies, so a file damaged on
shared storage fails with its name instead of becoming a wrong frame. A farm
node reads it with nothing but this library.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import image_io

FORMAT = "cvr sparse render 1"
MASK_CHANNEL = "Mask.V"
UNDENOISED_PREFIX = "Undenoised."
ALBEDO_PREFIX = "Albedo."
GUIDE_PREFIX = "Guide."
#: the parts a sparse render may carry besides its passes: (file prefix, attribute)
EXTRAS = ((UNDENOISED_PREFIX, "undenoised"), (ALBEDO_PREFIX, "albedo"), (GUIDE_PREFIX, "guide"))
_PREFIX = "cvr/"
#: the header attribute (after the prefix) holding :func:`pixels_digest` of the stored channels
DIGEST = "pixels_digest"


class SparseFileError(image_io.ImageIOError):
    """A file is not a sparse render, or is damaged (the message names the file)."""


@dataclass
class SparseFile:
    pixels: np.ndarray
    channels: list
    mask: np.ndarray
    settings: dict = field(default_factory=dict)
    #: the samples as rendered, before they were denoised (``cvr render --denoise``), and their channels
    undenoised: np.ndarray | None = None
    undenoised_channels: list = field(default_factory=list)
    #: the denoised samples' albedo ("<layer>.Denoising Albedo.R", ...) and a full-resolution albedo guide
    albedo: np.ndarray | None = None
    albedo_channels: list = field(default_factory=list)
    guide: np.ndarray | None = None
    guide_channels: list = field(default_factory=list)

    @property
    def method(self) -> str:
        return self.settings.get("method", "auto")

    @property
    def method_options(self) -> dict:
        return dict(self.settings.get("method_options") or {})

    @property
    def temporal(self) -> int:
        """Frames on each side the render meant this frame to be recovered with (0: alone)."""
        return int(self.settings.get("temporal") or 0)

    @property
    def still_shot(self) -> bool:
        """The render found nothing moving on screen across the animation's frames (their motion is 0)."""
        return bool(self.settings.get("still_shot"))

    @property
    def lattice_method(self) -> str | None:
        """The method the render found best on the held-out lattice (``SparseRender.lattice_method``), if any."""
        return self.settings.get("lattice_method")


def write_sparse(path, pixels: np.ndarray, channels, mask: np.ndarray, settings: dict, **extras) -> Path:
    """Write a sparse render (atomically: a temporary name, then renamed); ``extras``: ``undenoised``,
    ``albedo``, ``guide`` (arrays) with their ``..._channels``."""
    pixels = np.asarray(pixels, dtype=np.float32)
    parts = [pixels, np.asarray(mask, dtype=np.float32)[..., None]]
    channels = [*channels, MASK_CHANNEL]
    for prefix, name in EXTRAS:
        values, names = extras.pop(name, None), extras.pop(name + "_channels", ())
        if values is not None and len(names):
            parts.append(np.asarray(values, dtype=np.float32))
            channels += [prefix + channel for channel in names]
    if extras:
        raise TypeError(f"write_sparse() got unexpected parts {', '.join(sorted(extras))}")
    stacked = np.concatenate(parts, axis=-1)
    attributes = {_PREFIX + "format": FORMAT, _PREFIX + DIGEST: pixels_digest(stacked, channels)}
    for key, value in settings.items():
        if value is None:
            continue
        attributes[_PREFIX + key] = json.dumps(value)  # text: exact (an EXR float attribute is float32)
    return image_io.write_image(path, stacked, channels, attributes)


def pixels_digest(pixels: np.ndarray, channels) -> str:
    """A checksum of every channel's values, taken channel by channel in name order (so a reader that orders
    the channels otherwise computes the same digest)."""
    digest = hashlib.blake2b(digest_size=16)
    for name, index in sorted((name, i) for i, name in enumerate(channels)):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(pixels[..., index], dtype=np.float32).tobytes())
    return "blake2b-128:" + digest.hexdigest()


def is_sparse_attributes(attributes: dict) -> bool:
    return attributes.get(_PREFIX + "format") == FORMAT


def read_sparse(path) -> SparseFile:
    """Read a sparse render written by :func:`write_sparse` (clear errors for other or damaged files)."""
    return sparse_from_image(path, *image_io.read_image(path))


def sparse_from_image(path, pixels, channels, attributes) -> SparseFile:
    """The sparse render in an image read already (``image_io.read_image``'s ``pixels, channels, attributes``;
    ``path`` names it in errors)."""
    if not is_sparse_attributes(attributes):
        raise SparseFileError(f"{path}: not a sparse render (no {_PREFIX}format header); give --mask or --scale, "
                              "or --temporal N for the frames of an animation rendered in full")
    if MASK_CHANNEL not in channels:
        raise SparseFileError(f"{path}: the sparse render has no {MASK_CHANNEL} channel")
    written = attributes.get(_PREFIX + DIGEST)
    if written is not None and written != pixels_digest(pixels, channels):  # files before the digest have none
        raise SparseFileError(f"{path}: damaged: its pixels do not match the checksum written with them; "
                              "render this frame again")
    k = channels.index(MASK_CHANNEL)
    parts = {name: [i for i, channel in enumerate(channels) if channel.startswith(prefix)] for prefix, name in EXTRAS}
    extra = {i for part in parts.values() for i in part}
    keep = [i for i in range(len(channels)) if i != k and i not in extra]
    settings = {}
    for key, value in attributes.items():
        if not key.startswith(_PREFIX) or key in (_PREFIX + "format", _PREFIX + DIGEST):
            continue
        try:
            settings[key[len(_PREFIX):]] = json.loads(value) if isinstance(value, str) else value
        except ValueError:
            settings[key[len(_PREFIX):]] = value
    extras = {}
    for prefix, name in EXTRAS:
        extras[name] = pixels[..., parts[name]] if parts[name] else None
        extras[name + "_channels"] = [channels[i][len(prefix):] for i in parts[name]]
    return SparseFile(pixels=pixels[..., keep], channels=[channels[i] for i in keep], mask=pixels[..., k] > 0.5,
                      settings=settings, **extras)
