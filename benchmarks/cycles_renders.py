"""Converged and noisy Cycles renders of the benchmark scenes, cached on disk.

Each scene of ``paper_scenes.RECOVERY_SCENES`` is rendered in full twice: with
many samples (the reference; its own noise is estimated from two halves and
printed) and at the demo's sample count (what sparse samples look like).
Renders are cached as ``.npy`` under ``bench_out/renders/`` keyed by scene,
size, samples and Blender version; delete the folder to render again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: reference samples per scene: the volumes are ray-marched (little noise), the room path traced
REFERENCE_SAMPLES = {"cloud volume": 256, "medical volume": 256, "hard-edged": 256, "path traced": 1024,
                     "high-frequency texture": 128}


def render_rgb(builder, width, height, samples, seed=0):
    from cvr import operators, solvers

    scene = builder(width, height, samples)
    scene.cycles.seed = seed
    full = operators.render_sparse(scene, 1.0, backend="mask")
    return solvers.combined_rgb(full.pixels, full.channels).astype(np.float32), full.seconds


def cached_render(name, builder, width, height, samples, *, seed=0, cache=Path("bench_out/renders"), log=print):
    """The Combined RGB of ``builder``'s scene rendered in full, cached as ``.npy`` (per Blender version)."""
    import bpy

    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"{name.replace(' ', '_')}-{width}x{height}-{samples}spp-{bpy.app.version_string}.npy"
    if not path.exists():
        rgb, seconds = render_rgb(builder, width, height, samples, seed=seed)
        np.save(path, rgb)
        log(f"# rendered {name} {width}x{height} ({samples} spp) in {seconds:.1f} s")
    return np.load(path)


def cycles_images(width, height, *, noisy_samples=32, cache=Path("bench_out/renders"), scale=1.0, log=print):
    """``{scene: (reference, noisy)}`` (H, W, 3) linear float32; reference samples times ``scale``."""
    from paper_scenes import RECOVERY_SCENES

    out = {}
    for name, builder in RECOVERY_SCENES.items():
        reference = cached_render(name, builder, width, height, max(1, int(REFERENCE_SAMPLES[name] * scale)),
                                  cache=cache, log=log)
        noisy = cached_render(name, builder, width, height, noisy_samples, seed=7, cache=cache, log=log)
        out[name] = (reference, noisy)
    return out
