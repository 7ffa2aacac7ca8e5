"""Sparse rendering in Blender: trace only the chosen pixels, keep the scene intact.

The floor between the recovery library (``solvers``, numpy only) and the faces
(``cvr_addon``). Despite the name it holds no ``bpy.types.Operator``: those are in
``cvr_addon.operators``; this package is what they call. A pixel's journey
through it:

- ``render/``: a mask from ``solvers.masks`` becomes sparse passes. ``sparse.py``
  chooses a back-end (``camera_backend``: a compact render through an OSL camera;
  ``grid_backend``: a low-resolution lattice; ``mask_backend``: the full frame,
  masked) and renders from a temporary copy of the scene (``scene_state``);
  ``render_passes`` runs Cycles once and reads every pass back; ``calibration``
  checks the sparse camera once per Blender build; ``guides`` renders the albedo
  guide and ``adaptive`` a second, targeted pass.
- ``denoise.py`` (OpenImageDenoise through the compositor) and ``advice.py``
  (whether to denoise a lattice before recovering it).
- ``compressive_frame.py``: one frame from render to recovered passes.
- ``write_frames.py``: recovered frames and sparse-render files on disk.
- ``jobs/``: long work as cancellable units stepped by a timer: ``frame_jobs``
  (in this Blender), ``background_job`` with ``background_blender`` and
  ``background_child`` (the pixels rendered by a second Blender), and
  ``recovery_thread`` (the recovery off the main thread).
- ``errors.py``: every error type this floor raises.

Everything needs ``bpy`` at call time only; it is imported inside functions so
that the package imports where Blender is absent.
"""

from .compressive_frame import CompressiveFrame, render_compressive, render_samples
from .errors import BackgroundRenderError, RecoveryCancelled, RenderCancelled, SparseRenderError
from .jobs.background_blender import blender_executable
from .render.sparse import BACKENDS, SparseRender, choose_backend, frame_shape, refine, render_sparse, upscale_lattice
from .write_frames import save_sparse, sparse_path, sparse_settings, write_frame

__all__ = [
    "BACKENDS", "BackgroundRenderError", "CompressiveFrame", "RecoveryCancelled", "RenderCancelled", "SparseRender",
    "SparseRenderError", "blender_executable", "choose_backend", "frame_shape", "refine", "render_compressive",
    "render_samples", "render_sparse", "save_sparse", "sparse_path", "sparse_settings", "upscale_lattice",
    "write_frame",
]
