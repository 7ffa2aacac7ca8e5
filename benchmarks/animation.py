"""Animations at equal time per frame: each frame alone, or recovered with its neighbours?

    .venv/bin/python benchmarks/animation.py            # 7 scenes, 240x136, 8 frames
    .venv/bin/python benchmarks/animation.py --full     # 4 scenes, 960x540, 24 frames (hours: see below)
    .venv/bin/python benchmarks/animation.py --quick    # 2 scenes, 48x28, 4 frames: checks the script works
    options: --width W --height H --frames N --samples S --reference-factor K --scenes a,b --out PATH --fresh

A run (not --quick) can be done a scene at a time (``--scenes``): the results of each scene are kept in a JSON file
beside the Markdown (docs/benchmarks/animation.json, animation_full.json), and the Markdown is written from all the
scenes measured at the same settings, each with its date and command. Every frame's renders are kept in
.cache/animation/ (ignored by git), so a run that stops resumes at the frame it reached, and a change to the
windowed recovery is measured again without rendering (``--fresh`` renders everything anew).

Four animated scenes: (i) a still camera on a turning volume, (ii) a camera trucking past the volume,
(iii) the path-traced room with a camera move, (iv) a hard-edged ball crossing a textured floor
(disocclusions); and, at the default size, three surface scenes that no constant was tuned on, to check the
choices hold (a camera orbiting glossy balls, a metal ball rolling over a checker floor among others that
reflect it, a camera trucking past rods a pixel or two thick). The surface scenes' lead of (b-t) over (b) at
the default size is kept in operators/measured_advice.json for the reason ``cvr render`` prints on surfaces.
Each frame, at an equal ray budget (S samples per rendered pixel of a 2x2 lattice, S/4 per pixel of the full
frame):

- (a) the full frame at S/4 samples; (b) the same denoised by OpenImageDenoise;
- (b-t) (b) followed by the windowed recovery of ``solvers.temporal`` (every pixel "rendered"), what
  ``cvr recover --temporal 2`` does to an animation rendered in full (on surfaces along its Vector pass);
- (s) a 3-frame median of (b) warped onto each frame (the Super Image Denoiser's temporal mode): along the
  Vector pass on surfaces, along the optical flow where there is none (volumes);
- per frame: the lattice that moves with the frame, denoised, recovered alone (``auto``);
- temporal: the same recovered with its neighbours (``--temporal 2``; on surfaces along the lattice's Vector
  pass, which a frame rendered for its window has);
- defaults: what ``cvr render --frames`` does unasked: the temporal route on volumes; on surfaces each frame
  alone on the still's lattice, with the albedo guide where the frame asks for it;
- temporal at S/2 and S/4: the temporal route at half and a quarter of the rays (fewer samples per rendered
  pixel), to see what its lead is worth in time: (b)'s quality at a fraction of its time.

The reference is S x K samples per pixel, denoised (so its own noise does not count as flicker).
Measured: mean and worst-frame display PSNR (and linear), flicker (the mean absolute change of the
display-value error from one frame to the next, ``benchmarks/temporal.py``'s measure on display values) and
its ratio to (b)'s, the error where the ball uncovers the floor (iv: pixels whose reference changes by
more than 0.1 from the previous frame), the seconds per frame, and what a better choice of each frame's window
could gain (the rule against an oracle that picks 0, 1 or 2 frames a side for each frame from the reference).
Writes docs/benchmarks/animation.md, per-frame PSNR plots docs/evaluation/animation_*.png and a strip of (b)
beside temporal, docs/evaluation/animation_strip.gif (with --quick: bench_out/; with --full: animation_full*). The
reference's own noise is stated: the first two frames are rendered again with another seed, and the table gives
the PSNR between the two references and the flicker of one measured against the other (what a perfect sequence
would score).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from cvr import operators, solvers
from cvr.operators import advice
from cvr.solvers.metrics import display_values
from cvr.solvers.passes import motion_channels
from cvr.solvers.temporal import temporal_recover
from cvr.solvers.temporal.motion import estimate_flow, luminance, vector_flows, warp

sys.path.insert(0, str(Path(__file__).parent))

import advice_scenes  # noqa: E402
import paper_scenes  # noqa: E402
import report  # noqa: E402

FRACTION = 0.25
#: the temporal lattice at fewer rays than (b)'s: what its lead buys in time ("(b)'s quality in less time")
FEWER_RAYS = {"temporal, S/2": 2, "temporal, S/4": 4}
SEQUENCES = ("a", "b", "b-t", "s", "per frame", "temporal", "defaults", *FEWER_RAYS)
LABELS = {"a": "(a) full frame, S/4 samples", "b": "(b) full frame, S/4 samples + OIDN",
          "b-t": "(b-t) (b) + windowed recovery", "s": "(s) (b), 3-frame median along the motion",
          "per frame": "lattice moving with the frame, each frame alone",
          "temporal": "lattice moving with the frame, with its neighbours (--temporal 2)",
          "defaults": "cvr render --frames at its defaults",
          **{key: f"lattice with its neighbours at S/{divisor} samples (1/{divisor} of the rays)"
             for key, divisor in FEWER_RAYS.items()}}


def keyed(obj, frames, *, dx=0.0, turn_degrees=0.0) -> None:
    """Keys at frames 1 and ``frames``: ``obj`` moves ``dx`` along x and turns ``turn_degrees`` about z a frame."""
    x, z = obj.location.x, obj.rotation_euler.z
    for frame in (1, frames):
        if dx:
            obj.location.x = x + dx * (frame - 1)
            obj.keyframe_insert("location", frame=frame)
        if turn_degrees:
            obj.rotation_euler.z = z + math.radians(turn_degrees) * (frame - 1)
            obj.keyframe_insert("rotation_euler", frame=frame)


def turning_volume(width, height, samples, frames):
    scene = paper_scenes.smooth_volume(width, height, samples)
    keyed(next(o for o in scene.objects if o.type == "MESH"), frames, turn_degrees=2.0)
    return scene


def trucking_volume(width, height, samples, frames):
    scene = paper_scenes.smooth_volume(width, height, samples)
    keyed(scene.camera, frames, dx=0.04)
    return scene


def moving_room(width, height, samples, frames):
    scene = paper_scenes.path_traced(width, height, samples)
    keyed(scene.camera, frames, dx=0.03, turn_degrees=0.3)
    return scene


def crossing_ball(width, height, samples, frames):
    scene = paper_scenes.diffuse_texture(width, height, samples)
    keyed(next(o for o in scene.objects if o.type == "MESH" and "Ball" in o.name), frames, dx=0.15)
    return scene


def orbiting_glossy(width, height, samples, frames):
    scene = advice_scenes.glossy(width, height, samples)
    keyed(scene.camera, frames, dx=0.05, turn_degrees=0.4)
    return scene


def rolling_metal(width, height, samples, frames):
    scene = advice_scenes.metallic(width, height, samples)
    keyed(scene.objects["Gold"], frames, dx=0.12)
    return scene


def trucking_rods(width, height, samples, frames):
    scene = advice_scenes.fine_geometry(width, height, samples)
    keyed(scene.camera, frames, dx=0.03)
    return scene


CACHE = Path(__file__).resolve().parents[1] / ".cache" / "animation"
#: frames rendered again with another seed to state the reference's own noise
NOISE_FRAMES = 2
STRIP_SCENE = "camera past a volume"

SCENES = {"turning volume": turning_volume, "camera past a volume": trucking_volume,
          "room with a camera move": moving_room, "ball crossing a texture": crossing_ball}
#: scenes no constant of the windowed recovery was tuned on, to check that its choices hold elsewhere (at the
#: default size; ``--full`` measures the four above unless ``--scenes`` names these)
CHECK_SCENES = {"camera orbiting glossy balls": orbiting_glossy, "metal ball rolling over a checker": rolling_metal,
                "camera past fine rods": trucking_rods}
ALL_SCENES = {**SCENES, **CHECK_SCENES}
SURFACE_SCENES = ("room with a camera move", "ball crossing a texture", *CHECK_SCENES)


def flow_median(frames, motion=()):
    """(s): each frame the per-channel median of itself and its two neighbours warped onto it, along the Vector pass
    where ``motion`` (each frame's, :func:`motion_of`) has it, else along the estimated flow."""
    out = []
    for t, frame in enumerate(frames):
        stack = [frame]
        towards = vector_flows(motion[t][..., :4], None, motion[t][..., 4]) if len(motion) else (None, None)
        for s, known in zip((t - 1, t + 1), towards):
            if 0 <= s < len(frames):
                flow = estimate_flow(luminance(frame), luminance(frames[s]))
                if known is not None:
                    flow = np.where(np.isnan(known), flow, known)
                stack.append(warp(frames[s], flow))
        out.append(np.median(np.stack(stack), axis=0) if len(stack) == 3 else frame)
    return out


def cache_folder(name, args) -> Path:
    import bpy

    version = "-".join(str(v) for v in bpy.app.version)
    # "-artist": renders of the scenes as an artist's (no denoising passes stored), timed anew
    return CACHE / (f"{name.replace(' ', '_')}-{args.width}x{args.height}-{args.frames}f-s{args.samples}"
                    f"-k{args.reference_factor}-blender{version}-artist")


def render_frame(scene, frame, args, log) -> dict:
    """Every render of one frame: ``{sequence: image}``, the lattice's ``mask`` and ``{sequence: seconds}``."""
    quarter = max(1, args.samples // 4)
    scene.frame_set(frame)
    images, seconds = {}, {}
    scene.cycles.use_denoising = True
    ref = operators.render_sparse(scene, 1.0, backend="mask", samples=args.samples * args.reference_factor)
    images["reference"] = solvers.combined_rgb(ref.pixels, ref.channels)
    if frame <= NOISE_FRAMES:
        seed = scene.cycles.seed
        scene.cycles.seed = seed + 1
        try:
            again = operators.render_sparse(scene, 1.0, backend="mask", samples=args.samples * args.reference_factor)
        finally:
            scene.cycles.seed = seed
        images["reference, another seed"] = solvers.combined_rgb(again.pixels, again.channels)
    surfaces = surfaces_of(scene)
    layer = scene.view_layers[0]
    layer.use_pass_vector = layer.use_pass_z = surfaces  # an artist's full render for the window, on surfaces
    b = operators.render_sparse(scene, 1.0, backend="mask", samples=quarter)
    layer.use_pass_vector = layer.use_pass_z = False
    scene.cycles.use_denoising = False
    images["b"], seconds["b"] = solvers.combined_rgb(b.pixels, b.channels), b.seconds
    if surfaces:
        images["b motion"] = motion_of(b.pixels, b.channels)
    a = operators.render_sparse(scene, 1.0, backend="mask", samples=quarter)
    images["a"], seconds["a"] = solvers.combined_rgb(a.pixels, a.channels), a.seconds
    lattice = moving_lattice(scene, frame, args.samples, "per frame", images)
    seconds["per frame"] = lattice.render_seconds + lattice.recovery_seconds
    images["mask"] = lattice.sparse.mask
    log(f"  frame {frame}: reference {ref.seconds:.1f} s, (b) {b.seconds:.2f} s, lattice "
        f"{lattice.render_seconds:.2f} + {lattice.recovery_seconds:.2f} s")
    if surfaces:
        alone = operators.render_compressive(scene, fraction=FRACTION, distribution="grid", denoise=True,
                                             guides="auto", samples=args.samples)
        images["defaults"] = solvers.combined_rgb(alone.recovered, alone.channels)
        seconds["defaults"] = alone.render_seconds + alone.recovery_seconds
    return {"images": images, "seconds": seconds}


def moving_lattice(scene, frame, samples, name, images):
    """The frame's lattice, moving with the frame, at ``samples``, denoised and recovered alone: its colour (and, on
    surfaces, the Vector and Depth passes a frame rendered for its window has, as cvr render's) into ``images``
    under ``name`` (and ``"<name> motion"``); the render returned."""
    lattice = operators.render_compressive(scene, fraction=FRACTION, distribution="grid", denoise=True,
                                           samples=samples, phase=frame)
    images[name] = solvers.combined_rgb(lattice.recovered, lattice.channels)
    if surfaces_of(scene):
        images[f"{name} motion"] = motion_of(lattice.recovered, lattice.channels)
    return lattice


def render_fewer_rays(scene, frame, args, log) -> dict:
    """The frame's moving lattice at fewer samples (:data:`FEWER_RAYS`), each recovered alone: ``{"images":
    {"<key> alone": image}, "seconds": {key: seconds}}`` (kept apart in the cache, so frames rendered before
    these rows existed are not rendered again)."""
    scene.frame_set(frame)
    images, seconds = {}, {}
    for key, divisor in FEWER_RAYS.items():
        lattice = moving_lattice(scene, frame, max(1, args.samples // divisor), f"{key} alone", images)
        seconds[key] = lattice.render_seconds + lattice.recovery_seconds
    log(f"  frame {frame}: " + ", ".join(f"lattice at S/{divisor} {seconds[key]:.2f} s"
                                         for key, divisor in FEWER_RAYS.items()))
    return {"images": images, "seconds": seconds}


def surfaces_of(scene) -> bool:
    return not advice.is_volume_scene(scene)


def motion_of(pixels, channels) -> np.ndarray:
    """``(H, W, 5)``: the Vector pass (X, Y, Z, W) and the Depth of a render that has them."""
    vectors, depth = motion_channels(channels)
    if vectors is None or depth is None:
        raise RuntimeError("the render has no Vector and Depth passes")
    return pixels[..., vectors + [depth]]


def cached_frame(folder: Path | None, frame: int, render, fresh: bool, part: str = "") -> tuple[dict, bool]:
    """Frame ``frame``'s renders (those of ``part``) from ``folder`` (``True``), or ``render()`` stored there
    (``False``); no ``folder``: rendered, not stored."""
    if folder is None:
        return render(), False
    path = folder / f"frame_{frame:04d}{'-' + part if part else ''}.npz"
    if path.exists() and not fresh:
        with np.load(path) as stored:
            images = {key[len("image "):]: stored[key] for key in stored.files if key.startswith("image ")}
            seconds = json.loads(str(stored["seconds"]))
        return {"images": images, "seconds": seconds}, True
    made = render()
    folder.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.npz")
    np.savez_compressed(partial, seconds=json.dumps(made["seconds"]),
                        **{f"image {key}": value for key, value in made["images"].items()})
    partial.replace(path)  # a run stopped while writing leaves no half frame behind
    return made, False


def render_scene(name, args, log):
    scene = ALL_SCENES[name](args.width, args.height, args.samples, args.frames)
    # as an artist's scene: paper_scenes stores Cycles' denoising passes for benchmarks/paper.py, and the lattice
    # route would recover them too (at 960x540, most of a frame's recovery time)
    for layer in scene.view_layers:
        layer.cycles.denoising_store_passes = False
    shape = (args.height, args.width)
    folder = None if args.quick else cache_folder(name, args)  # the quick check renders what it measures
    seq = {key: [] for key in ("reference", "reference, another seed", "b motion", "per frame motion") + SEQUENCES}
    seconds = {key: [] for key in SEQUENCES}
    rendered, reused, loaded = [], 0, False

    def render(frame, how=render_frame):
        nonlocal loaded
        if not loaded:  # the first render of a process loads the scene: not timed
            operators.render_sparse(scene, FRACTION, samples=1)
            loaded = True
        return how(scene, frame, args, log)

    for frame in range(1, args.frames + 1):
        made, from_cache = cached_frame(folder, frame, lambda: render(frame), args.fresh)
        fewer, _ = cached_frame(folder, frame, lambda: render(frame, render_fewer_rays), args.fresh, "fewer-rays")
        reused += from_cache
        for key, image in {**made["images"], **fewer["images"]}.items():
            if key == "mask":
                rendered.append(image)
            else:
                seq.setdefault(key, []).append(image)
        for key, value in {**made["seconds"], **fewer["seconds"]}.items():
            seconds[key].append(value)
    if reused:
        log(f"  {reused} of {args.frames} frames' renders from {folder}")
    lattice = rendered.__getitem__  # the same phase, so the same pixels, at every sample count
    # (route, the frames it starts from, their rendered pixels, the seconds those frames took)
    routes = [("temporal", "per frame", lattice, "per frame"),
              ("b-t", "b", lambda t: np.ones(shape, dtype=bool), "b"),
              *((key, f"{key} alone", lattice, key) for key in FEWER_RAYS)]
    for key, source, mask_of, timed in routes:
        frames, motion = seq[source], {}
        if seq.get(source + " motion"):  # surfaces: along the Vector pass, as cvr render and cvr recover follow it
            frames = [np.concatenate([x, m], axis=-1) for x, m in zip(frames, seq[source + " motion"])]
            motion = dict(colour=[0, 1, 2], vectors=[3, 4, 5, 6], depth=7)
        masks = [mask_of(t) for t in range(args.frames)]
        results = temporal_recover(frames, masks, **motion)
        seq[key] = [r.image[..., :3] for r in results]
        seconds[key] = [s + r.seconds for s, r in zip(seconds[timed], results)]
        if key not in WINDOWED:
            continue
        seq[f"{key}, radius 1"] = [r.image[..., :3] for r in temporal_recover(frames, masks, radius=1, **motion)]
    if not seq["defaults"]:
        seq["defaults"], seconds["defaults"] = seq["temporal"], seconds["temporal"]
    start = time.perf_counter()
    seq["s"] = flow_median(seq["b"], seq["b motion"])
    seconds["s"] = [s + (time.perf_counter() - start) / args.frames for s in seconds["b"]]
    return seq, seconds, reused


def flicker(sequence, reference) -> float:
    errors = [display_values(x) - display_values(r) for x, r in zip(sequence, reference)]
    return float(np.mean([np.abs(b - a).mean() for a, b in zip(errors, errors[1:])]))


def uncovered_error(sequence, reference):
    """Display RMS error on the pixels whose reference changed by more than 0.1 since the previous frame."""
    squared, count = 0.0, 0
    for t in range(1, len(reference)):
        changed = np.abs(display_values(reference[t]) - display_values(reference[t - 1])).max(axis=-1) > 0.1
        diff = display_values(sequence[t]) - display_values(reference[t])
        squared += float((diff[changed] ** 2).sum())
        count += int(changed.sum()) * diff.shape[-1]
    return math.sqrt(squared / count) if count else float("nan")


def reference_noise(seq) -> dict:
    """The reference's own noise: PSNR between it and the same frames rendered with another seed, and the
    flicker of one measured against the other as a share of (b)'s over the same frames (about what a
    noise-free sequence would score: some of it is either reference's noise)."""
    ref, again = seq["reference"][:NOISE_FRAMES], seq["reference, another seed"]
    if len(again) < 2:
        return {}
    base = flicker(seq["b"][:len(again)], ref[:len(again)])
    return dict(psnr=float(np.mean([solvers.display_psnr(r, x) for r, x in zip(ref, again)])),
                flicker_ratio=flicker(again, ref[:len(again)]) / base if base else float("nan"))


#: the windowed routes, and the frames each recovers with its neighbours
WINDOWED = {"temporal": "per frame", "b-t": "b"}


def window_choice(seq, ref, rows) -> dict:
    """What choosing each frame's window better could gain: the mean display PSNR of each windowed route with its
    rule (up to 2 frames a side, a side ending where a neighbour disagrees), with 1 frame a side, with none (the
    frames it starts from), and with the best of the three for each frame, picked with the reference (an oracle:
    no choice made from the frames' own samples, held out or not, can do better). ``rows``: the sequences'
    measures, whose per-frame PSNR give radii 0 and 2."""
    out = {}
    for key, source in WINDOWED.items():
        one = [solvers.display_psnr(a, x) for a, x in zip(ref, seq[f"{key}, radius 1"])]
        per_frame = {0: rows[source]["per_frame"], 1: one, 2: rows[key]["per_frame"]}
        best = [max(scores) for scores in zip(*per_frame.values())]
        picks = [max(per_frame, key=lambda r: per_frame[r][t]) for t in range(len(ref))]
        out[key] = dict(alone=float(np.mean(per_frame[0])), one=float(np.mean(per_frame[1])),
                        rule=float(np.mean(per_frame[2])), oracle=float(np.mean(best)),
                        picks=[picks.count(r) for r in (0, 1, 2)])
    return out


def measure(seq, seconds):
    ref = seq["reference"]
    base_flicker, base_seconds = flicker(seq["b"], ref), float(np.mean(seconds["b"]))
    rows = {"reference noise": reference_noise(seq)}
    for name in SEQUENCES:
        display = [solvers.display_psnr(r, x) for r, x in zip(ref, seq[name])]
        linear = [solvers.psnr(r, x, data_range=float(r.max())) for r, x in zip(ref, seq[name])]
        value = flicker(seq[name], ref)
        rows[name] = dict(mean=float(np.mean(display)), worst=float(np.min(display)), linear=float(np.mean(linear)),
                          flicker=value, flicker_ratio=value / base_flicker if base_flicker else float("nan"),
                          uncovered=uncovered_error(seq[name], ref), seconds=float(np.mean(seconds[name])),
                          time_ratio=float(np.mean(seconds[name])) / base_seconds, per_frame=display)
    rows["window"] = window_choice(seq, ref, rows)
    return rows


def plot(path, name, rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 3.2))
    for key in SEQUENCES:
        axes.plot(range(1, len(rows[key]["per_frame"]) + 1), rows[key]["per_frame"], marker="o", label=LABELS[key])
    axes.set_xlabel("frame")
    axes.set_ylabel("display PSNR (dB)")
    axes.set_title(name)
    axes.legend(fontsize=6)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def strip(path, seq):
    """A GIF: (b) on the left, temporal on the right, the reference's gamma."""
    from PIL import Image

    frames = []
    for left, right in zip(seq["b"], seq["temporal"]):
        both = np.concatenate([display_values(left), np.ones((left.shape[0], 4, 3)), display_values(right)], axis=1)
        frames.append(Image.fromarray((np.clip(both, 0, 1) * 255).astype(np.uint8)))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=120, loop=0)


def settings(args) -> dict:
    return dict(width=args.width, height=args.height, frames=args.frames, samples=args.samples,
                reference_factor=args.reference_factor)


def load_results(path: Path, args) -> dict:
    """The scenes measured earlier at ``args``' settings, from the JSON file beside the Markdown."""
    if not path.exists():
        return {}
    stored = json.loads(path.read_text())
    return stored["scenes"] if stored.get("settings") == settings(args) else {}


def expected_scenes(args) -> dict:
    return SCENES if args.full or args.quick else ALL_SCENES


def record_advice(results) -> None:
    """The steady step's lead over the full render on the surface scenes measured, for the reason ``cvr render``
    prints on surfaces (operators/measured_advice.json)."""
    surfaces = [results[name]["rows"] for name in SURFACE_SCENES if name in results]
    if len(surfaces) < 2:
        return
    leads = [rows["b-t"]["mean"] - rows["b"]["mean"] for rows in surfaces]
    flickers = [rows["b-t"]["flicker_ratio"] for rows in surfaces]
    advice.record({advice.STEADY_LEAD: [round(min(leads), 1), round(max(leads), 1)],
                   advice.STEADY_FLICKER: [round(min(flickers), 2), round(max(flickers), 2)]})


def markdown(results, args) -> str:
    lines = [f"{args.width}x{args.height}, {args.frames} frames per scene; S = {args.samples} samples per rendered "
             f"pixel of the 2x2 lattice, {max(1, args.samples // 4)} per pixel of the full frame (equal rays); "
             f"reference {args.samples * args.reference_factor} samples per pixel + OpenImageDenoise. Flicker "
             "ratio: against (b)'s; uncovered: display RMS error where the reference changed by > 0.1 since the "
             "previous frame (disocclusions and moving edges); time: seconds per frame (render and recovery) "
             "against (b)'s, in the same process. Reference noise: its first frames rendered again with another "
             "seed; the PSNR between the two and the flicker of one measured against the other, against (b)'s "
             "(a noise-free sequence would score about that: flicker ratios near it are at the measure's floor).",
             ""]
    missing = [name for name in expected_scenes(args) if name not in results]
    if missing:
        lines += [f"Not measured at these settings yet: {', '.join(missing)}.", ""]
    for name, entry in results.items():
        rows = entry["rows"]
        lines += [f"### {name}", "", f"_Measured {entry['date']} by `{entry['command']}` ({entry['blender']}); "
                  f"{entry['reused']} of {args.frames} frames' renders from the cache._", ""]
        if not entry.get("artist_scene"):
            lines += ["_Rendered before the scenes were set as an artist's: their view layer stored Cycles' "
                      "denoising passes, which the lattice routes then recovered too, so their times against (b)'s "
                      "are higher than an artist's scene gives (PSNR and flicker are the same)._", ""]
        noise = rows.get("reference noise") or {}
        if noise:
            lines += [f"Reference noise: {noise['psnr']:.2f} dB between two seeds; flicker of one against the other "
                      f"{noise['flicker_ratio']:.2f} of (b)'s.", ""]
        lines += ["| sequence | mean PSNR (dB) | worst frame | linear PSNR | flicker "
                  "| flicker / (b) | uncovered RMS | time / (b) |", "|---|---|---|---|---|---|---|---|"]
        for key in (key for key in SEQUENCES if key in rows):  # a scene measured before a row existed lacks it
            row = rows[key]
            lines.append(f"| {LABELS[key]} | {row['mean']:.2f} | {row['worst']:.2f} | {row['linear']:.2f} | "
                         f"{row['flicker']:.5f} | {row['flicker_ratio']:.2f} | {row['uncovered']:.4f} | "
                         f"{row['time_ratio']:.2f} |")
        lines.append("")
    lines += ["### Targets (issue 29: at equal time per frame)", "",
              "| scene | temporal - (b), mean dB | flicker / (b) | uncovered RMS, temporal vs per frame | "
              "time / (b) | defaults - (b), mean dB | defaults' flicker / (b) | (b-t) - (b), mean dB "
              "| (b-t)'s flicker / (b) | uncovered RMS, (b-t) vs (b) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, entry in results.items():
        rows = entry["rows"]
        t, p, d, bt, b = rows["temporal"], rows["per frame"], rows["defaults"], rows["b-t"], rows["b"]
        lines.append(f"| {name} | {t['mean'] - b['mean']:+.2f} | {t['flicker_ratio']:.2f} | "
                     f"{t['uncovered']:.4f} vs {p['uncovered']:.4f} | {t['time_ratio']:.2f} | "
                     f"{d['mean'] - b['mean']:+.2f} | {d['flicker_ratio']:.2f} | {bt['mean'] - b['mean']:+.2f} | "
                     f"{bt['flicker_ratio']:.2f} | {bt['uncovered']:.4f} vs {b['uncovered']:.4f} |")
    fewer = {name: entry["rows"] for name, entry in results.items() if all(k in entry["rows"] for k in FEWER_RAYS)}
    if fewer:
        lines += ["", "### Fewer rays: the temporal lattice's lead spent on time", "",
                  "Mean display PSNR against (b)'s and seconds per frame against (b)'s, for the lattice moving with "
                  "the frame recovered with its neighbours at S samples (the rays of (b)) and at fewer. The target on "
                  "volumes: (b)'s quality in <= 0.5x its time.", "",
                  "| scene | " + " | ".join(f"{label}: dB - (b), time / (b)" for label in
                                           ("S", *(f"S/{d}" for d in FEWER_RAYS.values()))) + " |",
                  "|---|" + "---|" * (1 + len(FEWER_RAYS))]
        for name, rows in fewer.items():
            cells = [f"{rows[key]['mean'] - rows['b']['mean']:+.2f}, {rows[key]['time_ratio']:.2f}"
                     for key in ("temporal", *FEWER_RAYS)]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    chosen = {name: entry["rows"]["window"] for name, entry in results.items() if "window" in entry["rows"]}
    if chosen:
        lines += ["", "### The window: the rule against the best radius for each frame", "",
                  "Mean display PSNR (dB) of each windowed route with its rule (up to 2 frames a side, a side ending "
                  "where a neighbour disagrees on too many of the frame's samples), with 1 frame a side, with none, "
                  "and with the best of the three for each frame, picked with the reference: an oracle, so what "
                  "any choice of the window from the frames' own samples (held out or not) could gain at most.", "",
                  "| scene | route | none | 1 a side | rule | oracle | oracle - rule | frames the oracle gives "
                  "0 / 1 / 2 |", "|---|---|---|---|---|---|---|---|"]
        for name, window in chosen.items():
            for key, row in window.items():
                lines.append(f"| {name} | {key} | {row['alone']:.2f} | {row['one']:.2f} | {row['rule']:.2f} | "
                             f"{row['oracle']:.2f} | {row['oracle'] - row['rule']:+.2f} | "
                             f"{' / '.join(map(str, row['picks']))} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=240)
    parser.add_argument("--height", type=int, default=136)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--reference-factor", type=int, default=8)
    parser.add_argument("--scenes", help=f"some of: {', '.join(ALL_SCENES)} (default: all; with --full, the first "
                        f"{len(SCENES)}; with --quick, two)")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--full", action="store_true", help="960x540, 24 frames (the issue's size; hours here)")
    parser.add_argument("--fresh", action="store_true", help="render every frame anew, not from .cache/animation")
    report.add_out_option(parser, "animation")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "Animations: frames alone or with their neighbours, at equal time",
                        "Four animated scenes rendered every way at one ray budget per frame; PSNR, flicker, "
                        "disocclusions and time.", argv)
    if args.full:
        args.width, args.height, args.frames = 960, 540, 24
    names = args.scenes.split(",") if args.scenes else list(expected_scenes(args))
    if args.quick:
        args.width, args.height, args.frames, args.samples, args.reference_factor = 48, 28, 4, 4, 2
        names = names if args.scenes else ["camera past a volume", "ball crossing a texture"]
    unknown = [n for n in names if n not in ALL_SCENES]
    if unknown:
        parser.error(f"unknown scenes {unknown}; choose from {list(ALL_SCENES)}")
    stem = "animation_full" if args.full else "animation"
    out = report.output_path(args.out, args.quick, stem)
    # a run written elsewhere (--out) keeps its figures beside it, not over the docs' own
    figures = out.parent if args.quick or args.out else Path(__file__).resolve().parents[1] / "docs" / "evaluation"
    figures.mkdir(parents=True, exist_ok=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    store = out.with_suffix(".json")
    results = load_results(store, args)
    for name in names:
        print(f"{name}:", flush=True)
        seq, seconds, reused = render_scene(name, args, lambda text: print(text, flush=True))
        results[name] = dict(rows=measure(seq, seconds), date=f"{time.strftime('%Y-%m-%d %H:%M %Z')}",
                             command=run.command, blender=report.blender_version(), reused=reused,
                             artist_scene=True)
        plot(figures / f"{stem}_{name.replace(' ', '_').replace(',', '')}.png", name, results[name]["rows"])
        if name == STRIP_SCENE:  # one strip per run size, the scene where the lattice's window is the default
            strip(figures / f"{stem}_strip.gif", seq)
        # each scene is kept as soon as it is measured: a long run stopped later loses only the scene under way
        store.write_text(json.dumps(dict(settings=settings(args), scenes=results), indent=1))
        results = {key: results[key] for key in ALL_SCENES if key in results}
        run.write(out, markdown(results, args))
        if not args.quick and not args.full and args.out is None:  # the size that has every surface scene
            record_advice(results)
    print()
    print(markdown(results, args))


if __name__ == "__main__":
    main()
