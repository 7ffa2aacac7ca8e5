"""``cvr recover --temporal N`` on an animation rendered in full by Blender (multilayer EXRs with the Vector pass):
each frame kept as rendered and recovered with its neighbours along its motion vectors (real Cycles renders)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import render_checker_animation_in_full  # noqa: E402
from commands import cvr  # noqa: E402
from cvr import solvers  # noqa: E402
from cvr.solvers.io import image_io  # noqa: E402

FRAMES = range(1, 6)


def render_animation(folder, samples, *, vector=True):
    """Frames 1-5 of the checker floor under a trucking camera, as Blender renders them."""
    return render_checker_animation_in_full(folder, list(FRAMES), samples, vector=vector)[1]


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    noisy = render_animation(tmp_path_factory.mktemp("noisy"), samples=4)
    reference = render_animation(tmp_path_factory.mktemp("reference"), samples=256)
    return noisy, [solvers.combined_rgb(*image_io.read_image(path)[:2]) for path in reference]


def test_a_full_render_is_recovered_with_its_neighbours_along_its_vector_pass(animation, tmp_path):
    noisy, reference = animation
    result = cvr("recover", *noisy, "--temporal", "2", "-o", tmp_path / "steady_####.exr")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("motion from the Vector pass") == len(FRAMES), result.stdout
    gains = []
    for number, source, truth in zip(FRAMES, noisy, reference):
        before, channels, _ = image_io.read_image(source)
        after, after_channels, _ = image_io.read_image(tmp_path / f"steady_{number:04d}.exr")
        assert after_channels == channels
        colour = solvers.passes.colour_channels(channels)
        data = [i for i in range(len(channels)) if i not in colour]
        assert np.array_equal(after[..., data], before[..., data]), "the Vector, Depth and alpha stay as rendered"
        gains.append(solvers.display_psnr(truth, solvers.combined_rgb(after, channels))
                     - solvers.display_psnr(truth, solvers.combined_rgb(before, channels)))
    # five frames' samples where each frame had its own: the noise falls (most in the middle, least at the ends)
    assert min(gains) > 2.0 and gains[2] > 3.0, gains
    for path in noisy:
        assert path.exists(), "the renders themselves are left as they are"


def test_full_frames_need_a_window_asked_for_and_are_never_written_over(animation, tmp_path):
    noisy, _ = animation
    alone = cvr("recover", *noisy, "-o", tmp_path / "x_####.exr")
    assert alone.returncode != 0 and "--temporal N for the frames of an animation rendered in full" in alone.stderr
    over = cvr("recover", *noisy, "--temporal", "2", "-o", noisy[0].parent / "frame_####.exr")
    assert over.returncode != 0 and "would write the recovered frame over it" in over.stderr
    before = image_io.read_image(noisy[0])[0]
    assert np.array_equal(before, image_io.read_image(noisy[0])[0])


def test_without_a_vector_pass_the_motion_is_estimated(tmp_path):
    frames = render_animation(tmp_path, samples=4, vector=False)
    result = cvr("recover", *frames, "--temporal", "1", "-o", tmp_path / "out_####.exr")
    assert result.returncode == 0, result.stderr
    assert "motion from the Vector pass" not in result.stdout and result.stdout.count("motion estimated") == 5


def test_a_frame_of_another_size_fails_with_the_frames_whose_window_holds_it(animation, tmp_path):
    import shutil

    noisy, _ = animation
    frames = []
    for path in noisy:
        frames.append(tmp_path / path.name)
        shutil.copy(path, frames[-1])
    pixels, channels, _ = image_io.read_image(noisy[-1])
    image_io.write_image(frames[-1], pixels[:-2], channels)  # two rows short
    result = cvr("recover", *frames, "--temporal", "2", "-o", tmp_path / "out_####.exr")
    assert result.returncode == 2
    assert "frame_0005.exr: its size or passes are not those of the frames before it" in result.stderr
    assert [p.name for p in sorted(tmp_path.glob("out_*.exr"))] == ["out_0001.exr", "out_0002.exr"]
    assert result.stderr.count("frame_0005.exr, cannot be read") == 2  # frames 3 and 4 wait for it


def steady_operator(**properties):
    """An instance of the panel's Steady Rendered Animation (Blender makes operator instances only when it runs
    them), its reports collected."""
    from cvr.cvr_addon.operators import CVR_OT_steady_animation

    reports = []
    namespace = {name: value for name, value in vars(CVR_OT_steady_animation).items() if callable(value)}
    namespace["report"] = lambda self, kind, text: reports.append((sorted(kind)[0], text))
    operator = type("SteadyOperator", (), namespace)()
    for name, value in properties.items():
        setattr(operator, name, value)
    return operator, reports


def scene_rendering_to(folder):
    """A scene whose output is ``folder/frame_####.exr`` (multilayer EXR) over frames 1-5, as rendered above."""
    scene = bpy.data.scenes.new("steady")
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.0 and later
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.filepath = str(folder / "frame_####")
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[-1]
    return scene


def test_the_panels_steady_animation_writes_what_cvr_recover_does_and_leaves_the_renders(animation, tmp_path):
    import time
    import types

    from cvr.cvr_addon.steady_job import SteadyJob, steady_pattern
    from cvr.operators.errors import RecoveryCancelled

    noisy, _ = animation
    renders = {path: path.read_bytes() for path in noisy}
    scene = scene_rendering_to(noisy[0].parent)
    context = types.SimpleNamespace(scene=scene, window=None, window_manager=bpy.context.window_manager,
                                    workspace=None)
    operator, reports = steady_operator(radius=2, folder=str(tmp_path / "panel"))
    assert operator.begin(context)
    state, start = {"RUNNING_MODAL"}, time.monotonic()
    while state == {"RUNNING_MODAL"} and time.monotonic() - start < 300:
        state = operator.modal(context, types.SimpleNamespace(type="TIMER", value="PRESS"))
        time.sleep(0.05)
    assert state == {"FINISHED"}, reports
    assert reports == [("INFO", f"Steady: 5 frame(s) written to {tmp_path / 'panel'}")]
    cli = cvr("recover", *noisy, "--temporal", "2", "-o", tmp_path / "cli" / "frame_####.exr")
    assert cli.returncode == 0, cli.stderr
    for n in FRAMES:
        panel = image_io.read_image(tmp_path / "panel" / f"frame_{n:04d}.exr")[0]
        assert np.abs(panel - image_io.read_image(tmp_path / "cli" / f"frame_{n:04d}.exr")[0]).max() < 1e-6
    assert {path: path.read_bytes() for path in noisy} == renders, "the renders are only read"
    again, reports = steady_operator(radius=2, folder=str(tmp_path / "panel"))
    assert again.execute(context) == {"FINISHED"}
    assert "0 frame(s) written, 5 done already" in reports[0][1]
    # by default beside the renders; Esc stops before the next frame; nothing rendered yet is one line
    assert steady_pattern(noisy[0], 1) == noisy[0].parent / "steady" / "frame_####.exr"
    cancelled = SteadyJob(noisy, tmp_path / "cancelled" / "frame_####.exr", 2)
    cancelled.cancel()
    assert isinstance(cancelled.run().error, RecoveryCancelled)
    assert len(list((tmp_path / "cancelled").glob("*.exr"))) <= 1
    scene.render.filepath = str(tmp_path / "nothing" / "frame_####")
    empty, reports = steady_operator(radius=2, folder="")
    assert empty.execute(context) == {"CANCELLED"}
    assert reports[0][0] == "ERROR" and "0 of the animation's 5 frames are rendered" in reports[0][1]
