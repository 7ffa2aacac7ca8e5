"""Image files through OpenImageIO.

- EXR (and other float formats: HDR, float TIFF) hold scene-linear values and
  are read and written as they are, every channel with its name ("Combined.R",
  "Depth.Z", ...).
- PNG, JPEG and 8/16-bit TIFF are display-referred: their colour channels are
  decoded from the sRGB transfer function to linear on reading and encoded on
  writing (alpha and non-colour channels are left linear).
- Writes go to a temporary name beside the target and are renamed into place,
  so a failed or interrupted write never leaves a partial file under the target's
  name; a process killed mid-write leaves its temporary file, which the next
  write of the same target removes.

OpenImageIO is found as the ``OpenImageIO`` module (inside Blender, or the PyPI
``OpenImageIO`` wheel on a farm node), or else as the copy bundled inside an
installed ``bpy`` wheel, located without importing ``bpy``.
"""

from __future__ import annotations

import glob
import importlib
import importlib.util
import os
import shutil
import sys
from pathlib import Path

import numpy as np

DISPLAY_FORMATS = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".tga", ".webp"}
FLOAT_FORMATS = {".exr", ".hdr"}


class ImageIOError(OSError):
    """An image could not be read or written (the message names the file and the reason)."""


_module = None


def _bundled_site_packages():
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        return None
    root = Path(spec.origin).parent
    for candidate in sorted(root.glob("*/python/lib/python3*/site-packages")):
        if (candidate / "OpenImageIO").is_dir():
            return candidate
    return None


def oiio():
    """The OpenImageIO module (imported on first use)."""
    global _module
    if _module is not None:
        return _module
    try:
        _module = importlib.import_module("OpenImageIO")
    except ImportError:
        bundled = _bundled_site_packages()
        if bundled is None:
            raise ImageIOError(
                "OpenImageIO is not available: install it (pip install OpenImageIO) or the bpy module") from None
        sys.path.append(str(bundled))
        _module = importlib.import_module("OpenImageIO")
    return _module


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(v: np.ndarray) -> np.ndarray:
    v = np.clip(np.asarray(v, dtype=np.float32), 0.0, 1.0)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * np.power(v, 1 / 2.4) - 0.055).astype(np.float32)


def default_channel_names(count: int) -> list[str]:
    return {1: ["Y"], 2: ["Y", "A"], 3: ["R", "G", "B"], 4: ["R", "G", "B", "A"]}.get(
        count, [f"C{k}" for k in range(count)])


def colour_channels(names) -> list[int]:
    """Indices of the channels that carry display colour (R, G, B, or *.R ...)."""
    return [k for k, name in enumerate(names) if name.split(".")[-1] in ("R", "G", "B", "Y")]


def read_image(path) -> tuple[np.ndarray, list[str], dict]:
    """Read ``path``: ``(pixels (H, W, C) float32 linear, channel names, attributes)``.

    A multi-part EXR (Blender writes one part per pass) is read whole: the
    channels of every part of the first part's size, in file order.
    """
    pixels, names, attributes, display = _read_stored(path)
    if display:
        for k in colour_channels(names):
            pixels[..., k] = srgb_to_linear(pixels[..., k])
    return pixels, names, attributes


def _read_stored(path) -> tuple[np.ndarray, list[str], dict, bool]:
    """The file's values as stored (float32, display formats still encoded), names, attributes, and whether
    the format is a display one."""
    path = Path(path)
    if not path.is_file():
        raise ImageIOError(f"{path}: no such file")
    io = oiio()
    image = io.ImageInput.open(str(path))
    if image is None:
        raise ImageIOError(f"{path}: cannot read this image ({io.geterror().strip() or 'unknown format'})")
    parts, names = [], []
    try:
        spec = image.spec()
        attributes = {a.name: a.value for a in spec.extra_attribs}
        display = spec.format.basetype not in (io.FLOAT, io.HALF, io.DOUBLE)
        subimage = 0
        while image.seek_subimage(subimage, 0):
            part = image.spec()
            if (part.width, part.height) == (spec.width, spec.height):
                pixels = image.read_image(subimage, 0, 0, part.nchannels, "float")
                if pixels is None:
                    raise ImageIOError(f"{path}: the file is damaged or truncated ({image.geterror().strip()})")
                parts.append(np.asarray(pixels, dtype=np.float32).reshape(part.height, part.width, part.nchannels))
                names += list(part.channelnames) or default_channel_names(part.nchannels)
            subimage += 1
    finally:
        image.close()
    if not parts:
        raise ImageIOError(f"{path}: the file is damaged or truncated ({io.geterror().strip()})")
    pixels = parts[0] if len(parts) == 1 else np.concatenate(parts, axis=-1)
    return pixels, names, attributes, display


def _temporary_name(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")


def _remove_stale_partials(path: Path) -> None:
    """Remove what writes of ``path`` killed before their rename left (``path`` itself is now whole)."""
    pattern = glob.escape(f".{path.stem}.partial-") + "*" + glob.escape(path.suffix)
    for stale in path.parent.glob(pattern):
        try:
            stale.unlink()
        except OSError:  # gone already, or not ours to remove: the frame itself is whole either way
            pass


def write_image(path, pixels, channel_names=None, attributes=None, *, bit_depth: int | None = None) -> Path:
    """Write ``pixels`` ((H, W) or (H, W, C), linear) to ``path``; the format follows the extension.

    EXR is written as 32-bit float (``bit_depth=16`` for half) with ZIP compression;
    display formats as 8-bit (``bit_depth=16`` for PNG/TIFF), sRGB-encoded.
    """
    path = Path(path)
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.ndim != 3:
        raise ValueError(f"pixels must be (H, W) or (H, W, C), got shape {pixels.shape}")
    h, w, c = pixels.shape
    names = list(channel_names) if channel_names else default_channel_names(c)
    if len(names) != c:
        raise ValueError(f"{c} channels but {len(names)} names")
    suffix = path.suffix.lower()
    io = oiio()
    if suffix in DISPLAY_FORMATS:
        pixels = pixels.copy()
        for k in colour_channels(names):
            pixels[..., k] = linear_to_srgb(pixels[..., k])
        pixels = np.clip(pixels, 0, 1)
        fmt = io.UINT16 if bit_depth == 16 and suffix in (".png", ".tif", ".tiff") else io.UINT8
    else:
        fmt = io.HALF if bit_depth == 16 else io.FLOAT
    spec = io.ImageSpec(w, h, c, fmt)
    spec.channelnames = tuple(names)
    if suffix == ".exr":
        spec.attribute("compression", "zip")
    for key, value in (attributes or {}).items():
        spec.attribute(str(key), value if isinstance(value, (int, float)) else str(value))
    if not path.parent.is_dir():
        raise ImageIOError(f"{path}: the folder {path.parent} does not exist")
    temporary = _temporary_name(path)
    out = io.ImageOutput.create(str(path))
    if out is None:
        raise ImageIOError(f"{path}: no writer for '{suffix}' files ({io.geterror().strip()})")
    try:
        if not out.open(str(temporary), spec):
            raise ImageIOError(_write_failure(path, "cannot write", out.geterror(), pixels.nbytes))
        ok = out.write_image(np.ascontiguousarray(pixels))
        out.close()
        if not ok:
            raise ImageIOError(_write_failure(path, "writing failed", out.geterror(), pixels.nbytes))
        os.replace(temporary, path)
        _remove_stale_partials(path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


def _write_failure(path: Path, what: str, detail: str, size: int) -> str:
    """One line for a failed write; a full disk is named as such (OpenImageIO reports it only as a failed write)."""
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        free = None
    if free is not None and free < size:
        return (f"{path}: not written, the disk holding {path.parent} is full "
                f"({free / 2**20:.1f} MiB free, the image is {size / 2**20:.1f} MiB before compression)")
    return f"{path}: {what} ({detail.strip()})"


def frame_path(pattern, frame: int) -> Path:
    """``#`` runs in ``pattern`` become the zero-padded frame number, as in Blender's output path."""
    text = str(pattern)
    if "#" not in text:
        return Path(text)
    start = text.rindex("#")
    end = start
    while start > 0 and text[start - 1] == "#":
        start -= 1
    return Path(text[:start] + str(frame).zfill(end - start + 1) + text[end + 1:])


def read_mask(path) -> np.ndarray:
    """A mask image: True where any channel is nonzero."""
    pixels = _read_stored(path)[0]  # zero whether encoded or not: no sRGB decode needed
    return np.any(pixels != 0, axis=-1)


def write_mask(path, mask) -> Path:
    """Write a boolean mask as an 8-bit single-channel image (0 / 255)."""
    return write_image(path, np.asarray(mask, dtype=np.float32), ["mask"])
