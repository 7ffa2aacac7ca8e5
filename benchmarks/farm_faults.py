"""The farm under faults: frames lost, frames redone and time lost per fault, on a real Flamenco farm.

    .venv/bin/python benchmarks/farm_faults.py           # every case of tests/farm/test_flamenco_faults.py
    .venv/bin/python benchmarks/farm_faults.py --quick   # the clean two-Worker case only: checks the script
    options: --out PATH

Runs the fault tests (a real Flamenco Manager and two Workers from ../shared/tools/flamenco; Blender on the
Workers is the bpy module) with ``CVR_FARM_FAULTS_JSON`` set, so that each case writes its row, and turns
the rows into a table. A fault's time lost is its job's seconds less those of a clean run of the same job
on the same farm (the rows marked "none"). The tests assert what the table shows: no frame lost, none redone
beyond the frames a fault destroyed.

Writes docs/benchmarks/farm_faults.md (with ``--quick``: bench_out/farm_faults.md; ``--out`` a file or folder).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import report  # noqa: E402

TESTS = report.ROOT / "tests" / "farm" / "test_flamenco_faults.py"


def table(rows) -> str:
    clean = {row["workload"]: row["seconds"] for row in rows if row["fault"].startswith("none")}
    lines = ["Seconds from the job's submission to its end, less what the test held on purpose; time lost: those "
             "seconds less the clean run's of the same job. Frames redone: renders and recoveries beyond one a "
             "frame.", "",
             "| fault injected | job | frames | frames lost | frames redone | seconds | clean run (s) | time lost (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        base = clean.get(row["workload"])
        faulty = not row["fault"].startswith("none")
        lost = f"{row['seconds'] - base:.0f}" if faulty and base is not None else ""
        lines.append(f"| {row['fault']} | {row['workload']} | {row['frames']} | {row['lost']} | {row['redone']} | "
                     f"{row['seconds']:.0f} | {base if faulty and base is not None else ''} | {lost} |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="the clean two-Worker case only: checks the script")
    report.add_out_option(parser, "farm_faults")
    args = parser.parse_args(argv)
    run = report.Report(__file__, "The farm under faults",
                        "Faults injected into a real Flamenco farm (a Manager and two Workers on this machine, "
                        "shared storage a local folder) while it renders and recovers the demo volume: for each, "
                        "the frames lost (compared with a clean local run), the frames redone and the time lost.",
                        argv)
    with tempfile.TemporaryDirectory() as folder:
        rows_file = Path(folder) / "rows.json"
        command = [sys.executable, "-m", "pytest", str(TESTS), "-q", "-p", "no:cacheprovider", "-s"]
        if args.quick:
            command += ["-k", "test_two_workers_render_and_recover"]
        result = subprocess.run(command, cwd=report.ROOT, env=dict(os.environ, CVR_FARM_FAULTS_JSON=str(rows_file)))
        if result.returncode != 0:
            raise SystemExit(f"the fault tests failed (exit code {result.returncode}): no table written")
        rows = json.loads(rows_file.read_text())
    text = table(rows)
    print(text)
    run.write(report.output_path(args.out, args.quick, "farm_faults"), text,
              notes=["Flamenco 3.9-beta1 (../shared/tools/flamenco); the Manager's Worker timeout 20 s; its timeout "
                     "checker starts 5 minutes after the Manager, then looks once a minute"])


if __name__ == "__main__":
    main()
