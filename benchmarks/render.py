"""Render benchmark: does a sparse Cycles render cost the fraction of the pixels it traces?

    .venv/bin/python benchmarks/render.py             # the demo volume at 640x360, 64 samples
    .venv/bin/python benchmarks/render.py --quick     # 96x54: checks the script works
    options: --width W --height H --samples S --reference-factor K --out PATH

The demo's procedural volume (biased ray marching, short steps: tracing
dominates) is rendered in full and with 10%, 25% and 50% of its pixels (LPS,
camera back-end), all in this process, and the whole ``render_sparse`` call is
timed (shader compile, mapping texture, render, EXR read and scatter included),
each as a ratio to the full render. The recovered frames are scored against a
reference with ``--reference-factor`` times the samples; the reference's own
noise is given beside them (it must sit well below the errors measured). A
regular lattice is also rendered through the camera back-end twice, with the
mapping read from a texture and computed in the shader, to measure what the
texture lookup costs; and the sparse camera's calibration render is checked.

Writes docs/benchmarks/render.md (with ``--quick``: bench_out/render.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from cvr import operators, solvers
from cvr.operators.render import calibration, camera_backend, grid_backend
from cvr.operators import demo_scene
from cvr.operators.render.scene_state import render_copy
from cvr.solvers import masks

sys.path.insert(0, str(Path(__file__).parent))

import report  # noqa: E402

FRACTIONS = (0.10, 0.25, 0.50)


def lattice_render(scene, factor, *, computed):
    """Seconds for the camera back-end on the ``factor`` lattice, mapping from a texture or computed."""
    shape = operators.frame_shape(scene)
    indices = np.flatnonzero(masks.grid_mask(shape, factor).ravel())
    lattice = (factor, grid_backend.lattice_offset(factor)) if computed else None
    start = time.perf_counter()
    with render_copy(scene) as setup:
        values, _ = camera_backend.render_pixels(setup, indices, shape, lattice=lattice)
    return time.perf_counter() - start, values


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=360)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--reference-factor", type=int, default=4)
    parser.add_argument("--quick", action="store_true", help="a small run that only checks the script works")
    report.add_out_option(parser, "render")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "Render cost: does a sparse render cost the fraction of the pixels it traces?",
                        "Seconds of the whole `render_sparse` call for 10%, 25% and 50% of the demo volume's "
                        "pixels (LPS, sparse camera) against the full frame in the same process, and the PSNR "
                        "of their recoveries; the cost of the camera back-end's mapping texture; the sparse "
                        "camera's calibration.", argv)
    if args.quick:
        args.width, args.height, args.samples, args.reference_factor = 96, 54, 4, 2

    import bpy

    blender = f"Blender {bpy.app.version_string}"
    scene = demo_scene.build_demo_scene(width=args.width, height=args.height, samples=args.samples)
    print(f"{blender}; scene: demo volume {args.width}x{args.height}, {args.samples} samples, CPU", flush=True)
    check = calibration.run_calibration()
    print(f"sparse camera calibration: {check.checked} pixels, {check.misplaced} misplaced, {check.seconds:.2f} s",
          flush=True)
    reference_render = operators.render_sparse(scene, 1.0, backend="mask",
                                               samples=args.samples * args.reference_factor)
    reference = solvers.combined_rgb(reference_render.pixels, reference_render.channels)
    peak = float(reference.max())
    full = operators.render_sparse(scene, 1.0, backend="mask")
    print(f"reference ({args.samples * args.reference_factor} samples): {reference_render.seconds:.1f} s; "
          f"full: {full.seconds:.1f} s", flush=True)
    full_psnr = solvers.psnr(reference, solvers.combined_rgb(full.pixels, full.channels), data_range=peak)
    # var(full - reference) = var(full) (1 + 1/factor): the reference's own noise
    reference_noise_psnr = full_psnr + 10 * math.log10(args.reference_factor + 1)

    rows = [("full", 1.0, full.seconds, 1.0, full_psnr, None)]
    for fraction in FRACTIONS:
        sparse = operators.render_sparse(scene, fraction, distribution="lps", backend="camera")
        scores = {}
        for method in ("ss", "tv"):
            recovered = solvers.recover_channels(sparse.pixels, sparse.channels, sparse.mask, method)
            rgb = solvers.combined_rgb(recovered, sparse.channels)
            scores[method] = solvers.psnr(reference, rgb, data_range=peak)
        rows.append((f"LPS {fraction:.0%}", fraction, sparse.seconds, sparse.seconds / full.seconds,
                     scores["ss"], scores["tv"]))
        print(f"{fraction:.0%}: {sparse.seconds:.1f} s, ratio {sparse.seconds / full.seconds:.3f}, "
              f"PSNR SS {scores['ss']:.2f} TV {scores['tv']:.2f}", flush=True)

    factor = 2
    texture_s, texture_values = lattice_render(scene, factor, computed=False)
    computed_s, computed_values = lattice_render(scene, factor, computed=True)
    texture_again_s, _ = lattice_render(scene, factor, computed=False)
    lattice = np.flatnonzero(masks.grid_mask(full.shape, factor).ravel())
    lattice_pixels = solvers.combined_rgb(full.pixels, full.channels).reshape(-1, 3)[lattice]
    texture_error = float(np.abs(texture_values[:, :3] - lattice_pixels).mean())
    computed_error = float(np.abs(computed_values[:, :3] - lattice_pixels).mean())

    lines = [
        f"Demo volume {args.width}x{args.height}, {args.samples} samples per pixel, Cycles on the CPU. "
        f"Reference: {args.samples * args.reference_factor} samples; its own noise is at "
        f"{reference_noise_psnr:.1f} dB PSNR.",
        "",
        "| render | fraction | seconds | time / full | PSNR SS (dB) | PSNR TV (dB) |",
        "|---|---|---|---|---|---|",
    ]
    for name, fraction, seconds, ratio, ss, tv in rows:
        tv_text = "" if tv is None else f"{tv:.2f}"
        lines.append(f"| {name} | {fraction:.2f} | {seconds:.1f} | {ratio:.3f} | {ss:.2f} | {tv_text} |")
    ratio25 = dict((r[1], r[3]) for r in rows)[0.25]
    lines += [
        "",
        f"Target at 25%: time / full <= 0.30 -> {ratio25:.3f} ({'met' if ratio25 <= 0.30 else 'NOT met'}).",
        "",
        f"Mapping for a 1/{factor * factor} lattice through the camera back-end: texture {texture_s:.1f} s "
        f"(again: {texture_again_s:.1f} s), computed in the shader {computed_s:.1f} s "
        f"(ratio {computed_s / min(texture_s, texture_again_s):.3f}); mean difference from the full render "
        f"at those pixels: texture {texture_error:.2g}, computed {computed_error:.2g} (Monte-Carlo noise).",
        "",
        f"The sparse camera's calibration render (once per Blender build): {check.seconds:.2f} s, "
        f"{check.misplaced} of {check.checked} pixels misplaced.",
    ]
    text = "\n".join(lines)
    print()
    print(text)
    run.write(report.output_path(args.out, args.quick, "render"), text)


if __name__ == "__main__":
    main()
