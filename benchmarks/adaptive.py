"""The adaptive second pass: the same pixel count, part of it placed where the first recovery is least certain.

    .venv/bin/python benchmarks/adaptive.py           # three surface scenes and the volume at 480x270
    .venv/bin/python benchmarks/adaptive.py --quick   # the hard-edged scene at 240x136

For each scene, 25% of the pixels at the scene's samples: all LPS in one render, against a first LPS pass
of 15% or 20% and the rest placed by ``operators.render.adaptive.adaptive_refine``; SS recovers each; display PSNR
against the reference of benchmarks/equal_time.py (cached in bench_out/renders), seconds of both renders
and the first recovery included.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from cvr import operators, solvers  # noqa: E402
from cvr.operators.render.adaptive import adaptive_refine  # noqa: E402
import paper_scenes  # noqa: E402
from equal_time import psnr_cells, quick_run, reference  # noqa: E402
from paper import timed  # noqa: E402

FULL = [("hard-edged", 480, 270, 16, 512), ("path traced", 480, 270, 64, 1024),
        ("high-frequency texture", 480, 270, 16, 512), ("smooth volume", 480, 270, 32, 256)]
QUICK = [("hard-edged", 240, 136, 8, 128)]
TOTAL = 0.25


def main(argv=None):
    args, cache = quick_run(__doc__, argv)
    lines = ["| scene | pixels | display PSNR | PSNR | seconds |", "|---|---|---|---|---|"]
    for name, width, height, samples, reference_samples in (QUICK if args.quick else FULL):
        scene, ref = reference(paper_scenes.SCENES[name], name, width, height, reference_samples, cache, print)
        scene.cycles.samples = samples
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
            lines.append(f"| {name} {width}x{height}, {samples} spp | {label} | {psnr_cells(ref, rgb)} | "
                         f"{seconds + recovery:.1f} |")
            print(lines[-1], flush=True)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
