"""``cvr recover`` on sparse-render files: one frame, a list, or a ``#`` pattern, in parallel.

Each frame is read (``solvers.io.sparse_file``), recovered pass by pass with the
method its file names (or the one given), and written under a temporary name
then renamed, so a crash never leaves a partial frame. Frames whose output
exists already are skipped unless ``overwrite``: re-running after a crash
finishes the missing frames only. A damaged file fails its own frame with a
one-line reason; the other frames still complete. Frames run in worker
processes (outside Blender), each with its share of the CPU cores.
"""

from __future__ import annotations

import multiprocessing
import os
import re
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from ..solvers.io import image_io
from ..solvers.passes import combined_channels, recover_sparse
from ..solvers.io.sparse_file import read_sparse


@dataclass
class SequenceResult:
    written: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)  # (input, reason)


def expand_inputs(inputs) -> list[Path]:
    """Files named, with each ``#`` pattern replaced by the frames that exist for it, sorted."""
    paths = []
    for item in inputs:
        text = str(item)
        if "#" not in Path(text).name:
            paths.append(Path(text))
            continue
        pattern = Path(text)
        regex = re.compile("^" + re.sub(r"#+", lambda m: rf"(\d{{{len(m.group())}}})",
                                        re.escape(pattern.name).replace(r"\#", "#")) + "$")
        folder = pattern.parent
        found = sorted((p for p in folder.iterdir() if regex.match(p.name)),
                       key=lambda p: int(regex.match(p.name).group(1))) if folder.is_dir() else []
        if not found:
            raise ValueError(f"no files match {text}")
        paths.extend(found)
    return paths


def frame_number(path: Path) -> int | None:
    digits = re.findall(r"\d+", path.name)
    return int(digits[-1]) if digits else None


def output_for(source: Path, output, frame: int | None) -> Path:
    """Where the recovered frame of ``source`` goes: OUT (``#`` = frame), or beside it without ``.sparse``."""
    if output is not None:
        if "#" in str(output):
            if frame is None:
                raise ValueError(f"{source}: no frame number to put in {output}")
            return image_io.frame_path(output, frame)
        return Path(output)
    name = source.name
    if name.endswith(".sparse.exr"):
        return source.with_name(name[: -len(".sparse.exr")] + ".exr")
    return source.with_name(source.stem + ".recovered.exr")


def preview_path(target: Path) -> Path:
    """Where the PNG preview of a recovered EXR frame goes: ``preview/NAME.png`` beside it."""
    target = Path(target)
    return target.parent / "preview" / f"{target.stem}.png"


def _write_combined(path: Path, recovered, channels) -> None:
    index = combined_channels(channels)
    image_io.write_image(path, recovered[..., index], [c.rsplit(".", 1)[-1] for c in (channels[i] for i in index)])


def recover_file(source, target, method=None, options=None, preview=False) -> float:
    """Recover one sparse-render file into ``target``; returns the seconds the recovery took.

    With ``preview``, an EXR frame also gets a PNG of its Combined pass at :func:`preview_path`, written
    first: a frame on disk always has its preview, even when the process was killed between the two.
    """
    sparse = read_sparse(source)
    method = method or sparse.method
    options = sparse.method_options if options is None else options
    start = time.perf_counter()
    recovered = recover_sparse(sparse, method, **options)
    seconds = time.perf_counter() - start
    write_recovered(target, recovered, sparse.channels, preview)
    return seconds


def write_recovered(target, recovered, channels, preview=False) -> None:
    """A recovered frame at ``target``: every pass to EXR (its PNG preview first, with ``preview``), the Combined
    pass to other formats."""
    target = Path(target)
    if target.suffix.lower() == ".exr":
        if preview:
            preview_path(target).parent.mkdir(parents=True, exist_ok=True)
            _write_combined(preview_path(target), recovered, channels)
        image_io.write_image(target, recovered, channels)
    else:  # a picture of the Combined pass, sRGB (outside Blender there is no scene view transform)
        _write_combined(target, recovered, channels)


def _worker_init(threads: int) -> None:
    os.environ["CVR_THREADS"] = str(threads)


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` worker processes, each with its share of the cores. They are spawned, not forked: the caller may
    have read files already (the window a render recorded), and a fork of OpenImageIO's threads can leave a
    worker waiting forever on a lock that no thread of its own holds."""
    threads = max(1, (os.cpu_count() or 1) // jobs)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(threads,))


def _bar(done: int, total: int, failed: int, width: int = 30) -> str:
    filled = int(width * done / max(total, 1))
    tail = f", {failed} failed" if failed else ""
    return f"\rrecover: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} frames{tail}"


def recover_sequence(inputs, output=None, *, method=None, options=None, jobs=None, overwrite=False,
                     stream=sys.stderr, announce=None) -> SequenceResult:
    """Recover every frame of ``inputs``; ``announce(kind, source, target, seconds)``, if given, is called
    with kind ``"skipped"`` or ``"written"`` as each frame is done (with previews of EXR frames written)."""
    sources = expand_inputs(inputs)
    if output is not None and len(sources) > 1 and "#" not in str(output):
        raise ValueError("-o needs # where the frame number goes when recovering several frames")
    result = SequenceResult()
    todo = []
    for source in sources:
        target = output_for(source, output, frame_number(source))
        if target.exists() and not overwrite:
            result.skipped.append(target)
            if announce:
                announce("skipped", source, target, None)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            todo.append((source, target))
    total = len(todo)
    if stream is not None and result.skipped:
        print(f"recover: {len(result.skipped)} frame(s) done already, skipped (--overwrite to redo them)",
              file=stream)
    jobs = max(1, min(jobs or os.cpu_count() or 1, total or 1))
    finished = 0

    def report():
        if stream is not None:
            stream.write(_bar(finished, total, len(result.failed)))
            stream.flush()

    report()
    if jobs == 1 or "bpy" in sys.modules:  # inside Blender: no worker processes of the Blender binary
        for source, target in todo:
            try:
                seconds = recover_file(source, target, method, options, announce is not None)
                result.written.append(target)
                if announce:
                    announce("written", source, target, seconds)
            except (OSError, ValueError, KeyError) as error:
                result.failed.append((source, str(error).strip().splitlines()[0]))
            finished += 1
            report()
    else:
        with worker_pool(jobs) as pool:
            futures = {pool.submit(recover_file, s, t, method, options, announce is not None): (s, t)
                       for s, t in todo}
            for future in as_completed(futures):
                source, target = futures[future]
                try:
                    seconds = future.result()
                    result.written.append(target)
                    if announce:
                        announce("written", source, target, seconds)
                except (OSError, ValueError, KeyError) as error:
                    result.failed.append((source, str(error).strip().splitlines()[0]))
                finished += 1
                report()
    if stream is not None:
        stream.write("\n")
    return result
