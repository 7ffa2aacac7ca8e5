"""The benchmark scripts still run (their --quick modes) and write their outputs. Not their numbers."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def run(script, *args, timeout=300):
    result = subprocess.run([sys.executable, str(BENCHMARKS / script), *map(str, args)], capture_output=True,
                            text=True, timeout=timeout)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return result


def test_paper_evaluation_quick(tmp_path):
    run("paper.py", "--quick", "--out", tmp_path, timeout=180)
    for name in ("results.md", "results.json", "fig5_psnr.png", "fig9_time.png", "fig6_error.png",
                 "fig10_upscale.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    results = json.loads((tmp_path / "results.json").read_text())
    assert {r["method"] for r in results["recovery"]} == {"cs-wavelet", "cs-gradient", "tv", "ss"}
    assert len(results["equal_time"]) == 4
    options = {r["option"][:3] for rows in results["equal_time"].values() for r in rows}
    assert options == {"(a)", "(b)", "(c)", "(d)", "(e)"}
    assert all(math.isfinite(r["psnr"]) for r in results["recovery"])


def test_render_and_temporal_benchmarks_quick(tmp_path):
    run("render.py", "--quick", "--out", tmp_path)
    table = (tmp_path / "render.md").read_text()
    assert "time / full" in table
    import bpy

    assert f"Blender {bpy.app.version_string}." in table
    assert re.search(r" 0 of \d+ pixels misplaced", table)  # the calibration render found every pixel in place
    run("temporal.py", "--quick", "--out", tmp_path)
    assert "flicker" in (tmp_path / "temporal.md").read_text()


def test_equal_time_quick(tmp_path):
    run("equal_time.py", "--quick", "--out", tmp_path)
    results = json.loads((tmp_path / "equal_time.json").read_text())
    assert [r["option"][:3] for r in results["rows"]] == ["(a)", "(b)", "(c)", "(d)", "(e)"]
    assert all(math.isfinite(r["display_psnr"]) and r["seconds"] > 0 for r in results["rows"])
    assert len(results["against_b"]) == 1
    assert (tmp_path / "equal_time.png").stat().st_size > 0 and "(e) / (b) time" in (tmp_path / "equal_time.md").read_text()


def test_lattices_quick():
    result = run("lattices.py", "--quick")
    rows = [line for line in result.stdout.splitlines() if line.startswith("| 4 |")]
    assert [row.split(" | ")[1] for row in rows[-5:]] == [
        "25%, one lattice, denoised", "50%, two lattices, denoised", "50%, two lattices as rendered",
        "50% LPS as rendered", "75%, three lattices, denoised"]
    assert all(math.isfinite(float(row.split(" | ")[4])) for row in rows[-5:])


def test_guides_and_render_cost_quick():
    rows = [line for line in run("guides.py", "--quick").stdout.splitlines() if line.startswith("| diffuse")]
    assert [row.split(" | ")[2] for row in rows[-4:]] == [
        "(b) full frame + OIDN", "(e) 25% lattice, OIDN, SS", "(e) 25% lattice, OIDN, SS + 4-spp albedo guide",
        "(e) 25% lattice, OIDN, SS + 16-spp albedo guide"]
    rows = [line for line in run("render_cost.py", "--quick").stdout.splitlines() if line.startswith("| 192x108")]
    assert [row.split(" | ")[1] for row in rows[-3:]] == [
        "full frame", "25% lattice, grid back-end", "25% LPS, sparse camera"]
    assert rows[-3].endswith("| 1.000 |")
