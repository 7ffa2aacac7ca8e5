"""The Markdown file every benchmark script writes (a helper module, not a benchmark).

The file starts with a header the script fills in: what it measures, the exact command that wrote the
file, the date and the run's wall time, the Blender version, and the machine (CPU model, core count).
Then the script's tables. A full run writes ``docs/benchmarks/<script>.md``; a ``--quick`` run writes
``bench_out/<script>.md`` (gitignored), so the checks of the quick modes never touch the docs; ``--out``
names another file, or a folder to write ``<script>.md`` into.

A script made of parts that can be run alone (``recovery.py``) writes each part as a ``## `` section that
names its own run, and ``write_parts`` keeps the sections of the earlier file that this run did not make.
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import sys
import re
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "benchmarks"
SCRATCH = ROOT / "bench_out"


def add_out_option(parser, name: str) -> None:
    """``--out PATH`` on ``parser``: the Markdown file to write, or a folder to write ``name``.md into."""
    default = f"docs/benchmarks/{name}.md; with --quick, bench_out/{name}.md"
    parser.add_argument("--out", type=Path, metavar="PATH",
                        help=f"the Markdown file to write, or a folder for {name}.md (default: {default})")


def output_path(out, quick: bool, name: str) -> Path:
    """Where a run writes its Markdown: ``out`` (a ``.md`` file, or a folder), else the docs or, quick, bench_out."""
    if out is None:
        return (SCRATCH if quick else DOCS) / f"{name}.md"
    out = Path(out)
    return out if out.suffix == ".md" else out / f"{name}.md"


def _shown(path) -> str:
    """``path`` relative to the working folder where it lies inside it, else as it is."""
    absolute = os.path.abspath(path)
    here = os.getcwd()
    if absolute == here or absolute.startswith(here + os.sep):
        return os.path.relpath(absolute, here)
    return str(path)


def command_line(script: str, argv=None) -> str:
    """The command that ran ``script`` with ``argv`` (default: this process's arguments)."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    return shlex.join([_shown(sys.executable), _shown(script), *argv])


def blender_version() -> str:
    try:
        import bpy
    except ImportError:
        return "none (bpy is not importable here)"
    return f"{bpy.app.version_string} (the bpy module)"


def machine() -> str:
    """CPU model and logical core count of this machine, and the OS and Python that ran the script."""
    model = ""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            model = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), "")
    except OSError:
        pass
    model = model or platform.processor() or platform.machine() or "unknown CPU"
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return (f"{model}, {usable} logical cores; {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def _load():
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return None


class Report:
    """Start the clock when the script starts; ``write`` the header and the body when it is done."""

    def __init__(self, script: str, title: str, measures: str, argv=None):
        self.script, self.title, self.measures = script, title, measures
        self.command = command_line(script, argv)
        self.started = time.perf_counter()
        self.date = datetime.datetime.now().astimezone()
        self.load = _load()

    def header(self, notes=()) -> str:
        seconds = time.perf_counter() - self.started
        took = f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"
        lines = [f"# {self.title}", "", self.measures, "",
                 f"Written by `{_shown(self.script)}`; rerun the command to regenerate it (do not edit by hand).", "",
                 f"- Command: `{self.command}`",
                 f"- Date: {self.date:%Y-%m-%d %H:%M %Z} (the run took {took})",
                 f"- Blender: {blender_version()}",
                 f"- Machine: {machine()}"]
        if self.load is not None:
            lines.append(f"- Load average (1 min) at the start and the end: {self.load:.1f}, {_load():.1f} "
                         "(other work on the machine slows the timings)")
        lines += [f"- {note}" for note in notes]
        return "\n".join(lines) + "\n"

    def write(self, path: Path, body: str, notes=()) -> Path:
        """Write the header, then ``body`` (Markdown), to ``path``; say where."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.header(notes) + "\n" + body.strip("\n") + "\n")
        print(f"wrote {path}", flush=True)
        return path


def _sections(text: str) -> dict[str, str]:
    """``{title: section}`` of the ``## `` sections of a file ``write_parts`` wrote (the header left out)."""
    return {match.group(1): match.group(0).strip("\n")
            for match in re.finditer(r"^## (.+?)\n.*?(?=^## |\Z)", text, flags=re.M | re.S)}


def write_parts(run: Report, path: Path, titles: list[str], made: dict[str, str]) -> Path:
    """Write the parts in ``made`` (``{title: Markdown body}``) and keep the other ``titles`` from ``path``.

    Each part made here gets a line naming this run (date and command), so a part kept from an earlier
    run still says when and how it was measured; the header lists the parts made, kept and missing.
    """
    path = Path(path)
    earlier = _sections(path.read_text()) if path.exists() else {}
    stamp = f"_This part: {run.date:%Y-%m-%d %H:%M %Z}, `{run.command}`._"
    sections, kept, missing = [], [], []
    for title in titles:
        if title in made:
            sections.append(f"## {title}\n\n{stamp}\n\n{made[title].strip(chr(10))}")
        elif title in earlier:
            sections.append(earlier[title])
            kept.append(title)
        else:
            missing.append(title)
    notes = ["Parts made by this run: " + "; ".join(t for t in titles if t in made)]
    if kept:
        notes.append("Parts kept from earlier runs (each names its own): " + "; ".join(kept))
    if missing:
        notes.append("Parts not run yet: " + "; ".join(missing))
    return run.write(path, "\n\n".join(sections), notes)
