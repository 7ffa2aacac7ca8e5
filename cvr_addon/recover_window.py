"""``cvr recover`` of an animation's sparse-render files, or of its frames rendered in full, with each frame's
neighbours (``solvers.temporal``, along the frames' Vector pass where they have one).

Every file is first recovered alone (in worker processes, a few frames ahead); each frame that is to be
written is then recovered again with the frames on each side of it and written as :mod:`.recover_sequence`
writes (its preview first, each file under a temporary name then renamed). Neighbours are read as needed,
also those whose own output exists (they are recovered in memory, not written again), so re-running after a
crash writes only the missing frames and each with the same neighbours. A frame missing from the numbering
is named in one line and its neighbours are recovered without it; the first and last frames use the side
they have. A damaged file fails its own frame and the frames whose window it is in (named in their line): they
are recovered once it is whole, with the neighbours a clean run gives them, rather than written without it.
"""

from __future__ import annotations

import os
import sys

from pathlib import Path

import numpy as np

from ..operators.temporal import usual_step
from ..solvers.io import image_io
from ..solvers.io.sparse_file import is_sparse_attributes, read_sparse, sparse_from_image
from ..solvers.passes import recover_sparse
from ..solvers.temporal import temporal_stream_passes
from .recover_sequence import (SequenceResult, _bar, expand_inputs, frame_number, output_for, worker_pool,
                               write_recovered)


def recorded_radius(sources) -> int:
    """The window the render asked for (``cvr render --temporal``; the first readable file's), 0 if none."""
    for source in sources:
        try:
            return read_sparse(source).temporal
        except (OSError, ValueError, KeyError):
            continue
    return 0


def _recover_alone(source, method, options):
    """``(recovered, channels, rendered mask, still shot)`` of one file: a sparse render recovered alone, or a
    frame rendered in full (any image: every pixel rendered, kept as it is)."""
    pixels, channels, attributes = image_io.read_image(source)
    if not is_sparse_attributes(attributes):
        return pixels, list(channels), np.ones(pixels.shape[:2], dtype=bool), False
    sparse = sparse_from_image(source, pixels, channels, attributes)
    recovered = recover_sparse(sparse, method or sparse.method,
                               **(sparse.method_options if options is None else options))
    return recovered, list(sparse.channels), sparse.mask, sparse.still_shot


def recover_sequence_temporal(inputs, output=None, *, radius: int, neighbours=(), method=None, options=None,
                              jobs=None, overwrite=False, stream=sys.stderr, announce=None) -> SequenceResult:
    """Recover every frame of ``inputs`` with up to ``radius`` neighbours on each side; ``announce`` as in
    :func:`.recover_sequence.recover_sequence`, plus ``("note", source, target, text)`` per frame written.
    ``neighbours``: more sparse files (the frames around ``inputs``, e.g. another farm task's), read for the
    windows only; a missing one is named and left out."""
    own = expand_inputs(inputs)
    if output is not None and len(own) > 1 and "#" not in str(output):
        raise ValueError("-o needs # where the frame number goes when recovering several frames")
    result = SequenceResult()
    extra = []
    for path in map(Path, neighbours):
        if path.exists():
            extra.append(path)
        elif stream is not None:
            print(f"recover: neighbour {path} is not there; the frames beside it are recovered without it",
                  file=stream)
    mine = set(own)
    sources = sorted(set(own) | set(extra), key=lambda p: (frame_number(p) is None, frame_number(p) or 0, str(p)))
    numbers = [frame_number(s) for s in sources]
    targets = [output_for(s, output, n) for s, n in zip(sources, numbers)]
    for source, target in zip(sources, targets):
        if source in mine and Path(target).resolve() == Path(source).resolve():
            raise ValueError(f"{source}: -o would write the recovered frame over it; name another file")
    wanted = []
    for source, target in zip(sources, targets):
        if source not in mine:
            wanted.append(False)
            continue
        done = target.exists() and not overwrite
        wanted.append(not done)
        if done:
            result.skipped.append(target)
            if announce:
                announce("skipped", source, target, None)
    if stream is not None and result.skipped:
        print(f"recover: {len(result.skipped)} frame(s) done already, skipped (--overwrite to redo them)", file=stream)
    # a frame is read if it is written or a neighbour of one
    needed = [any(wanted[j] for j in range(max(0, i - radius), min(len(sources), i + radius + 1)))
              for i in range(len(sources))]
    usual = usual_step(n for n in numbers if n is not None)
    total, finished = sum(wanted), 0
    jobs = max(1, min(jobs or os.cpu_count() or 1, total or 1))
    channels_of = {}

    def say(text):
        if stream is not None:
            print(f"\nrecover: {text}", file=stream)

    def items(pool):
        ahead = []
        order = [i for i in range(len(sources)) if needed[i]]
        position = 0
        while position < len(order) or ahead:
            while position < len(order) and len(ahead) < jobs + radius:
                i = order[position]
                job = (pool.submit(_recover_alone, sources[i], method, options) if pool
                       else _recover_alone)
                ahead.append((i, job))
                position += 1
            i, job = ahead.pop(0)
            previous = order[order.index(i) - 1] if order.index(i) > 0 else None
            if previous is not None and numbers[i] is not None and numbers[previous] is not None \
                    and numbers[i] - numbers[previous] > usual:
                missing = ", ".join(str(n) for n in range(numbers[previous] + usual, numbers[i], usual))
                say(f"frame(s) {missing} missing: frames {numbers[previous]} and {numbers[i]} are recovered "
                    "without them")
                yield ("gap", i), None, None, None
            try:
                recovered, channels, mask, still = job.result() if pool else job(sources[i], method, options)
            except (OSError, ValueError, KeyError) as error:
                reason = str(error).strip().splitlines()[0]
                damaged.add(i)
                if wanted[i]:
                    result.failed.append((sources[i], reason))
                else:
                    say(f"{sources[i]}: cannot be read ({reason})")
                yield ("gap", i), None, None, None
                continue
            layout = list(channels), mask.shape
            if first_layout.setdefault("frame", layout) != layout:  # the window takes the first frame's
                damaged.add(i)
                if wanted[i]:
                    result.failed.append((sources[i], f"{sources[i]}: its size or passes are not those of the "
                                                      "frames before it"))
                yield ("gap", i), None, None, None
                continue
            channels_of[i] = channels
            still_of[i] = still, mask.shape
            yield i, recovered, channels, mask

    still_of = {}
    first_layout = {}
    damaged = set()  # indices of the files that could not be read

    def damaged_beside(key):
        """A damaged file within the frame's window: the frame waits for it rather than being written without it
        for good (its output would then be skipped on every later run)."""
        near = [j for j in damaged if j != key and numbers[j] is not None and numbers[key] is not None
                and abs(numbers[j] - numbers[key]) <= radius * usual]
        return sources[min(near, key=lambda j: abs(numbers[j] - numbers[key]))] if near else None

    def motion(a, b):
        """0 between frames whose render found nothing moving on screen; otherwise estimated."""
        (still_a, shape), (still_b, _) = still_of[a], still_of[b]
        return np.zeros((2, *shape), dtype=np.float32) if still_a and still_b else None

    def run(pool):
        nonlocal finished
        for key, frame in temporal_stream_passes(items(pool), radius=radius, motion=motion, step=usual):
            channels = channels_of.pop(key)
            if not wanted[key]:
                continue
            blocker = damaged_beside(key)
            if blocker is not None:
                result.failed.append((sources[key], f"{sources[key]}: not recovered: the frame beside it, "
                                      f"{blocker.name}, cannot be read (recover again once it is whole)"))
                continue
            recovered = frame.image
            target = targets[key]
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                write_recovered(target, recovered, channels, preview=announce is not None)
            except OSError as error:
                result.failed.append((sources[key], str(error).strip().splitlines()[0]))
                continue
            result.written.append(target)
            finished += 1
            if announce:
                announce("written", sources[key], target, frame.seconds)
                announce("note", sources[key], target, frame.note)
            if stream is not None:
                stream.write(_bar(finished, total, len(result.failed)))
                stream.flush()

    if jobs == 1 or "bpy" in sys.modules:
        run(None)
    else:
        with worker_pool(jobs) as pool:
            run(pool)
    if stream is not None:
        stream.write("\n")
    return result
