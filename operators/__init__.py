"""Sparse rendering in Blender: trace only the chosen pixels, keep the scene intact.

Everything here needs ``bpy``; it is imported lazily so that the package
imports where Blender is absent.
"""

from .background import BackgroundRenderError, blender_executable
from .compressive import CompressiveFrame, render_compressive, render_samples
from .errors import SparseRenderError
from ..solvers.image_io import frame_path
from .output import save_sparse, sparse_path, sparse_settings, write_frame
from ..solvers.passes import combined_channels, pass_groups, recover_channels
from .render_output import RenderCancelled
from .sparse import BACKENDS, SparseRender, choose_backend, frame_shape, refine, render_sparse, upscale_lattice

__all__ = [
    "BACKENDS", "BackgroundRenderError", "CompressiveFrame", "RenderCancelled", "SparseRender", "SparseRenderError",
    "blender_executable", "choose_backend", "combined_channels", "frame_path", "frame_shape", "pass_groups",
    "recover_channels", "refine", "render_compressive", "render_samples", "render_sparse", "save_sparse",
    "sparse_path", "sparse_settings", "upscale_lattice", "write_frame",
]
