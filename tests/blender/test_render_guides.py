"""The albedo guide on real Cycles renders: a first-hit render of the texture, and the recovery it guides."""

from __future__ import annotations

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import diffuse_checker_scene, diff, fingerprint, glossy_balls_scene  # noqa: E402
from cvr import operators, solvers  # noqa: E402
from cvr.operators import advice, demo_scene  # noqa: E402
from cvr.operators.render.guides import render_albedo_guide  # noqa: E402
from cvr.solvers.io.sparse_file import read_sparse  # noqa: E402


@pytest.fixture(scope="module")
def checker():
    """The diffuse checker at 96x54, 4 spp, and a 256-spp reference of it."""
    scene = diffuse_checker_scene(samples=4)
    reference = operators.render_sparse(scene, 1.0, backend="mask", samples=256)
    return scene, solvers.combined_rgb(reference.pixels, reference.channels)


def test_the_guide_is_the_texture_and_leaves_the_scene_alone(checker):
    scene, _ = checker
    before = fingerprint(scene)
    guide, seconds = render_albedo_guide(scene, samples=8)
    assert diff(before, fingerprint(scene)) == []
    assert seconds > 0
    assert set(guide) == {"ViewLayer"}
    albedo = guide["ViewLayer"]
    assert albedo.shape == (54, 96, 3)
    # the checker's two colours, not lit: the plane's pixels are one or the other (or a mix at their edges)
    plane = albedo[albedo.sum(axis=-1) > 0.05]
    light = np.abs(plane - [0.8, 0.7, 0.5]).max(axis=-1) < 0.02
    dark = np.abs(plane - [0.05, 0.05, 0.08]).max(axis=-1) < 0.02
    assert light.mean() > 0.3
    assert dark.mean() > 0.1
    assert (light | dark).mean() > 0.7


def test_the_guide_puts_the_texture_back(checker):
    scene, reference = checker
    plain = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss", samples=16,
                                         denoise=True)
    lines = []
    guided = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss", samples=16,
                                          denoise=True, guides=True, guide_samples=16, report=lines.append)
    assert "guided by the albedo: ViewLayer" in lines
    assert any(line.startswith("rendering the albedo guide (16 samples") for line in lines)
    assert guided.sparse.guide.shape == (54, 96, 3)
    assert plain.sparse.guide is None
    assert np.array_equal(guided.sparse.pixels, plain.sparse.pixels)  # the same samples
    before, after = (solvers.display_psnr(reference, solvers.combined_rgb(frame.recovered, frame.channels))
                     for frame in (plain, guided))
    print(f"diffuse checker, 25% lattice at 16 spp: {before:.2f} dB display, {after:.2f} dB with a 16-spp guide")
    assert after > before + 3.0
    # the passes other than the colour are those of the plain recovery
    alpha = solvers.combined_channels(guided.channels)[3]
    assert np.array_equal(guided.recovered[..., alpha], plain.recovered[..., alpha])


def test_the_sparse_file_keeps_the_guide_and_recovers_the_same_frame(checker, tmp_path):
    scene, _ = checker
    frame = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss", samples=8,
                                         denoise=True, guides=True, guide_samples=4)
    settings = operators.sparse_settings(scene, frame.sparse, method="ss", method_options={}, distribution="grid",
                                         denoise=True, guides=True)
    read = read_sparse(operators.save_sparse(tmp_path / "f.sparse.exr", frame.sparse, settings))
    assert read.settings["guides"] is True
    assert read.channels == frame.channels
    assert np.array_equal(read.guide, frame.sparse.guide)
    assert read.guide_channels == frame.sparse.guide_channels
    assert np.array_equal(read.albedo, frame.sparse.albedo)
    assert read.albedo_channels == frame.sparse.albedo_channels
    # a farm node recovers the file into the same frame
    assert np.allclose(solvers.recover_sparse(read, "ss"), frame.recovered, atol=1e-5)


def test_guides_need_denoised_samples_and_auto_says_when():
    scene = diffuse_checker_scene(width=32, height=18)
    with pytest.raises(operators.SparseRenderError, match="denoise"):
        operators.render_compressive(scene, fraction=0.25, distribution="grid", guides=True)
    with pytest.raises(operators.SparseRenderError, match="upscale"):
        operators.render_sparse(scene, 0.25, distribution="grid", scale=2, denoise=True, guides=True)
    assert advice.choose_guides(scene, "auto", denoise=True) == ("auto", advice.GUIDES_FROM_THE_FRAME)
    assert advice.choose_guides(scene, "auto", denoise=False) == (False, "the samples are not denoised on a lattice")
    assert advice.choose_guides(scene, "off", denoise=True) == (False, "off")
    with pytest.raises(ValueError, match="--denoise on"):
        advice.choose_guides(scene, "on", denoise=False)
    assert advice.choose_guides(scene, "on", denoise=True) == (True, "asked for")
    volume = demo_scene.build_demo_scene(width=32, height=18, samples=2)
    on, why = advice.choose_guides(volume, "auto", denoise=True)
    assert on is False
    assert why.startswith("a volume scene")
    with pytest.raises(ValueError, match="unknown guides mode"):
        advice.choose_guides(volume, "maybe", denoise=True)


def _guided_and_not(scene, reference, samples):
    """``{guides: (display PSNR, frame)}`` of the denoised 25% lattice with the guide off, on and auto."""
    out = {}
    for guides in (False, True, "auto"):
        frame = operators.render_compressive(scene, fraction=0.25, distribution="grid", method="ss",
                                             samples=samples, denoise=True, guides=guides)
        out[guides] = (solvers.display_psnr(reference, solvers.combined_rgb(frame.recovered, frame.channels)),
                       frame)
    return out


def _reference(scene):
    full = operators.render_sparse(scene, 1.0, backend="mask", samples=256)
    return solvers.combined_rgb(full.pixels, full.channels)


def test_auto_renders_the_guide_for_a_diffuse_texture():
    scene = diffuse_checker_scene(samples=4)
    reference = _reference(scene)
    frames = _guided_and_not(scene, reference, 16)
    auto = frames["auto"][1]
    [note] = auto.sparse.notes
    assert note.startswith("albedo guide on: held-out samples: the guided recovery predicts them")
    assert auto.sparse.guide is not None
    assert frames["auto"][0] == pytest.approx(frames[True][0], abs=0.05)
    assert frames["auto"][0] > frames[False][0] + 3.0


def test_auto_leaves_the_guide_off_where_gloss_makes_it_worse():
    scene = glossy_balls_scene(samples=4)
    reference = _reference(scene)
    frames = _guided_and_not(scene, reference, 16)
    scores = {guides: round(score, 2) for guides, (score, _) in frames.items()}
    print(f"glossy balls, 25% lattice at 16 spp, display PSNR by guide: {scores}")
    auto = frames["auto"][1]
    [note] = auto.sparse.notes
    rendered = auto.sparse.guide is not None
    assert note.startswith(f"albedo guide {'on' if rendered else 'off'}: held-out samples")
    # the choice is the better frame of the two (or within 0.3 dB of it)
    assert frames["auto"][0] >= max(frames[True][0], frames[False][0]) - 0.3
    assert frames[True][0] < frames[False][0]  # the scene is one the guide hurts
    assert not rendered


def test_the_method_chosen_with_the_guide_travels_in_the_sparse_file(tmp_path):
    """Where the render decided against a guide, the method it scored on the lattice is recorded; a farm node
    recovering the file uses it, and gets the frame the render's own process would have."""
    scene = glossy_balls_scene(samples=8)
    sparse = operators.render_sparse(scene, 0.25, distribution="grid", denoise=True, guides="auto")
    assert sparse.guide is None
    assert sparse.lattice_method in solvers.METHODS
    settings = operators.sparse_settings(scene, sparse, method="auto", method_options={}, distribution="grid",
                                         denoise=True)
    read = read_sparse(operators.save_sparse(tmp_path / "f.sparse.exr", sparse, settings))
    assert read.settings["guides"] is False
    assert read.lattice_method == sparse.lattice_method
    lines = []
    here = solvers.recover_sparse(sparse, "auto")
    there = solvers.recover_sparse(read, "auto", report=lines.append)
    assert lines[0] == (f"auto: {sparse.lattice_method} for the denoised lattice (it predicted the held-out "
                        "lattice best)")
    assert np.allclose(here, there, atol=1e-5)
