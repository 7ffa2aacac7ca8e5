"""Recovery library: pure numpy / scipy, importable without ``bpy``.

A pixel's journey: :mod:`~.masks` chooses the pixels to render, the renderer
fills them in, :func:`recover` (or :func:`upscale`) estimates the rest with one
of the methods of Liu and Alim, "Compressive Volume Rendering" (2015), and
:mod:`~.metrics` measures the result. :mod:`~.io` reads and writes the files.

Layout
------
- ``masks``, ``recover``, ``passes``, ``metrics``: the public functions below.
- ``methods/``: one module per recovery method (``ss``, ``tv``, ``cs_wavelet``,
  ``cs_gradient``, ``triharmonic``, ``hybrid``, ``auto``, ``guides``), each with
  the problem it solves in its docstring. Call them through :func:`recover`.
- ``noise`` (how far to trust each sample) and ``perceptual`` (the domain colour
  is recovered in): models the methods share.
- ``io/``: image files (``image_io``) and sparse-render files (``sparse_file``).
- ``synthetic``: deterministic test images for tests and benchmarks.
- ``_numerics/``: internal numerical helpers (linear operators, filters,
  conjugate gradients, PDHG, fills, threading); not part of the API.

Examples
--------
Upscale a low-resolution frame by 2 and measure it against the full one:

>>> from cvr import solvers
>>> full = solvers.synthetic.volume_image((64, 96))
>>> upscaled = solvers.upscale(full[::2, ::2], 2)
>>> upscaled.shape == full.shape, bool(solvers.display_psnr(full, upscaled) > 30)
(True, True)
"""

from . import synthetic
from .io.image_io import ImageIOError, read_image, read_mask, write_image, write_mask
from .io.sparse_file import SparseFile, SparseFileError, read_sparse, write_sparse
from .masks import (DISTRIBUTIONS, grid_mask, lattice_in, lattice_mask, lps_mask, lps_order, make_mask, poisson_mask,
                    random_mask)
from .methods.guides import guide_gain, guided_recover
from .metrics import delta_e_luv, display_psnr, error_image, evaluate, psnr, ssim
from .passes import combined_channels, combined_rgb, pass_groups, recover_channels, recover_sparse
from .recover import METHODS, method_options, place_on_lattice, recover, upscale

__all__ = [
    # which pixels to render
    "DISTRIBUTIONS", "grid_mask", "lattice_mask", "lattice_in", "lps_mask", "lps_order", "make_mask", "poisson_mask",
    "random_mask",
    # recovery
    "METHODS", "recover", "upscale", "place_on_lattice", "method_options", "guided_recover", "guide_gain",
    "pass_groups", "recover_channels", "recover_sparse", "combined_channels", "combined_rgb",
    # error measures
    "psnr", "display_psnr", "ssim", "delta_e_luv", "error_image", "evaluate",
    # files
    "ImageIOError", "read_image", "write_image", "read_mask", "write_mask",
    "SparseFile", "SparseFileError", "read_sparse", "write_sparse",
    # test images
    "synthetic",
]
