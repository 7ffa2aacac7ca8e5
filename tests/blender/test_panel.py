"""The panel's Render Compressive as an artist gets it: a background Blender renders, this one stays responsive.

The operators' modal path is driven with timer events, as Blender's event
loop would (the same way as tests/blender/test_build_extension.py). The background Blender
is ``bpy-blender``, tests/helpers/bpy_blender.py: the bpy module behind Blender's
command line (``-b FILE --python SCRIPT -- ARGS``), so the command and the
child script are exactly those a real Blender runs; it is not Blender's own
executable, which the bpy module does not have.
"""

from __future__ import annotations

import os
import time
import types
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import diff, diffuse_checker_scene, emission_plane_scene, fingerprint  # noqa: E402
from bpy_blender import write_wrapper  # noqa: E402

import cvr  # noqa: E402
from cvr import solvers  # noqa: E402
from cvr.cvr_addon import operators as addon_operators, results  # noqa: E402
from cvr import operators  # noqa: E402
from cvr.operators import advice, demo_scene  # noqa: E402
from cvr.operators.jobs.background_job import BackgroundJob  # noqa: E402
from cvr.solvers.io import image_io
from cvr.solvers import masks  # noqa: E402


class Event:
    def __init__(self, kind):
        self.type, self.value = kind, "PRESS"


class Run(types.SimpleNamespace):
    pass


def modal_operator(operator_class, **properties):
    """An instance of ``operator_class``'s methods (Blender makes operator instances only when it runs them)."""
    reports = []
    namespace = {name: value for name, value in vars(operator_class).items() if callable(value)}
    namespace["report"] = lambda self, kind, text: reports.append((sorted(kind)[0], text))
    driver = type("ModalDriver", (addon_operators._CompressiveRender,), namespace)()
    driver.write_still = False
    for name, value in properties.items():
        setattr(driver, name, value)
    return driver, reports


def drive(operator_class, *, escape_when=None, timeout=300, **properties) -> Run:
    """Begin the operator and send it timer events every 0.05 s until it ends; each step is timed."""
    driver, reports = modal_operator(operator_class, **properties)
    start = time.perf_counter()
    began = driver.begin(bpy.context)
    begin_seconds = time.perf_counter() - start
    state, steps, longest = ({"RUNNING_MODAL"} if began else {"CANCELLED"}), 0, 0.0
    while state == {"RUNNING_MODAL"} and time.perf_counter() - start < timeout:
        kind = "ESC" if escape_when is not None and escape_when(driver) else "TIMER"
        before = time.perf_counter()
        state = driver.modal(bpy.context, Event(kind))
        longest = max(longest, time.perf_counter() - before)
        steps += 1
        time.sleep(0.05)
    return Run(state=sorted(state)[0], steps=steps, longest=longest, seconds=time.perf_counter() - start,
               begin_seconds=begin_seconds, reports=reports, driver=driver,
               job=getattr(driver, "_job", None))


@pytest.fixture(scope="module", autouse=True)
def addon(tmp_path_factory):
    """The add-on registered from source, its background Blender the bpy-module stand-in."""
    wrapper = write_wrapper(tmp_path_factory.mktemp("blender"))
    previous = os.environ.get("CVR_BLENDER")
    os.environ["CVR_BLENDER"] = str(wrapper)
    cvr.register()
    yield wrapper
    cvr.unregister()
    if previous is None:
        os.environ.pop("CVR_BLENDER", None)
    else:
        os.environ["CVR_BLENDER"] = previous


def recovered_of(scene):
    return results.pixels_of(results.scene_image(scene, "recovered"))


@pytest.fixture(scope="module")
def long_render(addon):
    """One still of the demo volume, long enough (>= 10 s) to show what a user waits through."""
    scene = demo_scene.build_demo_scene(width=480, height=270, samples=128)
    scene.render.threads_mode, scene.render.threads = "FIXED", 1  # a core stays free for this Blender
    scene.cvr.fraction = 0.25
    scene.cvr.denoise = "off"  # LPS through the sparse camera, in stages (denoising renders one lattice)
    before = fingerprint(scene)
    run = drive(bpy.types.CVR_OT_render_compressive)
    run.previews = run.driver._previews
    run.before, run.after = before, fingerprint(scene)
    run.scene = scene
    run.image = recovered_of(scene)
    run.sparse = results.pixels_of(results.scene_image(scene, "sparse"))
    return run


def test_modal_responsive(long_render):
    run = long_render
    print(f"modal steps: {run.steps}, longest {run.longest:.3f} s, render {run.seconds:.1f} s")
    import resource

    here = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"(begin: {run.begin_seconds:.2f} s to save the copy and start the background Blender; its peak "
          f"memory {run.job.background_memory_mib:.0f} MiB, this Blender's {here:.0f} MiB)")
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob)
    assert run.seconds >= 10.0
    assert run.longest <= 0.1


def test_live_preview_stages(long_render):
    run = long_render
    first = run.previews[0]
    print(f"live preview: first after {first:.2f} s of {run.seconds:.1f} s ({first / run.seconds:.0%}), "
          f"{len(run.previews)} previews")
    # 1% and 4% of the pixels, then the frame (25%); a preview still recovering when the next stage lands
    # gives way to it (on a loaded machine), so at least one shows
    assert 1 <= len(run.previews) <= 2
    assert first <= 0.15 * run.seconds


def test_background_render_is_the_recovery_of_its_pixels_and_leaves_the_scene(long_render):
    run = long_render
    mask = run.sparse[..., 3] > 0.5
    assert np.array_equal(mask, masks.lps_mask(mask.shape, 0.25))  # the stages together: the LPS prefix
    direct = solvers.recover(run.sparse[..., :3], mask, run.scene.cvr.method, **run.scene.cvr.method_options())
    assert np.abs(direct - run.image[..., :3]).max() < 1e-4
    assert np.abs(run.image[..., 3] - 1).max() < 1e-4
    assert diff(run.before, run.after) == [".images: [] -> ['CVR Recovered [Compressive demo]', " \
                                          "'CVR Sparse [Compressive demo]']"]
    summary = results.scene_image(run.scene)[results.SUMMARY]
    assert summary.startswith("25% of the pixels rendered in ")
    assert run.reports[-1][0] == "INFO"
    assert summary in run.reports[-1][1]


def small_scene(strength=1.0):
    scene = emission_plane_scene(width=48, height=36, samples=4)
    material = bpy.data.materials["Pattern"]
    material.node_tree.nodes["Emission"].inputs["Strength"].default_value = strength
    scene.cvr.fraction = 0.3
    return scene


def test_unsaved_changes_are_rendered_and_the_file_is_untouched(tmp_path):
    scene = small_scene()
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    saved = blend.read_bytes()
    assert sorted(bpy.ops.cvr.render_compressive()) == ["FINISHED"]  # in this Blender, as saved
    as_saved = recovered_of(scene)[..., :3].mean()
    bpy.data.materials["Pattern"].node_tree.nodes["Emission"].inputs["Strength"].default_value = 3.0  # unsaved

    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob)
    assert recovered_of(scene)[..., :3].mean() == pytest.approx(3.0 * as_saved, rel=0.02)
    assert blend.read_bytes() == saved
    assert bpy.data.filepath == str(blend)
    assert not run.job.process.folder.exists()  # the copy and the sparse files are gone


def test_escape_ends_the_background_blender_at_once(tmp_path):
    scene = demo_scene.build_demo_scene(width=320, height=180, samples=256)
    scene.cvr.denoise = "off"
    before = fingerprint(scene)
    run = drive(bpy.types.CVR_OT_render_compressive, escape_when=lambda driver: driver._previews)
    assert run.state == "CANCELLED"
    assert run.reports[-1] == ("WARNING", "Compressive render cancelled")
    assert run.longest <= 0.5  # the Esc step included: the process is killed, not waited for
    assert run.job.process.returncode == -9  # killed while it rendered
    assert not run.job.process.folder.exists()
    assert diff(before, fingerprint(scene)) == [".images: [] -> ['CVR Recovered [Compressive demo]', " \
                                                "'CVR Sparse [Compressive demo]']"]  # the first preview only
    assert results.scene_image(scene)[results.SUMMARY].startswith("preview ")


def test_a_background_blender_killed_from_outside_is_one_line_and_the_scene_and_file_are_kept(tmp_path):
    """As an out-of-memory kill would: SIGKILL to the background Blender while it renders."""
    import signal

    scene = demo_scene.build_demo_scene(width=320, height=180, samples=256)
    scene.cvr.denoise = "off"
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    saved = blend.read_bytes()
    before = fingerprint(scene)
    killed = []

    def kill_once_previewed(driver):
        if driver._previews and not killed:
            process = driver._job.process._process
            os.killpg(process.pid, signal.SIGKILL)
            killed.append(process.pid)
        return False

    run = drive(bpy.types.CVR_OT_render_compressive, escape_when=kill_once_previewed)
    assert killed and run.state == "CANCELLED"
    kind, text = run.reports[-1]
    assert kind == "ERROR" and "\n" not in text
    assert text.startswith("Compressive render failed: the background Blender was killed from outside (SIGKILL), "
                           "as the system does when memory runs out (log: ")
    assert Path(text.rsplit("(log: ", 1)[1].rstrip(")")).is_file()
    assert not run.job.process.folder.exists()  # its copy of the scene and its files are gone
    assert blend.read_bytes() == saved  # the file on disk as it was
    assert bpy.data.filepath == str(blend)
    assert diff(before, fingerprint(scene)) == [".images: [] -> ['CVR Recovered [Compressive demo]', " \
                                                "'CVR Sparse [Compressive demo]']"]  # the preview it had shown


def test_a_scene_the_background_blender_cannot_render_is_one_line_with_its_log():
    scene = small_scene()
    scene.camera = None
    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "CANCELLED"
    kind, text = run.reports[-1]
    assert kind == "ERROR"
    assert text.startswith("Compressive render failed: ")
    assert "\n" not in text
    assert "camera" in text
    log = Path(text.rsplit("(log: ", 1)[1].rstrip(")"))
    assert "Traceback" in log.read_text()
    assert results.scene_image(scene) is None
    assert not run.job.process.folder.exists()


def test_a_crashing_background_blender_is_reported_with_its_last_words(tmp_path, monkeypatch):
    crash = tmp_path / "crashing-blender"
    crash.write_text("#!/bin/sh\necho 'Writing: /tmp/blender.crash.txt'\necho 'Segmentation fault' >&2\nexit 139\n")
    crash.chmod(0o755)
    monkeypatch.setenv("CVR_BLENDER", str(crash))
    scene = small_scene()
    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "CANCELLED"
    kind, text = run.reports[-1]
    assert kind == "ERROR"
    assert "the background Blender ended with exit code 139: Segmentation fault" in text
    assert results.scene_image(scene) is None


def test_compare_renders_the_full_frame_in_the_background_and_shows_the_figures(monkeypatch):
    scene = small_scene()
    scene.cvr.compare = True
    figures = []
    for where in ("background", "here"):
        if where == "here":  # no Blender executable to start: the in-process path, which renders the same
            monkeypatch.delenv("CVR_BLENDER")
        run = drive(bpy.types.CVR_OT_render_compressive)
        assert run.state == "FINISHED", run.reports
        assert isinstance(run.job, BackgroundJob) == (where == "background")
        error = results.scene_image(scene, "error")
        assert error is not None
        summary = results.scene_image(scene)[results.SUMMARY]
        assert "full render" in summary
        assert "saved" in summary
        assert summary.endswith("dB PSNR")
        figures.append(float(summary.rsplit(" ", 3)[-3]))
        bpy.data.images.remove(error)
    assert run.reports[0] == ("INFO", "No Blender executable to render in the background: rendering here")
    assert abs(figures[0] - figures[1]) < 0.5, figures  # the same pixels, rendered in another process


def test_write_still_only_when_asked(tmp_path):
    scene = small_scene()
    scene.render.filepath = str(tmp_path / "still_")
    scene.render.image_settings.file_format = "OPEN_EXR"
    expected = Path(scene.render.frame_path(frame=scene.frame_current))
    assert sorted(bpy.ops.cvr.render_compressive()) == ["FINISHED"]
    assert not expected.exists()
    assert sorted(bpy.ops.cvr.render_compressive(write_still=True)) == ["FINISHED"]
    pixels, channels, _ = image_io.read_image(expected)
    combined = [channels.index(f"ViewLayer.Combined.{c}") for c in "RGB"]
    assert np.abs(pixels[..., combined] - recovered_of(scene)[..., :3]).max() < 1e-5


def test_the_recovered_image_saves_like_a_render(tmp_path):
    scene = small_scene()
    assert sorted(bpy.ops.cvr.render_compressive()) == ["FINISHED"]
    image = results.scene_image(scene)
    path = tmp_path / "saved.exr"
    scene.render.image_settings.file_format = "OPEN_EXR"
    image.save_render(str(path), scene=scene)  # what Image > Save As writes
    pixels, _, _ = image_io.read_image(path)
    assert np.abs(pixels[..., :3] - recovered_of(scene)[..., :3]).max() < 1e-5


def test_present_takes_an_open_image_editor_else_follows_the_render_display_preference():
    image = object()
    ours = types.SimpleNamespace(image=types.SimpleNamespace(name="CVR Recovered [Scene]"))
    other = types.SimpleNamespace(image=None)
    areas = [types.SimpleNamespace(type="VIEW_3D", spaces=None),
             types.SimpleNamespace(type="IMAGE_EDITOR", spaces=types.SimpleNamespace(active=other)),
             types.SimpleNamespace(type="IMAGE_EDITOR", spaces=types.SimpleNamespace(active=ours))]
    window = types.SimpleNamespace(screen=types.SimpleNamespace(areas=areas))
    context = types.SimpleNamespace(window_manager=types.SimpleNamespace(windows=[window]), window=window,
                                    preferences=types.SimpleNamespace(view=types.SimpleNamespace(
                                        render_display_type="WINDOW")))
    assert results.present(context, image) == "editor"
    assert ours.image is image
    assert other.image is None  # the editor showing our last result
    areas.pop()
    assert results.present(context, image) == "editor"
    assert other.image is image
    areas.pop()
    context.preferences.view.render_display_type = "NONE"
    assert results.present(context, image) == "none"
    assert [a.type for a in areas] == ["VIEW_3D"]  # nothing of the layout changed


def test_animation_in_the_background_writes_every_frame_and_leaves_the_frame(tmp_path):
    scene = small_scene()
    scene.frame_start, scene.frame_end = 1, 2
    scene.frame_set(5)
    scene.cvr.output = str(tmp_path / "anim" / "frame_####.exr")
    scene.cvr.keep_sparse = True
    run = drive(bpy.types.CVR_OT_render_compressive_animation)
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob)
    assert sorted(p.name for p in (tmp_path / "anim").iterdir()) == [
        "frame_0001.exr", "frame_0001.sparse.exr", "frame_0002.exr", "frame_0002.sparse.exr"]
    assert scene.frame_current == 5
    from cvr.solvers.io.sparse_file import read_sparse
    from cvr.solvers.passes import recover_channels

    for frame in (1, 2):
        sparse = read_sparse(tmp_path / "anim" / f"frame_{frame:04d}.sparse.exr")
        assert sparse.settings["frame"] == frame
        assert sparse.mask.sum() == masks.pixel_count(sparse.mask.shape, 0.3)
        pixels, channels, _ = image_io.read_image(tmp_path / "anim" / f"frame_{frame:04d}.exr")
        assert channels == sparse.channels
        expected = recover_channels(sparse.pixels, sparse.channels, sparse.mask, scene.cvr.method,
                                    **scene.cvr.method_options())
        assert np.abs(pixels - expected).max() < 1e-5


def test_textures_on_relative_paths_render_from_the_temporary_copy(tmp_path):
    """The copy is saved elsewhere: relative paths (//tex.png) must still find the files beside the .blend."""
    scene = small_scene()
    project = tmp_path / "project"
    project.mkdir()
    texture = bpy.data.images.new("tex", 8, 8, float_buffer=False)
    texture.pixels.foreach_set(np.tile(np.array([0.2, 0.6, 0.9, 1.0], np.float32), 64))
    texture.filepath_raw = str(project / "tex.png")
    texture.file_format = "PNG"
    texture.save()
    tree = bpy.data.materials["Pattern"].node_tree
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = texture
    tree.links.new(node.outputs["Color"], tree.nodes["Emission"].inputs["Color"])
    bpy.ops.wm.save_as_mainfile(filepath=str(project / "shot.blend"), relative_remap=True)
    texture.filepath = "//tex.png"
    texture.reload()
    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "FINISHED", run.reports
    colour = recovered_of(scene)[..., :3].reshape(-1, 3).mean(axis=0)
    expected = srgb_to_linear(np.array([0.2, 0.6, 0.9]))
    assert np.abs(colour - expected).max() < 0.03, (colour, expected)  # not Blender's pink for a missing file


def srgb_to_linear(v):
    v = np.asarray(v, dtype=float)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


@pytest.mark.parametrize("where", ["background", "here"])
def test_the_adaptive_share_is_a_last_stage(where, monkeypatch):
    if where == "here":
        monkeypatch.delenv("CVR_BLENDER")
    scene = small_scene()
    scene.cvr.fraction, scene.cvr.adaptive = 0.3, 0.4
    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob) == (where == "background")
    mask = results.pixels_of(results.scene_image(scene, "sparse"))[..., 3] > 0.5
    n = mask.size
    assert abs(int(mask.sum()) - round(0.3 * n)) <= 1
    first = masks.lps_mask(mask.shape, 0.18)
    assert np.array_equal(mask & first, first)
    assert not np.array_equal(mask, masks.lps_mask(mask.shape, 0.3))


def test_blenders_sample_lines_move_the_progress_within_a_render(tmp_path):
    """A real Blender prints "... | Sample 16/64" lines in background mode (the bpy module does not): a
    stand-in printing them, and the reader's events."""
    from cvr.operators.jobs.background_blender import BackgroundRender

    fake = tmp_path / "printing-blender"
    fake.write_text("#!/bin/sh\n"
                    "echo 'CVR-EVENT {\"event\": \"rendering\", \"frame\": 1, \"stage\": 0, \"stages\": 1, "
                    "\"fraction\": 0.25}'\n"
                    "echo 'Fra:1 Mem:35.20M (Peak 40.10M) | Time:00:01.02 | Remaining:00:02.10 | Mem:8.00M, "
                    "Peak:8.00M | Scene, ViewLayer | Sample 16/64'\n")
    fake.chmod(0o755)
    process = BackgroundRender(str(fake), {}, save_copy=lambda path: path.write_text(""), blend_name="x.blend")
    process.start()
    deadline = time.perf_counter() + 30
    while not process.ended and time.perf_counter() < deadline:
        time.sleep(0.02)
    assert process.returncode == 0
    assert process.sample_fraction == 0.25
    assert [e["event"] for e in process.events()] == ["rendering"]
    process.remove()
    assert not process.folder.exists()


@pytest.mark.parametrize("where", ["background", "here"])
def test_the_albedo_guide_recovers_the_panels_denoised_surface(where, monkeypatch):
    if where == "here":
        monkeypatch.delenv("CVR_BLENDER")
    scene = diffuse_checker_scene(width=96, height=54, samples=16)
    scene.cvr.denoise, scene.cvr.method, scene.cvr.guide_samples = "on", "ss", 8
    assert scene.cvr.guides_choice() == ("auto", advice.GUIDES_FROM_THE_FRAME)  # decided from the frame
    run = drive(bpy.types.CVR_OT_render_compressive)
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob) == (where == "background")
    library = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss", denoise=True,
                                           guides="auto", guide_samples=8)
    assert library.sparse.guide is not None  # the frame's own samples asked for it
    plain = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss", denoise=True)
    rgb = lambda frame: solvers.combined_rgb(frame.recovered, frame.channels)  # noqa: E731
    # the same samples and the same guide, recovered the same way, as the library's guided frame
    assert np.abs(recovered_of(scene)[..., :3] - rgb(library)).max() < 1e-4
    assert np.abs(rgb(library) - rgb(plain)).mean() > 0.005  # and the guide made a difference
    scene.cvr.denoise = "off"
    assert scene.cvr.guides_choice()[0] is False


@pytest.mark.parametrize("where", ["background", "here"])
def test_an_animation_of_a_volume_is_recovered_with_its_neighbours_as_cvr_render_does(where, tmp_path, monkeypatch):
    from commands import cvr as cvr_command

    if where == "here":
        monkeypatch.delenv("CVR_BLENDER")
    scene = demo_scene.build_demo_scene(width=48, height=28, samples=4)
    scene.frame_start, scene.frame_end = 1, 4
    scene.cvr.output = str(tmp_path / "panel" / "frame_####.exr")
    radius, why = scene.cvr.temporal_choice()
    assert radius == 2 and "volume" in why
    blend = tmp_path / "volume.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    run = drive(bpy.types.CVR_OT_render_compressive_animation)
    assert run.state == "FINISHED", run.reports
    assert isinstance(run.job, BackgroundJob) == (where == "background")
    assert run.job.temporal == 2
    assert sorted(p.name for p in (tmp_path / "panel").iterdir()) == [f"frame_{n:04d}.exr" for n in range(1, 5)]
    local = cvr_command("render", blend, "-o", tmp_path / "cli" / "frame_####.exr", "--frames", "1-4")
    assert local.returncode == 0, local.stderr
    assert "note: temporal: 3 neighbouring frames" in local.stdout
    for n in range(1, 5):
        panel = image_io.read_image(tmp_path / "panel" / f"frame_{n:04d}.exr")[0]
        assert np.abs(panel - image_io.read_image(tmp_path / "cli" / f"frame_{n:04d}.exr")[0]).max() < 1e-4
    scene.cvr.temporal = "off"
    assert scene.cvr.temporal_choice()[0] == 0
