"""Animations: which frames a frame may borrow samples from, and when to do it at all.

The windowed recovery itself is ``solvers.temporal``; this module reads what only the scene
knows: where the shot changes (camera markers) and which frames were asked for.
"""

from __future__ import annotations

from ..solvers.temporal import DEFAULT_RADIUS

TEMPORAL_MODES = ("auto", "off")
#: the fewest frames the window is worth its flow for (with fewer, each frame has at most one neighbour)
MIN_FRAMES = 3


def parse_temporal(text) -> str | int:
    """``auto``, ``off`` or a radius ``N >= 0`` (frames on each side)."""
    text = str(text).strip().lower()
    if text in TEMPORAL_MODES:
        return text
    try:
        radius = int(text)
    except ValueError:
        raise ValueError(f"--temporal takes auto, off or a number of frames on each side, got {text!r}") from None
    if radius < 0:
        raise ValueError(f"--temporal N: N frames on each side is 0 or more, got {radius}")
    return radius


def choose_temporal(mode, frames) -> tuple[int, str]:
    """``(radius, why)``: how many frames on each side a frame of ``frames`` is recovered with."""
    if mode == "off" or mode == 0:
        return 0, "as asked: every frame recovered alone"
    if mode != "auto":
        return int(mode), (f"up to {int(mode)} frames on each side, as asked; the lattice moves with the frame, "
                           "and neighbours whose colour disagrees (fast motion, a cut) are left out frame by frame")
    if len(frames) < MIN_FRAMES:
        return 0, f"{'one frame' if len(frames) == 1 else f'{len(frames)} frames'}: a still is recovered alone"
    return DEFAULT_RADIUS, (f"an animation: the lattice moves with the frame and each frame is recovered with up to "
                            f"{DEFAULT_RADIUS} frames on each side, warped onto it by their optical flow; colour "
                            "that disagrees with the frame's own samples (disocclusions, fast motion, a cut) is "
                            "left out, pixel by pixel and frame by frame")


def shot_starts(scene, frames) -> set:
    """The frames of ``frames`` where a new shot starts: a camera marker switches the camera there, or the
    frames asked for jump (``1-10,50-60``: 50 starts a shot of its own)."""
    markers = sorted((m.frame, m.camera) for m in scene.timeline_markers if m.camera is not None)

    def camera_at(frame):
        bound = None
        for at, camera in markers:
            if at <= frame:
                bound = camera
        return bound

    frames = list(frames)
    steps = [b - a for a, b in zip(frames, frames[1:])]
    usual = max(sorted(set(steps)), key=steps.count) if steps else 1
    starts = set()
    for a, b in zip(frames, frames[1:]):
        if b - a != usual or (markers and camera_at(a) != camera_at(b)):
            starts.add(b)
    return starts
