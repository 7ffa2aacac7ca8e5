"""Work across frames: each frame of an animation recovered with its neighbours' samples.

- :mod:`.motion` -- where each pixel of frame ``t`` is in frame ``s``: optical flow on the frames' own
  (per-frame) recoveries, since Cycles writes no motion for volumes and the OSL camera none at all.
- :mod:`.window` -- the windowed recovery: neighbours warped onto the frame, what disagrees rejected,
  the rest averaged with weights that favour rendered samples; scene cuts and fast motion shrink the window.
"""

from .motion import compose_flows, estimate_flow, warp
from .window import (DEFAULT_RADIUS, TemporalFrame, temporal_frame, temporal_recover, temporal_stream,
                     temporal_stream_passes)

__all__ = ["estimate_flow", "warp", "compose_flows", "temporal_frame", "temporal_recover", "temporal_stream",
           "temporal_stream_passes", "TemporalFrame", "DEFAULT_RADIUS"]
