"""Sparse rendering in Blender: trace only the chosen pixels, keep the scene intact.

Everything here needs ``bpy``; it is imported lazily so that the package
imports where Blender is absent.
"""

from .recovery import combined_channels, recover_channels
from .render_output import RenderCancelled, pass_groups
from .sparse import BACKENDS, SparseRender, SparseRenderError, choose_backend, frame_shape, refine, render_sparse

__all__ = [
    "BACKENDS", "RenderCancelled", "SparseRender", "SparseRenderError", "choose_backend", "combined_channels",
    "frame_shape", "pass_groups", "recover_channels", "refine", "render_sparse",
]
