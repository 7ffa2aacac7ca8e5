"""The paper's comparison, from Cycles renders made here, and an equal-time comparison.

    .venv/bin/python benchmarks/paper.py            # the full run; writes docs/evaluation/
    .venv/bin/python benchmarks/paper.py --quick    # tiny renders: checks the script; bench_out/paper-quick/
    options: --width W --height H --out FOLDER

Scenes (benchmarks/paper_scenes.py): smooth volume, hard-edged, path traced,
high-frequency texture. Each is rendered once to convergence (REFERENCE_SAMPLES
samples, no denoising) and that reference is what the recovery experiments
subsample, as the paper does:

- Fig. 5: PSNR against the fraction of missing pixels, CS-Wavelet, CS-Gradient,
  TV and SS, random and LPS masks;
- Fig. 9: recovery seconds against the fraction missing;
- Fig. 6: CIELUV error images (70% missing, LPS);
- Table 3: mean PSNR per image category and method;
- Fig. 10: upscaling x2 and x4 from a lattice (SS, TV, OpenImageIO's lanczos3).

Equal time (what a Blender user would do instead, same render budget): the
budget is a 25% compressive render at BASE_SAMPLES; against it (a) the full
frame at a quarter of the samples, (b) the same denoised by Cycles'
OpenImageDenoise, (c) half resolution at BASE_SAMPLES upscaled by
OpenImageIO's lanczos3, (d) compressive with SS and with TV, (e) compressive
with SS then OpenImageDenoise on the recovered frame guided by the recovered
albedo and normal. PSNR and SSIM against the reference; seconds measured.

Writes results.md (the header of ``report``, then the tables), results.json, the reference PNGs and the
figures (fig5_psnr.png, fig9_time.png, fig6_error.png, fig10_upscale.png) to the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import paper_scenes  # noqa: E402
import report  # noqa: E402
from recovery import mask_for  # noqa: E402

from cvr import operators, solvers  # noqa: E402
from cvr.operators.denoise import denoise  # noqa: E402
from cvr.solvers.io import image_io  # noqa: E402

METHODS = ["cs-wavelet", "cs-gradient", "tv", "ss"]
DISTRIBUTIONS = ["random", "lps"]
REFERENCE_SAMPLES = {"smooth volume": 512, "hard-edged": 512, "path traced": 2048, "high-frequency texture": 512}
BASE_SAMPLES = {"smooth volume": 32, "hard-edged": 32, "path traced": 128, "high-frequency texture": 32}


def passes(render_pixels, channels, name):
    index = [i for i, c in enumerate(channels) if c.rsplit(".", 1)[0].endswith(name)]
    return render_pixels[..., index]


def timed(function, *args, **kwargs):
    start = time.perf_counter()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - start


def oiio_upscale(lowres: np.ndarray, factor: int, shape) -> np.ndarray:
    """Lanczos3 resampling of lattice samples: low-res pixel i sits at full pixel i k + (k-1)//2."""
    io = image_io.oiio()
    h, w = shape
    source = io.ImageBuf(np.ascontiguousarray(lowres, dtype=np.float32))
    shift = (factor - 1) // 2 + 0.5 - factor / 2.0
    matrix = (factor, 0, 0, 0, factor, 0, shift, shift, 1)
    out = io.ImageBufAlgo.warp(source, matrix, filtername="lanczos3", roi=io.ROI(0, w, 0, h, 0, 1, 0, 3))
    return np.asarray(out.get_pixels(io.FLOAT), dtype=np.float32).reshape(h, w, 3)


def recovery_experiments(references, fractions_missing, log):
    rows = []
    for scene_name, reference in references.items():
        peak = float(reference.max())
        for missing in fractions_missing:
            for distribution in DISTRIBUTIONS:
                for method in METHODS:
                    mask = mask_for(method, reference.shape[:2], 1 - missing, distribution)
                    recovered, seconds = timed(solvers.recover, reference, mask, method)
                    rows.append({"scene": scene_name, "missing": missing, "distribution": distribution,
                                 "method": method, "psnr": solvers.psnr(reference, recovered, data_range=peak),
                                 "seconds": seconds})
            log(f"  recovery: {scene_name}, {missing:.0%} missing")
    return rows


def upscale_experiments(references, factors):
    rows = []
    for scene_name, reference in references.items():
        peak = float(reference.max())
        for factor in factors:
            o = (factor - 1) // 2
            lowres = reference[o::factor, o::factor]
            h, w = lowres.shape[0] * factor, lowres.shape[1] * factor
            target = reference[:h, :w]
            results = {"ss": solvers.upscale(lowres, factor, "ss"), "tv": solvers.upscale(lowres, factor, "tv"),
                       "lanczos3": oiio_upscale(lowres, factor, (h, w))}
            for method, image in results.items():
                rows.append({"scene": scene_name, "factor": factor, "method": method,
                             "psnr": solvers.psnr(target, image, data_range=peak)})
    return rows


def equal_time(build, scene_name, size, samples, reference, log):
    peak = float(reference.max())
    score = lambda image: (solvers.psnr(reference, image, data_range=peak),  # noqa: E731
                           solvers.ssim(reference, image, data_range=peak), solvers.display_psnr(reference, image))
    scene = build(*size, samples)
    rows = []

    sparse = operators.render_sparse(scene, 0.25, distribution="lps")
    for method in ("ss", "tv"):
        recovered, seconds = timed(solvers.recover_channels, sparse.pixels, sparse.channels, sparse.mask, method)
        rgb = solvers.combined_rgb(recovered, sparse.channels)
        rows.append({"option": f"(d) compressive 25%, {method.upper()}", "seconds": sparse.seconds + seconds,
                     "samples": samples, **dict(zip(("psnr", "ssim", "display_psnr"), score(rgb)))})
        if method == "ss":
            albedo = passes(recovered, sparse.channels, "Denoising Albedo")
            normal = passes(recovered, sparse.channels, "Denoising Normal")
            denoised, denoise_seconds = timed(denoise, rgb, albedo, normal)
            rows.append({"option": "(e) compressive 25%, SS, then OpenImageDenoise",
                         "seconds": sparse.seconds + seconds + denoise_seconds, "samples": samples,
                         **dict(zip(("psnr", "ssim", "display_psnr"), score(denoised)))})

    quarter = max(1, samples // 4)
    fewer = operators.render_sparse(scene, 1.0, backend="mask", samples=quarter)
    rows.append({"option": "(a) full frame, fewer samples", "seconds": fewer.seconds, "samples": quarter,
                 **dict(zip(("psnr", "ssim", "display_psnr"), score(solvers.combined_rgb(fewer.pixels, fewer.channels))))})
    scene.cycles.use_denoising = True
    denoised = operators.render_sparse(scene, 1.0, backend="mask", samples=quarter)
    scene.cycles.use_denoising = False
    rows.append({"option": "(b) full frame, fewer samples, OpenImageDenoise", "seconds": denoised.seconds,
                 "samples": quarter, **dict(zip(("psnr", "ssim", "display_psnr"), score(solvers.combined_rgb(denoised.pixels, denoised.channels))))})
    scene.render.resolution_percentage = 50
    half = operators.render_sparse(scene, 1.0, backend="mask")
    scene.render.resolution_percentage = 100
    h, w = reference.shape[:2]
    io = image_io.oiio()
    small = io.ImageBuf(np.ascontiguousarray(solvers.combined_rgb(half.pixels, half.channels)))
    (upscaled, resample_seconds) = timed(io.ImageBufAlgo.resize, small, filtername="lanczos3",
                                         roi=io.ROI(0, w, 0, h, 0, 1, 0, 3))
    image = np.asarray(upscaled.get_pixels(io.FLOAT), dtype=np.float32).reshape(h, w, 3)
    rows.append({"option": "(c) half resolution, lanczos3 upscale", "seconds": half.seconds + resample_seconds,
                 "samples": samples, **dict(zip(("psnr", "ssim", "display_psnr"), score(image)))})
    log(f"  equal time: {scene_name}")
    return sorted(rows, key=lambda r: r["option"])


def plot_fig5_fig9(rows, scenes, out):
    for key, ylabel, name in (("psnr", "PSNR (dB)", "fig5_psnr.png"), ("seconds", "recovery seconds", "fig9_time.png")):
        figure, axes = plt.subplots(1, len(scenes), figsize=(4 * len(scenes), 3.4), squeeze=False)
        for ax, scene_name in zip(axes[0], scenes):
            for method in METHODS:
                for distribution, style in (("random", "--"), ("lps", "-")):
                    points = sorted((r["missing"], r[key]) for r in rows if r["scene"] == scene_name
                                    and r["method"] == method and r["distribution"] == distribution)
                    ax.plot([100 * p[0] for p in points], [p[1] for p in points], style, marker="o", markersize=3,
                            label=f"{method} {distribution}")
            ax.set_title(scene_name)
            ax.set_xlabel("missing pixels (%)")
            ax.set_ylabel(ylabel)
            if key == "seconds":
                ax.set_yscale("log")
        axes[0][0].legend(fontsize=7)
        figure.tight_layout()
        figure.savefig(out / name, dpi=110)
        plt.close(figure)


def plot_fig6(references, out):
    names = list(references)
    figure, axes = plt.subplots(len(names), len(METHODS), figsize=(3 * len(METHODS), 2.4 * len(names)),
                                squeeze=False)
    for row, scene_name in enumerate(names):
        reference = references[scene_name]
        for column, method in enumerate(METHODS):
            mask = mask_for(method, reference.shape[:2], 0.3, "lps")
            error = solvers.error_image(reference, solvers.recover(reference, mask, method))
            axes[row][column].imshow(error, cmap="gray", vmin=0, vmax=1)
            axes[row][column].set_axis_off()
            axes[row][column].set_title(f"{scene_name}: {method}", fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "fig6_error.png", dpi=60)
    plt.close(figure)


def plot_fig10(rows, out):
    figure, ax = plt.subplots(figsize=(6, 3.4))
    labels = sorted({(r["scene"], r["factor"]) for r in rows})
    x = np.arange(len(labels))
    for i, method in enumerate(("ss", "tv", "lanczos3")):
        values = [next(r["psnr"] for r in rows if (r["scene"], r["factor"]) == label and r["method"] == method)
                  for label in labels]
        ax.bar(x + 0.27 * (i - 1), values, width=0.27, label=method)
    ax.set_xticks(x, [f"{s}\nx{f}" for s, f in labels], fontsize=6)
    ax.set_ylabel("PSNR (dB)")
    ax.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(out / "fig10_upscale.png", dpi=110)
    plt.close(figure)


def markdown(rows, upscale_rows, equal_rows, references, size, fractions_missing):
    lines = [f"Renders: {size[0]}x{size[1]}, Cycles on the CPU. References (no denoising): "
             + ", ".join(f"{name} {REFERENCE_SAMPLES[name]} samples ({references[name]['seconds']:.0f} s)"
                         for name in references) + ".", ""]
    lines += ["### Table 3: mean PSNR (dB) per category, over " + ", ".join(f"{m:.0%}" for m in fractions_missing)
              + " missing", "", "| image | dist. | " + " | ".join(METHODS) + " |",
              "|---|---|" + "---|" * len(METHODS)]
    for scene_name in references:
        for distribution in DISTRIBUTIONS:
            cells = []
            for method in METHODS:
                values = [r["psnr"] for r in rows if r["scene"] == scene_name and r["method"] == method
                          and r["distribution"] == distribution]
                cells.append(f"{np.mean(values):.2f}")
            lines.append(f"| {scene_name} | {distribution} | " + " | ".join(cells) + " |")
    lines += ["", "### PSNR (dB) / seconds per fraction missing (LPS)", "",
              "| image | missing | " + " | ".join(METHODS) + " |", "|---|---|" + "---|" * len(METHODS)]
    for scene_name in references:
        for missing in fractions_missing:
            cells = [next(f"{r['psnr']:.2f} / {r['seconds']:.2f}s" for r in rows if r["scene"] == scene_name
                          and r["method"] == m and r["distribution"] == "lps" and r["missing"] == missing)
                     for m in METHODS]
            lines.append(f"| {scene_name} | {missing:.0%} | " + " | ".join(cells) + " |")
    lines += ["", "### Fig. 10: upscaling PSNR (dB)", "", "| image | factor | ss | tv | lanczos3 |", "|---|---|---|---|---|"]
    for scene_name in references:
        for factor in sorted({r["factor"] for r in upscale_rows}):
            cells = [next(f"{r['psnr']:.2f}" for r in upscale_rows if r["scene"] == scene_name and r["factor"] == factor
                          and r["method"] == m) for m in ("ss", "tv", "lanczos3")]
            lines.append(f"| {scene_name} | x{factor} | " + " | ".join(cells) + " |")
    lines += ["", "### Equal time: PSNR (dB) / SSIM / display PSNR (dB, clipped, gamma 2.2) / seconds against the reference", "",
              "| image | option | samples | PSNR | SSIM | display PSNR | seconds |", "|---|---|---|---|---|---|---|"]
    for scene_name, equal in equal_rows.items():
        for r in equal:
            lines.append(f"| {scene_name} | {r['option']} | {r['samples']} | {r['psnr']:.2f} | {r['ssim']:.4f} | "
                         f"{r['display_psnr']:.2f} | {r['seconds']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--quick", action="store_true", help="tiny renders and two fractions: checks the script")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    run_report = report.Report(__file__, "The paper's comparison on Cycles renders, and an equal-time comparison",
                               "PSNR and recovery seconds of CS-Wavelet, CS-Gradient, TV and SS against the "
                               "fraction of missing pixels on converged Cycles renders, upscaling from a lattice, "
                               "and what the same render budget gives spent in other ways.", argv)
    fractions_missing = [0.3, 0.5, 0.7, 0.9]
    factors = [2, 4]
    reference_samples, base_samples = dict(REFERENCE_SAMPLES), dict(BASE_SAMPLES)
    if args.quick:
        args.width, args.height = 48, 36
        fractions_missing, factors = [0.5, 0.8], [2]
        reference_samples = {k: 16 for k in reference_samples}
        base_samples = {k: 4 for k in base_samples}
    out = args.out or (Path("bench_out/paper-quick") if args.quick else Path("docs/evaluation"))
    out.mkdir(parents=True, exist_ok=True)
    size = (args.width, args.height)
    log = lambda text: print(text, flush=True)  # noqa: E731

    references, reference_info = {}, {}
    for scene_name, build in paper_scenes.SCENES.items():
        scene = build(*size, reference_samples[scene_name])
        render = operators.render_sparse(scene, 1.0, backend="mask")
        references[scene_name] = solvers.combined_rgb(render.pixels, render.channels)
        reference_info[scene_name] = {"seconds": render.seconds}
        image_io.write_image(out / f"reference_{scene_name.replace(' ', '_')}.png", references[scene_name])
        log(f"reference {scene_name}: {reference_samples[scene_name]} samples, {render.seconds:.1f} s")
    REFERENCE_SAMPLES.update(reference_samples)

    equal_rows = {name: equal_time(paper_scenes.SCENES[name], name, size, base_samples[name], references[name], log)
                  for name in references}
    rows = recovery_experiments(references, fractions_missing, log)
    upscale_rows = upscale_experiments(references, factors)
    plot_fig5_fig9(rows, list(references), out)
    plot_fig6(references, out)
    plot_fig10(upscale_rows, out)
    text = markdown(rows, upscale_rows, equal_rows, reference_info, size, fractions_missing)
    run_report.write(out / "results.md", text)
    (out / "results.json").write_text(json.dumps({"recovery": rows, "upscale": upscale_rows, "equal_time": equal_rows,
                                                  "references": reference_info}, indent=1))
    print(text)
    print(f"wrote {out}/results.md, results.json, fig5_psnr.png, fig9_time.png, fig6_error.png, fig10_upscale.png")


if __name__ == "__main__":
    main()
