"""One lattice or a union of shifted lattices for the denoise mode? Display PSNR against seconds.

    .venv/bin/python benchmarks/lattices.py             # the 960x540 volume, budgets 4, 16, 64
    .venv/bin/python benchmarks/lattices.py --quick     # a 240x136 volume, one budget: checks the script works
    options: --out PATH

A budget of ``s`` samples per pixel of the full frame, spent on a fraction ``f`` of the pixels at
``s / f`` samples each:

- 25%: the 2x2 lattice (grid back-end), denoised by Cycles, SS (``cvr render --denoise on``: (e) of
  benchmarks/equal_time.py);
- 50%: two shifted 2x2 lattices (a quincunx, two low-resolution renders), each denoised, SS;
- 50%: the same two lattices as rendered, and 50% LPS (the sparse camera) as rendered, recovered by
  the default (``auto``);
- 75%: three shifted lattices, each denoised, SS.

Against the reference of benchmarks/equal_time.py (cached in bench_out/renders); seconds of the
render(s) and the recovery, and their ratio to the 25% lattice's at the same budget (same process).

Writes docs/benchmarks/lattices.md (with ``--quick``: bench_out/lattices.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from cvr import operators, solvers  # noqa: E402
import paper_scenes  # noqa: E402
import report  # noqa: E402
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
    args, cache = quick_run(__doc__, "lattices", argv)
    run = report.Report(__file__, "One lattice or a union of shifted lattices for the denoise mode",
                        "Display and linear PSNR against seconds for a budget of samples per full-frame pixel "
                        "spent on one 2x2 lattice, two or three shifted lattices (each denoised by Cycles, then "
                        "SS), or 50% as rendered, on the smooth volume.", argv)
    name, width, height, budgets, reference_samples = QUICK if args.quick else FULL
    scene, ref = reference(paper_scenes.SCENES[name], name, width, height, reference_samples, cache, print)
    lines = [f"The {name} at {width}x{height}; PSNR against a {reference_samples}-spp reference (no denoising); "
             "seconds of the render(s) and the recovery, and their ratio to the 25% lattice's at the same budget.",
             "",
             "| budget (spp) | pixels | samples each | seconds | time / 25% lattice | display PSNR | PSNR |",
             "|---|---|---|---|---|---|---|"]
    for budget in budgets:
        base = None
        for label, fraction, distribution, denoise, method in OPTIONS:
            samples = max(1, int(round(budget / fraction)))
            sparse = operators.render_sparse(scene, fraction, distribution=distribution, samples=samples,
                                             denoise=denoise)
            recovered, recovery = timed(solvers.recover_sparse, sparse, method)
            rgb = solvers.combined_rgb(recovered, sparse.channels)
            seconds = sparse.seconds + recovery
            base = seconds if base is None else base
            lines.append(f"| {budget} | {label} | {samples} | {seconds:.1f} | {seconds / base:.2f} | "
                         f"{psnr_cells(ref, rgb)} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines)
    print(text)
    run.write(report.output_path(args.out, args.quick, "lattices"), text)


if __name__ == "__main__":
    main()
