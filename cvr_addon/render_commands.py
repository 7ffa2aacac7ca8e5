"""``cvr render`` and ``cvr demo``: compressive renders through ``bpy`` (imported here only)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .. import solvers
from ..solvers import memory
from ..solvers.io import image_io


class RenderCommandError(ValueError):
    """A user-facing error of ``cvr render``/``cvr demo`` (printed as one line)."""


def parse_frames(text: str | None) -> list[int] | None:
    """``"5"``, ``"1-10"``, ``"1..10"``, ``"1-10:2"`` (every 2nd) or a comma list of those; None: current frame."""
    if text is None:
        return None
    frames, seen = [], set()
    for item in text.split(","):
        match = re.fullmatch(r"\s*(-?\d+)\s*(?:(?:-|\.\.)\s*(-?\d+)\s*)?(?::\s*(\d+)\s*)?", item)
        if not match:
            raise RenderCommandError(f"--frames must look like 12, 1-10, 1-10:2 or 1,5-7, got {text!r}")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        step = int(match.group(3) or 1)
        if last < first:
            raise RenderCommandError(f"--frames {item.strip()}: the last frame comes before the first")
        if step < 1:
            raise RenderCommandError(f"--frames {item.strip()}: the step must be at least 1")
        for n in range(first, last + 1, step):
            if n not in seen:
                seen.add(n)
                frames.append(n)
    return frames


def _bpy():
    try:
        import bpy
    except ImportError:
        raise RenderCommandError("this command renders with Blender: install the bpy module "
                                 "(pip install bpy==5.3.0) or run it inside Blender") from None
    return bpy


def _open_blend(path: Path | None):
    """The scene to render: the .blend opened from ``path``, or (inside Blender) the one already open."""
    bpy = _bpy()
    if path is None:
        if not bpy.data.filepath:
            raise RenderCommandError("give SCENE.blend (no .blend file is open)")
        return bpy.context.scene
    if not path.is_file():
        raise RenderCommandError(f"{path}: no such file")
    if path.suffix.lower() != ".blend":
        raise RenderCommandError(f"{path}: not a .blend file")
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), load_ui=False)
    except RuntimeError as error:
        raise RenderCommandError(f"{path}: Blender cannot open it ({str(error).strip().splitlines()[-1]})") from None
    return bpy.context.scene


def blend_relative(path) -> Path:
    """``//...`` as Blender reads it, relative to the open .blend file's folder; other paths as given."""
    import bpy

    text = str(path)
    if text.startswith("//"):
        if not bpy.data.filepath:
            raise RenderCommandError(f"{text}: // means the .blend file's folder, and this scene has no file")
        return Path(bpy.path.abspath(text))
    return Path(path)


def _progress(text: str) -> None:
    print(f"  {text}", flush=True)


def blender_time(seconds: float) -> str:
    """A duration as Blender prints it after a frame (``Time: 01:02.34``), which render managers count."""
    minutes, rest = divmod(max(seconds, 0.0), 60.0)
    return f"Time: {int(minutes):02d}:{rest:05.2f} (Saving: 00:00.00)"


def _check_frame_fits(scene, args, distribution: str) -> None:
    """Refuse, before anything renders, an output frame (the scene's times ``--scale``) too large for memory."""
    from ..operators import frame_shape

    h, w = frame_shape(scene)
    shape = (h * args.scale, w * args.scale)
    try:
        if args.sparse_only:  # the recovery runs elsewhere; here the mask and the sparse frame
            memory.check_mask(shape, distribution)
        else:  # the combined pass, RGBA, is the least a frame recovers
            memory.check_recovery(shape, 4, args.method or "auto")
    except memory.FrameTooLarge as error:
        raise RenderCommandError(f"--scale {args.scale}: {error}") from None


def command_render(args, method_options: dict) -> None:
    from .. import operators
    from ..operators.advice import choose_denoise, choose_guides
    from ..operators.temporal import choose_temporal, shot_starts, still_shot, usual_step, window_neighbours

    scene = _open_blend(args.scene)
    args.output = blend_relative(args.output)
    if args.keep_sparse is not None:
        args.keep_sparse = blend_relative(args.keep_sparse)
    frames = parse_frames(args.frames) or [scene.frame_current]
    if len(frames) > 1 and "#" not in str(args.output):
        raise RenderCommandError("-o needs # where the frame number goes when rendering several frames "
                                 "(e.g. out_####.exr)")
    if args.sparse_only and Path(args.output).suffix.lower() != ".exr":
        raise RenderCommandError("--sparse-only writes multilayer EXR: give -o NAME.exr")
    if args.keep_sparse is not None:
        args.keep_sparse.mkdir(parents=True, exist_ok=True)
    fraction, distribution = args.fraction, args.distribution or "lps"
    if fraction is None:  # with --scale K: the lattice of a render at the scene's resolution
        fraction, distribution = operators.upscale_lattice(args.scale) if args.scale > 1 else (0.25, distribution)
    denoise, why = choose_denoise(scene, args.denoise, fraction=fraction, backend=args.backend, scale=args.scale,
                                  distribution=args.distribution, samples=args.samples)
    if denoise:
        distribution = "grid"
    print(f"denoise the samples: {'on' if denoise else 'off'} ({why})", flush=True)
    try:
        guides, why = choose_guides(scene, args.guides, denoise=denoise)
    except ValueError as error:
        raise RenderCommandError(str(error)) from None
    if denoise:  # the guide is a question only for denoised samples
        print(f"albedo guide: {_switch(guides)} ({why})", flush=True)
    args.distribution = distribution
    _check_frame_fits(scene, args, distribution)
    animation = parse_frames(args.animation) or frames
    if not set(frames) <= set(animation):
        raise RenderCommandError("--frames must be frames of --animation (the whole animation they belong to)")
    radius, why = choose_temporal(args.temporal, animation, scene)
    if len(animation) > 1 or args.temporal != "auto":
        print(f"temporal: {'off' if radius == 0 else f'on, {radius} frames each side'} ({why})", flush=True)
    cuts = shot_starts(scene, animation) if radius else set()
    motion = None
    reach = sorted({animation[j] for i in map(animation.index, frames)
                    for j in range(max(0, i - radius), min(len(animation), i + radius + 1))})
    if radius and still_shot(scene, reach):  # the frames this run's windows reach
        motion = "still"
        print("temporal: nothing moves on screen over these frames: the motion is known to be 0", flush=True)
    render_options = dict(fraction=fraction, distribution=distribution, seed=args.seed, backend=args.backend,
                          samples=args.samples, scale=args.scale, denoise=denoise)
    if guides:
        render_options.update(guides=guides, guide_samples=args.guide_samples)

    def save_sparse(target, sparse, number):
        settings = operators.sparse_settings(scene, sparse, method=args.method, method_options=method_options,
                                             temporal=radius, still_shot=motion == "still", **render_options,
                                             **({"phase": number} if radius else {}))
        operators.save_sparse(target, sparse, settings)

    paths = {number: solvers.io.image_io.frame_path(args.output, number) for number in frames}
    breaks = {number for i, number in enumerate(frames) if number in cuts
              or (i and animation.index(number) != animation.index(frames[i - 1]) + 1)}
    neighbours = set()
    if radius and not args.sparse_only and not args.overwrite:  # a resumed render: the windows of the frames
        neighbours = window_neighbours(frames, [n for n in frames if not paths[n].exists()], radius, breaks)

    def frames_to_write():
        """``(number, path, CompressiveFrame)`` for each frame recovered here (path None: a written frame whose
        samples are rendered again for its neighbours' windows only); None for one skipped (a gap in the
        temporal window) or one whose samples only were written."""
        for number in frames:
            path = paths[number]
            path.parent.mkdir(parents=True, exist_ok=True)  # as Blender does for its render output
            if number in breaks:
                yield number, path, None  # a new shot, or frames of the animation not asked for here
            if path.exists() and not args.overwrite:
                damage = _damage(path) if args.sparse_only else None
                if number in neighbours:
                    print(f"frame {number}: {path} exists, kept; its samples are rendered again for the windows "
                          "of the frames next to it, which are not written yet", flush=True)
                    path = None
                elif damage is None:
                    print(f"frame {number}: {path} exists, skipped (--overwrite to render it again)", flush=True)
                    if args.progress_lines:
                        print(f"Skipping existing frame {number}", flush=True)
                    yield number, path, None
                    continue
                else:
                    print(f"frame {number}: the existing file cannot be used ({damage}); rendering it again",
                          flush=True)
            scene.frame_set(number)
            phase = {"phase": number} if radius else {}
            try:
                if args.sparse_only:
                    sparse = operators.render_samples(scene, adaptive=args.adaptive, method=args.method,
                                                      options=method_options, report=_progress, **render_options,
                                                      **phase)
                    save_sparse(path, sparse, number)
                    h, w = sparse.shape
                    print(f"frame {number}: rendered {sparse.count} of {w}x{h} pixels ({sparse.count / (w * h):.1%}, "
                          f"{sparse.backend} back-end) in {sparse.seconds:.2f} s -> {path}", flush=True)
                    for note in sparse.notes:
                        print(f"  note: {note}")
                    if args.progress_lines:
                        print(blender_time(sparse.seconds), flush=True)
                    continue
                frame = operators.render_compressive(scene, method=args.method, options=method_options,
                                                     adaptive=args.adaptive, report=_progress, **render_options,
                                                     **phase)
            except (operators.RenderCancelled, operators.SparseRenderError, OSError) as error:
                raise RenderCommandError(f"frame {number}: {error}") from None
            if args.keep_sparse is not None and path is not None:
                save_sparse(args.keep_sparse / operators.sparse_path(path).name, frame.sparse, number)
            yield number, path, frame

    def write(number, path, frame, recovered, extra_seconds=0.0, note=None):
        operators.write_frame(path, recovered, frame.channels, scene)
        sparse = frame.sparse
        h, w = sparse.shape
        print(f"frame {number}: rendered {sparse.count} of {w}x{h} pixels ({sparse.count / (w * h):.1%}, "
              f"{sparse.backend} back-end) in {frame.render_seconds:.2f} s; recovered with {args.method} in "
              f"{frame.recovery_seconds + extra_seconds:.2f} s -> {path}", flush=True)
        for line in sparse.notes + ([note] if note else []):
            print(f"  note: {line}")
        if args.progress_lines:
            print(blender_time(frame.render_seconds + frame.recovery_seconds + extra_seconds), flush=True)

    if not radius or args.sparse_only:
        for number, path, frame in frames_to_write():
            if frame is not None:
                write(number, path, frame, frame.recovered)
        return
    _write_temporal(frames_to_write(), radius, write, still=motion == "still", step=usual_step(frames))


def _write_temporal(rendered, radius: int, write, still: bool = False, step: int = 1) -> None:
    """Each frame's colour recovered with its neighbours' (``solvers.temporal``, along the frames' Vector pass where
    they have one) and written as soon as its window is complete; the frames wait in memory until then.
    ``still``: nothing moves on screen (the motion is 0); ``step``: frames of the animation between two rendered."""
    from ..solvers.temporal import temporal_stream_passes

    waiting, shape = {}, []

    def items():
        for number, path, frame in rendered:
            if frame is None:
                yield number, None, None, None
                continue
            waiting[number] = path, frame
            shape[:] = [frame.sparse.shape]
            yield number, frame.recovered, frame.channels, frame.sparse.mask

    def no_motion(a, b):
        return np.zeros((2, *shape[0]), dtype=np.float32)

    for number, result in temporal_stream_passes(items(), radius=radius, motion=no_motion if still else None,
                                                 step=step):
        path, frame = waiting.pop(number)
        if path is not None:  # None: a neighbour only, written before
            write(number, path, frame, result.image, result.seconds, result.note)


def temporal_type(text):
    """``--temporal``'s argument type: auto, off or a number of frames on each side."""
    import argparse

    from ..operators.temporal import parse_temporal

    try:
        return parse_temporal(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _switch(choice) -> str:
    """How a choice of True, False or "auto" (decided for each frame) reads."""
    return "auto" if choice == "auto" else "on" if choice else "off"


def _damage(path) -> str | None:
    """Why the sparse-render file at ``path`` cannot be recovered (damaged, truncated, no sparse render), or None."""
    try:
        solvers.read_sparse(path)
    except image_io.ImageIOError as error:
        return str(error).removeprefix(f"{path}: ")
    return None


def command_demo(args) -> None:
    from .. import operators
    from ..operators.advice import choose_denoise
    from ..operators import demo_scene

    _bpy()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    scene = demo_scene.build_demo_scene(width=args.width, height=args.height, samples=args.samples)
    print(f"demo: a procedural volume, {args.width}x{args.height}, {args.samples} samples per pixel", flush=True)
    full = operators.render_sparse(scene, 1.0, backend="mask")
    print(f"full render: {full.seconds:.1f} s", flush=True)
    denoise, why = choose_denoise(scene, args.denoise, fraction=args.fraction)
    print(f"denoise the samples: {'on' if denoise else 'off'} ({why})", flush=True)
    frame = operators.render_compressive(scene, fraction=args.fraction, distribution="grid" if denoise else "lps",
                                         method=args.method, denoise=denoise, report=_progress)
    reference = solvers.combined_rgb(full.pixels, full.channels)
    recovered = solvers.combined_rgb(frame.recovered, frame.channels)
    operators.write_frame(out / "full.png", full.pixels, full.channels, scene)
    operators.write_frame(out / "sparse.png", frame.sparse.pixels, frame.channels, scene)
    operators.write_frame(out / "recovered.png", frame.recovered, frame.channels, scene)
    operators.write_frame(out / "recovered.exr", frame.recovered, frame.channels, scene)
    image_io.write_image(out / "error.png", solvers.error_image(reference, recovered), ["Y"])
    total = frame.render_seconds + frame.recovery_seconds
    peak = float(reference.max())
    scores = solvers.evaluate(reference, recovered, data_range=peak)
    print(f"compressive: {frame.sparse.count / frame.sparse.mask.size:.0%} of the pixels "
          f"({frame.sparse.backend} back-end) rendered in {frame.render_seconds:.1f} s, recovered with "
          f"{args.method} in {frame.recovery_seconds:.1f} s")
    print(f"time saved: {1 - total / full.seconds:.0%} ({total:.1f} s instead of {full.seconds:.1f} s); "
          f"PSNR {scores['psnr']:.2f} dB, SSIM {scores['ssim']:.4f} against the full render "
          f"(peak {peak:.2f})")
    print(f"wrote {out}/full.png sparse.png recovered.png recovered.exr error.png")


def add_progress_lines_flag(parser) -> None:
    parser.add_argument("--progress-lines", action="store_true",
                        help="also print Blender's lines per frame (Time:, Skipping, Saved: of a PNG preview), "
                        "which render managers such as Flamenco count as progress")


def add_render_parsers(sub, *, fraction_type, positive_int, add_method_flags, methods) -> None:
    from ..operators.advice import ADAPTIVE_SHARE, DENOISE_MODES, GUIDE_MODES
    from ..operators.render.guides import GUIDE_SAMPLES
    from ..solvers.masks import DISTRIBUTIONS

    render = sub.add_parser(
        "render", help="render a .blend compressively and recover the frames",
        description="Render a fraction of the pixels of each frame of SCENE with Blender (the bpy module), "
        "recover the rest and write OUT. The .blend file is never modified.")
    render.add_argument("scene", type=Path, metavar="SCENE.blend", nargs="?",
                        help="the scene file (inside Blender: omit it to render the open file)")
    render.add_argument("-o", "--output", required=True, type=Path,
                        help="output image: .exr keeps every pass, .png/.jpg/.tif the Combined pass through the "
                        "scene's view transform; # becomes the frame number (out_####.exr)")
    render.add_argument("--fraction", type=fraction_type, default=None,
                        help="fraction of the pixels to render (default 0.25; with --scale: 1/K^2)")
    render.add_argument("--distribution", choices=DISTRIBUTIONS, default=None,
                        help="pixel distribution (default lps; grid where the samples are denoised)")
    render.add_argument("--denoise", choices=DENOISE_MODES, default="auto",
                        help="denoise the samples on lattices (grid, m/k^2 of the pixels) before recovering them: "
                        "auto (default: on for Cycles scenes whose fraction is a lattice; on volumes it reaches a "
                        "denoised full render's quality in less time, on surfaces it is the better compressive "
                        "route; the reason is printed), on, off")
    render.add_argument("--guides", choices=GUIDE_MODES, default="auto",
                        help="with denoised samples, render a full-resolution albedo guide (no diffuse bounce) and "
                        "recover the colour guided by it: auto (default: decided for each frame from its own "
                        "denoised lattice, on where a guided recovery predicts held-out samples better, as on "
                        "texture, off where the shading does not follow the albedo, as on gloss; off for "
                        "volumes; each frame prints its choice), on, off")
    render.add_argument("--guide-samples", type=positive_int, default=GUIDE_SAMPLES, metavar="N",
                        help=f"samples per pixel of the albedo guide (default {GUIDE_SAMPLES})")
    render.add_argument("--seed", type=int, default=0, help="random/poisson seed; LPS ordering offset")
    render.add_argument("--method", choices=methods, default="auto",
                        help="recovery method (default auto: ss, triharmonic, hybrid or tv, whichever best "
                        "predicts held-out samples of the frame)")
    render.add_argument("--backend", choices=("auto", "camera", "grid", "mask"), default="auto",
                        help="auto (default), camera (OSL compact render), grid (low-resolution lattice), "
                        "mask (full render, no time saved)")
    render.add_argument("--adaptive", type=float, default=ADAPTIVE_SHARE, metavar="SHARE",
                        help="place this share of the pixels (0 to 0.9, e.g. 0.4) by a second render where a first "
                        "recovery is least certain (default 0: one render)")
    render.add_argument("--samples", type=positive_int, help="samples per pixel (default: the scene's)")
    render.add_argument("--scale", type=positive_int, default=1, metavar="K",
                        help="upscale: the output is K times the scene's resolution")
    render.add_argument("--frames", help="frames: 12, 1-10, 1-10:2 (a step), 1,5-7 (default: the current frame)")
    render.add_argument("--animation", metavar="FRAMES",
                        help="the frames of the whole animation --frames is part of, as --frames takes them (a farm "
                        "renders it in chunks): the temporal choice, shot cuts and the still-shot test look at all "
                        "of them, so every chunk renders alike (default: --frames)")
    render.add_argument("--temporal", type=temporal_type, default="auto", metavar="auto|off|N",
                        help="animations: the rendered pixels move with the frame and each frame is recovered with "
                        "up to N frames on each side, warped onto it by their optical flow, colour that disagrees "
                        "with its own samples left out (auto, the default: 2 for 3 frames or more; off: every frame "
                        "alone). Camera markers and jumps in --frames start a new shot. With --sparse-only the "
                        "files record it for `cvr recover`")
    render.add_argument("--overwrite", action="store_true",
                        help="render frames whose output exists too (default: skip them, to resume)")
    render.add_argument("--sparse-only", action="store_true",
                        help="write the rendered pixels of each frame (every pass, the mask and the settings) "
                        "as a multilayer EXR for `cvr recover`, and recover nothing")
    render.add_argument("--keep-sparse", type=Path, metavar="DIR",
                        help="also write the rendered pixels and the mask (EXR) into DIR")
    add_progress_lines_flag(render)
    add_method_flags(render)

    demo = sub.add_parser(
        "demo", help="render the built-in volume scene compressively and compare with its full render",
        description="Build a procedural volume scene, render it in full and with a fraction of its pixels, "
        "recover, and write the images, the error image, the time saved and the PSNR.")
    demo.add_argument("-o", "--output", default="demo_out", help="folder for the images (default demo_out)")
    demo.add_argument("--fraction", type=fraction_type, default=0.25)
    demo.add_argument("--method", choices=methods, default="auto")
    demo.add_argument("--denoise", choices=DENOISE_MODES, default="auto",
                      help="denoise the samples on a lattice first (auto: on, the demo is a volume)")
    demo.add_argument("--width", type=positive_int, default=960)
    demo.add_argument("--height", type=positive_int, default=540)
    demo.add_argument("--samples", type=positive_int, default=32)
