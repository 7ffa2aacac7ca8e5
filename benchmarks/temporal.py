"""Temporal stability: does a compressively rendered animation flicker more than a full render?

    .venv/bin/python benchmarks/temporal.py             # the demo volume, 240x136, 8 frames
    .venv/bin/python benchmarks/temporal.py --quick     # 64x36, 3 frames: checks the script works
    options: --frames N --width W --height H --samples S --reference-factor K --fraction F --out PATH

A camera pans across the demo volume. Each frame is rendered in full, with 25%
of its pixels through the sparse camera using the same LPS ordering every
frame ("fixed") or an ordering offset by the frame number ("varying"), with
the same ordering at 1/fraction times the samples (the full render's cost), and at
``--reference-factor`` times the samples as the reference. Flicker of a
sequence X against the reference R is the mean absolute change of its error
from one frame to the next, mean |(X_t - R_t) - (X_t-1 - R_t-1)|: what the eye
sees as shimmer on top of the real motion. Also measured: PSNR against the
reference, averaged over the frames, and the seconds per frame of each sequence
(render and recovery) against the full render's, in the same process.

Writes docs/benchmarks/temporal.md (with ``--quick``: bench_out/temporal.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from cvr import operators, solvers
from cvr.operators import demo_scene

sys.path.insert(0, str(Path(__file__).parent))

import report  # noqa: E402


def flicker(sequence, reference) -> float:
    errors = [x - r for x, r in zip(sequence, reference)]
    return float(np.mean([np.abs(b - a).mean() for a, b in zip(errors, errors[1:])]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--width", type=int, default=240)
    parser.add_argument("--height", type=int, default=136)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--reference-factor", type=int, default=8)
    parser.add_argument("--fraction", type=float, default=0.25)
    parser.add_argument("--quick", action="store_true")
    report.add_out_option(parser, "temporal")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "Temporal stability of a compressively rendered animation",
                        "How much a sequence rendered from a fraction of its pixels flickers against a full "
                        "render of the same samples, frame to frame, on a camera pan across the demo volume; "
                        "PSNR and seconds per frame beside it.", argv)
    if args.quick:
        args.frames, args.width, args.height, args.samples, args.reference_factor = 3, 64, 36, 4, 2

    scene = demo_scene.build_demo_scene(width=args.width, height=args.height, samples=args.samples)
    camera = scene.camera
    start = camera.location.copy()
    for frame in range(1, args.frames + 1):
        camera.location.x = start.x + 0.06 * (frame - 1)
        camera.keyframe_insert("location", frame=frame)
    sequences = {"reference": [], "full": [], "fixed": [], "varying": [], "equal_time": []}
    seconds = {name: [] for name in sequences}
    equal_samples = int(round(args.samples / args.fraction))
    for frame in range(1, args.frames + 1):
        scene.frame_set(frame)
        ref = operators.render_sparse(scene, 1.0, backend="mask", samples=args.samples * args.reference_factor)
        sequences["reference"].append(solvers.combined_rgb(ref.pixels, ref.channels))
        full = operators.render_sparse(scene, 1.0, backend="mask")
        sequences["full"].append(solvers.combined_rgb(full.pixels, full.channels))
        seconds["full"].append(full.seconds)
        for name, seed, samples in (("fixed", 0, None), ("varying", frame, None), ("equal_time", 0, equal_samples)):
            frame_result = operators.render_compressive(scene, fraction=args.fraction, seed=seed, method="ss",
                                                        samples=samples)
            sequences[name].append(solvers.combined_rgb(frame_result.recovered, frame_result.channels))
            seconds[name].append(frame_result.render_seconds + frame_result.recovery_seconds)
        print(f"frame {frame} done", flush=True)

    reference = sequences["reference"]
    peak = float(max(r.max() for r in reference))
    lines = [f"Demo volume {args.width}x{args.height}, camera pan over {args.frames} frames, {args.samples} samples, "
             f"{args.fraction:.0%} of the pixels (LPS, sparse camera, SS); reference "
             f"{args.samples * args.reference_factor} samples. Flicker: the mean absolute change of the error against the reference from one frame to the "
             "next; seconds: render and recovery per frame, the mean over the frames.", "",
             "| sequence | flicker | flicker / full render's | mean PSNR (dB) | seconds per frame | time / full |",
             "|---|---|---|---|---|---|"]
    base = flicker(sequences["full"], reference)
    base_seconds = float(np.mean(seconds["full"]))
    for name in ("full", "fixed", "varying", "equal_time"):
        value = flicker(sequences[name], reference)
        psnr = np.mean([solvers.psnr(r, x, data_range=peak) for r, x in zip(reference, sequences[name])])
        label = {"full": "full render", "fixed": "compressive, same ordering every frame",
                 "varying": "compressive, ordering offset by the frame",
                 "equal_time": f"compressive, same ordering, {equal_samples} samples (the full render's time)"}[name]
        per_frame = float(np.mean(seconds[name]))
        lines.append(f"| {label} | {value:.5f} | {value / base:.2f} | {psnr:.2f} | {per_frame:.2f} | "
                     f"{per_frame / base_seconds:.2f} |")
    text = "\n".join(lines)
    print()
    print(text)
    run.write(report.output_path(args.out, args.quick, "temporal"), text)


if __name__ == "__main__":
    main()
