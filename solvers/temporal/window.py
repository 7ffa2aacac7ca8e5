"""The windowed recovery of frame ``t`` from frames ``t - r ... t + r``.

Each frame has first been recovered alone (``x_s``, from its own samples ``M_s``). Its
neighbours are warped onto it along the flow (:mod:`.motion`) and averaged with it,

    x_t' = sum_s w_s x_s(p + f_ts(p)) / sum_s w_s,
    w_s(p) = k_s(p) (1 + c M_s(p + f_ts(p))),    k_s(p) = exp(-(d_s(p) / tau(p))^2),

where ``M_s`` warped is 1 where the neighbour rendered the pixel and 0 where it interpolated it
(so a lattice whose phase moves each frame fills frame ``t``'s missing pixels from real samples),
``d_s`` is the display-value difference between the warped neighbour and ``x_t`` and ``tau`` grows
with the local contrast of ``x_t``: colour a neighbour brings that frame ``t``'s own samples do not
support — a disocclusion, a wrong flow, a light that changed — is rejected pixel by pixel, as TAA
clamps history to the current neighbourhood and SVGF rejects on mismatch. A neighbour that agrees
over too few of the frame's own rendered pixels (fast motion, a scene cut) ends the window on its
side; a cut the caller names ends it too. The first and last frames use one side.
Only colour channels are averaged; data passes (depth, normals, ids) stay the frame's own.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..metrics import display_values
from .motion import compose_flows, estimate_flow, inside, luminance, warp

#: frames on each side a window reaches by default
DEFAULT_RADIUS = 2
#: extra weight of a rendered sample over an interpolated value
SAMPLE_WEIGHT = 3.0
#: rejection scale: this many local standard deviations of the frame's own display values ...
TAU_SPREAD = 3.0
#: ... plus this floor (display units, of 1)
TAU_FLOOR = 0.02
#: a neighbour whose colour is kept on less than this share of the frame's own rendered pixels ends the window
AGREE_MIN = 0.5


@dataclass
class TemporalFrame:
    #: the frame recovered with its neighbours, ``(H, W, C)`` as the inputs
    image: np.ndarray
    #: offsets (``s - t``) of the neighbours averaged in
    neighbours: tuple = ()
    #: offset -> share of the frame's rendered pixels where that neighbour's colour was kept
    agreement: dict = field(default_factory=dict)
    #: why the window stops where it does, one phrase per side that stopped short of ``radius``
    stops: list = field(default_factory=list)
    #: the time the windowed recovery took (flows, warps, weights)
    seconds: float = 0.0

    @property
    def note(self) -> str:
        if not self.neighbours:
            why = "; ".join(self.stops) or "no neighbouring frame"
            return f"temporal: the frame alone ({why})"
        kept = ", ".join(f"{offset:+d}: {self.agreement[offset]:.0%}" for offset in self.neighbours)
        stops = f"; {'; '.join(self.stops)}" if self.stops else ""
        return f"temporal: {len(self.neighbours)} neighbouring frames, colour kept on ({kept}){stops}"


def _check(frames, masks):
    if len(frames) != len(masks) or len(frames) == 0:
        raise ValueError(f"give one mask per frame ({len(frames)} frames, {len(masks)} masks)")
    shape = np.shape(frames[0])
    for number, (frame, mask) in enumerate(zip(frames, masks)):
        if np.shape(frame) != shape or np.ndim(frame) != 3:
            raise ValueError(f"frame {number} is {np.shape(frame)}, not (H, W, C) {shape} as the first")
        if np.shape(mask) != shape[:2]:
            raise ValueError(f"mask {number} is {np.shape(mask)}, not the frames' {shape[:2]}")


def _tolerance(display: np.ndarray) -> np.ndarray:
    """``tau``: the rejection scale at each pixel, from the local contrast of the frame's own display values."""
    from scipy import ndimage

    grey = display.mean(axis=-1)
    mean = ndimage.uniform_filter(grey, 3)
    spread = np.sqrt(np.maximum(ndimage.uniform_filter(grey * grey, 3) - mean * mean, 0.0))
    return TAU_SPREAD * spread + TAU_FLOOR


class _Flows:
    """Flows between consecutive frames, computed once and chained for farther neighbours."""

    def __init__(self, frames, colour, cache, keys):
        self.frames, self.colour = frames, colour
        self.cache = {} if cache is None else cache
        self.keys = list(range(len(frames))) if keys is None else list(keys)
        self.lumas = {}

    def luma(self, i):
        if i not in self.lumas:
            self.lumas[i] = luminance(np.asarray(self.frames[i])[..., self.colour])
        return self.lumas[i]

    def step(self, a, b):
        key = (self.keys[a], self.keys[b])
        if key not in self.cache:
            self.cache[key] = estimate_flow(self.luma(a), self.luma(b))
        return self.cache[key]

    def chain(self, t, s, previous):
        """Flow ``t -> s`` from the flow ``t -> s -/+ 1`` (None when ``s`` is next to ``t``)."""
        near = s - 1 if s > t else s + 1
        step = self.step(near, s)
        return step if previous is None else compose_flows(previous, step)


def temporal_frame(frames, masks, index: int, *, radius: int = DEFAULT_RADIUS, cuts=(), colour=None,
                   flows: dict | None = None, keys=None) -> TemporalFrame:
    """Frame ``index`` of ``frames`` recovered with its neighbours (the module's equation).

    Parameters
    ----------
    frames : sequence of (H, W, C) arrays
        Every frame recovered alone (linear values), in order.
    masks : sequence of (H, W) bool arrays
        The pixels each frame rendered.
    index : int
        The frame to recover.
    radius : int, optional
        Neighbours on each side at most; 0 returns the frame as it is.
    cuts : iterable of int, optional
        Indices where a new shot starts: no window reaches across one.
    colour : sequence of int, optional
        The channels averaged (default all); the others are frame ``index``'s own.
    flows : dict, optional
        A cache of flows between consecutive frames, ``(key a, key b) -> (2, H, W)``, shared by the calls for one
        sequence.
    keys : sequence, optional
        Each frame's key in ``flows`` (default its index), for a window that slides along a longer sequence.

    Returns
    -------
    TemporalFrame
    """
    start = time.perf_counter()
    _check(frames, masks)
    if int(radius) != radius or radius < 0:
        raise ValueError(f"the window radius is a whole number of frames >= 0, got {radius}")
    count = len(frames)
    if not 0 <= index < count:
        raise IndexError(f"frame {index} of a sequence of {count}")
    centre = np.asarray(frames[index], dtype=np.float32)
    colour = list(range(centre.shape[-1])) if colour is None else list(colour)
    result = TemporalFrame(image=centre.copy())
    if radius == 0 or not colour:
        return result
    cut_set = {int(c) for c in cuts}
    own = np.asarray(masks[index], dtype=bool)
    display = display_values(centre[..., colour])
    tau = _tolerance(display)
    weight = 1.0 + SAMPLE_WEIGHT * own.astype(np.float32)
    total = weight[..., None] * centre[..., colour]
    weights = weight.copy()
    chain = _Flows(frames, colour, flows, keys)
    for side in (-1, 1):
        flow = None
        for distance in range(1, int(radius) + 1):
            s = index + side * distance
            if not 0 <= s < count:
                break
            if (s if side > 0 else s + 1) in cut_set:
                result.stops.append(f"a cut {'before' if side < 0 else 'after'} this frame"
                                    if distance == 1 else f"a cut {distance} frames {'back' if side < 0 else 'on'}")
                break
            flow = chain.chain(index, s, flow)
            seen = inside(flow)
            neighbour = warp(np.asarray(frames[s], dtype=np.float32)[..., colour], flow)
            difference = np.abs(display_values(neighbour) - display).mean(axis=-1)
            keep = np.exp(-(difference / tau) ** 2) * seen
            agreement = float(keep[own].mean()) if own.any() else float(keep.mean())
            if agreement < AGREE_MIN:
                result.stops.append(f"frame {s - index:+d} agrees on {agreement:.0%} of the rendered pixels "
                                    "(fast motion or a cut)")
                break
            rendered = warp(np.asarray(masks[s], dtype=np.float32), flow, channel_axis=None)
            w = keep * (1.0 + SAMPLE_WEIGHT * rendered)
            total += w[..., None] * neighbour
            weights += w
            result.agreement[s - index] = agreement
    result.neighbours = tuple(sorted(result.agreement))
    result.image[..., colour] = total / weights[..., None]
    result.seconds = time.perf_counter() - start
    return result


def temporal_recover(frames, masks, *, radius: int = DEFAULT_RADIUS, cuts=(), colour=None,
                     progress=None) -> list:
    """Every frame of a sequence recovered with its neighbours (:func:`temporal_frame`); a list of
    :class:`TemporalFrame`. ``progress(done, total)`` is called after each frame."""
    flows: dict = {}
    out = []
    for index in range(len(frames)):
        out.append(temporal_frame(frames, masks, index, radius=radius, cuts=cuts, colour=colour, flows=flows))
        for key in [key for key in flows if max(key) < index - radius]:
            del flows[key]  # the window has moved past them
        if progress:
            progress(index + 1, len(frames))
    return out


def temporal_stream(items, *, radius: int = DEFAULT_RADIUS, colour=None):
    """The windowed recovery of a sequence that arrives frame by frame, holding at most ``2 radius + 1`` frames.

    ``items`` yields ``(key, frame, mask)`` in order; a ``frame`` of None is a gap (a frame that is not there,
    or a cut: no window reaches across it). Yields ``(key, TemporalFrame)`` for each frame as soon as the ``radius`` frames after it have arrived
    (or the sequence has ended).
    """
    keys, frames, masks, gaps = [], [], [], set()
    flows: dict = {}

    def finish(i):
        local_cuts = {j for j in range(1, len(frames)) if (keys[j - 1], keys[j]) in gaps}
        return keys[i], temporal_frame(frames, masks, i, radius=radius, cuts=local_cuts, colour=colour,
                                       flows=flows, keys=keys)

    pending = 0  # buffer index of the next frame to yield
    previous_gap = False
    for key, frame, mask in items:
        if frame is None:
            previous_gap = True
            continue
        if previous_gap and keys:
            gaps.add((keys[-1], key))
        previous_gap = False
        keys.append(key), frames.append(frame), masks.append(mask)
        while pending < len(frames) and len(frames) - 1 - pending >= radius:
            yield finish(pending)
            pending += 1
        drop = max(0, pending - radius)
        if drop:
            for j in range(drop):
                for pair in [pair for pair in flows if keys[j] in pair]:
                    del flows[pair]
            gaps = {pair for pair in gaps if pair[1] not in keys[:drop]}
            del keys[:drop], frames[:drop], masks[:drop]
            pending -= drop
    while pending < len(frames):
        yield finish(pending)
        pending += 1
