"""What a sparse render of 25% of the pixels costs against the full frame, per back-end, at 960x540 and 1080p.

    .venv/bin/python benchmarks/render_cost.py             # the demo volume at 960x540 and 1920x1080
    .venv/bin/python benchmarks/render_cost.py --quick     # 192x108: checks the script works
    options: --samples S --out PATH

Each of the full frame (mask back-end), the 2x2 lattice (grid back-end) and 25% LPS (the sparse camera) is
rendered at 1 and at ``--samples`` samples per pixel, and the whole ``render_sparse`` call timed (copy of
the scene, shader compile, mapping, render, EXR write and read). Two sample counts split each time into a
fixed part and a part per sample: ``T(s) = fixed + s * per_sample``. Each time at ``--samples`` is also given
as a ratio to the full frame's, rendered in the same process.

Writes docs/benchmarks/render_cost.md (with ``--quick``: bench_out/render_cost.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cvr import operators
from cvr.operators.render import calibration
from cvr.operators import demo_scene

sys.path.insert(0, str(Path(__file__).parent))

import report  # noqa: E402

#: (label, render_sparse arguments)
RENDERS = [("full frame", dict(fraction=1.0, backend="mask")),
           ("25% lattice, grid back-end", dict(fraction=0.25, distribution="grid", backend="grid")),
           ("25% LPS, sparse camera", dict(fraction=0.25, distribution="lps", backend="camera"))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--quick", action="store_true")
    report.add_out_option(parser, "render_cost")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "Render cost per back-end: 25% of the pixels against the full frame",
                        "Seconds of the whole `render_sparse` call for the full frame, the 2x2 lattice (grid "
                        "back-end) and 25% LPS (sparse camera) on the demo volume, split into a fixed part and a "
                        "part per sample, and each as a ratio to the full frame rendered in the same process.",
                        argv)
    sizes = [(192, 108)] if args.quick else [(960, 540), (1920, 1080)]
    calibration.run_calibration()  # once per Blender build, not part of a render's cost
    lines = [f"The demo volume, Cycles on the CPU; seconds of the whole `render_sparse` call at 1 and "
             f"{args.samples} samples per pixel, split as T(s) = fixed + s * per sample; the last column is the "
             f"ratio to the full frame at {args.samples} spp, same size.", "",
             f"| size | render | 1 spp | {args.samples} spp | fixed | per sample | time / full at {args.samples} spp |",
             "|---|---|---|---|---|---|---|"]
    for width, height in sizes:
        scene = demo_scene.build_demo_scene(width=width, height=height, samples=args.samples)
        full = None
        for label, options in RENDERS:
            one = operators.render_sparse(scene, samples=1, **options).seconds
            many = operators.render_sparse(scene, samples=args.samples, **options).seconds
            per_sample = (many - one) / (args.samples - 1)
            full = many if full is None else full
            lines.append(f"| {width}x{height} | {label} | {one:.2f} | {many:.2f} | {one - per_sample:.2f} | "
                         f"{per_sample:.3f} | {many / full:.3f} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    run.write(report.output_path(args.out, args.quick, "render_cost"), text)


if __name__ == "__main__":
    main()
