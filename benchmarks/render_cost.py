"""What a sparse render of 25% of the pixels costs against the full frame, per back-end, at 960x540 and 1080p.

    .venv/bin/python benchmarks/render_cost.py           # the demo volume at 960x540 and 1920x1080 (about 5 minutes)
    .venv/bin/python benchmarks/render_cost.py --quick   # 192x108

Each of the full frame (mask back-end), the 2x2 lattice (grid back-end) and 25% LPS (the sparse camera) is
rendered at 1 and at ``--samples`` samples per pixel, and the whole ``render_sparse`` call timed (copy of
the scene, shader compile, mapping, render, EXR write and read). Two sample counts split each time into a
fixed part and a part per sample: ``T(s) = fixed + s * per_sample``.
"""

from __future__ import annotations

import argparse

from cvr import operators
from cvr.operators.render import calibration
from cvr.operators import demo_scene

#: (label, render_sparse arguments)
RENDERS = [("full frame", dict(fraction=1.0, backend="mask")),
           ("25% lattice, grid back-end", dict(fraction=0.25, distribution="grid", backend="grid")),
           ("25% LPS, sparse camera", dict(fraction=0.25, distribution="lps", backend="camera"))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    sizes = [(192, 108)] if args.quick else [(960, 540), (1920, 1080)]
    import bpy

    calibration.run_calibration()  # once per Blender build, not part of a render's cost
    lines = [f"Blender {bpy.app.version_string}, the demo volume, CPU; seconds of render_sparse", "",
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
    print("\n".join(lines))


if __name__ == "__main__":
    main()
