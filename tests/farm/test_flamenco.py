"""The Flamenco job type on a real Flamenco 3.9 Manager and Worker (tests/helpers/flamenco_farm.py).

Blender on the Worker is the bpy module behind Blender's command line
(tests/helpers/bpy_blender.py): real Cycles sparse renders and real recoveries run.
"""

from __future__ import annotations

import re
import time
import types

import numpy as np
import pytest

from flamenco_farm import Farm, FlamencoError, frames_in, job_settings as settings, missing_binaries, save_scene
from commands import cvr
from cvr.solvers.io import image_io

pytestmark = [pytest.mark.skipif(missing_binaries() is not None, reason=f"Flamenco: {missing_binaries()}"),
              pytest.mark.xdist_group("flamenco")]  # one Manager for the module: one pytest worker


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    pytest.importorskip("bpy")
    farm = Farm(tmp_path_factory.mktemp("farm"))
    try:
        yield farm.start()
    finally:
        farm.stop()


def test_job_type_refuses_bad_settings(farm, tmp_path):
    good = settings(tmp_path / "scene.blend", tmp_path / "out", "1-3", 2)
    farm.check(good)
    for change, words in [({"addon_module": None}, 'setting "addon_module" is missing'),
                          ({"method": None}, 'setting "method" is missing'),
                          ({"fraction": 0}, 'setting "fraction" must be in (0, 1]'),
                          ({"distribution": "spiral"}, 'setting "distribution" must be one of'),
                          ({"backend": "cuda"}, 'setting "backend" must be one of'),
                          ({"guides": "maybe"}, 'setting "guides" must be one of'),
                          ({"guide_samples": 0}, 'setting "guide_samples" must be a whole number'),
                          ({"chunk_size": 0}, 'setting "chunk_size"'),
                          ({"stall_limit": -5}, 'setting "stall_limit" must be a whole number of seconds'),
                          ({"addon_module": "bl_ext.x; import os"}, 'setting "addon_module" must be a Python module')]:
        bad = {k: v for k, v in {**good, **change}.items() if v is not None}
        with pytest.raises(FlamencoError, match=re.escape(words)):
            farm.check(bad)


def test_render_then_recover_on_the_farm_equals_a_local_render(farm, tmp_path):
    blend = save_scene(farm.shared / "scene.blend")
    out = farm.shared / "job-1-5"
    start = time.monotonic()
    job = farm.submit(settings(blend, out, "1-5", 2))
    status = farm.wait(job)
    seconds = time.monotonic() - start
    tasks = farm.tasks(job)
    assert status["status"] == "completed", [(t["name"], t["status"]) for t in tasks]
    assert [t["name"] for t in tasks] == ["render-1,2", "recover-1,2", "render-3,4", "recover-3,4", "render-5",
                                          "recover-5"]
    print(f"Flamenco job 1-5 by 2: {len(tasks)} tasks in {seconds:.0f} s")
    for task in tasks:
        (command,) = task["commands"]
        assert command["name"] == "blender-render" and command["parameters"]["exeArgs"] == "{blenderArgs}"
        args = command["parameters"]["args"]
        assert "--progress-lines" in args
        cvr_args = args[args.index("--") + 1:]
        assert cvr_args[:2] == ["--stall-limit", "1800"], cvr_args  # the job type's default, watched by cvr
        if task["name"].startswith("render"):
            assert args[args.index("--fraction") + 1] == "0.3"  # the float32 setting, in shortest form
            assert args[args.index("--animation") + 1] == "1-5"  # every chunk decides for the whole animation
        else:
            assert command["parameters"]["blendfile"] == ""
            # the frames around the chunk that its windows reach (2 on each side), another task's files
            around = {"recover-1,2": [3, 4], "recover-3,4": [1, 2, 5], "recover-5": [3, 4]}[task["name"]]
            listed = args[args.index("--neighbours") + 1:]
            assert [int(p.rsplit("/", 1)[-1].split(".")[0]) for p in listed] == around
        frames = 1 if task["name"].endswith("-5") else 2
        assert task["steps_total"] == frames and task["steps_completed"] == frames, task
    log = farm.task_log(tasks[1]["id"])
    assert "Saved: '" in log and "preview" in log and "Time: " in log
    assert frames_in(out / "sparse", ".sparse.exr") == frames_in(out, ".exr") == [1, 2, 3, 4, 5]
    assert frames_in(out / "preview", ".png") == [1, 2, 3, 4, 5]

    # one local run recovers each frame with its neighbours across the chunks' borders: the farm's recovery
    # tasks, one per chunk, match it only if each read the neighbouring chunks' files after they were rendered
    local = cvr("render", blend, "-o", tmp_path / "local_######.exr", "--frames", "1-5", "--fraction", 0.3)
    assert local.returncode == 0, local.stderr
    assert "temporal: on" in local.stdout
    assert "temporal: 4 neighbouring frames" in farm.task_log(tasks[3]["id"])  # frame 3 of recover-3,4
    for n in range(1, 6):
        farm_frame = image_io.read_image(out / f"{n:06d}.exr")[0]
        assert np.abs(farm_frame - image_io.read_image(tmp_path / f"local_{n:06d}.exr")[0]).max() < 1e-5


def test_a_failing_frame_fails_the_job_and_a_requeue_redoes_only_what_is_missing(farm):
    blend = save_scene(farm.shared / "broken.blend", broken_frame=3)
    out = farm.shared / "job-broken"
    job = farm.submit(settings(blend, out, "1-4", 2))
    assert farm.wait(job)["status"] == "failed"
    tasks = {t["name"]: t for t in farm.tasks(job)}
    assert tasks["render-3,4"]["status"] == "failed" and tasks["render-1,2"]["status"] == "completed"
    log = farm.task_log(tasks["render-3,4"]["id"])
    assert "frame 3: the scene camera 'Not a camera' (frame 3) is an object of type EMPTY" in log
    # frames 1-2 are rendered; their recovery waits for the frames beside them (their windows reach 3 and 4)
    assert frames_in(out / "sparse", ".sparse.exr") == [1, 2] and frames_in(out, ".exr") == []
    assert tasks["recover-1,2"]["status"] != "completed"
    kept = {p: p.stat().st_mtime_ns for p in [*(out / "sparse").glob("*"), *out.glob("*.exr")]}

    save_scene(blend)  # the cause removed: the same scene without the broken marker
    farm.requeue(job, "camera marker fixed")
    assert farm.wait(job, timeout=900)["status"] == "completed"
    assert frames_in(out, ".exr") == [1, 2, 3, 4]
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # frames 1-2 were not rendered again
    logs = {t["name"]: farm.task_log(t["id"]) for t in farm.tasks(job)}
    runs = {name: log.count("going to run") for name, log in logs.items()}
    # the Manager requeued the failed task and what waited for it; the frames done were not touched
    assert runs == {"render-1,2": 1, "recover-1,2": 1, "render-3,4": 2, "recover-3,4": 1}
    assert "frame 3: rendered" in logs["render-3,4"].split("going to run")[-1]


def test_a_sparse_frame_list_renders_exactly_those_frames(farm):
    blend = save_scene(farm.shared / "list.blend")
    out = farm.shared / "job-list"
    job = farm.submit(settings(blend, out, "3, 5-10, 47", 4))
    assert farm.wait(job)["status"] == "completed"
    assert [t["name"] for t in farm.tasks(job)] == ["render-3,5-7", "recover-3,5-7", "render-8-10,47",
                                                     "recover-8-10,47"]
    wanted = [3, 5, 6, 7, 8, 9, 10, 47]
    assert frames_in(out / "sparse", ".sparse.exr") == frames_in(out, ".exr") == wanted


def test_settings_follow_the_scene_panel_as_flamencos_add_on_evaluates_them(farm):
    """Flamenco's add-on evaluates a visible setting's ``eval`` only with evalInfo.showLinkButton."""
    import bpy

    from cvr.cvr_addon import properties

    job_type = farm.call("GET", "/jobs/type/compressive-render")
    by_key = {s["key"]: s for s in job_type["settings"]}
    bpy.utils.register_class(properties.CompressiveSettings)
    properties.register()
    try:
        scene = bpy.context.scene
        scene.cvr.fraction, scene.cvr.distribution, scene.cvr.method, scene.cvr.backend = 0.4, "random", "tv", "grid"
        scene.cvr.guides, scene.cvr.guide_samples = "off", 32
        expected = {"fraction": 0.4, "distribution": "random", "method": "tv", "backend": "grid", "guides": "off",
                    "guide_samples": 32}
        for key, value in expected.items():
            setting = by_key[key]
            assert setting["evalInfo"]["showLinkButton"] is True, key
            got = eval(setting["eval"], {"C": bpy.context})
            assert got == pytest.approx(value) if key == "fraction" else got == value, (key, got)
            if key not in ("fraction", "guide_samples"):  # every choice of the panel is one the job type accepts
                panel = {i.identifier for i in properties.CompressiveSettings.bl_rna.properties[key].enum_items}
                assert panel <= set(setting["choices"]), (key, panel)
    finally:
        properties.unregister()
        bpy.utils.unregister_class(properties.CompressiveSettings)
    # without the extension the defaults apply
    assert eval(by_key["method"]["eval"], {"C": bpy.context}) == "auto"


def test_steady_recovers_full_renders_in_chunks_as_one_local_run_does(farm, tmp_path):
    import bpy

    from blender_scenes import render_checker_animation_in_full

    frames = list(range(1, 7))
    scene, rendered = render_checker_animation_in_full(farm.shared / "full", frames, samples=4, truck=0.6)
    renders = {path: path.read_bytes() for path in rendered}
    job_type = {s["key"]: s for s in farm.call("GET", "/jobs/type/compressive-steady")["settings"]}
    pattern = eval(job_type["input"]["eval"], {"C": types.SimpleNamespace(scene=scene), "abspath": bpy.path.abspath})
    assert pattern == str(farm.shared / "full" / "frame_####.exr")  # the scene's output path, as the add-on sends it
    good = {"frames": "1-6", "chunk_size": 3, "radius": 2, "input": pattern,
            "addon_module": "bl_ext.user_default.compressive_rendering"}
    for change, words in [({"radius": 0}, 'setting "radius" must be a whole number from 1 to 4'),
                          ({"input": str(farm.shared / "full" / "frame.exr")}, 'setting "input" must have #'),
                          ({"output": pattern}, 'names the rendered frames themselves'),
                          ({"input": None}, 'setting "input" is missing'),
                          ({"stall_limit": 1.5}, 'setting "stall_limit" must be a whole number of seconds')]:
        with pytest.raises(FlamencoError, match=re.escape(words)):
            farm.check({k: v for k, v in {**good, **change}.items() if v is not None}, job_type="compressive-steady")
    job = farm.submit(good, job_type="compressive-steady")
    assert farm.wait(job)["status"] == "completed", [(t["name"], t["status"]) for t in farm.tasks(job)]
    tasks = farm.tasks(job)
    assert [t["name"] for t in tasks] == ["steady-1-3", "steady-4-6"]
    for task, around in zip(tasks, ([4, 5], [2, 3])):  # the frames of the other chunk that the windows reach
        args = task["commands"][0]["parameters"]["args"]
        assert [int(p[-8:-4]) for p in args[args.index("--neighbours") + 1:]] == around
        assert args[args.index("--") + 1: args.index("--") + 3] == ["--stall-limit", "1800"]
        assert task["steps_total"] == task["steps_completed"] == 3
    steady = farm.shared / "full" / "steady"
    assert sorted(p.name for p in steady.glob("*.exr")) == [p.name for p in rendered]
    local = cvr("recover", *rendered, "--temporal", "2", "-o", tmp_path / "frame_####.exr")
    assert local.returncode == 0, local.stderr
    assert local.stdout.count("motion from the Vector pass") == len(frames)
    for path in rendered:
        farm_frame = image_io.read_image(steady / path.name)[0]
        assert np.abs(farm_frame - image_io.read_image(tmp_path / path.name)[0]).max() < 1e-5
    assert {path: path.read_bytes() for path in rendered} == renders, "the renders are only read"
    # a requeue redoes only what is missing
    (steady / rendered[4].name).unlink()
    before = {p.name: p.stat().st_mtime_ns for p in steady.glob("*.exr")}
    farm.requeue(job, "frame 5 lost")
    assert farm.wait(job)["status"] == "completed"
    after = {p.name: p.stat().st_mtime_ns for p in steady.glob("*.exr")}
    assert {name for name in after if before.get(name) != after[name]} == {rendered[4].name}
