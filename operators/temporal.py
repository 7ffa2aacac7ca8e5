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


def on_surfaces() -> str:
    """Why ``auto`` leaves the frames of a surface scene alone, and what steadies an animation of one."""
    from .advice import STEADY_FLICKER, STEADY_LEAD, lead_in_words, measured

    steady, flicker = measured(STEADY_LEAD), measured(STEADY_FLICKER)
    return ("surfaces: a lattice that moves with the frame shimmers on texture and edges, and each frame alone on "
            "the still's lattice (with the albedo guide where it helps) measured better on textured surfaces "
            "(docs/benchmarks/animation.md); --temporal N recovers each frame with its neighbours along the Vector "
            "pass instead. To steady an animation of surfaces, render it in full and recover it with "
            "cvr recover --temporal 2 (the panel: Steady Rendered Animation)"
            + (f", which was {lead_in_words(steady)} than the full render there at {flicker[0]:.2f}-{flicker[1]:.2f} "
               "of its flicker" if steady and flicker else ""))


def choose_temporal(mode, frames, scene=None) -> tuple[int, str]:
    """``(radius, why)``: how many frames on each side a frame of ``frames`` is recovered with. ``auto`` turns it
    on for animations of volume scenes (``scene``; :func:`operators.advice.is_volume_scene`), where the
    neighbours' samples make the frames better and steadier, and leaves surfaces alone."""
    from .advice import is_volume_scene

    if mode == "off" or mode == 0:
        return 0, "as asked: every frame recovered alone"
    if mode != "auto":
        return int(mode), (f"up to {int(mode)} frames on each side, as asked; the lattice moves with the frame, "
                           "and neighbours whose colour disagrees (fast motion, a cut) are left out frame by frame")
    if len(frames) < MIN_FRAMES:
        return 0, f"{'one frame' if len(frames) == 1 else f'{len(frames)} frames'}: a still is recovered alone"
    if scene is not None and not is_volume_scene(scene):
        return 0, on_surfaces()
    return DEFAULT_RADIUS, (f"an animation of a volume: the lattice moves with the frame and each frame is recovered "
                            f"with up to {DEFAULT_RADIUS} frames on each side, warped onto it by their optical flow; "
                            "colour its own samples do not support (disocclusions, fast motion, a cut) is left "
                            "out, pixel by pixel and frame by frame")


def usual_step(frames) -> int:
    """The commonest step between consecutive frames of ``frames`` (1 for ``1-10``, 2 for ``1-10:2``)."""
    frames = list(frames)
    steps = [b - a for a, b in zip(frames, frames[1:])]
    return max(sorted(set(steps)), key=steps.count) if steps else 1


def window_neighbours(frames, todo, radius: int, breaks) -> set:
    """The frames of ``frames`` outside ``todo`` that the window of a frame in ``todo`` holds: up to ``radius``
    frames away in ``frames`` with no break between (``breaks``: the frames that start a shot or follow a jump).
    A resumed render needs their samples again for the frames it writes to equal an uninterrupted run's."""
    frames, todo = list(frames), set(todo)
    shot, shots = 0, {}
    for number in frames:
        shot += number in breaks
        shots[number] = shot
    at = {number: i for i, number in enumerate(frames)}
    return {n for n in frames if n not in todo
            and any(shots[m] == shots[n] and abs(at[m] - at[n]) <= radius for m in todo)}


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
    usual = usual_step(frames)
    starts = set()
    for a, b in zip(frames, frames[1:]):
        if b - a != usual or (markers and camera_at(a) != camera_at(b)):
            starts.add(b)
    return starts


def _geometry_may_move(scene) -> bool:
    """Whether something besides object transforms can move on screen: an armature, an animated shape key,
    modifier or object data (a deforming mesh)."""
    for obj in scene.objects:
        if obj.type == "ARMATURE":
            return True
        data = getattr(obj, "data", None)
        keys = getattr(data, "shape_keys", None)
        for owner in (data, keys):
            if owner is not None and getattr(owner, "animation_data", None) is not None:
                return True
        if obj.animation_data is not None and obj.animation_data.action is not None:
            for curve in obj.animation_data.action.fcurves if hasattr(obj.animation_data.action, "fcurves") else ():
                if curve.data_path.startswith("modifiers"):
                    return True
    return False


def still_shot(scene, frames) -> bool:
    """True where nothing moves on screen over ``frames``: every object's placement and the camera's lens and shift
    are the same in each frame (animated materials, lights or volumes' density may still change). Then the
    motion between frames is known to be 0 and is not estimated. The scene is put back on its own frame."""
    if _geometry_may_move(scene):
        return False
    current = scene.frame_current

    def state():
        camera = scene.camera
        data = camera.data if camera is not None and camera.type == "CAMERA" else None
        placed = [tuple(round(v, 6) for row in obj.matrix_world for v in row) for obj in scene.objects]
        lens = (data.lens, data.shift_x, data.shift_y, data.ortho_scale) if data is not None else ()
        return placed, lens, camera.name if camera else None  # a frame whose camera is no camera fails its render

    try:
        first = None
        for frame in frames:
            scene.frame_set(frame)
            now = state()
            if first is None:
                first = now
            elif now != first:
                return False
        return True
    finally:
        scene.frame_set(current)
