"""Run inside a background Blender: render the sparse pixels of a job and write them to files.

Started by :class:`operators.jobs.background_blender.BackgroundRender` as
``blender -b COPY.blend --python background_child.py -- JOB.json``. It loads the
add-on's package from its own folder (whatever name Blender installed it
under), renders each frame's pixels (in stages, each a refinement of the last,
when the job asks for a live preview), writes each stage as a sparse-render
file and prints one ``CVR-EVENT {json}`` line per event on stdout, which the
parent reads. Errors end it with one ``error`` event and exit code 1.
"""

import importlib
import importlib.util
import json
import os
import sys
import time
import traceback
from pathlib import Path

EVENT = "CVR-EVENT "
PACKAGE = "cvr_background"


def emit(kind: str, **fields) -> None:
    print(EVENT + json.dumps({"event": kind, **fields}), flush=True)


def peak_memory_mib() -> float | None:
    """This process's peak resident memory (what a second Blender costs), where the platform says."""
    try:
        import resource
    except ImportError:  # Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def load_package():
    """The add-on's package, loaded from the folder above this file under a private name."""
    for entry in os.environ.get("CVR_PARENT_SYS_PATH", "").split(os.pathsep):
        if entry and entry not in sys.path:  # the parent's dependencies (e.g. an extension's wheels)
            sys.path.append(entry)
    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location(PACKAGE, root / "__init__.py",
                                                  submodule_search_locations=[str(root)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = package
    spec.loader.exec_module(package)
    return importlib.import_module(PACKAGE + ".operators")


def frame_steps(library, scene, options: dict, stages: list, adaptive: float) -> list[tuple[str, float]]:
    """``[(kind, fraction)]``: a render, refinements (the live preview's stages), an adaptive pass."""
    total = stages[-1]
    if adaptive:  # the stages render the first pass, the adaptive pass the rest
        stages = [f for f in stages if f < total * (1.0 - adaptive)] + [total * (1.0 - adaptive)]
    if len(stages) > 1:
        chosen, _ = library.choose_backend(scene, options.get("backend", "auto"), None)
        if chosen != "camera" or options.get("distribution") != "lps":
            stages = stages[-1:]  # only the sparse camera renders a continuation at its cost
    steps = [("render", stages[0])] + [("refine", f) for f in stages[1:]]
    return steps + ([("adaptive", total)] if adaptive else [])


def render_frame(library, scene, job: dict, frame: int, out: Path) -> None:
    adaptive_refine = importlib.import_module(PACKAGE + ".operators.render.adaptive").adaptive_refine
    options = dict(job["render_options"])
    if job.get("temporal"):  # an animation recovered with its neighbours: the pixels move with the frame
        options["phase"] = frame
    steps = frame_steps(library, scene, options, list(job.get("stages") or [options["fraction"]]),
                        options.pop("adaptive", 0.0))
    backend, samples = options.get("backend", "auto"), options.get("samples")
    sparse = None
    for stage, (kind, fraction) in enumerate(steps):
        emit("rendering", frame=frame, stage=stage, stages=len(steps), fraction=fraction)
        start = time.perf_counter()
        if kind == "render":
            sparse = library.render_sparse(scene, **{**options, "fraction": fraction})
        elif kind == "refine":
            sparse = library.refine(scene, sparse, fraction, backend=backend, samples=samples)
        else:
            sparse = adaptive_refine(scene, sparse, fraction - sparse.count / sparse.mask.size,
                                     method=job["method"], options=job["method_options"], backend=backend,
                                     samples=samples, seed=options.get("seed", 0))
        seconds = time.perf_counter() - start
        path = out / f"frame_{frame}_stage_{stage}.sparse.exr"
        settings = library.sparse_settings(scene, sparse, method=job["method"], method_options=job["method_options"],
                                           **{**options, "fraction": fraction})
        library.save_sparse(path, sparse, settings)
        emit("sparse", frame=frame, stage=stage, stages=len(steps), path=str(path), seconds=seconds,
             backend=sparse.backend, notes=sparse.notes, rendered=sparse.rendered, count=sparse.count)
    if job.get("compare"):
        emit("rendering", frame=frame, stage="full")
        start = time.perf_counter()
        full = library.render_sparse(scene, 1.0, backend="mask", scale=options.get("scale", 1),
                                     samples=options.get("samples"))
        seconds = time.perf_counter() - start
        path = out / f"frame_{frame}_full.sparse.exr"
        library.save_sparse(path, full, {"frame": frame})
        emit("full", frame=frame, path=str(path), seconds=seconds)


def main(argv) -> int:
    job_path = Path(argv[argv.index("--") + 1])
    job = json.loads(job_path.read_text())
    try:
        library = load_package()
        import bpy

        scene = bpy.data.scenes.get(job["scene"]) or bpy.context.scene
        out = job_path.parent
        for frame in job["frames"]:
            if scene.frame_current != frame:
                scene.frame_set(frame)
            render_frame(library, scene, job, frame, out)
    except Exception as error:  # one line for the parent; the traceback for the log
        traceback.print_exc(file=sys.stdout)
        emit("error", message=" ".join(str(error).split()) or type(error).__name__)
        return 1
    emit("done", peak_memory_mib=peak_memory_mib())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
