"""Recovery benchmark: PSNR and seconds per method x distribution x fraction kept.

    .venv/bin/python benchmarks/recovery.py             # every part below
    .venv/bin/python benchmarks/recovery.py --quick     # the synthetic table on tiny images: checks the script
    parts: --skip-cycles --skip-synthetic --skip-1080p --skip-memory, or one alone: --only-cycles
        --only-step-rules --only-limits --only-noise --only-synthetic --only-1080p --only-memory
    options: --size N --cs-maxiter N --cycles-size WxH --out PATH

Parts, each a section of the output. (1) Cycles renders (``benchmarks/cycles_renders.py``, rendered and
cached by this script, needs ``bpy``): a cloud and a CT-like volume, hard-edged
surfaces, a path-traced room and a fine texture at 400x300, LPS masks, the
samples taken from the converged reference (and, in the last rows, from a
32-sample render: Monte-Carlo noise). PSNR in display values (clipped, gamma
2.2: what people see) and in linear values (peak = the reference's maximum);
the auto column (the default) says which method it chose, and a line after
the table counts the cases where it is within 0.3 dB of the better of SS and TV.
TV's steps to its stopping rule under each PDHG step-size rule on the same renders.
(1b) Noisy samples at the demo's count (32 spp) of the smooth volume at
960x540 and the surface scenes at 480x270 against their converged references:
SS interpolating (``lam=1e-2``), with the weight chosen by cross-validation,
and the default (that and firefly weights), beside biharmonic.
(1c) What is left above biharmonic on the smooth renders at 20% and 50% LPS:
the default beside a bound on any local choice between five models (the best
per 8x8 square, chosen by the true error) and the noise ceiling (from a second
render with another seed).
(2) Synthetic images, linear PSNR, every method in the scene-linear domain (the
paper's setting): two smooth volume renderings and a hard-edged isosurface
(noise-free), and two photos from scikit-image. (3) 1920x1080 RGB at 25% LPS:
time, iterations and seconds per iteration of each method on the synthetic
volume, TV's block steps against the generic PDHG, and on the 1080p Cycles volume
(display PSNR against its 128-spp render), then the whole ``cvr recover`` of that
frame, the default against one spline with its weight given. (4) The peak memory
of the default recovery of a 3840x2160 frame.

Peers run in the same process on the same inputs: scikit-image's
``inpaint_biharmonic`` (on linear values, as a user would call it), a
nearest-neighbour fill and, if OpenCV is installed, Telea inpainting.
CS-Gradient is given masks of sample locations plus their right and lower
neighbours (the pixels it needs), at the same total fraction.

Writes docs/benchmarks/recovery.md (with ``--quick``: bench_out/recovery.md; ``--out`` a file or folder):
the parts this run made, and those of the file's earlier runs that this one did not make, each part
naming its own run; the header lists which.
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
from cvr.solvers.methods import cs_gradient
from cvr.solvers._numerics import fill
from cvr.solvers import masks, synthetic

sys.path.insert(0, str(Path(__file__).parent))  # cycles_renders, paper_scenes, report

import report  # noqa: E402

try:
    import cv2
except ImportError:
    cv2 = None

METHODS = ["ss", "auto", "triharmonic", "hybrid", "tv", "cs-wavelet", "cs-gradient"]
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


def run_table(size, cs_maxiter, names=None):
    """The synthetic table's rows: every image of ``images`` (or those in ``names``)."""
    rows = []
    columns = METHODS + ["biharmonic", "nearest"] + (["telea"] if cv2 is not None else [])
    for name, image in images(size).items():
        if names is not None and name not in names:
            continue
        for distribution in DISTRIBUTIONS:
            for fraction in FRACTIONS:
                cells = {}
                for method in METHODS:
                    mask = mask_for(method, image.shape[:2], fraction, distribution)
                    options = {"maxiter": cs_maxiter} if method.startswith("cs-") else {}
                    out, seconds = timed(lambda: solvers.recover(np.where(mask[..., None], image, 0), mask,
                                                                 method, perceptual=False, **options))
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


def full_hd(cycles=True):
    """Time and quality at 1920x1080 RGB, 25% LPS: the synthetic volume (linear values, every method), and
    the Cycles volume (display PSNR against its 128-spp render, the default perceptual domain)."""
    shape = (1080, 1920)
    image = synthetic.volume_image(shape, seed=1)
    mask = masks.lps_mask(shape, 0.25)
    sparse = np.where(mask[..., None], image, 0)
    lines = ["| 1920x1080 RGB, 25% LPS | PSNR (dB) | seconds | iterations | seconds per iteration |",
             "|---|---|---|---|---|"]

    def run(method, values, options, score, perceptual):
        count = []
        callback = (lambda k, *_: count.append(k) and False)
        out, seconds = timed(lambda: solvers.recover(values, mask, method, callback=callback, perceptual=perceptual,
                                                     **options))
        per_step = f"{seconds / len(count):.3f}" if method == "tv" else "-"
        steps = "-" if method == "auto" else len(count)  # its callbacks count the scoring too
        return f"{score(out):.2f} | {seconds:.2f} | {steps} | {per_step}"

    for method, options in (("ss", {}), ("auto", {}), ("triharmonic", {}), ("hybrid", {}), ("tv", {})):
        lines.append(f"| synthetic volume, {method} | "
                     + run(method, sparse, options, lambda out: solvers.psnr(image, out), False) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    out, seconds = timed(lambda: np.moveaxis(fill.nearest_fill(np.moveaxis(sparse, -1, 0), mask), 0, -1))
    lines.append(f"| synthetic volume, nearest | {solvers.psnr(image, out):.2f} | {seconds:.2f} | - | - |")
    lines += ["", tv_steps_against_pdhg(np.moveaxis(sparse, -1, 0).astype(np.float32), mask)]
    if cycles:
        from cycles_renders import cached_render
        from paper_scenes import SCENES

        reference = cached_render("smooth volume", SCENES["smooth volume"], 1920, 1080, 128)
        rendered = np.where(mask[..., None], reference, 0).astype(np.float32)
        for method in ("ss", "auto", "triharmonic", "hybrid", "tv"):
            lines.append(f"| Cycles volume (display PSNR), {method} | " + run(
                method, rendered, {}, lambda out: solvers.display_psnr(reference, out), True) + " |")
            print(lines[-1], file=sys.stderr, flush=True)
        lines += ["", whole_command(reference, mask)]
    return "\n".join(lines)


def whole_command(reference, mask, runs=5):
    """Seconds of the whole ``cvr recover`` of a frame (EXR and mask in, EXR out), interleaved runs.

    The default against one spline with GCV's weight given (``--method ss
    --lam``): no choice made, the least that any default ending in SS's spline
    takes on this machine.
    """
    import statistics
    import subprocess
    import tempfile

    from cvr.solvers.io import image_io
    from cvr.solvers import noise
    from cvr.solvers.perceptual import encode

    samples = np.zeros((3,) + mask.shape, dtype=np.float32)
    samples[:, mask] = encode(np.moveaxis(reference, -1, 0)[:3, mask].astype(np.float32))
    lam = noise.gcv_lambda(samples, mask)  # auto's weight: the one its spline is solved with
    with tempfile.TemporaryDirectory() as folder:
        sparse, mask_file, out = (Path(folder) / name for name in ("sparse.exr", "mask.png", "out.exr"))
        image_io.write_image(sparse, np.where(mask[..., None], reference, 0))
        image_io.write_mask(mask_file, mask)
        command = [sys.executable, "-c", "from cvr.cvr_addon.cli import main; main()", "recover", str(sparse),
                   "--mask", str(mask_file), "-o", str(out), "--overwrite"]
        variants = {"auto (default)": [], f"ss --lam {lam:g}": ["--method", "ss", "--lam", f"{lam:g}"]}
        seconds = {name: [] for name in variants}
        for _ in range(runs):
            for name, extra in variants.items():
                start = time.perf_counter()
                subprocess.run(command + extra, check=True, capture_output=True)
                seconds[name].append(time.perf_counter() - start)
    medians = {name: statistics.median(times) for name, times in seconds.items()}
    floor = medians[f"ss --lam {lam:g}"]
    return (f"The whole `cvr recover` of the Cycles volume (EXR in and out), medians of {runs} interleaved runs: "
            + ", ".join(f"{name} {median:.2f} s ({median / floor:.2f}x the spline alone)"
                        for name, median in medians.items()) + ".")


def generic_tv(data, mask, *, tol, maxiter, step_rule="moved"):
    """TV (rendered pixels kept) by the generic :func:`pdhg.pdhg` from a pull-push fill: ``(x, steps)``."""
    from cvr.solvers._numerics import linops, pdhg
    from cvr.solvers.methods import tv

    start = np.where(mask, data, fill.push_pull_fill(data, mask))
    x, _, steps = pdhg.pdhg(
        start, np.zeros((2,) + data.shape, np.float32),
        K=lambda v, out: linops.grad(v, out), KT=lambda v, out: linops.grad_adjoint(v, out),
        prox_g=lambda v, tau: np.where(mask, data, v),
        prox_fstar=lambda v, sigma, rows: tv.project_dual_ball(v, "isotropic", out=v),
        norm_K2=8.0, objective=tv.tv_norm, tol=tol, maxiter=maxiter, step_rule=step_rule)
    return x, steps


def tv_steps_against_pdhg(data, mask, steps=50):
    """Seconds per step of TV's block steps against the generic PDHG on the same problem, same process."""
    from cvr.solvers.methods import tv

    start = np.where(mask, data, fill.push_pull_fill(data, mask))
    _, blocks = timed(lambda: tv.tv_recover(data, mask, tol=0.0, maxiter=steps, x0=start))
    _, whole = timed(lambda: generic_tv(data, mask, tol=0.0, maxiter=steps))
    return (f"TV, {steps} steps on the same data: block steps {blocks / steps:.3f} s per step, the generic PDHG "
            f"{whole / steps:.3f} s ({blocks / whole:.2f} of its time).")


def tv_with_step_rule(sparse, mask, step_rule):
    """TV (display values) by the generic PDHG with ``step_rule``: ``(image, steps)``."""
    from cvr.solvers.perceptual import decode, encode

    data = np.where(mask, encode(np.ascontiguousarray(np.moveaxis(sparse, -1, 0))), 0).astype(np.float32)
    x, steps = generic_tv(data, mask, tol=1e-4, maxiter=5000, step_rule=step_rule)
    return np.moveaxis(decode(x), 0, -1), steps


def step_rules_table(width, height):
    """TV's steps to its stopping rule under each PDHG step-size rule, on the Cycles renders (same code, from
    a zero dual), and TV as it runs (the moved rule in block steps, started from the fill: ``tv.dual_start``)."""
    from cycles_renders import cycles_images

    from cvr.solvers._numerics import pdhg

    lines = [f"| TV, Cycles render ({width}x{height}) | samples | kept | "
             + " | ".join(f"{rule}: steps / display PSNR / seconds" for rule in pdhg.STEP_RULES)
             + " | tv (started from the fill) |", "|" + "---|" * (4 + len(pdhg.STEP_RULES))]
    totals = dict.fromkeys(pdhg.STEP_RULES + ("tv, started from the fill",), 0)
    for name, (reference, noisy) in cycles_images(width, height, log=lambda t: print(t, file=sys.stderr)).items():
        for fraction, samples, source in [(f, "converged", reference) for f in (0.2, 0.5, 0.8)] + [(0.25, "32 spp", noisy)]:
            mask = masks.lps_mask(reference.shape[:2], fraction)
            sparse = np.where(mask[..., None], source, 0).astype(np.float32)
            cells = []
            for rule in pdhg.STEP_RULES:
                (out, steps), seconds = timed(lambda: tv_with_step_rule(sparse, mask, rule))
                totals[rule] += steps
                cells.append(f"{steps} / {solvers.display_psnr(reference, out):.2f} / {seconds:.1f}s")
            counted = []
            out, seconds = timed(lambda: solvers.recover(sparse, mask, "tv",
                                                         callback=lambda k, _x: counted.append(k) and False))
            totals["tv, started from the fill"] += len(counted)
            cells.append(f"{len(counted)} / {solvers.display_psnr(reference, out):.2f} / {seconds:.1f}s")
            lines.append(f"| {name} | {samples} | {fraction:.0%} | " + " | ".join(cells) + " |")
            print(lines[-1], file=sys.stderr, flush=True)
    lines += ["", "TV's steps in all: " + ", ".join(f"{rule} {count}" for rule, count in totals.items()) + "."]
    return "\n".join(lines)


#: what auto chose, case by case (its column shows it)
AUTO_CHOICES = []
#: the Cycles table's columns: (name, recovery of (sparse, mask))
CYCLES_COLUMNS = [
    ("ss linear", lambda sparse, mask: solvers.recover(sparse, mask, "ss", perceptual=False)),
    ("ss lam 1e-2", lambda sparse, mask: solvers.recover(sparse, mask, "ss", lam=1e-2)),
    ("ss", lambda sparse, mask: solvers.recover(sparse, mask, "ss")),
    ("triharmonic", lambda sparse, mask: solvers.recover(sparse, mask, "triharmonic")),
    ("hybrid", lambda sparse, mask: solvers.recover(sparse, mask, "hybrid")),
    ("tv", lambda sparse, mask: solvers.recover(sparse, mask, "tv")),
    ("auto (default)", lambda sparse, mask: solvers.recover(
        sparse, mask, "auto", report=lambda method, errors: AUTO_CHOICES.append(method))),
    ("biharmonic", lambda sparse, mask: inpaint_biharmonic(sparse, ~mask, channel_axis=-1)),
]


def cycles_table(width, height):
    from cycles_renders import cycles_images

    rows = []
    choices = []
    for name, (reference, noisy) in cycles_images(width, height, log=lambda t: print(t, file=sys.stderr)).items():
        peak = float(reference.max())
        cases = [(f, "converged", reference) for f in (0.2, 0.5, 0.8)] + [(0.25, "32 spp", noisy)]
        for fraction, samples, source in cases:
            mask = masks.lps_mask(reference.shape[:2], fraction)
            sparse = np.where(mask[..., None], source, 0).astype(np.float32)
            cells = {}
            for column, recovery in CYCLES_COLUMNS:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    out, seconds = timed(lambda: recovery(sparse, mask))
                cells[column] = (solvers.display_psnr(reference, out),
                                 solvers.psnr(reference, out, data_range=peak), seconds)
            choices.append(AUTO_CHOICES.pop())
            rows.append((name, samples, fraction, cells))
            line = "  ".join(f"{k} {v[0]:.2f}/{v[1]:.2f}dB {v[2]:.1f}s" for k, v in cells.items())
            print(f"# {name} {samples} {fraction}: {line}", file=sys.stderr, flush=True)
    columns = [c for c, _ in CYCLES_COLUMNS]
    lines = [f"| Cycles render ({width}x{height}) | samples | kept | " + " | ".join(columns) + " |",
             "|" + "---|" * (3 + len(columns))]
    shortfalls = []
    for (name, samples, fraction, cells), chosen in zip(rows, choices):
        best = max(cells[c][0] for c in columns)
        parts = []
        for c in columns:
            shown, linear, seconds = cells[c]
            text = f"{shown:.2f} / {linear:.2f} / {seconds:.1f}s" + (f" ({chosen})" if c.startswith("auto") else "")
            parts.append(f"**{text}**" if shown == best else text)
        lines.append(f"| {name} | {samples} | {fraction:.0%} | " + " | ".join(parts) + " |")
        shortfalls.append((max(cells["ss"][0], cells["tv"][0]) - cells["auto (default)"][0], name, samples, fraction))
    within = sum(short <= 0.3 for short, *_ in shortfalls)
    misses = ", ".join(f"{n} {s} {f:.0%} by {short:.2f} dB" for short, n, s, f in shortfalls if short > 0.3)
    lines += ["", f"auto (the default) within 0.3 dB of the better of ss and tv: {within} of {len(rows)} cases"
              + (f"; missed: {misses}" if misses else "")]
    return "\n".join(lines)


def display_errors(reference, candidate):
    """Per-pixel squared error of what a display shows, the channel mean (``solvers.display_psnr``'s terms)."""
    from cvr.solvers.metrics import display_values

    shown = lambda v: display_values(np.asarray(v, dtype=np.float64)[..., :3])  # noqa: E731
    return ((shown(candidate) - shown(reference)) ** 2).mean(axis=-1)


def best_per_block(errors, block):
    """Display PSNR of choosing, in every ``block`` x ``block`` square, the candidate whose true error is least."""
    count, height, width = errors.shape
    pad = ((0, 0), (0, -height % block), (0, -width % block))
    tiles = np.pad(errors, pad).reshape(count, -(-height // block), block, -(-width // block), block)
    return float(10 * np.log10(errors[0].size / tiles.sum(axis=(2, 4)).min(axis=0).sum()))


def limits_table(width, height, block=8):
    """What is left above ``inpaint_biharmonic`` on the smooth renders (target: + 0.5 dB at 20% and 50% LPS).

    Beside the default: the best of five models (SS, the triharmonic, the
    hybrid, TV and biharmonic on display-like values) chosen in every
    ``block`` x ``block`` square by its error against the reference, which no
    method can know (a bound on any local choice between them); and the noise
    ceiling, a recovery exact at the samples and perfect elsewhere, from the
    distance to a second render of the scene with another seed (its noise is
    the reference's, and the unrendered pixels' share of it is all such a
    recovery gets wrong).
    """
    from cycles_renders import REFERENCE_SAMPLES, cached_render, cycles_images
    from paper_scenes import RECOVERY_SCENES
    from cvr.solvers.perceptual import decode, encode

    images = cycles_images(width, height, log=lambda t: print(t, file=sys.stderr))
    lines = [f"| smooth render ({width}x{height}), converged samples | kept | biharmonic | auto (default) "
             f"| best single model | best of five per {block}x{block} square (oracle) | noise ceiling |",
             "|---|---|---|---|---|---|---|"]
    for name in ("cloud volume", "medical volume"):
        reference = images[name][0]
        second = cached_render(f"{name} seed 1", RECOVERY_SCENES[name], width, height, REFERENCE_SAMPLES[name],
                               seed=1, log=lambda t: print(t, file=sys.stderr))
        apart = solvers.display_psnr(reference, second)
        for fraction in (0.2, 0.5):
            mask = masks.lps_mask(reference.shape[:2], fraction)
            sparse = np.where(mask[..., None], reference, 0).astype(np.float32)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                biharmonic = inpaint_biharmonic(sparse, ~mask, channel_axis=-1)
                shown = np.where(mask[..., None], encode(np.clip(sparse, 0, None)), 0)
                models = {"biharmonic (display-like values)": decode(
                    inpaint_biharmonic(shown, ~mask, channel_axis=-1).astype(np.float32))}
            for method in ("ss", "triharmonic", "hybrid", "tv"):
                models[method] = solvers.recover(sparse, mask, method)
            default = solvers.display_psnr(reference, solvers.recover(sparse, mask, "auto"))
            base = solvers.display_psnr(reference, biharmonic)
            single = max(models, key=lambda m: solvers.display_psnr(reference, models[m]))
            oracle = best_per_block(np.stack([display_errors(reference, x) for x in models.values()]), block)
            ceiling = apart + 10 * np.log10(2) + 10 * np.log10(1 / (1 - fraction))
            lines.append(f"| {name} | {fraction:.0%} | {base:.2f} | {default:.2f} ({default - base:+.2f}) | "
                         f"{solvers.display_psnr(reference, models[single]):.2f} ({single}) | "
                         f"{oracle:.2f} ({oracle - base:+.2f}) | {ceiling:.2f} ({ceiling - base:+.2f}) |")
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


#: noisy samples at the demo's count: (scene, width, height, reference samples)
NOISE_SCENES = [("smooth volume", 960, 540, 256), ("path traced", 480, 270, 1024), ("hard-edged", 480, 270, 512),
                ("high-frequency texture", 480, 270, 512)]


def noise_table(samples=32):
    """Noise-aware SS on 25% LPS of renders at the demo's sample count, against converged references."""
    from cycles_renders import cached_render
    from paper_scenes import SCENES

    from cvr.solvers import noise
    from cvr.solvers.perceptual import encode

    columns = [
        ("ss lam 1e-2 (interpolating)", dict(lam=1e-2)),
        ("ss lam by GCV, no firefly weights", dict(fireflies=False)),
        ("ss (GCV + firefly weights)", {}),
    ]
    lines = [f"| {samples}-spp render, 25% LPS | full frame at {samples} spp | "
             + " | ".join(c for c, _ in columns) + " | auto (default) | biharmonic | weight chosen | seconds (ss) "
             "| seconds (auto) |",
             "|" + "---|" * (len(columns) + 7)]
    log = lambda t: print(t, file=sys.stderr)  # noqa: E731
    for name, width, height, reference_samples in NOISE_SCENES:
        reference = cached_render(name, SCENES[name], width, height, reference_samples, log=log)
        noisy = cached_render(name, SCENES[name], width, height, samples, seed=7, log=log)
        mask = masks.lps_mask(reference.shape[:2], 0.25)
        sparse = np.where(mask[..., None], noisy, 0).astype(np.float32)
        cells = [f"{solvers.display_psnr(reference, noisy):.2f}"]
        for _, options in columns:
            out, seconds = timed(lambda: solvers.recover(sparse, mask, "ss", **options))
            cells.append(f"{solvers.display_psnr(reference, out):.2f}")
        chosen = []
        out, auto_seconds = timed(lambda: solvers.recover(sparse, mask, "auto", report=lambda m, e: chosen.append(m)))
        cells.append(f"{solvers.display_psnr(reference, out):.2f} ({chosen[0]})")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            biharmonic = inpaint_biharmonic(sparse, ~mask, channel_axis=-1)
        cells.append(f"{solvers.display_psnr(reference, biharmonic):.2f}")
        cells.append(f"{noise.gcv_lambda(encode(sparse).transpose(2, 0, 1), mask):g}")
        cells += [f"{seconds:.2f}", f"{auto_seconds:.2f}"]
        lines.append(f"| {name} {width}x{height} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def peak_memory_4k():
    """Peak bytes numpy allocates for the default recovery of a 3840x2160 RGB frame at 25% LPS."""
    import tracemalloc

    shape = (2160, 3840)
    image = synthetic.volume_image(shape, seed=1)
    mask = masks.lps_mask(shape, 0.25)
    sparse = np.where(mask[..., None], image, 0).astype(np.float32)
    tracemalloc.start()
    _, seconds = timed(lambda: solvers.recover(sparse, mask))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return (f"Peak memory of the default recovery (auto, perceptual) of a 3840x2160 RGB frame at 25% LPS: "
            f"{peak / 2**30:.2f} GiB above the input ({sparse.nbytes / 2**20:.0f} MiB), {seconds:.1f} s.")


#: the parts of a run, in the order of the output: (name, title)
PARTS = [
    ("cycles", "Cycles renders"),
    ("step-rules", "TV's step-size rules"),
    ("limits", "What is left above biharmonic"),
    ("noise", "Noisy samples"),
    ("synthetic", "Synthetic images"),
    ("1080p", "1920x1080"),
    ("memory", "Peak memory at 3840x2160"),
]


def selected_parts(args) -> list[str]:
    """The parts this run makes, from the ``--only-*`` and ``--skip-*`` options."""
    if args.quick:
        return ["synthetic"]
    alone = [name for name, flag in (("cycles", args.only_cycles), ("noise", args.only_noise),
                                     ("step-rules", args.only_step_rules), ("limits", args.only_limits),
                                     ("synthetic", args.only_synthetic), ("1080p", args.only_1080p),
                                     ("memory", args.only_memory)) if flag]
    if alone:
        return alone[:1]
    skipped = set()
    if args.skip_cycles:
        skipped |= {"cycles", "step-rules", "limits", "noise"}
    if args.skip_synthetic:
        skipped.add("synthetic")
    if args.skip_1080p:
        skipped.add("1080p")
    if args.skip_memory:
        skipped.add("memory")
    return [name for name, _ in PARTS if name not in skipped]


def section(name, args) -> str:
    """The Markdown of one part: a caption and its tables."""
    width, height = (int(v) for v in args.cycles_size.split("x"))
    if name == "cycles":
        body = ["Display PSNR / linear PSNR (dB) / seconds of each recovery, LPS masks, Cycles renders at "
                f"{width}x{height}; best display PSNR of a row in bold.", "", cycles_table(width, height)]
    elif name == "step-rules":
        body = ["TV's steps to its stopping rule under each step-size rule of solvers._numerics.pdhg, the same "
                "generic PDHG otherwise, and TV as it runs; display PSNR and seconds beside.", "",
                step_rules_table(width, height)]
    elif name == "limits":
        body = ["What is left above biharmonic on the smooth renders (display PSNR, dB): the default beside a bound "
                "on any local choice between five models and the noise ceiling.", "", limits_table(width, height)]
    elif name == "noise":
        body = ["Noisy samples at the demo's count, 25% LPS: display PSNR (dB) against the converged reference.",
                "", noise_table()]
    elif name == "synthetic":
        body = synthetic_text(args)
    elif name == "1080p":
        body = ["1920x1080 RGB at 25% LPS: PSNR, seconds, iterations and seconds per iteration of each method"
                + ("" if args.skip_cycles else ", on the synthetic volume and on the Cycles volume") + ".", "",
                full_hd(cycles=not args.skip_cycles)]
    else:
        body = [peak_memory_4k()]
    return "\n".join(body)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=160)
    parser.add_argument("--cs-maxiter", type=int, default=400)
    parser.add_argument("--skip-1080p", action="store_true")
    parser.add_argument("--only-1080p", action="store_true", help="only the 1920x1080 table")
    parser.add_argument("--skip-cycles", action="store_true", help="no Cycles renders (needs bpy)")
    parser.add_argument("--cycles-size", default="400x300")
    parser.add_argument("--only-noise", action="store_true", help="only the noisy-samples table")
    parser.add_argument("--only-step-rules", action="store_true", help="only the table of TV's step-size rules")
    parser.add_argument("--only-limits", action="store_true",
                        help="only the table of what is left above biharmonic on the smooth renders")
    parser.add_argument("--skip-synthetic", action="store_true", help="no synthetic-image table")
    parser.add_argument("--skip-memory", action="store_true", help="no peak memory of a 3840x2160 recovery")
    parser.add_argument("--only-cycles", action="store_true", help="only the table of methods on Cycles renders")
    parser.add_argument("--only-synthetic", action="store_true", help="only the synthetic-image table")
    parser.add_argument("--only-memory", action="store_true", help="only the peak memory of a 3840x2160 recovery")
    parser.add_argument("--quick", action="store_true",
                        help="only the synthetic table, on tiny images with CS capped: checks the script works")
    report.add_out_option(parser, "recovery")
    args = parser.parse_args(argv)
    if args.quick:
        args.size, args.cs_maxiter = 24, 10
    run = report.Report(__file__, "Recovery: PSNR and seconds per method, distribution and fraction kept",
                        "The quality (display and linear PSNR) and seconds of every recovery method and of "
                        "peers (biharmonic, nearest, Telea) on Cycles renders and synthetic images, and the time "
                        "and memory of recovering large frames; the header lists the parts this file holds.",
                        argv)
    titles = dict(PARTS)
    made = {}
    for name in selected_parts(args):
        made[titles[name]] = section(name, args)
        print(f"## {titles[name]}\n\n{made[titles[name]]}\n", flush=True)
    report.write_parts(run, report.output_path(args.out, args.quick, "recovery"), [t for _, t in PARTS], made)


def synthetic_text(args):
    # --quick: one smooth and one hard-edged image
    columns, rows = run_table(args.size, args.cs_maxiter,
                              ("volume A (smooth)", "isosurface (edges)") if args.quick else None)
    return ["Synthetic images, linear PSNR (dB) / seconds, every method in the linear domain; best PSNR of a "
            f"row in bold. CS methods capped at {args.cs_maxiter} iterations.", "", markdown(columns, rows, args.size)]


if __name__ == "__main__":
    main()
