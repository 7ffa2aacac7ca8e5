"""Refuse a frame that cannot fit in memory, before anything is allocated.

A mask or a recovery of ``N`` pixels needs working memory proportional to
``N`` (and, for a recovery, to the number of channels). The peak of each is
modelled as ``bytes_per_pixel * N``, with per-distribution and per-method
constants set above the peaks measured by ``tests/library/test_memory.py``,
which checks the model against the real peak. A request whose need exceeds
the memory the system reports as available is refused with a
:class:`FrameTooLarge` naming the size and the memory it would need, so a
command ends in one line instead of a ``MemoryError`` deep inside numpy.

Where the available memory cannot be read (no ``/proc/meminfo`` and no
``sysconf``), only sizes beyond :data:`MAX_PIXELS` are refused.
"""

from __future__ import annotations

import os

#: larger than any frame a renderer writes (OpenEXR and Blender stop at 65536 per side)
MAX_PIXELS = 65536 * 65536

#: peak working memory of a mask, bytes per pixel of the frame
MASK_BYTES_PER_PIXEL = {"lps": 80.0, "random": 24.0, "poisson": 200.0, "grid": 4.0}

#: peak working memory of a recovery, bytes per pixel and channel (beyond its input)
RECOVERY_BYTES_PER_VALUE = {
    "auto": 100.0, "ss": 100.0, "triharmonic": 100.0, "hybrid": 100.0, "tv": 80.0, "cs-wavelet": 200.0,
    "cs-gradient": 200.0,
}


class FrameTooLarge(ValueError):
    """The requested frame would not fit in memory; the message names its size and the memory it needs."""


def available_bytes() -> int | None:
    """Memory the system can give this process now (``MemAvailable``), else its physical memory; None if unknown."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def _size(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def check_fits(shape, bytes_per_pixel: float, what: str, *, available: int | None = None) -> None:
    """Raise :class:`FrameTooLarge` unless ``bytes_per_pixel`` for every pixel of ``shape`` fits in memory.

    Parameters
    ----------
    shape : (height, width)
        The frame.
    bytes_per_pixel : float
        Peak bytes the work needs per pixel.
    what : str
        The work, as the message names it ("an LPS mask", "recovering 3 channels with ss").
    available : int, optional
        Bytes available; by default :func:`available_bytes`.
    """
    h, w = (int(v) for v in shape)
    pixels = h * w
    need = pixels * float(bytes_per_pixel)
    if pixels > MAX_PIXELS:
        raise FrameTooLarge(f"{w}x{h} is too large for {what}: {pixels:,} pixels, at most {MAX_PIXELS:,} "
                            f"(65536x65536)")
    available = available_bytes() if available is None else available
    if available is not None and need > available:
        raise FrameTooLarge(f"{w}x{h} is too large for {what}: it would need about {_size(need)} of memory, "
                            f"{_size(available)} available")


def check_mask(shape, distribution: str, **kwargs) -> None:
    """Refuse a mask of ``distribution`` on ``shape`` that would not fit in memory."""
    bytes_per_pixel = MASK_BYTES_PER_PIXEL.get(distribution, max(MASK_BYTES_PER_PIXEL.values()))
    check_fits(shape, bytes_per_pixel, f"a mask ({distribution})", **kwargs)


def check_recovery(shape, channels: int, method: str, **kwargs) -> None:
    """Refuse a recovery of ``channels`` channels on ``shape`` with ``method`` that would not fit in memory."""
    per_value = RECOVERY_BYTES_PER_VALUE.get(method, max(RECOVERY_BYTES_PER_VALUE.values()))
    check_fits(shape, per_value * max(1, int(channels)),
               f"recovering {channels} channel{'s' if channels != 1 else ''} with {method}", **kwargs)
