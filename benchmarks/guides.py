"""The albedo guide on surfaces: denoise-then-recover with and without it, against a denoised full render.

    .venv/bin/python benchmarks/guides.py             # four surface scenes at 480x270, budgets 4 and 16
    .venv/bin/python benchmarks/guides.py --quick     # the diffuse texture at 160x90, one budget
    options: --out PATH

A budget of ``s`` samples per full-frame pixel: (b) the full frame at ``s`` samples denoised by Cycles;
(e) the 25% lattice at ``4 s`` samples denoised at its resolution, then SS (``cvr render --denoise on``);
(e) with a full-resolution albedo guide of 4 or 16 samples (``--guides on``), its render charged to the
frame. Seconds: the whole ``render_compressive`` call (renders, guide, recovery), and their ratio to (b)'s
at the same budget (same process). Display and linear PSNR against the references of
benchmarks/equal_time.py (cached in bench_out/renders).

Writes docs/benchmarks/guides.md (with ``--quick``: bench_out/guides.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from cvr import operators, solvers  # noqa: E402
import paper_scenes  # noqa: E402
import report  # noqa: E402
from equal_time import psnr_cells, quick_run, reference, rgb  # noqa: E402

BUILDERS = {**paper_scenes.SCENES, "diffuse texture": paper_scenes.diffuse_texture}
#: (scene, width, height, budgets, reference samples)
FULL = [("diffuse texture", 480, 270, (4, 16), 512), ("hard-edged", 480, 270, (4, 16), 512),
        ("path traced", 480, 270, (4, 16), 1024), ("high-frequency texture", 480, 270, (4, 16), 512)]
QUICK = [("diffuse texture", 160, 90, (4,), 128)]
GUIDE_SAMPLES = (4, 16)


def main(argv=None):
    args, cache = quick_run(__doc__, "guides", argv)
    run = report.Report(__file__, "The albedo guide on surfaces",
                        "Display and linear PSNR against seconds of denoise-then-recover (the 25% lattice, "
                        "denoised by Cycles, then SS) with and without a full-resolution albedo guide, against "
                        "the full frame denoised by Cycles at the same budget, on surface scenes.", argv)
    lines = ["PSNR against each scene's converged reference (no denoising); seconds of the whole render "
             "(renders, guide, recovery), and their ratio to (b)'s at the same budget.", "",
             "| scene | budget (spp) | option | seconds | time / (b) | display PSNR | PSNR |",
             "|---|---|---|---|---|---|---|"]
    for name, width, height, budgets, reference_samples in (QUICK if args.quick else FULL):
        scene, ref = reference(BUILDERS[name], name, width, height, reference_samples, cache, print)

        def row(budget, option, image, seconds, base):
            lines.append(f"| {name} {width}x{height} | {budget} | {option} | {seconds:.1f} | {seconds / base:.2f} | "
                         f"{psnr_cells(ref, image)} |")
            print(lines[-1], flush=True)

        for budget in budgets:
            scene.cycles.use_denoising = True
            full = operators.render_sparse(scene, 1.0, backend="mask", samples=budget)
            scene.cycles.use_denoising = False
            row(budget, "(b) full frame + OIDN", rgb(full), full.seconds, full.seconds)
            for guides in (0,) + GUIDE_SAMPLES:
                frame = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss",
                                                     samples=4 * budget, denoise=True, guides=bool(guides),
                                                     guide_samples=guides or 1)
                option = "(e) 25% lattice, OIDN, SS" + (f" + {guides}-spp albedo guide" if guides else "")
                row(budget, option, solvers.combined_rgb(frame.recovered, frame.channels),
                    frame.render_seconds + frame.recovery_seconds, full.seconds)
    text = "\n".join(lines)
    print(text)
    run.write(report.output_path(args.out, args.quick, "guides"), text)


if __name__ == "__main__":
    main()
