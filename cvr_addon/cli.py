"""The ``cvr`` command: masks, recovery, evaluation and the demo, from files.

Other tools and farm scripts call it, so its arguments are a contract:

    cvr mask --size WxH --fraction F --distribution {lps,random,poisson,grid} [--seed N] -o MASK.png
    cvr recover SPARSE --mask MASK -o OUT [--method M] [method options]
    cvr recover LOWRES --scale K -o OUT [--method M] [method options]
    cvr recover SPARSE.exr ... | "NAME_####.sparse.exr" [-o OUT_####.exr] [--method M [options]]
                [--jobs N] [--overwrite]
    cvr eval REFERENCE CANDIDATE [--error-image ERR.png]
    cvr render [SCENE.blend] -o OUT [--fraction F] [--distribution D] [--seed N] [--method M [options]]
               [--backend B] [--samples N] [--scale K] [--frames A-B:S,...] [--keep-sparse DIR]
               [--sparse-only] [--overwrite]
    cvr demo [-o DIR] [--fraction F] [--method M] [--width W] [--height H] [--samples N]
    cvr build-extension [-o DIR] [--platform NAME ...]

Bad input ends with a non-zero exit status and one line naming the problem;
no output file is left behind (files are written under a temporary name and
renamed). Only ``render`` and ``demo`` import ``bpy`` (in ``render_commands``);
``build-extension`` runs Blender's ``blender_ext.py`` from the installed ``bpy``.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import time
from pathlib import Path

from .. import solvers
from ..solvers.io import image_io
from ..solvers.masks import DISTRIBUTIONS
from .render_commands import (RenderCommandError, add_progress_lines_flag, add_render_parsers, blender_time,
                              temporal_type as _temporal_type)
from .watchdog import watched


def _spline_weight(text: str):
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'auto', got {text!r}") from None


#: command-line flags of the method options, and the option each one sets
METHOD_FLAGS = {
    "lam": ("--lam", _spline_weight,
            "SS, hybrid, auto: weight of the BL2 spline energy, or 'auto' (SS's and auto's default: chosen "
            "from the samples' noise by cross-validation; hybrid's default 1e-2)"),
    "eps": ("--eps", float, "TV, CS-Wavelet: allowed RMS deviation from each rendered value (default 0)"),
    "tol": ("--tol", float, "stopping tolerance of the method's solver (see its docstring)"),
    "maxiter": ("--maxiter", int, "safety limit on the solver's iterations"),
    "norm": ("--tv-norm", str, "TV: isotropic (default) or anisotropic"),
    "blur": ("--blur", float, "CS-Wavelet: Fourier-domain blur std (default 20)"),
    "workers": ("--threads", int, "SS, triharmonic, hybrid, auto: worker threads (default: CVR_THREADS or the "
                "CPU count)"),
}


def add_method_flags(parser) -> None:
    for option, (flag, kind, text) in METHOD_FLAGS.items():
        parser.add_argument(flag, dest=option, type=kind, default=None, help=text)
    parser.add_argument("--linear", action="store_true",
                        help="recover colour in scene-linear values, not the perceptual (display-like) domain")


class CommandError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1920x1080, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    return w, h


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"fraction must be a number, got {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"fraction must be in (0, 1], got {value}")
    return value


def _whole_number(text: str, minimum: int, expected: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{expected}, got {value}")
    return value


def _positive_int(text: str) -> int:
    return _whole_number(text, 1, "expected a positive integer")


def _method_options(args) -> dict:
    allowed = solvers.method_options(args.method)
    options = {}
    for option, (flag, _, _) in METHOD_FLAGS.items():
        value = getattr(args, option)
        if value is None:
            continue
        if option not in allowed:
            raise CommandError(f"{flag} does not apply to method {args.method!r}")
        options[option] = value
    if getattr(args, "linear", False):
        options["perceptual"] = False
    return options


class RecoveryProgress:
    """One line on ``stream`` with what a recovery runs and its steps, at most once per ``every`` seconds.

    A single frame can take long (TV runs hundreds of steps on a large frame)
    and would otherwise print nothing until it is written. Nothing is
    printed for a recovery shorter than ``every``.
    """

    def __init__(self, method: str, stream=sys.stderr, every: float = 1.0):
        self.label = "scoring the candidates" if method == "auto" else method
        self.stream, self.every = stream, every
        self.steps, self.shown, self.width = 0, False, 0
        self.last = time.monotonic()

    def step(self, *_) -> bool:
        """The methods' callback: counts a step; never stops the recovery."""
        self.steps += 1
        now = time.monotonic()
        if now - self.last >= self.every:
            self.last = now
            text = f"recover: {self.label}, step {self.steps}"
            self.width = max(self.width, len(text))
            self.stream.write("\r" + text.ljust(self.width))
            self.stream.flush()
            self.shown = True
        return False

    def chosen(self, method: str) -> None:
        """``auto`` has chosen: its steps from now on are ``method``'s."""
        self.label, self.steps = method, 0

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------------------
# subcommands


def command_mask(args) -> None:
    w, h = args.size
    try:
        mask = solvers.make_mask((h, w), args.fraction, args.distribution, seed=args.seed)
    except ValueError as error:
        raise CommandError(str(error)) from None
    image_io.write_mask(args.output, mask)
    print(f"{args.output}: {int(mask.sum())} of {w * h} pixels ({mask.mean():.4f}), {args.distribution}")


def command_recover(args) -> None:
    if args.mask is None and args.scale is None:
        return command_recover_sparse(args)
    if len(args.input) != 1 or args.output is None:
        raise CommandError("with --mask or --scale give one image and -o OUT")
    args.method = args.method or "auto"
    options = _method_options(args)
    progress = RecoveryProgress(args.method)
    chosen = []
    if args.method == "auto":
        options["report"] = lambda method, errors: chosen.append(method) or progress.chosen(method)
    if "callback" in inspect.signature(solvers.METHODS[args.method]).parameters:
        options["callback"] = progress.step
    source = args.input[0]
    values, names, _ = image_io.read_image(source)
    start = time.perf_counter()
    try:
        if args.scale is not None:
            recovered = solvers.upscale(values, args.scale, args.method, **options)
        else:
            mask = image_io.read_mask(args.mask)
            if mask.shape != values.shape[:2]:
                raise CommandError(f"{source} is {values.shape[1]}x{values.shape[0]} but the mask "
                                   f"{args.mask} is {mask.shape[1]}x{mask.shape[0]}")
            recovered = solvers.recover(values, mask, args.method, **options)
    finally:
        progress.close()
    seconds = time.perf_counter() - start
    image_io.write_image(args.output, recovered, names)
    method = f"auto ({chosen[0]})" if chosen else args.method  # a constant image is filled, nothing chosen
    print(f"{args.output}: recovered with {method} in {seconds:.2f} s")


def command_recover_sparse(args) -> None:
    """Sparse-render files (``cvr render --sparse-only``): the file says how; flags override."""
    from .recover_sequence import preview_path, recover_sequence
    from .recover_window import recover_sequence_temporal

    options = None  # the file's method and options
    if args.method:
        options = _method_options(args)
    elif any(getattr(args, option) is not None for option in METHOD_FLAGS) or args.linear:
        raise CommandError("method options need --method (otherwise each file's own method and options are used)")
    announce = None
    if args.progress_lines:  # Blender's lines, which render managers count; no progress bar
        def announce(kind, source, target, seconds):
            if kind == "skipped":
                print(f"Skipping existing frame {target}", flush=True)
                return
            if target.suffix.lower() == ".exr":
                print(f"Saved: '{preview_path(target)}'", flush=True)
            print(blender_time(seconds), flush=True)
    common = dict(method=args.method, options=options, jobs=args.jobs, overwrite=args.overwrite,
                  stream=None if args.progress_lines else sys.stderr)
    radius = _recover_radius(args)
    if radius:
        def announce_note(kind, source, target, detail, _announce=announce):
            if kind == "note":
                print(f"{target}: {detail}", flush=True)
            elif _announce:
                _announce(kind, source, target, detail)

        result = recover_sequence_temporal(args.input, args.output, radius=radius, neighbours=args.neighbours or (),
                                           announce=announce_note, **common)
    else:
        result = recover_sequence(args.input, args.output, announce=announce, **common)
    for path in result.written:
        print(f"{path}: recovered")
    for source, reason in result.failed:
        print(f"cvr recover: error: {reason}" if str(source) in reason else f"cvr recover: error: {source}: {reason}",
              file=sys.stderr)
    if result.failed:
        raise SystemExit(2)


def _recover_radius(args) -> int:
    """Frames on each side each file is recovered with: ``--temporal N``/``off``, or (auto) what the render
    recorded (``cvr render --temporal`` with ``--sparse-only``), with more than one file."""
    from .recover_sequence import expand_inputs
    from .recover_window import recorded_radius

    if args.temporal == "off":
        return 0
    if args.temporal != "auto":
        return int(args.temporal)
    try:
        sources = expand_inputs(args.input) + [p for p in args.neighbours or () if p.exists()]
    except ValueError as error:
        raise CommandError(str(error)) from None
    return recorded_radius(sources) if len(sources) > 1 else 0


def command_eval(args) -> None:
    reference, _, _ = image_io.read_image(args.reference)
    candidate, _, _ = image_io.read_image(args.candidate)
    if reference.shape != candidate.shape:
        raise CommandError(f"{args.reference} is {reference.shape[1]}x{reference.shape[0]}x{reference.shape[2]} "
                           f"but {args.candidate} is {candidate.shape[1]}x{candidate.shape[0]}x{candidate.shape[2]}")
    if args.error_image:
        image_io.write_image(args.error_image, solvers.error_image(reference, candidate), ["Y"])
    print(json.dumps(solvers.evaluate(reference, candidate, data_range=args.data_range)))


def command_render(args) -> None:
    from .render_commands import command_render as run

    run(args, _method_options(args))


def command_demo(args) -> None:
    from .render_commands import command_demo as run

    run(args)


def command_build_extension(args) -> None:
    try:
        from . import build_extension
    except ImportError:  # the installed extension leaves the zip builder out
        raise CommandError("build-extension runs from a source checkout of Compressive Rendering, "
                           "not from the installed extension") from None
    try:
        build_extension.build_extension(args.output, args.platform or None)
    except build_extension.BuildError as error:
        raise CommandError(str(error)) from None


# ---------------------------------------------------------------------------


def _stall_limit(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seconds, got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"seconds >= 0, got {text}")
    return value


def _retries(text: str) -> int:
    return _whole_number(text, 0, "a whole number >= 0")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cvr", description="Compressive rendering: render a fraction of "
                                     "the pixels, recover the rest.")
    parser.add_argument("--stall-limit", type=_stall_limit, default=0.0, metavar="SECONDS",
                        help="end the command when this many seconds pass with no line written and no Cycles status "
                        "update (a hung Blender on a farm), and run it again, as when it crashes; the command runs in "
                        "a process of its own that this one watches (default 0: off)")
    parser.add_argument("--stall-retries", type=_retries, default=1, metavar="N",
                        help="with --stall-limit: how many times a stalled or crashed command runs again before it "
                        "fails (status 124 after a stall, 128 + the signal after a crash; default 1)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    mask = sub.add_parser("mask", help="write a pixel mask", description="Write a mask image: white pixels "
                          "are rendered.")
    mask.add_argument("--size", type=_parse_size, required=True, metavar="WxH", help="frame size, e.g. 1920x1080")
    mask.add_argument("--fraction", type=_fraction, required=True, help="fraction of pixels kept, in (0, 1]")
    mask.add_argument("--distribution", choices=DISTRIBUTIONS, default="lps",
                      help="lps (progressive low discrepancy, default), random, poisson (blue noise), "
                      "grid (lattices: m of every k x k block, e.g. 1/4, 1/2, 3/4, 1/9)")
    mask.add_argument("--seed", type=int, default=0, help="random/poisson seed; LPS ordering offset")
    mask.add_argument("-o", "--output", required=True, type=Path, help="mask image to write (PNG)")
    mask.set_defaults(run=command_mask)

    recover = sub.add_parser("recover", help="recover a frame from its rendered pixels",
                             description="Recover the missing pixels of SPARSE (only the pixels the mask marks "
                             "are read, whatever the others hold), or upscale a low-resolution frame.")
    recover.add_argument("input", type=Path, nargs="+", metavar="SPARSE",
                         help="sparse-render EXR(s) from `cvr render --sparse-only` (a list, or a pattern with #), "
                         "or one image holding the rendered pixels with --mask / --scale, or with --temporal N the "
                         "frames of an animation rendered in full (each kept as rendered and recovered with its "
                         "neighbours, along their Vector pass where they have one)")
    source = recover.add_mutually_exclusive_group()
    source.add_argument("--mask", type=Path, help="mask image: nonzero means rendered")
    source.add_argument("--scale", type=_positive_int, metavar="K", help="upscale a full low-resolution frame by K")
    recover.add_argument("-o", "--output", type=Path, help="output image; format from extension; # becomes the "
                         "frame number (default for sparse renders: NAME.exr beside NAME.sparse.exr)")
    recover.add_argument("--method", choices=list(solvers.METHODS), default=None, help="recovery method "
                         "(default: the sparse render's, else auto)")
    recover.add_argument("--jobs", type=_positive_int, help="frames recovered at once (default: one per core)")
    recover.add_argument("--overwrite", action="store_true", help="recover frames whose output exists too")
    recover.add_argument("--temporal", type=_temporal_type, default="auto", metavar="auto|off|N",
                         help="an animation's sparse files or full frames: recover each frame with up to N frames on "
                         "each side (auto, the default: as `cvr render --temporal` recorded in the sparse files; off: "
                         "each alone)")
    recover.add_argument("--neighbours", type=Path, nargs="+", action="extend", metavar="SPARSE",
                         help="sparse files of the frames around these (another farm task's), read for the temporal "
                         "window only, not recovered; one that is missing is named and left out")
    add_method_flags(recover)
    add_progress_lines_flag(recover)
    recover.set_defaults(run=command_recover)

    evaluate = sub.add_parser("eval", help="compare a candidate with a reference",
                              description="Print one JSON object with psnr, ssim and delta_e_luv_mean.")
    evaluate.add_argument("reference", type=Path)
    evaluate.add_argument("candidate", type=Path)
    evaluate.add_argument("--error-image", type=Path, help="write the CIELUV error image (dE 0..20 -> black..white)")
    evaluate.add_argument("--data-range", type=float, default=1.0, help="peak value for PSNR/SSIM (default 1)")
    evaluate.set_defaults(run=command_eval)

    add_render_parsers(sub, fraction_type=_fraction, positive_int=_positive_int, add_method_flags=add_method_flags,
                       methods=list(solvers.METHODS))
    sub.choices["render"].set_defaults(run=command_render)
    sub.choices["demo"].set_defaults(run=command_demo)

    try:
        from .build_extension import PLATFORMS
    except ImportError:  # the installed extension: the command explains itself when run
        PLATFORMS = None

    build = sub.add_parser("build-extension", help="build the installable extension zips",
                           description="Download the wheels the add-on needs (scipy, scikit-image, PyWavelets and "
                           "their dependencies; never numpy) for every platform and Python of Blender 4.5+, and "
                           "build one zip per platform with Blender's blender_ext.py.")
    build.add_argument("-o", "--output", type=Path, default=Path("dist"), help="folder for the zips (default dist)")
    build.add_argument("--platform", action="append", choices=list(PLATFORMS) if PLATFORMS else None,
                       help="build for this platform only (repeatable; default: all)")
    build.set_defaults(run=command_build_extension)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return watched(lambda: run_command(args), args.stall_limit, args.stall_retries,
                       arguments=sys.argv[1:] if argv is None else argv)
    except ValueError as error:  # the stall limit's own arguments
        print(f"cvr: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C while the watcher starts the command
        print(f"cvr {args.command}: interrupted", file=sys.stderr)
        return 130


def run_command(args) -> int:
    """The parsed command, run here; its exit status, with a failure told in one line."""
    try:
        args.run(args)
    except (CommandError, RenderCommandError, ValueError, TypeError, image_io.ImageIOError, OSError,
            RuntimeError) as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        print(f"cvr {args.command}: error: {message}", file=sys.stderr)
        return 2
    except MemoryError:  # the size checks refuse what cannot fit; this is what slipped past them
        print(f"cvr {args.command}: error: out of memory (try a smaller frame, or fewer --jobs)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cvr {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
