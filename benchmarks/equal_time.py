"""Is the frame better for the same time? Display PSNR against seconds, every render timed.

    .venv/bin/python benchmarks/equal_time.py           # the full run (long); writes docs/evaluation/
    .venv/bin/python benchmarks/equal_time.py --quick   # one small volume, one budget; bench_out/equal-time/
    options: --out FOLDER, and --only WxH, --scene NAME, --budgets 32,64 to rerun a part and keep the
    rest of the last run's rows (from equal_time.json in the output folder)

A budget of ``s`` samples per pixel of the full frame is spent five ways:

- (a) the full frame at ``s`` samples;
- (b) (a) denoised by Cycles (OpenImageDenoise, albedo and normal): what a user does instead;
- (c) half resolution at ``4 s`` samples, upscaled by OpenImageIO's lanczos3;
- (d) compressive: 25% of the pixels (LPS, the sparse camera) at ``4 s`` samples, SS;
- (e) denoise, then recover: the 2x2 lattice (25%, the grid back-end) at ``4 s`` samples, denoised by
  Cycles at that resolution, then SS (``cvr render --denoise on``);
- (f) on surfaces, (e) with a full-resolution albedo guide of 16 samples, its render in the time
  (``cvr render --denoise on --guides on``).

Each is scored against a reference of many samples and no denoising (the samples are in the
table's heading). Seconds are wall time of the render and the recovery in this
process, on the same machine one after the other. For each (b) the cheapest (e) at least as good
in display PSNR is found and the ratio of their times given.

Writes equal_time.md (the header of ``report``, then the tables), equal_time.json and equal_time.png to
the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import bpy  # noqa: E402

from cvr import operators, solvers  # noqa: E402
from cvr.operators import advice  # noqa: E402
from paper import oiio_upscale, timed  # noqa: E402
import paper_scenes  # noqa: E402
import report  # noqa: E402

#: (scene, width, height, budgets, reference samples)
FULL = [
    ("smooth volume", 960, 540, (0.25, 0.5, 2, 4, 8, 16, 32, 64), 256),
    ("smooth volume", 1920, 1080, (2, 4, 8), 128),
    ("hard-edged", 960, 540, (4, 16), 512),
    ("path traced", 960, 540, (16, 64), 1024),
    ("high-frequency texture", 960, 540, (4, 16), 512),
]
QUICK = [("smooth volume", 240, 136, (4,), 64)]


def rgb(render):
    return solvers.combined_rgb(render.pixels, render.channels)


def reference(build, name, width, height, samples, cache: Path, log):
    """The converged frame (cached per Blender version) and the PSNR of one half-sample render against it."""
    path = cache / f"{name.replace(' ', '_')}-{width}x{height}-{samples}spp-{bpy.app.version_string}.npy"
    scene = build(width, height, samples)
    # as a user's scene: paper_scenes stores Cycles' denoising passes for benchmarks/paper.py, and every
    # sparse render here would recover them too (a large part of (e)'s recovery time)
    for layer in scene.view_layers:
        layer.cycles.denoising_store_passes = False
    if not path.exists():
        full = operators.render_sparse(scene, 1.0, backend="mask")
        np.save(path, rgb(full))
        log(f"  reference {name}: {samples} spp in {full.seconds:.0f} s")
    image = np.load(path)
    return scene, image


def quick_run(description: str, name: str, argv=None):
    """``(args, cache)`` of a benchmark whose options are ``--quick`` and ``--out`` (its Markdown, see
    ``report.output_path``; ``name`` is the script's); ``cache`` holds the references."""
    parser = argparse.ArgumentParser(description=description.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small run that only checks the script works")
    report.add_out_option(parser, name)
    args = parser.parse_args(argv)
    cache = Path("bench_out/renders")
    cache.mkdir(parents=True, exist_ok=True)
    return args, cache


def psnr_cells(ref, image) -> str:
    """The display and linear PSNR of ``image`` against ``ref`` (peak: its largest value) as two table cells."""
    return (f"{solvers.display_psnr(ref, image):.2f} | "
            f"{solvers.psnr(ref, image, data_range=float(ref.max())):.2f}")


def options(scene, budget: float):
    """``{option: (image, seconds)}`` for one budget (samples per pixel of the full frame). Below 1 the full
    frame cannot follow: (a) and (b) render 1 sample, and cost more than the budget."""
    out = {}
    whole = max(1, int(round(budget)))
    quarter = max(1, int(round(4 * budget)))
    full = operators.render_sparse(scene, 1.0, backend="mask", samples=whole)
    out["(a) full frame"] = (rgb(full), full.seconds)
    scene.cycles.use_denoising = True
    denoised = operators.render_sparse(scene, 1.0, backend="mask", samples=whole)
    scene.cycles.use_denoising = False
    out["(b) full frame + OIDN"] = (rgb(denoised), denoised.seconds)
    h, w = operators.frame_shape(scene)
    half = operators.render_sparse(scene, 0.25, distribution="grid", backend="grid", samples=quarter)
    lowres = rgb(half)[0::2, 0::2]
    upscaled, seconds = timed(oiio_upscale, lowres, 2, (h, w))
    out["(c) half res + lanczos3"] = (upscaled, half.seconds + seconds)
    sparse = operators.render_sparse(scene, 0.25, distribution="lps", samples=quarter)
    recovered, seconds = timed(solvers.recover_channels, sparse.pixels, sparse.channels, sparse.mask, "ss")
    out["(d) 25% LPS + SS"] = (solvers.combined_rgb(recovered, sparse.channels), sparse.seconds + seconds)
    lattice = operators.render_sparse(scene, 0.25, distribution="grid", samples=quarter, denoise=True)
    recovered, seconds = timed(solvers.recover_sparse, lattice, "ss")
    out["(e) 25% lattice, OIDN, SS"] = (solvers.combined_rgb(recovered, lattice.channels), lattice.seconds + seconds)
    if not advice.is_volume_scene(scene):
        guided = operators.render_sparse(scene, 0.25, distribution="grid", samples=quarter, denoise=True,
                                         guides=True, guide_samples=16)
        recovered, seconds = timed(solvers.recover_sparse, guided, "ss")
        out["(f) (e) + 16-spp albedo guide"] = (solvers.combined_rgb(recovered, guided.channels),
                                               guided.seconds + seconds)
    return out


def run(scenes: list, cache: Path, log) -> list[dict]:
    rows = []
    for name, width, height, budgets, samples in scenes:
        scene, ref = reference(paper_scenes.SCENES[name], name, width, height, samples, cache, log)
        peak = float(ref.max())
        for budget in budgets:
            for option, (image, seconds) in options(scene, budget).items():
                rows.append({"scene": name, "size": f"{width}x{height}", "budget": budget, "option": option,
                             "seconds": round(seconds, 2), "display_psnr": round(solvers.display_psnr(ref, image), 2),
                             "psnr": round(solvers.psnr(ref, image, data_range=peak), 2)})
                log(f"  {name} {width}x{height} s={budget:>4} {option:<28} {seconds:6.1f} s  "
                    f"{rows[-1]['display_psnr']:6.2f} dB display  {rows[-1]['psnr']:6.2f} dB linear")
    return rows


def against_b(rows) -> list[dict]:
    """For each (b): the cheapest (e) of the same scene at least as good in display PSNR, and the time ratio."""
    out = []
    for b in (r for r in rows if r["option"].startswith("(b)")):
        es = sorted((r for r in rows if (r["scene"], r["size"]) == (b["scene"], b["size"])
                     and r["option"].startswith("(e)") and r["display_psnr"] >= b["display_psnr"]),
                    key=lambda r: r["seconds"])
        out.append({"scene": f"{b['scene']} {b['size']}", "budget": b["budget"], "b_seconds": b["seconds"],
                    "b_display_psnr": b["display_psnr"],
                    "e_budget": es[0]["budget"] if es else None, "e_seconds": es[0]["seconds"] if es else None,
                    "ratio": round(es[0]["seconds"] / b["seconds"], 2) if es else None})
    return out


def markdown(rows, ratios, scenes) -> str:
    references = ", ".join(f"{name} {w}x{h} {spp} spp" for name, w, h, _, spp in scenes)
    lines = [f"Blender {bpy.app.version_string}; references (no denoising): {references}; display PSNR "
             "(clipped, gamma 2.2) and linear PSNR in dB", "", "| scene | budget (spp) | option | seconds | display PSNR | PSNR |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} {r['size']} | {r['budget']} | {r['option']} | {r['seconds']:.1f} | "
                     f"{r['display_psnr']:.2f} | {r['psnr']:.2f} |")
    lines += ["", "(b)'s quality by (e): the cheapest (e) at least as good in display PSNR", "",
              "| scene | (b) budget | (b) seconds | (b) display PSNR | (e) budget | (e) seconds | (e) / (b) time |",
              "|---|---|---|---|---|---|---|"]
    for r in ratios:
        e = (f"{r['e_budget']} | {r['e_seconds']:.1f} | {r['ratio']:.2f}" if r["e_budget"] is not None
             else "none as good | - | -")
        lines.append(f"| {r['scene']} | {r['budget']} | {r['b_seconds']:.1f} | {r['b_display_psnr']:.2f} | {e} |")
    return "\n".join(lines) + "\n"


def plot(rows, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(dict.fromkeys((r["scene"], r["size"]) for r in rows))
    figure, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 3.6), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        for option in dict.fromkeys(r["option"] for r in rows):
            points = sorted((r["seconds"], r["display_psnr"]) for r in rows if (r["scene"], r["size"]) == scene
                            and r["option"] == option)
            ax.plot(*zip(*points), marker="o", label=option)
        ax.set_title(" ".join(scene))
        ax.set_xlabel("seconds")
        ax.set_xscale("log")
        ax.set_ylabel("display PSNR (dB)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(out / "equal_time.png", dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one small volume at one budget (CI)")
    parser.add_argument("--out", type=Path, help="folder for the table, the JSON and the plot")
    parser.add_argument("--only", metavar="WxH", help="run only the scenes of this size")
    parser.add_argument("--scene", help="run only this scene (of paper_scenes)")
    parser.add_argument("--budgets", help="run only these budgets, comma-separated (e.g. 32,64)")
    # with any of the three, the rows of an earlier run's JSON in the output folder that are not rerun are kept
    args = parser.parse_args(argv)
    run_report = report.Report(__file__, "Equal time: is the frame better for the same time?",
                               "Display and linear PSNR against seconds of five ways (six on surfaces) to spend a "
                               "budget of samples per full-frame pixel, every render timed in this process, and "
                               "for each Cycles-denoised full frame the cheapest denoise-then-recover frame at "
                               "least as good, as a ratio of their times.", argv)
    out = args.out or Path("bench_out/equal-time" if args.quick else "docs/evaluation")
    out.mkdir(parents=True, exist_ok=True)
    cache = Path("bench_out/renders")
    cache.mkdir(parents=True, exist_ok=True)
    scenes = QUICK if args.quick else FULL
    selected = [s for s in scenes if (not args.only or f"{s[1]}x{s[2]}" == args.only)
                and (not args.scene or s[0] == args.scene)]
    if args.budgets:
        budgets = tuple(float(b) if "." in b else int(b) for b in args.budgets.split(","))
        selected = [(name, w, h, budgets, spp) for name, w, h, _, spp in selected]
    if not selected:
        parser.error("no scene of the benchmark matches --only / --scene")
    fresh = run(selected, cache, lambda text: print(text, flush=True))
    earlier = []
    if (args.only or args.scene or args.budgets) and (out / "equal_time.json").exists():
        rerun = {(r["scene"], r["size"], r["budget"]) for r in fresh}
        earlier = [r for r in json.loads((out / "equal_time.json").read_text())["rows"]
                   if (r["scene"], r["size"], r["budget"]) not in rerun]
    rows = earlier + fresh
    order = {(name, f"{w}x{h}"): i for i, (name, w, h, _, _) in enumerate(scenes)}
    rows.sort(key=lambda r: (order.get((r["scene"], r["size"]), len(order)), r["budget"]))
    ratios = against_b(rows)
    text = markdown(rows, ratios, scenes)
    notes = []
    if earlier:
        notes.append("Rows rerun by this command: " + ", ".join(sorted({f"{r['scene']} {r['size']} s={r['budget']}"
                                                                          for r in fresh}))
                     + "; the others are kept from the earlier run's equal_time.json")
    run_report.write(out / "equal_time.md", text, notes)
    (out / "equal_time.json").write_text(json.dumps({"blender": bpy.app.version_string, "rows": rows,
                                                     "against_b": ratios}, indent=1))
    plot(rows, out)
    print(text)


if __name__ == "__main__":
    main()
