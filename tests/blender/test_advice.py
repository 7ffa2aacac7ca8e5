"""Denoise, then recover: a lattice rendered by the grid back-end, denoised by Cycles at its resolution."""

from __future__ import annotations

import json

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_scenes import eevee_engine, emission_plane_scene, glossy_balls_scene  # noqa: E402
from cvr import operators, solvers  # noqa: E402
from cvr.operators import advice, demo_scene  # noqa: E402
from cvr.solvers.io.sparse_file import read_sparse  # noqa: E402


@pytest.fixture(scope="module")
def volume_renders():
    """The demo volume at 192x108: a 2-spp lattice plain and denoised, and a 128-spp reference."""
    scene = demo_scene.build_demo_scene(width=192, height=108, samples=2)
    plain = operators.render_sparse(scene, 0.25, distribution="grid")
    denoised = operators.render_sparse(scene, 0.25, distribution="grid", denoise=True)
    reference = operators.render_sparse(scene, 1.0, backend="mask", samples=128)
    return scene, plain, denoised, solvers.combined_rgb(reference.pixels, reference.channels)


def test_denoised_samples_are_closer_to_the_converged_frame(volume_renders):
    _, plain, denoised, reference = volume_renders
    assert denoised.backend == "grid"
    assert np.array_equal(denoised.mask, plain.mask)
    m = denoised.mask
    rgb = lambda render: solvers.combined_rgb(render.pixels, render.channels)[m]  # noqa: E731
    before = solvers.display_psnr(reference[m], rgb(plain))
    after = solvers.display_psnr(reference[m], rgb(denoised))
    print(f"lattice samples at 2 spp: {before:.2f} dB display as rendered, {after:.2f} dB denoised")
    assert after > before + 1.5  # measured +3.0 against a 256-spp reference
    recovered = solvers.recover_channels(denoised.pixels, denoised.channels, denoised.mask, "ss")
    plain_recovered = solvers.recover_channels(plain.pixels, plain.channels, plain.mask, "ss")
    recovered, plain_recovered = (solvers.display_psnr(reference, solvers.combined_rgb(out, denoised.channels))
                                  for out in (recovered, plain_recovered))
    print(f"recovered: {recovered:.2f} dB display from denoised samples, {plain_recovered:.2f} dB from plain ones")
    # measured +0.8 dB: the noise-aware spline (the default) smooths the plain samples' noise itself
    assert recovered > plain_recovered + 0.5


def test_the_samples_as_rendered_are_kept_and_the_added_passes_are_not(volume_renders):
    _, plain, denoised, _ = volume_renders
    assert denoised.channels == plain.channels  # no Noisy Image, no Denoising guides among the user's passes
    assert [c.rpartition(".")[0] for c in denoised.undenoised_channels] == ["ViewLayer.Noisy Image"] * 4
    combined = solvers.combined_channels(plain.channels)
    # the same samples: Cycles' undenoised Combined is the plain render's
    assert np.abs(denoised.undenoised - plain.pixels[..., combined]).max() < 1e-4


def test_the_sparse_file_keeps_the_undenoised_samples_apart(volume_renders, tmp_path):
    scene, _, denoised, _ = volume_renders
    settings = operators.sparse_settings(scene, denoised, method="ss", method_options={}, distribution="grid",
                                         denoise=True)
    read = read_sparse(operators.save_sparse(tmp_path / "f.sparse.exr", denoised, settings))
    assert read.channels == denoised.channels
    assert read.settings["denoise"] is True
    assert np.array_equal(read.pixels, denoised.pixels)
    assert np.array_equal(read.mask, denoised.mask)
    assert read.undenoised_channels == denoised.undenoised_channels
    assert np.array_equal(read.undenoised, denoised.undenoised)


def test_a_union_of_shifted_lattices_is_denoised_lattice_by_lattice(volume_renders):
    scene, _, _, reference = volume_renders
    plain = operators.render_sparse(scene, 0.5, distribution="grid")
    denoised = operators.render_sparse(scene, 0.5, distribution="grid", denoise=True)
    assert denoised.backend == "grid"
    assert np.array_equal(denoised.mask, solvers.make_mask(plain.shape, 0.5, "grid"))
    m = denoised.mask
    rgb = lambda render: solvers.combined_rgb(render.pixels, render.channels)[m]  # noqa: E731
    before = solvers.display_psnr(reference[m], rgb(plain))
    after = solvers.display_psnr(reference[m], rgb(denoised))
    print(f"two shifted lattices at 2 spp: {before:.2f} dB display as rendered, {after:.2f} dB denoised")
    assert after > before + 1.5
    combined = solvers.combined_channels(plain.channels)
    assert np.abs(denoised.undenoised - plain.pixels[..., combined]).max() < 1e-4  # the same samples


def test_each_shifted_lattice_has_its_own_noise():
    scene = demo_scene.build_demo_scene(width=192, height=108, samples=2)
    renders = []
    for seed in (0, 7):
        scene.cycles.seed = seed
        render = operators.render_sparse(scene, 0.5, distribution="grid")
        renders.append(solvers.combined_rgb(render.pixels, render.channels))
    noise = renders[0] - renders[1]  # the two renders' noise, per pixel
    first, second = noise[0::2, 0::2].ravel(), noise[1::2, 1::2].ravel()  # the quincunx's two lattices
    correlation = np.corrcoef(first, second)[0, 1]
    print(f"noise correlation between the two lattices: {correlation:.3f}")
    # measured 0.01 on the 960x540 volume; 0.93 (and 1.7 dB lost) when both took the scene's seed
    assert abs(correlation) < 0.3


def test_a_layer_storing_its_denoising_passes_keeps_them():
    scene = demo_scene.build_demo_scene(width=32, height=18, samples=2)
    scene.view_layers[0].cycles.denoising_store_passes = True
    render = operators.render_sparse(scene, 0.25, distribution="grid", denoise=True)
    names = {c.rpartition(".")[0] for c in render.channels}
    assert {"ViewLayer.Noisy Image", "ViewLayer.Denoising Albedo", "ViewLayer.Denoising Normal"} <= names
    assert render.undenoised_channels == []


def test_denoising_needs_a_lattice_and_the_grid_back_end():
    scene = demo_scene.build_demo_scene(width=32, height=18, samples=2)
    with pytest.raises(operators.SparseRenderError, match="lattice"):
        operators.render_sparse(scene, 0.25, distribution="lps", denoise=True)
    with pytest.raises(operators.SparseRenderError, match="grid back-end"):
        operators.render_sparse(scene, 0.25, distribution="grid", backend="camera", denoise=True)


def test_auto_denoises_volumes_and_says_why_not_elsewhere():
    scene = demo_scene.build_demo_scene(width=32, height=18, samples=2)
    assert advice.is_volume_scene(scene)
    assert advice.choose_denoise(scene, "auto", fraction=0.25) == (True, advice.ON_VOLUMES)
    assert advice.choose_denoise(scene, "auto", fraction=0.5) == (True, advice.ON_VOLUMES)  # two lattices
    assert advice.choose_denoise(scene, "auto", fraction=0.25, samples=256) == (True, advice.ON_VOLUMES)
    more = advice.choose_denoise(scene, "auto", fraction=0.5, samples=advice.UNION_DENOISE_SAMPLES + 1)
    assert more[0] is False
    assert "2 shifted lattices at 33 samples" in more[1]
    scene.cycles.samples = 64
    assert advice.choose_denoise(scene, "auto", fraction=0.75)[0] is False  # the scene's samples count
    assert advice.choose_denoise(scene, "on", fraction=0.75) == (True, "asked for")
    scene.cycles.samples = 2
    assert advice.choose_denoise(scene, "off", fraction=0.25) == (False, "off")
    assert advice.choose_denoise(scene, "auto", fraction=0.3)[1].startswith("0.3 of the pixels is no union of lattices")
    assert "random distribution was asked" in advice.choose_denoise(scene, "auto", fraction=0.25,
                                                                     distribution="random")[1]
    assert advice.choose_denoise(scene, "auto", fraction=0.25, backend="camera")[0] is False
    scene.render.resolution_y = 27
    assert "does not divide" in advice.choose_denoise(scene, "auto", fraction=0.25)[1]
    scene.render.resolution_y = 18
    scene.render.engine = eevee_engine()
    assert "not Cycles" in advice.choose_denoise(scene, "auto", fraction=0.25)[1]

    surfaces = emission_plane_scene(width=32, height=18)
    assert not advice.is_volume_scene(surfaces)
    on, why = advice.choose_denoise(surfaces, "auto", fraction=0.25)
    assert on is True
    assert why == advice.on_surfaces()
    assert "compare a full render with a quarter of the samples and Cycles' denoiser" in why
    with pytest.raises(ValueError, match="unknown denoise mode"):
        advice.choose_denoise(surfaces, "maybe", fraction=0.25)


def test_the_surface_reason_gives_the_margins_the_advice_benchmark_measured(tmp_path, monkeypatch):
    measured = json.loads(advice.MEASURED.read_text())
    low, high = measured[advice.LATTICE_LEAD]
    assert low > 0  # the denoised lattice is ahead of the samples as rendered on every surface scene of the set
    assert f"({low:.1f}-{high:.1f} dB better than the samples as rendered" in advice.on_surfaces()
    for span, words in (([1.2, 5.9], "which was 1.2-5.9 dB better there"),
                        ([-4.6, 5.9], "which was from 4.6 dB worse to 5.9 dB better there"),
                        ([-3.0, -1.0], "which was 1.0-3.0 dB worse there")):
        fake = tmp_path / "measured.json"
        fake.write_text(json.dumps({**measured, advice.FULL_RENDER_LEAD: span}))
        monkeypatch.setattr(advice, "MEASURED", fake)
        assert words in advice.on_surfaces()
    monkeypatch.setattr(advice, "MEASURED", tmp_path / "missing.json")
    assert "dB" not in advice.on_surfaces()  # without the measurements the reason stands without figures


def test_temporal_auto_on_surfaces_points_to_the_steady_step_with_the_lead_the_animation_benchmark_measured(
        tmp_path, monkeypatch):
    from cvr.operators.temporal import choose_temporal

    scene = glossy_balls_scene(32, 18, 1)
    measured = json.loads(advice.MEASURED.read_text())
    low, high = measured[advice.STEADY_LEAD]
    assert low > -0.5  # steadying a full render did not cost a surface scene of the set its quality
    radius, why = choose_temporal("auto", range(1, 9), scene)
    assert radius == 0 and why.startswith("surfaces: ")
    assert "cvr recover --temporal 2 (the panel: Steady Rendered Animation)" in why
    flicker = measured[advice.STEADY_FLICKER]
    assert f"{advice.lead_in_words([low, high])} than the full render there at {flicker[0]:.2f}-{flicker[1]:.2f}" in why
    fake = tmp_path / "measured.json"
    fake.write_text(json.dumps({advice.LATTICE_LEAD: [1.0, 2.0]}))
    monkeypatch.setattr(advice, "MEASURED", fake)
    assert "dB" not in choose_temporal("auto", range(1, 9), scene)[1]  # no figures without the measurements
    advice.record({advice.STEADY_LEAD: [0.3, 1.5], advice.STEADY_FLICKER: [0.5, 0.75]})
    stored = json.loads(fake.read_text())
    assert stored[advice.LATTICE_LEAD] == [1.0, 2.0], "one benchmark's figures must not drop the other's"
    assert "0.3-1.5 dB better than the full render there at 0.50-0.75 of its flicker" in \
        choose_temporal("auto", range(1, 9), scene)[1]


def test_auto_takes_the_better_compressive_route_on_a_surface_scene():
    """Glossy balls under an area lamp (no texture, no guide): the denoised lattice that --denoise auto picks
    against the samples as rendered, the same pixel count and samples, recovered by auto. (At 96x54 the half
    resolution loses more than the denoiser gains; from 160x90 on the lattice is ahead.)"""
    scene = glossy_balls_scene(width=160, height=90, samples=16)
    full = operators.render_sparse(scene, 1.0, backend="mask", samples=256)
    reference = solvers.combined_rgb(full.pixels, full.channels)
    denoise, _ = advice.choose_denoise(scene, "auto", fraction=0.25)
    scores = {}
    for route in (True, False):
        frame = operators.render_compressive(scene, fraction=0.25, distribution="grid" if route else "lps",
                                             denoise=route)
        scores[route] = solvers.display_psnr(reference, solvers.combined_rgb(frame.recovered, frame.channels))
    print(f"glossy balls 160x90, 25% at 16 spp: denoised lattice {scores[True]:.2f} dB, "
          f"as rendered {scores[False]:.2f} dB")
    assert denoise is True
    assert scores[denoise] > scores[not denoise]
