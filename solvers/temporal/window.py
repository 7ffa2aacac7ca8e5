"""The windowed recovery of frame ``t`` from frames ``t - r ... t + r``.

Each frame has first been recovered alone (``x_s``, from its own samples ``M_s``). Its
neighbours are warped onto it along the flow ``f_ts`` (known motion where the caller has it, the
frames' Vector pass on surfaces, the optical flow of :mod:`.motion` elsewhere) and averaged with it,

    x_t' = sum_s w_s x_s(p + f_ts(p)) / sum_s w_s,
    w_s(p) = e_s k_s(p) (c M_s(p + f_ts(p)) + u(p)),
    k_s(p) = exp(-(d_s(p) / (tau + sigma(p)))^2) exp(-(b_s(p) / beta)^2) exp(-(|f_ts(p) + f_st(p + f_ts(p))| / rho)^2),
    u(p) = 1 / (1 + (sigma(p) / sigma_0)^2).

``M_s`` warped is 1 where the neighbour rendered the pixel and 0 where it interpolated it (so a
lattice whose phase moves each frame fills frame ``t``'s missing pixels from real samples); ``u``
is the weight of an interpolated value: as much as a sample's where the frame's own samples around
``p`` are smooth (``sigma``, their standard deviation over 5 x 5, small: averaging there removes
noise), next to nothing on texture and edges, which only samples resolve. ``e_s`` is 1/2 for the two
frames at the window's edges ``s = t +/- r`` and 1 inside (a trapezoid): a 2 x 2 lattice's phase comes
back every 4 frames, so with ``r = 2`` each phase then counts once, instead of the one shared by both
edges twice, which changed from frame to frame (flicker). ``k_s`` rejects: ``d_s``
is how far the warped neighbour's display values fall outside the range of the frame's own samples
over the 5 x 5 neighbourhood (TAA's neighbourhood clamp, widened where those samples vary, since
between samples that differ an interpolation cannot tell what lies); ``b_s`` is how far the warped
neighbour's local mean (5 x 5) lies from the frame's: on texture the range spans a shadow or a highlight
that moved (the surface holds still, its shading does not), a change of the mean shows it while noise and
missed texture average out; and a pixel that does not come back to itself along the flow there and back
was hidden in one of the two frames (a disocclusion) or is tracked wrongly. A neighbour that agrees over
too few of the frame's own rendered pixels (fast motion, a scene cut) ends the window on its side; a cut
the caller names ends it too. The first and last frames use one side. Only colour channels are averaged;
data passes (depth, normals, ids) stay the frame's own.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..metrics import display_values
from .motion import compose_flows, estimate_flow, inside, luminance, vector_flows, warp

#: frames on each side a window reaches by default
DEFAULT_RADIUS = 2
#: ``c``: weight of a rendered sample beyond an interpolated value's (at most 1): on detail at the pixel scale
#: only a sample is right, so the frame of the window that rendered a pixel outweighs those that guessed it
SAMPLE_WEIGHT = 3.0
#: ``e_s`` of the frames at the window's edges
EDGE_WEIGHT = 0.5
#: ``sigma_0``: local contrast (display units) at which an interpolated value counts half
SMOOTH_SPREAD = 0.05
#: ``tau``: how far outside the frame's own local range (display units, of 1) a neighbour's colour is half kept
TAU = 0.02
#: estimated motion below this (pixels, over 5 x 5) is taken for none (:func:`_snap`)
STILL_MOTION = 0.25
#: a pixel that lands this far (pixels) from itself after the flow there and back is half kept
ROUND_TRIP = 0.5
#: a neighbour whose colour is kept on less than this share of the frame's own rendered pixels ends the window
AGREE_MIN = 0.5
#: ``beta``: a change of the local mean (display units) at which a neighbour's colour is kept a third
BETA = 0.05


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
    #: where the motion came from: "known" (the caller's), "the Vector pass", "estimated" (from the images)
    motion: tuple = ()

    @property
    def note(self) -> str:
        if not self.neighbours:
            why = "; ".join(self.stops) or "no neighbouring frame"
            return f"temporal: the frame alone ({why})"
        kept = ", ".join(f"{offset:+d}: {self.agreement[offset]:.0%}" for offset in self.neighbours)
        stops = f"; {'; '.join(self.stops)}" if self.stops else ""
        motion = {"known": "known", "the Vector pass": "from the Vector pass", "estimated": "estimated"}
        how = f", motion {' and '.join(motion[m] for m in self.motion)}" if self.motion else ""
        return f"temporal: {len(self.neighbours)} neighbouring frames{how}, colour kept on ({kept}){stops}"


def _check(frames, masks):
    if len(frames) != len(masks) or len(frames) == 0:
        raise ValueError(f"give one mask per frame ({len(frames)} frames, {len(masks)} masks)")
    shape = np.shape(frames[0])
    for number, (frame, mask) in enumerate(zip(frames, masks)):
        if np.shape(frame) != shape or np.ndim(frame) != 3:
            raise ValueError(f"frame {number} is {np.shape(frame)}, not (H, W, C) {shape} as the first")
        if np.shape(mask) != shape[:2]:
            raise ValueError(f"mask {number} is {np.shape(mask)}, not the frames' {shape[:2]}")


def _range(display: np.ndarray, own: np.ndarray):
    """The lowest and highest display value of each channel among the frame's rendered pixels in each pixel's
    5 x 5 neighbourhood (a 2 x 2 lattice has 4 to 9 there) and the pixel's own value: what the frame's samples
    support there (TAA's neighbourhood clamp, on samples rather than on interpolated values)."""
    from scipy import ndimage

    size = (5, 5, 1)
    rendered = own[..., None]
    low = np.minimum(ndimage.minimum_filter(np.where(rendered, display, np.inf), size=size), display)
    high = np.maximum(ndimage.maximum_filter(np.where(rendered, display, -np.inf), size=size), display)
    return low, high


def _outside(values: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``d``: how far ``values`` fall outside ``[low, high]``, the mean over the channels."""
    return (np.maximum(low - values, 0.0) + np.maximum(values - high, 0.0)).mean(axis=-1)


def _mean_shift(warped: np.ndarray, display: np.ndarray, both: np.ndarray) -> np.ndarray:
    """``b``: how far the warped neighbour's local mean lies from the frame's over the pixels both rendered
    (``both``, 0 to 1) in each pixel's 5 x 5 neighbourhood, display values, the mean over the channels; 0 where
    they share fewer than 3 there. Sample against sample, noise averages out and a shadow or a highlight that
    moved does not; an interpolated value's local mean carries what it missed of the texture."""
    from scipy import ndimage

    size = (5, 5)
    count = ndimage.uniform_filter(both, size) * 25.0
    difference = ndimage.uniform_filter(both[..., None] * (warped - display), size + (1,)) * 25.0
    shift = np.abs(difference / np.maximum(count, 1e-6)[..., None]).mean(axis=-1)
    return np.where(count >= 3.0, shift, 0.0)


def _spread(display: np.ndarray, own: np.ndarray) -> np.ndarray:
    """``sigma``: the standard deviation of the frame's rendered display values in each pixel's 5 x 5
    neighbourhood, the mean over the channels: the detail an interpolation between them can miss."""
    from scipy import ndimage

    size = (5, 5, 1)
    rendered = own[..., None]
    values = np.where(rendered, display, 0.0)
    count = np.maximum(ndimage.uniform_filter(rendered.astype(np.float32), size), 1e-6)
    mean = ndimage.uniform_filter(values, size) / count
    variance = ndimage.uniform_filter(values * values, size) / count - mean * mean
    return np.sqrt(np.maximum(variance, 0.0)).mean(axis=-1)


def _snap(flow: np.ndarray) -> np.ndarray:
    """``flow`` with the motion below :data:`STILL_MOTION` over a 5 x 5 neighbourhood set to 0. Two frames sampled on
    different lattices never give exactly 0 flow where the picture holds still (a still camera, the background
    behind a moving object): staying put keeps a neighbour's samples on their own pixels there."""
    from scipy import ndimage

    if STILL_MOTION <= 0:
        return flow
    speed = ndimage.uniform_filter(np.hypot(flow[0], flow[1]), 5)
    return np.where(speed < STILL_MOTION, 0.0, flow).astype(np.float32)


class _Flows:
    """Flows between consecutive frames, computed once and chained for farther neighbours: the caller's known
    motion, else the frames' Vector pass, else (and where the Vector pass has none) estimated."""

    def __init__(self, frames, colour, cache, keys, motion, masks=None, vectors=None, depth=None):
        self.frames, self.colour, self.motion = frames, colour, motion
        self.masks, self.vectors, self.depth = masks, vectors, depth
        self.cache = {} if cache is None else cache
        self.keys = list(range(len(frames))) if keys is None else list(keys)
        self.lumas = {}
        self.used = set()

    def from_vectors(self, a, b):
        """Frame ``a``'s Vector pass towards ``b`` (its neighbour), NaN where it has none; None where the pass is 0
        everywhere (Cycles writes no motion with motion blur on, nor for volumes: estimated then)."""
        frame = np.asarray(self.frames[a])
        vector = frame[..., list(self.vectors)]
        if not np.any(vector):
            return None
        depth = frame[..., self.depth] if self.depth is not None else None
        mask = self.masks[a] if self.masks is not None else None
        previous, following = vector_flows(vector, mask, depth)
        return following if b > a else previous

    def luma(self, i):
        if i not in self.lumas:
            self.lumas[i] = luminance(np.asarray(self.frames[i])[..., self.colour])
        return self.lumas[i]

    def step(self, a, b):
        """The flow from frame ``a`` to its neighbour ``b``; what it came from is added to ``self.used``."""
        key = (self.keys[a], self.keys[b])
        if key not in self.cache:
            source = "known"
            known = self.motion(*key) if self.motion is not None else None
            if known is None and self.vectors is not None:
                known, source = self.from_vectors(a, b), "the Vector pass"
            if known is None:
                self.cache[key] = _snap(estimate_flow(self.luma(a), self.luma(b))), ("estimated",)
            else:
                known = np.asarray(known, dtype=np.float32)
                unknown = np.isnan(known)
                sources = (source,)
                if unknown.any():  # no surface there (volumes, the world): estimated
                    known = np.where(unknown, _snap(estimate_flow(self.luma(a), self.luma(b))), known)
                    sources += ("estimated",)
                self.cache[key] = known, sources
        flow, sources = self.cache[key]
        self.used.update(sources)
        return flow

    def chain(self, t, s, previous):
        """Flows ``t -> s`` and ``s -> t`` from those of ``t`` and ``s -/+ 1`` (None when ``s`` is next to ``t``)."""
        near = s - 1 if s > t else s + 1
        forward, backward = self.step(near, s), self.step(s, near)
        if previous is None:
            return forward, backward
        return compose_flows(previous[0], forward), compose_flows(backward, previous[1])


def temporal_frame(frames, masks, index: int, *, radius: int = DEFAULT_RADIUS, cuts=(), colour=None,
                   flows: dict | None = None, keys=None, motion=None, vectors=None, depth=None) -> TemporalFrame:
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
        A cache of flows between consecutive frames, ``(key a, key b) -> ((2, H, W), sources)``, shared by the
        calls for one sequence.
    keys : sequence, optional
        Each frame's key in ``flows`` (default its index), for a window that slides along a longer sequence.
    motion : callable, optional
        ``motion(key a, key b)``: the known ``(2, H, W)`` flow from frame ``a`` to the next or previous frame ``b``
        (zeros for a shot that holds still), or None where it is not known, and NaN in the pixels where it is not;
        the flow is taken from the Vector pass (``vectors``) or estimated from the images
        (:func:`.motion.estimate_flow`) where it is not known.
    vectors : sequence of 4 int, optional
        The channels of the frames' Cycles Vector pass (X, Y, Z, W; :func:`.motion.vector_flows`), for consecutive
        frames of the animation: the motion of surfaces, the flow estimated only where there is none.
    depth : int, optional
        The channel of the frames' Depth pass: with ``vectors``, it tells where a ray met no surface.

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
    spread = _spread(display, own)
    low, high = _range(display, own)
    interpolated = 1.0 / (1.0 + (spread / SMOOTH_SPREAD) ** 2)
    weight = interpolated + SAMPLE_WEIGHT * own.astype(np.float32)
    total = weight[..., None] * centre[..., colour]
    weights = weight.copy()
    chain = _Flows(frames, colour, flows, keys, motion, masks, vectors, depth)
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
            there = flow[0]
            neighbour = warp(np.asarray(frames[s], dtype=np.float32)[..., colour], there)
            # a pixel that does not come back to itself along the flow there and back was hidden in one frame
            # (a disocclusion) or is tracked wrongly
            round_trip = compose_flows(there, flow[1])
            consistent = np.exp(-(np.hypot(round_trip[0], round_trip[1]) / ROUND_TRIP) ** 2)
            warped = display_values(neighbour)
            rendered = warp(np.asarray(masks[s], dtype=np.float32), there, channel_axis=None)
            outside = _outside(warped, low, high)
            shift = _mean_shift(warped, display, own * rendered)
            keep = (np.exp(-(outside / (TAU + spread)) ** 2) * np.exp(-(shift / BETA) ** 2)
                    * inside(there) * consistent)
            agreement = float(keep[own].mean()) if own.any() else float(keep.mean())
            if agreement < AGREE_MIN:
                result.stops.append(f"frame {s - index:+d} agrees on {agreement:.0%} of the rendered pixels "
                                    "(fast motion or a cut)")
                break
            edge = EDGE_WEIGHT if distance == radius else 1.0
            w = edge * keep * (interpolated + SAMPLE_WEIGHT * rendered)
            total += w[..., None] * neighbour
            weights += w
            result.agreement[s - index] = agreement
    result.neighbours = tuple(sorted(result.agreement))
    result.motion = tuple(source for source in ("known", "the Vector pass", "estimated") if source in chain.used)
    result.image[..., colour] = total / weights[..., None]
    result.seconds = time.perf_counter() - start
    return result


def temporal_recover(frames, masks, *, radius: int = DEFAULT_RADIUS, cuts=(), colour=None, motion=None,
                     vectors=None, depth=None, progress=None) -> list:
    """Every frame of a sequence recovered with its neighbours (:func:`temporal_frame`; ``motion`` takes frame
    indices); a list of :class:`TemporalFrame`. ``progress(done, total)`` is called after each frame."""
    flows: dict = {}
    out = []
    for index in range(len(frames)):
        out.append(temporal_frame(frames, masks, index, radius=radius, cuts=cuts, colour=colour, flows=flows,
                                  motion=motion, vectors=vectors, depth=depth))
        for key in [key for key in flows if max(key) < index - radius]:
            del flows[key]  # the window has moved past them
        if progress:
            progress(index + 1, len(frames))
    return out


def temporal_stream(items, *, radius: int = DEFAULT_RADIUS, colour=None, motion=None, vectors=None, depth=None):
    """The windowed recovery of a sequence that arrives frame by frame, holding at most ``2 radius + 1`` frames.

    ``items`` yields ``(key, frame, mask)`` in order; a ``frame`` of None is a gap (a frame that is not there,
    or a cut: no window reaches across it). Yields ``(key, TemporalFrame)`` for each frame as soon as the
    ``radius`` frames after it have arrived (or the sequence has ended). ``motion(key a, key b)``, ``vectors``
    and ``depth`` as in :func:`temporal_frame`.
    """
    keys, frames, masks, gaps = [], [], [], set()
    flows: dict = {}

    def finish(i):
        local_cuts = {j for j in range(1, len(frames)) if (keys[j - 1], keys[j]) in gaps}
        return keys[i], temporal_frame(frames, masks, i, radius=radius, cuts=local_cuts, colour=colour,
                                       flows=flows, keys=keys, motion=motion, vectors=vectors, depth=depth)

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


def temporal_stream_passes(items, *, radius: int = DEFAULT_RADIUS, motion=None, step: int = 1):
    """:func:`temporal_stream` over frames with all their passes (a render's, a file's).

    ``items`` yields ``(key, frame, channels, mask)``, ``frame`` ``(H, W, C)`` with the channel names ``channels``,
    or ``(key, None, None, None)`` for a gap. The first frame's names say which channels are colour (averaged) and
    which its Vector and Depth passes (the motion followed on surfaces, where ``step``, the frames of the animation
    between two frames given, is 1: ``solvers.passes.window_channels``); the later frames have the same channels.
    Yields ``(key, TemporalFrame)``, its ``image`` the whole frame: the colour recovered with the neighbours, every
    other channel as it was.
    """
    from ..passes import window_channels

    items = iter(items)
    head, frames = [], {}
    for item in items:
        head.append(item)
        if item[1] is not None:
            break
    picked, keywords = window_channels(head[-1][2]) if head and head[-1][1] is not None else ([], {})
    if step != 1:  # a Vector pass is the motion to the next and previous frames of the animation
        keywords.update(vectors=None, depth=None)
    colour = picked[: len(keywords.get("colour", ()))]

    def window_items():
        for key, frame, channels, mask in itertools.chain(head, items):
            if frame is None:
                yield key, None, None
                continue
            frames[key] = frame
            yield key, np.asarray(frame)[..., picked], mask

    for key, result in temporal_stream(window_items(), radius=radius, motion=motion, **keywords):
        whole = np.array(frames.pop(key), dtype=np.float32)
        whole[..., colour] = result.image[..., : len(colour)]
        result.image = whole
        yield key, result
