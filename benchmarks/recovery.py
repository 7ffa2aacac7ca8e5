"""Recovery benchmark: PSNR and seconds per method x distribution x fraction kept.

    .venv/bin/python benchmarks/recovery.py [--size 160] [--skip-1080p]

Images: two smooth volume renderings and a hard-edged isosurface (noise-free,
so the reference is converged: no Monte-Carlo noise caps the PSNR), and two
photos from scikit-image. Peers run in the same process on the same inputs:
scikit-image's ``inpaint_biharmonic``, a nearest-neighbour fill and, if OpenCV
is installed, Telea inpainting. CS-Gradient is given masks of sample locations
plus their right and lower neighbours (the pixels it needs), at the same total
fraction. Prints a Markdown table (also written to bench_out/recovery.md).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from skimage import data, transform
from skimage.restoration import inpaint_biharmonic

from cvr import solvers
from cvr.solvers import cs_gradient, fill, masks, synthetic

try:
    import cv2
except ImportError:
    cv2 = None

METHODS = ["ss", "tv", "tgv", "cs-wavelet", "cs-gradient"]
FRACTIONS = [0.2, 0.5, 0.8]
DISTRIBUTIONS = ["random", "lps"]


def images(size):
    shape = (size, size)
    photo = lambda a: transform.resize(a, shape, anti_aliasing=True).astype(np.float32)  # noqa: E731
    return {
        "volume A (smooth)": synthetic.volume_image(shape, seed=1),
        "volume B (smooth)": synthetic.volume_image(shape, seed=7),
        "isosurface (edges)": synthetic.isosurface_image(shape, seed=1),
        "photo: astronaut": photo(data.astronaut() / 255.0) ** 2.2,
        "photo: camera": np.repeat(photo(data.camera() / 255.0)[..., None] ** 2.2, 3, axis=-1),
    }


def mask_for(method, shape, fraction, distribution):
    if method == "cs-gradient":
        # locations at a third of the budget, each with its two neighbours
        locations = masks.make_mask(shape, fraction / 3, distribution, seed=0)
        return cs_gradient.gradient_sampling_mask(locations)
    return masks.make_mask(shape, fraction, distribution, seed=0)


def timed(function):
    start = time.perf_counter()
    result = function()
    return result, time.perf_counter() - start


def peers(image, mask):
    sparse = np.where(mask[..., None], image, 0)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out["biharmonic"] = timed(lambda: inpaint_biharmonic(sparse, ~mask, channel_axis=-1))
    out["nearest"] = timed(lambda: np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1))
    if cv2 is not None:
        # OpenCV's float inpainting misbehaves on [0, 1] data: scale to 8 bits
        scaled = np.clip(sparse * 255, 0, 255).astype(np.uint8)
        out["telea"] = timed(lambda: cv2.inpaint(scaled, (~mask).astype(np.uint8), 3, cv2.INPAINT_TELEA) / 255.0)
    return out


def run_table(size, cs_maxiter):
    rows = []
    columns = METHODS + ["biharmonic", "nearest"] + (["telea"] if cv2 is not None else [])
    for name, image in images(size).items():
        for distribution in DISTRIBUTIONS:
            for fraction in FRACTIONS:
                cells = {}
                for method in METHODS:
                    mask = mask_for(method, image.shape[:2], fraction, distribution)
                    options = {"maxiter": cs_maxiter} if method.startswith("cs-") else {}
                    out, seconds = timed(lambda: solvers.recover(np.where(mask[..., None], image, 0), mask,
                                                                 method, **options))
                    cells[method] = (solvers.psnr(image, out), seconds)
                mask = masks.make_mask(image.shape[:2], fraction, distribution, seed=0)
                for peer, (out, seconds) in peers(image, mask).items():
                    cells[peer] = (solvers.psnr(image, out), seconds)
                rows.append((name, distribution, fraction, cells))
                line = "  ".join(f"{k} {v[0]:.1f}dB/{v[1]:.2f}s" for k, v in cells.items())
                print(f"# {name} {distribution} {fraction}: {line}", file=sys.stderr, flush=True)
    return columns, rows


def markdown(columns, rows, size):
    head = f"| image ({size}x{size}) | dist. | kept | " + " | ".join(columns) + " |"
    lines = [head, "|" + "---|" * (3 + len(columns))]
    for name, distribution, fraction, cells in rows:
        best = max(cells[c][0] for c in columns)
        parts = []
        for c in columns:
            psnr, seconds = cells[c]
            text = f"{psnr:.1f} / {seconds:.2f}s"
            parts.append(f"**{text}**" if psnr == best else text)
        lines.append(f"| {name} | {distribution} | {fraction:.0%} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def full_hd(tgv_maxiter):
    shape = (1080, 1920)
    image = synthetic.volume_image(shape, seed=1)
    mask = masks.lps_mask(shape, 0.25)
    sparse = np.where(mask[..., None], image, 0)
    lines = ["| 1920x1080 RGB, 25% LPS | PSNR (dB) | seconds | iterations |", "|---|---|---|---|"]
    for method, options in (("ss", {}), ("tv", {}), ("tgv", {"maxiter": tgv_maxiter})):
        count = []
        callback = (lambda k, *_: count.append(k) and False)
        out, seconds = timed(lambda: solvers.recover(sparse, mask, method, callback=callback, **options))
        lines.append(f"| {method} | {solvers.psnr(image, out):.2f} | {seconds:.2f} | {len(count)} |")
        print(lines[-1], file=sys.stderr, flush=True)
    out, seconds = timed(lambda: np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1))
    lines.append(f"| nearest | {solvers.psnr(image, out):.2f} | {seconds:.2f} | - |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=160)
    parser.add_argument("--cs-maxiter", type=int, default=400)
    parser.add_argument("--tgv-maxiter-1080p", type=int, default=400)
    parser.add_argument("--skip-1080p", action="store_true")
    args = parser.parse_args()
    columns, rows = run_table(args.size, args.cs_maxiter)
    text = ["PSNR (dB) / seconds; best PSNR of a row in bold. CS methods capped at "
            f"{args.cs_maxiter} iterations.", "", markdown(columns, rows, args.size)]
    if not args.skip_1080p:
        text += ["", full_hd(args.tgv_maxiter_1080p)]
    report = "\n".join(text)
    print(report)
    out = Path("bench_out")
    out.mkdir(exist_ok=True)
    (out / "recovery.md").write_text(report + "\n")


if __name__ == "__main__":
    main()
