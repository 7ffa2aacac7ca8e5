"""The recovery methods, one module each; :func:`solvers.recover` dispatches to them.

``ss`` (the variational spline), ``tv`` (total variation), ``cs_wavelet`` and
``cs_gradient`` (the paper's compressed-sensing baselines), ``triharmonic`` (an
exact third-order interpolant), ``hybrid`` (the spline where the samples are
smooth, TV where they are not), ``auto`` (the method that best predicts held-out
samples of the frame) and ``guides`` (texture from an albedo guide, shading
from the samples, around any of the others).
"""
