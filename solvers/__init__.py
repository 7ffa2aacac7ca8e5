"""Recovery library: pure numpy / scipy, importable without ``bpy``.

A pixel's journey: :mod:`~.masks` chooses the pixels to render, the renderer
fills them in, :func:`recover` (or :func:`upscale`) estimates the rest with one
of the methods of Liu and Alim, "Compressive Volume Rendering" (2015), and
:mod:`~.metrics` measures the result. :mod:`~.image_io` reads and writes the
files.
"""

from .masks import DISTRIBUTIONS, grid_mask, lps_mask, lps_order, make_mask, poisson_mask, random_mask
from .metrics import delta_e_luv, display_psnr, error_image, evaluate, psnr, ssim
from .passes import combined_channels, combined_rgb, pass_groups, recover_channels, recover_sparse
from .recover import METHODS, method_options, place_on_lattice, recover, upscale

__all__ = [
    "DISTRIBUTIONS", "METHODS",
    "grid_mask", "lps_mask", "lps_order", "make_mask", "poisson_mask", "random_mask",
    "recover", "upscale", "place_on_lattice", "method_options",
    "pass_groups", "recover_channels", "recover_sparse", "combined_channels", "combined_rgb",
    "psnr", "display_psnr", "ssim", "delta_e_luv", "error_image", "evaluate",
]
