"""The benchmark scripts still run (their --quick modes) and write their Markdown: the header (what, the command,
date, Blender, machine) and the tables, to the path given, never to the docs. Not their numbers."""

import importlib.util
import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("bpy")

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
#: modules of benchmarks/ that the scripts import, not benchmarks themselves
HELPERS = {"advice_scenes.py", "cycles_renders.py", "paper_scenes.py", "report.py"}
#: every benchmark script, each checked by a test below
SCRIPTS = {"adaptive.py", "advice.py", "equal_time.py", "farm_faults.py", "guides.py", "lattices.py", "paper.py",
           "recovery.py", "render.py", "render_cost.py", "temporal.py", "animation.py", "volume_motion.py"}


def run(script, *args, timeout=300):
    result = subprocess.run([sys.executable, str(BENCHMARKS / script), *map(str, args)], capture_output=True,
                            text=True, timeout=timeout)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return result


def quick(script, out, *extra, timeout=300):
    """Run ``script --quick --out out``; the Markdown it wrote, its header checked."""
    run(script, "--quick", "--out", out, *extra, timeout=timeout)
    path = out if out.suffix == ".md" else out / script.replace(".py", ".md")
    return checked(path, script, ["--quick", "--out", str(out), *map(str, extra)])


def checked(path, script, args):
    """The text of ``path``, after checking it starts with the header and holds a Markdown table."""
    import bpy

    text = path.read_text()
    lines = text.splitlines()
    assert lines[0].startswith("# "), lines[0]
    command = next(line for line in lines if line.startswith("- Command: `"))
    assert command.endswith(f"benchmarks/{script} {shlex.join(args)}`"), command
    assert any(line.startswith("- Date: 20") for line in lines)
    assert f"- Blender: {bpy.app.version_string}" in text
    assert any(line.startswith("- Machine: ") and "logical cores" in line for line in lines)
    assert any(line.startswith("|---|") for line in lines), "no Markdown table"
    return text


def rows(text, start):
    return [line.split(" | ") for line in text.splitlines() if line.startswith(start)]


def test_every_benchmark_script_is_checked_here():
    assert {path.name for path in BENCHMARKS.glob("*.py")} == SCRIPTS | HELPERS


def test_output_paths_keep_quick_runs_out_of_the_docs(tmp_path):
    spec = importlib.util.spec_from_file_location("report", BENCHMARKS / "report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    root = BENCHMARKS.parent
    assert report.output_path(None, False, "lattices") == root / "docs" / "benchmarks" / "lattices.md"
    assert report.output_path(None, True, "lattices") == root / "bench_out" / "lattices.md"
    assert report.output_path(tmp_path, True, "lattices") == tmp_path / "lattices.md"
    assert report.output_path(tmp_path / "x.md", False, "lattices") == tmp_path / "x.md"


def test_paper_evaluation_quick(tmp_path):
    run("paper.py", "--quick", "--out", tmp_path)
    for name in ("results.md", "results.json", "fig5_psnr.png", "fig9_time.png", "fig6_error.png",
                 "fig10_upscale.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    checked(tmp_path / "results.md", "paper.py", ["--quick", "--out", str(tmp_path)])
    results = json.loads((tmp_path / "results.json").read_text())
    assert {r["method"] for r in results["recovery"]} == {"cs-wavelet", "cs-gradient", "tv", "ss"}
    assert len(results["equal_time"]) == 4
    options = {r["option"][:3] for rows in results["equal_time"].values() for r in rows}
    assert options == {"(a)", "(b)", "(c)", "(d)", "(e)"}
    assert all(math.isfinite(r["psnr"]) for r in results["recovery"])


def test_equal_time_quick(tmp_path):
    run("equal_time.py", "--quick", "--out", tmp_path)
    results = json.loads((tmp_path / "equal_time.json").read_text())
    assert [r["option"][:3] for r in results["rows"]] == ["(a)", "(b)", "(c)", "(d)", "(e)"]
    assert all(math.isfinite(r["display_psnr"]) and r["seconds"] > 0 for r in results["rows"])
    assert len(results["against_b"]) == 1
    text = checked(tmp_path / "equal_time.md", "equal_time.py", ["--quick", "--out", str(tmp_path)])
    assert (tmp_path / "equal_time.png").stat().st_size > 0 and "(e) / (b) time" in text


def test_render_quick(tmp_path):
    text = quick("render.py", tmp_path)  # a folder: render.md in it
    assert "time / full" in text
    assert re.search(r" 0 of \d+ pixels misplaced", text)  # the calibration render found every pixel in place


def test_temporal_quick(tmp_path):
    text = quick("temporal.py", tmp_path / "stability.md")  # a file
    assert "flicker" in text
    assert rows(text, "| full render |")[0][-1] == "1.00 |"


def test_render_cost_quick(tmp_path):
    found = rows(quick("render_cost.py", tmp_path / "cost.md"), "| 192x108")
    assert [row[1] for row in found] == ["full frame", "25% lattice, grid back-end", "25% LPS, sparse camera"]
    assert found[0][-1] == "1.000 |"


def test_lattices_quick(tmp_path):
    found = rows(quick("lattices.py", tmp_path / "lattices.md"), "| 4 |")
    assert [row[1] for row in found] == [
        "25%, one lattice, denoised", "50%, two lattices, denoised", "50%, two lattices as rendered",
        "50% LPS as rendered", "75%, three lattices, denoised"]
    assert found[0][4] == "1.00"  # time against the 25% lattice's
    assert all(math.isfinite(float(row[5])) for row in found)


def test_guides_quick(tmp_path):
    found = rows(quick("guides.py", tmp_path / "guides.md"), "| diffuse")
    assert [row[2] for row in found] == [
        "(b) full frame + OIDN", "(e) 25% lattice, OIDN, SS", "(e) 25% lattice, OIDN, SS + 4-spp albedo guide",
        "(e) 25% lattice, OIDN, SS + 16-spp albedo guide"]
    assert found[0][4] == "1.00"  # time against (b)'s


def test_advice_quick(tmp_path):
    measured = (BENCHMARKS.parent / "operators" / "measured_advice.json").read_text()
    text = quick("advice.py", tmp_path / "advice.md", timeout=600)
    defaults = rows(text, "| glossy | 16 | defaults")
    assert len(defaults) == 1 and defaults[0][2].startswith("defaults (denoise on, guide auto: ")
    settings = {row[2] for row in rows(text, "| glossy | 16 | ") if len(row) == 9}
    assert settings == {"method", "denoise", "guides"}  # each automatic choice judged
    assert "## The adaptive pass at equal time" in text
    assert re.search(r"Right in \d+ of 2 cases from the frame", text)
    # a quick run leaves the measured advice the tool quotes alone
    assert (BENCHMARKS.parent / "operators" / "measured_advice.json").read_text() == measured


def test_adaptive_quick(tmp_path):
    found = rows(quick("adaptive.py", tmp_path / "adaptive.md"), "| hard-edged")
    assert [row[1] for row in found] == ["25% LPS", "20% LPS + 5% adaptive", "15% LPS + 10% adaptive"]
    assert found[0][-1] == "1.00 |"  # time against the one pass
    assert all(math.isfinite(float(row[2])) for row in found)


def test_recovery_quick_keeps_the_parts_it_did_not_run(tmp_path):
    out = tmp_path / "recovery.md"
    earlier = "| an earlier run's Cycles table |"
    out.write_text(f"# old header\n\n- Command: `old`\n\n## Cycles renders\n\n_This part: old._\n\n{earlier}\n\n"
                   "## Synthetic images\n\n| stale synthetic row |\n")
    text = quick("recovery.py", out)
    assert "- Parts made by this run: Synthetic images" in text
    assert "- Parts kept from earlier runs (each names its own): Cycles renders" in text
    assert "- Parts not run yet: TV's step-size rules;" in text
    assert earlier in text and "stale synthetic row" not in text and "# old header" not in text
    assert text.index("## Cycles renders") < text.index("## Synthetic images")
    synthetic = text[text.index("## Synthetic images"):]
    assert synthetic.splitlines()[2].startswith("_This part: 20") and "recovery.py --quick" in synthetic
    found = rows(text, "| volume A (smooth) |")
    assert len(found) == 6 and "| image (24x24) | dist. | kept | ss | auto |" in text


def test_farm_faults_quick(tmp_path):
    sys.path.insert(0, str(BENCHMARKS.parent / "tests" / "helpers"))
    from flamenco_farm import missing_binaries

    if missing_binaries():
        pytest.skip(f"Flamenco: {missing_binaries()}")
    found = rows(quick("farm_faults.py", tmp_path / "faults.md", timeout=600), "| none |")
    assert [row[1:5] for row in found] == [["small 1-24 by 4", "24", "0", "0"]]  # no frame lost or redone
    assert float(found[0][5]) > 0  # its seconds


def test_animation_quick(tmp_path):
    text = quick("animation.py", tmp_path / "animation.md", timeout=600)
    for scene in ("camera past a volume", "ball crossing a texture"):
        assert f"### {scene}" in text and f"| {scene} | " in text  # its table and its row of the targets
        assert (tmp_path / f"animation_{scene.replace(' ', '_')}.png").stat().st_size > 1000
    assert "(b-t) (b) + windowed recovery" in text and "cvr render --frames at its defaults" in text
    assert (tmp_path / "animation_strip.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert len(re.findall(r"Reference noise: \d+\.\d\d dB between two seeds", text)) == 2
    windows = re.findall(r"^\| (.+?) \| (temporal|b-t) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| \+[\d.]+ \| "
                         r"(\d+) / (\d+) / (\d+) \|$", text, re.M)
    assert {(scene, route) for scene, route, *_ in windows} == {
        (scene, route) for scene in ("camera past a volume", "ball crossing a texture") for route in ("temporal", "b-t")}
    for *_, none, one, rule, oracle, r0, r1, r2 in windows:  # the oracle picks the best of the three each frame
        assert float(oracle) >= max(map(float, (none, one, rule))) - 0.005 and int(r0) + int(r1) + int(r2) == 4
    fewer = re.findall(r"^\| (.+?) \| ([+-][\d.]+), ([\d.]+) \| ([+-][\d.]+), ([\d.]+) \| ([+-][\d.]+), ([\d.]+) \|$",
                       text.split("### Fewer rays")[1], re.M)
    assert [scene for scene, *_ in fewer] == ["camera past a volume", "ball crossing a texture"]
    assert text.count("lattice with its neighbours at S/2 samples (1/2 of the rays)") == 2
    # a scene at a time: the one measured again is replaced, the other is kept with the run that measured it
    again = quick("animation.py", tmp_path / "animation.md", "--scenes", "ball crossing a texture", timeout=600)
    first = shlex.join(["--quick", "--out", str(tmp_path / "animation.md")]) + "`"
    second = shlex.join(["--quick", "--out", str(tmp_path / "animation.md"), "--scenes", "ball crossing a texture"])
    kept, remeasured = again.split("### ball crossing a texture")
    assert "### camera past a volume" in kept and first in kept and second in remeasured.split("### Targets")[0]
    assert "| camera past a volume | " in again and "| ball crossing a texture | " in again


def test_volume_motion_quick(tmp_path):
    found = rows(quick("volume_motion.py", tmp_path / "motion.md"), "| ")
    table = [row for row in found if row[1] in ("none", "estimated", "reprojected")]
    assert [(row[0].lstrip("| "), row[1]) for row in table] == [
        (scene, motion) for scene in ("turning volume", "camera past a volume")
        for motion in ("none", "estimated", "reprojected")]
    for row in table:
        warp, window, flicker, seconds = float(row[2]), float(row[3]), float(row[5]), float(row[6])
        assert 10 < warp < 100 and 10 < window < 100 and flicker > 0 and seconds >= 0
    # the camera trucks past the volume: any motion found warps better than none
    trucking = {row[1]: float(row[2]) for row in table if row[0].endswith("camera past a volume")}
    assert trucking["reprojected"] > trucking["none"] and trucking["estimated"] > trucking["none"]
