"""One lattice or a union of shifted lattices for the denoise mode? Display PSNR against seconds.

    .venv/bin/python benchmarks/lattices.py           # the 960x540 volume, budgets 4, 16, 64 (about 7 minutes)
    .venv/bin/python benchmarks/lattices.py --quick   # a 240x136 volume, one budget

A budget of ``s`` samples per pixel of the full frame, spent on a fraction ``f`` of the pixels at
``s / f`` samples each:

- 25%: the 2x2 lattice (grid back-end), denoised by Cycles, SS (``cvr render --denoise on``: (e) of
  benchmarks/equal_time.py);
- 50%: two shifted 2x2 lattices (a quincunx, two low-resolution renders), each denoised, SS;
- 50%: the same two lattices as rendered, and 50% LPS (the sparse camera) as rendered, recovered by
  the default (``auto``);
- 75%: three shifted lattices, each denoised, SS.

Against the reference of benchmarks/equal_time.py (cached in bench_out/renders); seconds of the
render(s) and the recovery.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from cvr import operators, solvers  # noqa: E402
import paper_scenes  # noqa: E402
from equal_time import psnr_cells, quick_run, reference  # noqa: E402
from paper import timed  # noqa: E402

FULL = ("smooth volume", 960, 540, (4, 16, 64), 256)
QUICK = ("smooth volume", 240, 136, (4,), 64)
#: (label, fraction, distribution, denoise, method)
OPTIONS = [
    ("25%, one lattice, denoised", 0.25, "grid", True, "ss"),
    ("50%, two lattices, denoised", 0.5, "grid", True, "ss"),
    ("50%, two lattices as rendered", 0.5, "grid", False, "auto"),
    ("50% LPS as rendered", 0.5, "lps", False, "auto"),
    ("75%, three lattices, denoised", 0.75, "grid", True, "ss"),
]


def main(argv=None):
    args, cache = quick_run(__doc__, argv)
    name, width, height, budgets, reference_samples = QUICK if args.quick else FULL
    scene, ref = reference(paper_scenes.SCENES[name], name, width, height, reference_samples, cache, print)
    lines = [f"{name} {width}x{height}, reference {reference_samples} spp", "",
             "| budget (spp) | pixels | samples each | seconds | display PSNR | PSNR |", "|---|---|---|---|---|---|"]
    for budget in budgets:
        for label, fraction, distribution, denoise, method in OPTIONS:
            samples = max(1, int(round(budget / fraction)))
            sparse = operators.render_sparse(scene, fraction, distribution=distribution, samples=samples,
                                             denoise=denoise)
            recovered, recovery = timed(solvers.recover_sparse, sparse, method)
            rgb = solvers.combined_rgb(recovered, sparse.channels)
            lines.append(f"| {budget} | {label} | {samples} | {sparse.seconds + recovery:.1f} | "
                         f"{psnr_cells(ref, rgb)} |")
            print(lines[-1], flush=True)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
