"""The adaptive second pass: the same pixel count, part of it placed where the first recovery is least certain.

    .venv/bin/python benchmarks/adaptive.py             # three surface scenes and the volume at 480x270
    .venv/bin/python benchmarks/adaptive.py --quick     # the hard-edged scene at 240x136: checks the script works
    options: --out PATH

For each scene, 25% of the pixels at the scene's samples: all LPS in one render, against a first LPS pass
of 15% or 20% and the rest placed by ``operators.render.adaptive.adaptive_refine``; SS recovers each; display PSNR
against the reference of benchmarks/equal_time.py (cached in bench_out/renders), seconds of both renders
and the first recovery included, and their ratio to the one-pass render's (same process).

Writes docs/benchmarks/adaptive.md (with ``--quick``: bench_out/adaptive.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from cvr import operators, solvers  # noqa: E402
from cvr.operators.render.adaptive import adaptive_refine  # noqa: E402
import paper_scenes  # noqa: E402
import report  # noqa: E402
from equal_time import psnr_cells, quick_run, reference  # noqa: E402
from paper import timed  # noqa: E402

FULL = [("hard-edged", 480, 270, 16, 512), ("path traced", 480, 270, 64, 1024),
        ("high-frequency texture", 480, 270, 16, 512), ("smooth volume", 480, 270, 32, 256)]
QUICK = [("hard-edged", 240, 136, 8, 128)]
TOTAL = 0.25


def main(argv=None):
    args, cache = quick_run(__doc__, "adaptive", argv)
    run = report.Report(__file__, "The adaptive second pass",
                        "Display and linear PSNR against seconds of 25% of the pixels rendered as LPS in one "
                        "pass, or as a first LPS pass and the rest placed where its recovery is least certain "
                        "(`adaptive_refine`), recovered by SS.", argv)
    lines = ["PSNR against each scene's converged reference; seconds of the render(s) and the recovery (the "
             "first recovery included), and their ratio to the one-pass 25% LPS of the same scene.", "",
             "| scene | pixels | display PSNR | PSNR | seconds | time / one pass |", "|---|---|---|---|---|---|"]
    for name, width, height, samples, reference_samples in (QUICK if args.quick else FULL):
        scene, ref = reference(paper_scenes.SCENES[name], name, width, height, reference_samples, cache, print)
        scene.cycles.samples = samples
        base = None
        for first_fraction in (TOTAL, 0.20, 0.15):
            first = operators.render_sparse(scene, first_fraction, distribution="lps")
            seconds = first.seconds
            sparse = first
            if first_fraction < TOTAL:
                sparse = adaptive_refine(scene, first, TOTAL - first_fraction)
                seconds += sparse.seconds
            recovered, recovery = timed(solvers.recover_channels, sparse.pixels, sparse.channels, sparse.mask, "ss")
            rgb = solvers.combined_rgb(recovered, sparse.channels)
            label = "25% LPS" if first_fraction == TOTAL else (
                f"{first_fraction:.0%} LPS + {TOTAL - first_fraction:.0%} adaptive")
            total = seconds + recovery
            base = total if base is None else base
            lines.append(f"| {name} {width}x{height}, {samples} spp | {label} | {psnr_cells(ref, rgb)} | "
                         f"{total:.1f} | {total / base:.2f} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    run.write(report.output_path(args.out, args.quick, "adaptive"), text)


if __name__ == "__main__":
    main()
