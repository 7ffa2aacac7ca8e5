"""The motion of volumes for the window: reprojected along the volume's own depth, or estimated from the images?

    .venv/bin/python benchmarks/volume_motion.py           # the two volume scenes of animation.py --full
    .venv/bin/python benchmarks/volume_motion.py --quick   # 48x28, 4 frames: checks the script works

Cycles writes no Vector pass and no Depth for volumes, so the window of ``solvers.temporal`` estimates their
motion from the frames' own recoveries (optical flow, ``solvers.temporal.motion.estimate_flow``). Issue 29 names
another route: a depth pass of the volume, from a copy of its material that emits (its view distance, 1, 0) at its
density and absorbs at that density, nothing else lit (the world black, no scattering). Its red over its green is
the depth along each ray weighted by what the ray sees, its green the opacity. Each pixel is then reprojected:
out along its ray to that depth, moved as the volume's object moves, and into the other frame's camera. Where the
opacity is below 0.05 the median depth of the opaque pixels stands in, and the depth is blurred by 2 pixels.
The depth pass is rendered at the lattice's resolution (half the frame's) at 2 samples, in one process for the
whole sequence, the cheap form the issue asks for.

Measured on the renders ``benchmarks/animation.py --full`` keeps in .cache/animation (run it first; with --quick
the frames are rendered here), for the turning volume (a still camera: the volume's own motion) and the camera
trucking past it:

- the warp: each frame's next reference warped onto it along each motion, display PSNR against its own reference
  (the pixels the motion keeps inside the frame), for no motion, the estimated flow and the reprojection;
- the window: the lattice moving with the frame recovered with its neighbours (``--temporal 2``) along each
  motion, mean display PSNR and flicker against (b)'s;
- cost: seconds per frame of the depth pass and of the estimated flow (both directions), against (b)'s
  (the full frame at S/4 samples + OpenImageDenoise), which is rendered again here for the first frames, in this
  process.

Writes docs/benchmarks/volume_motion.md (with --quick: bench_out/; --out a file or folder).
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from cvr import operators, solvers
from cvr.solvers.metrics import display_values
from cvr.solvers.temporal import temporal_recover
from cvr.solvers.temporal.motion import estimate_flow, inside, luminance, warp

sys.path.insert(0, str(Path(__file__).parent))

import animation  # noqa: E402
import report  # noqa: E402

SCENES = ("turning volume", "camera past a volume")
DEPTH_SAMPLES = 2
#: below this opacity a pixel shows the world, not the volume: it takes the median depth of the opaque pixels
OPAQUE = 0.05
#: the depth's blur, in frame pixels
BLUR = 2.0
#: the frames whose (b) is rendered again here, for the time baseline
BASELINE_FRAMES = 3
MOTIONS = ("none", "estimated", "reprojected")


def volume_object(scene):
    return next(o for o in scene.objects if o.type == "MESH" and o.active_material is not None)


def principled_volume(material):
    return next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeVolumePrincipled")


@contextmanager
def depth_material(scene):
    """While inside, the volume's material is a copy that emits (view distance, 1, 0) at its density and absorbs at
    it, and the world is black: a render then holds the volume's depth (red / green) and opacity (green)."""
    import bpy

    obj = volume_object(scene)
    original = obj.active_material
    if not principled_volume(original).inputs["Emission Strength"].links:
        raise RuntimeError("the volume's emission strength is not its density: no depth pass from it")
    copy = original.copy()
    nodes, links = copy.node_tree.nodes, copy.node_tree.links
    volume = principled_volume(copy)
    volume.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)  # absorbs, scatters nothing
    for link in list(volume.inputs["Emission Color"].links):
        links.remove(link)
    camera, combine = nodes.new("ShaderNodeCameraData"), nodes.new("ShaderNodeCombineXYZ")
    links.new(camera.outputs["View Distance"], combine.inputs["X"])
    combine.inputs["Y"].default_value, combine.inputs["Z"].default_value = 1.0, 0.0
    links.new(combine.outputs["Vector"], volume.inputs["Emission Color"])
    background = scene.world.node_tree.nodes["Background"].inputs["Color"]
    world = tuple(background.default_value)
    obj.active_material, background.default_value = copy, (0.0, 0.0, 0.0, 1.0)
    try:
        yield
    finally:
        obj.active_material, background.default_value = original, world
        bpy.data.materials.remove(copy)


def render_depth(scene, frame, shape) -> tuple[np.ndarray, np.ndarray, float]:
    """Frame ``frame``'s volume depth and opacity at half the frame's resolution, each ``(H/2, W/2)``, and the
    seconds the render took (the scene's resolution halved for it and put back)."""
    r = scene.render
    size = r.resolution_x, r.resolution_y
    scene.frame_set(frame)
    r.resolution_x, r.resolution_y = max(1, shape[1] // 2), max(1, shape[0] // 2)
    try:
        rendered = operators.render_sparse(scene, 1.0, backend="mask", samples=DEPTH_SAMPLES)
    finally:
        r.resolution_x, r.resolution_y = size
    rgb = solvers.combined_rgb(rendered.pixels, rendered.channels)
    opacity = np.clip(rgb[..., 1], 0.0, 1.0)
    depth = np.where(opacity > 1e-6, rgb[..., 0] / np.maximum(opacity, 1e-6), 0.0)
    return depth, opacity, rendered.seconds


def upsampled(image, shape) -> np.ndarray:
    """A half-resolution ``image`` brought to the frame's ``shape`` (bilinear, pixel centres matched)."""
    from scipy import ndimage

    rows = ((np.arange(shape[0]) + 0.5) * image.shape[0] / shape[0] - 0.5).astype(np.float32)
    cols = ((np.arange(shape[1]) + 0.5) * image.shape[1] / shape[1] - 0.5).astype(np.float32)
    return ndimage.map_coordinates(image, np.meshgrid(rows, cols, indexing="ij"), order=1, mode="nearest")


def frame_depth(depth, opacity, shape) -> tuple[np.ndarray, np.ndarray]:
    """The frame's depth and opacity from the half-resolution pass: the depth filled where the world shows (the
    median depth of the opaque pixels) and blurred."""
    from scipy import ndimage

    opaque = opacity >= OPAQUE
    fill = float(np.median(depth[opaque])) if opaque.any() else 10.0
    depth = ndimage.gaussian_filter(np.where(opaque, depth, fill), BLUR / 2)
    return upsampled(depth, shape), upsampled(opacity, shape)


def view(scene, frame) -> dict:
    """Frame ``frame``'s camera (its matrix, its frame's extent on the plane ``z`` of camera space) and the volume
    object's matrix."""
    scene.frame_set(frame)
    camera = scene.camera
    corners = np.array([tuple(v) for v in camera.data.view_frame(scene=scene)])
    return dict(camera=np.array(camera.matrix_world), object=np.array(volume_object(scene).matrix_world),
                x=(corners[:, 0].min(), corners[:, 0].max()), y=(corners[:, 1].min(), corners[:, 1].max()),
                z=float(corners[0, 2]))


def reprojected_flow(depth, opaque, here, there) -> np.ndarray:
    """``(2, H, W)`` flow (rows, columns) from frame ``here`` to ``there`` (:func:`view`): each pixel's point at
    ``depth`` along its ray, moved with the volume's object where ``opaque`` (the world stays), seen by
    ``there``'s camera."""
    h, w = depth.shape
    rows, cols = np.mgrid[:h, :w].astype(np.float64)
    (x0, x1), (y0, y1), z = here["x"], here["y"], here["z"]
    rays = np.stack([x0 + (cols + 0.5) / w * (x1 - x0), y1 - (rows + 0.5) / h * (y1 - y0), np.full_like(rows, z)])
    rays *= depth / np.linalg.norm(rays, axis=0)  # View Distance is along the ray
    points = np.einsum("ij,jhw->ihw", here["camera"], np.concatenate([rays, np.ones((1, h, w))]))
    moved = np.einsum("ij,jhw->ihw", there["object"] @ np.linalg.inv(here["object"]), points)
    points = np.where(opaque[None], moved, points)
    seen = np.einsum("ij,jhw->ihw", np.linalg.inv(there["camera"]), points)
    (x0, x1), (y0, y1), z = there["x"], there["y"], there["z"]
    plane_x, plane_y = seen[0] * z / seen[2], seen[1] * z / seen[2]
    col = (plane_x - x0) / (x1 - x0) * w - 0.5
    row = (y1 - plane_y) / (y1 - y0) * h - 0.5
    return np.stack([row - rows, col - cols]).astype(np.float32)


def warp_psnr(reference, flows) -> float:
    """Mean display PSNR of each frame's next reference warped onto it along ``flows[t]`` (``t -> t + 1``), over the
    pixels the flow keeps inside the frame."""
    scores = []
    for t, flow in enumerate(flows):
        keep = inside(flow)
        diff = display_values(warp(reference[t + 1], flow)) - display_values(reference[t])
        scores.append(-10.0 * np.log10(max(float((diff[keep] ** 2).mean()), 1e-12)))
    return float(np.mean(scores))


def frames_of(name, args, log):
    """``(scene, {sequence: [image]}, masks)`` of the scene: from the animation benchmark's cache, or rendered."""
    scene = animation.ALL_SCENES[name](args.width, args.height, args.samples, args.frames)
    for layer in scene.view_layers:
        layer.cycles.denoising_store_passes = False
    folder = None if args.quick else animation.cache_folder(name, args)
    if folder is not None and not (folder / f"frame_{args.frames:04d}.npz").exists():
        raise SystemExit(f"{folder} lacks frame {args.frames}: run benchmarks/animation.py --full first")
    seq, masks = {key: [] for key in ("reference", "per frame", "b")}, []
    operators.render_sparse(scene, 0.25, samples=1)  # the first render of a process loads the scene: not timed
    for frame in range(1, args.frames + 1):
        made, _ = animation.cached_frame(folder, frame, lambda: animation.render_frame(scene, frame, args, log), False)
        for key in seq:
            seq[key].append(made["images"][key])
        masks.append(made["images"]["mask"])
    return scene, seq, masks


def baseline_seconds(scene, args) -> float:
    """(b)'s seconds per frame, rendered again in this process: the full frame at S/4 samples, denoised."""
    seconds = []
    scene.cycles.use_denoising = True
    try:
        for frame in range(1, min(BASELINE_FRAMES, args.frames) + 1):
            scene.frame_set(frame)
            seconds.append(operators.render_sparse(scene, 1.0, backend="mask",
                                                   samples=max(1, args.samples // 4)).seconds)
    finally:
        scene.cycles.use_denoising = False
    return float(np.mean(seconds))


def measure_scene(name, args, log) -> dict:
    scene, seq, masks = frames_of(name, args, log)
    shape, count = seq["reference"][0].shape[:2], args.frames
    views = [view(scene, frame) for frame in range(1, count + 1)]
    depth_seconds, depths = [], []
    with depth_material(scene):
        for frame in range(1, count + 1):
            depth, opacity, seconds = render_depth(scene, frame, shape)
            start = time.perf_counter()
            depths.append(frame_depth(depth, opacity, shape))
            depth_seconds.append(seconds + time.perf_counter() - start)
    flows = {key: {} for key in MOTIONS}
    still = np.zeros((2, *shape), dtype=np.float32)  # one array for every pair: no motion
    flow_seconds = []
    for t in range(count - 1):
        for a, b in ((t, t + 1), (t + 1, t)):
            flows["none"][a, b] = still
            start = time.perf_counter()
            flows["estimated"][a, b] = estimate_flow(luminance(seq["per frame"][a]), luminance(seq["per frame"][b]))
            flow_seconds.append(time.perf_counter() - start)
            depth, opacity = depths[a]
            start = time.perf_counter()
            flows["reprojected"][a, b] = reprojected_flow(depth, opacity >= OPAQUE, views[a], views[b])
            depth_seconds[a] += time.perf_counter() - start
    base = baseline_seconds(scene, args)
    ref, b_flicker = seq["reference"], animation.flicker(seq["b"], seq["reference"])
    rows = {}
    for key in MOTIONS:
        motion = flows[key]
        # the estimated route is the window's own, as cvr render runs it
        known = None if key == "estimated" else (lambda a, b, m=motion: m[a, b])
        recovered = [r.image[..., :3] for r in temporal_recover(seq["per frame"], masks, motion=known)]
        rows[key] = dict(warp=warp_psnr(ref, [motion[t, t + 1] for t in range(count - 1)]),
                         mean=float(np.mean([solvers.display_psnr(r, x) for r, x in zip(ref, recovered)])),
                         flicker_ratio=animation.flicker(recovered, ref) / b_flicker)
        log(f"  {key}: warp {rows[key]['warp']:.2f} dB, window {rows[key]['mean']:.2f} dB")
    rows["none"]["seconds"] = 0.0
    rows["estimated"]["seconds"] = 2.0 * float(np.mean(flow_seconds)) * (count - 1) / count
    rows["reprojected"]["seconds"] = float(np.mean(depth_seconds))
    for key in MOTIONS:
        rows[key]["time_ratio"] = rows[key]["seconds"] / base
    rows["b"] = dict(mean=float(np.mean([solvers.display_psnr(r, x) for r, x in zip(ref, seq["b"])])), seconds=base)
    return rows


def markdown(results, args) -> str:
    lines = [f"{args.width}x{args.height}, {args.frames} frames; the depth pass at {args.width // 2}x"
             f"{args.height // 2}, {DEPTH_SAMPLES} samples. Warp: display PSNR of each frame's next reference warped "
             "onto it; window: the lattice moving with the frame recovered with its neighbours along that motion "
             "(--temporal 2), mean display PSNR and flicker against (b)'s; cost: seconds per frame of the motion "
             "(the depth pass and its reprojection both ways; the flow both ways) against (b)'s, rendered again "
             f"here for {min(BASELINE_FRAMES, args.frames)} frames.", "",
             "| scene | motion | warp PSNR (dB) | window PSNR (dB) | window - (b) | flicker / (b) | seconds a frame "
             "| time / (b) |", "|---|---|---|---|---|---|---|---|"]
    for name, rows in results.items():
        for key in MOTIONS:
            row = rows[key]
            lines.append(f"| {name} | {key} | {row['warp']:.2f} | {row['mean']:.2f} | "
                         f"{row['mean'] - rows['b']['mean']:+.2f} | {row['flicker_ratio']:.2f} | "
                         f"{row['seconds']:.2f} | {row['time_ratio']:.3f} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    report.add_out_option(parser, "volume_motion")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "Volumes' motion for the window: reprojected along their depth or estimated",
                        "The two animated volume scenes' motion from a depth pass of the volume and the cameras, "
                        "against the optical flow the window estimates: warp accuracy, the window's PSNR and flicker, "
                        "and cost.", argv)
    args.width, args.height, args.frames, args.samples, args.reference_factor = 960, 540, 24, 16, 8
    if args.quick:
        args.width, args.height, args.frames, args.samples, args.reference_factor = 48, 28, 4, 4, 2
    results = {}
    for name in SCENES:
        print(f"{name}:", flush=True)
        results[name] = measure_scene(name, args, lambda text: print(text, flush=True))
    run.write(report.output_path(args.out, args.quick, "volume_motion"), markdown(results, args))
    print(markdown(results, args))


if __name__ == "__main__":
    main()
