"""The windowed recovery across frames (solvers.temporal) and the lattices that move with the frame."""

import numpy as np
import pytest

from cvr import solvers
from cvr.solvers import masks
from cvr.solvers.temporal import (estimate_flow, temporal_frame, temporal_recover, temporal_stream,
                                  temporal_stream_passes, warp)
from cvr.solvers.temporal.motion import compose_flows, luminance, vector_flows


@pytest.mark.parametrize("factor, count", [(2, 1), (2, 2), (3, 1), (4, 1), (4, 2), (4, 4)])
def test_any_consecutive_frames_of_a_moving_lattice_render_every_pixel_once(factor, count):
    shape = (4 * factor, 5 * factor)
    window = factor * factor // count
    for first in range(7):
        seen = np.zeros(shape, dtype=int)
        for frame in range(first, first + window):
            seen += masks.lattice_mask(shape, factor, masks.moving_lattice(factor, count, frame))
        assert (seen == 1).all(), f"frames {first}..{first + window - 1} render some pixel {seen.max()} times"


def test_the_first_frame_of_a_moving_lattice_is_the_stills():
    for factor in (2, 3, 4):
        still = masks.grid_mask((4 * factor, 4 * factor), factor)
        assert np.array_equal(masks.lattice_mask(still.shape, factor, masks.moving_lattice(factor, 1, 0)), still)


def test_consecutive_phases_of_the_2x2_lattice_are_diagonal_opposites():
    # a checkerboard over two frames: frame t and t + 1 together are a quincunx, as even as two frames can be
    first, second = masks.moving_lattice(2, 1, 0)[0], masks.moving_lattice(2, 1, 1)[0]
    assert abs(first[0] - second[0]) == 1 and abs(first[1] - second[1]) == 1


def texture(shape, seed=0):
    """Per-pixel random colour: no interpolation can guess a missing pixel, only a sample can."""
    return np.random.default_rng(seed).uniform(0.05, 0.95, (*shape, 3)).astype(np.float32)


def moving_masks(shape, frames, factor=2):
    return [masks.lattice_mask(shape, factor, masks.moving_lattice(factor, 1, t)) for t in range(frames)]


def per_frame(frames, rendered):
    return [solvers.recover(f * m[..., None], m, "ss") for f, m in zip(frames, rendered)]


def still(shape):
    return lambda a, b: np.zeros((2, *shape), dtype=np.float32)


def test_a_still_shot_over_four_frames_recovers_every_pixel_from_a_rendered_sample():
    from scipy import ndimage

    shape = (32, 40)
    # detail at the pixel scale (band-limited, as a pixel filter leaves it): a 2x2 lattice cannot resolve it
    truth = ndimage.gaussian_filter(texture(shape), (1.0, 1.0, 0))
    truth = (0.05 + 0.9 * (truth - truth.min()) / (truth.max() - truth.min())).astype(np.float32)
    rendered = moving_masks(shape, 4)
    alone = per_frame([truth] * 4, rendered)
    result = temporal_recover(alone, rendered, radius=3, motion=still(shape))
    rendered_by = np.argmax(np.stack(rendered), axis=0)
    kept = np.take_along_axis(np.stack(alone), rendered_by[None, ..., None], axis=0)[0]
    for t in range(4):
        missing = ~rendered[t]
        assert np.abs(alone[t] - truth)[missing].mean() > 0.03, "the lattice alone must miss the detail"
        # each pixel comes from the frame of the window that rendered it, as that frame kept it; at the frame's
        # edge the clamp to the frame's own samples (fewer there) lets an interpolation in here and there
        error = np.abs(result[t].image - kept).max(axis=-1)
        assert np.quantile(error, 0.9) < 0.03 and np.quantile(error[2:-2, 2:-2], 0.99) < 0.04, \
            f"frame {t}: pixels the window rendered are off by {np.quantile(error, [0.9, 0.99])}"
        assert solvers.display_psnr(truth, result[t].image) > solvers.display_psnr(truth, alone[t]) + 6
        assert result[t].neighbours == tuple(o for o in range(-3, 4) if o and 0 <= t + o < 4)


def smooth_texture(shape, seed=3):
    from scipy import ndimage

    noise = np.random.default_rng(seed).uniform(0, 1, (*shape, 3))
    return ndimage.gaussian_filter(noise, (2.0, 2.0, 0)).astype(np.float32) * 3 - 0.9


def checker(shape, square=4):
    rows, cols = np.indices(shape)
    board = ((rows // square + cols // square) % 2).astype(np.float32)
    return np.dstack([0.1 + 0.8 * board, 0.5 + 0.3 * board, 0.9 - 0.7 * board]).astype(np.float32)


def uniform_flow(shape, rows, cols):
    return np.stack([np.full(shape, float(rows)), np.full(shape, float(cols))]).astype(np.float32)


def moving_checker(shape=(48, 64), step=(2, 2), frames=4):
    """Frames of a checker whose every pixel moves ``step`` (rows, columns) a frame: frame t's pixel p is at
    p - t step in frame 0 (an odd step could follow the lattice's phase and render the same pixels)."""
    big = checker((shape[0] + 20, shape[1] + 20))
    return [big[10 - step[0] * t: 10 - step[0] * t + shape[0], 10 - step[1] * t: 10 - step[1] * t + shape[1]]
            for t in range(frames)]


def test_a_moving_checker_with_known_motion_is_reprojected_exactly():
    shape, step = (48, 64), (2, 2)
    truth = moving_checker(shape, step)
    core = (slice(8, -8), slice(8, -8))
    assert np.abs(warp(truth[0], uniform_flow(shape, -step[0], -step[1])) - truth[1])[core].max() < 1e-6
    rendered = moving_masks(shape, 4)
    alone = per_frame(truth, rendered)

    def motion(a, b):
        return uniform_flow(shape, (b - a) * step[0], (b - a) * step[1])

    result = temporal_recover(alone, rendered, radius=3, motion=motion)
    for t in range(4):
        error = np.abs(result[t].image - truth[t])[core]
        alone_error = np.abs(alone[t] - truth[t])[core]
        assert alone_error.max() > 0.2, "alone the lattice cannot resolve 4-pixel squares"
        assert error.mean() < 0.3 * alone_error.mean() and error.max() < 0.1, \
            f"frame {t}: the window's samples of the moving checker land off by {error.mean()} (max {error.max()})"


def test_the_checker_moves_as_exactly_along_its_vector_pass_and_the_flow_is_estimated_where_it_has_none():
    shape, step = (48, 64), (2, 2)
    truth = moving_checker(shape, step)
    rendered = moving_masks(shape, 4)
    alone = per_frame(truth, rendered)
    # Cycles' Vector pass of each frame (a pixel was at (row - Y, col + X), will be at (row + W, col - Z)), only
    # at the rendered pixels, and its depth
    vector = np.zeros((*shape, 4), dtype=np.float32)
    vector[..., 0], vector[..., 1], vector[..., 2], vector[..., 3] = -step[1], step[0], -step[1], step[0]
    depth = np.full(shape, 3.0, dtype=np.float32)
    frames = [np.concatenate([a, np.where(m[..., None], vector, 0), (depth * m)[..., None]], axis=-1)
              for a, m in zip(alone, rendered)]
    previous, following = vector_flows(vector, rendered[0], depth)
    assert np.allclose(previous, uniform_flow(shape, -step[0], -step[1])) and \
        np.allclose(following, uniform_flow(shape, *step))
    result = temporal_recover(frames, rendered, radius=3, colour=[0, 1, 2], vectors=[3, 4, 5, 6], depth=7)
    core = (slice(8, -8), slice(8, -8))
    for t in range(4):
        error = np.abs(result[t].image[..., :3] - truth[t])[core]
        assert error.mean() < 0.3 * np.abs(alone[t] - truth[t])[core].mean() and error.max() < 0.1
        assert np.array_equal(result[t].image[..., 3:], frames[t][..., 3:]), "the passes stay the frame's own"
    # where no surface was met (depth 1e10) the Vector pass says nothing: those pixels' flow is estimated
    far = np.zeros(shape, dtype=bool)
    far[:, :20] = True
    previous, _ = vector_flows(vector, None, np.where(far, 1e10, 3.0))
    assert np.isnan(previous[:, far]).all() and not np.isnan(previous[:, ~far]).any()
    for frame in frames:
        frame[..., 7] = np.where(far, 1e10, 3.0)
    estimated = temporal_recover(frames, rendered, radius=1, colour=[0, 1, 2], vectors=[3, 4, 5, 6], depth=7)
    assert all(np.isfinite(r.image).all() for r in estimated)


def test_the_optical_flow_finds_a_smooth_shift():
    from scipy import ndimage

    shape = (64, 80)
    big = np.clip(ndimage.gaussian_filter(smooth_texture((84, 100), seed=7), (2, 2, 0)) * 2 - 0.3, 0.02, 1.0)
    frame0, frame1 = big[10:74, 10:90], big[8:72, 7:87]  # every pixel moves 2 down, 3 right
    flow = estimate_flow(luminance(frame1), luminance(frame0))  # frame 1's pixel p is at p - (2, 3) in frame 0
    core = (slice(8, -8), slice(8, -8))
    assert np.allclose(flow[0][core], -2, atol=0.4) and np.allclose(flow[1][core], -3, atol=0.4)
    assert abs(flow[0][core].mean() + 2) < 0.05 and abs(flow[1][core].mean() + 3) < 0.05
    assert np.abs(warp(frame0, flow) - frame1)[core].mean() < 0.01


def test_the_lucas_kanade_flow_is_scikit_images():
    from scipy import ndimage
    from skimage.registration import optical_flow_ilk

    from cvr.solvers.temporal import motion

    base = ndimage.gaussian_filter(np.random.default_rng(1).random((90, 130)).astype(np.float32), 2)
    a, b = base[5:85, 5:125], base[3:83, 6:126]
    ours, theirs = motion._lucas_kanade_pyramid(a, b, 5), optical_flow_ilk(a, b, radius=5)
    assert np.abs(theirs).max() > 1.0 and np.allclose(ours, theirs, atol=1e-3)


def test_flows_compose_along_a_chain():
    shape = (20, 30)
    one = np.stack([np.full(shape, 1.0), np.full(shape, -2.0)]).astype(np.float32)
    two = np.stack([np.full(shape, 0.5), np.full(shape, 1.0)]).astype(np.float32)
    both = compose_flows(one, two)
    assert np.allclose(both[0], 1.5) and np.allclose(both[1], -1.0)


def crossing(frames, shape, size=10, step=4):
    """A bright square moving right over a textured background: each frame uncovers a strip behind it."""
    background = np.clip(smooth_texture(shape, seed=5) * 0.4 + 0.2, 0.0, 1.0)
    out, covered = [], []
    for t in range(frames):
        image = background.copy()
        here = np.zeros(shape, dtype=bool)
        here[10:10 + size, 4 + step * t: 4 + step * t + size] = True
        image[here] = (1.0, 0.9, 0.1)
        out.append(image)
        covered.append(here)
    return out, covered, background


def test_a_disocclusion_is_rejected_no_stale_colour_on_the_uncovered_pixels():
    shape, step = (40, 64), 4
    truth, covered, background = crossing(5, shape, step=step)
    rendered = moving_masks(shape, 5)
    alone = per_frame(truth, rendered)

    def motion(a, b):  # motion vectors, as a renderer writes them: the square moves, the background holds still
        flow = np.zeros((2, *shape), dtype=np.float32)
        flow[1][covered[a]] = (b - a) * step
        return flow

    result = temporal_recover(alone, rendered, radius=2, motion=motion)
    for t in range(1, 5):
        uncovered = covered[t - 1] & ~covered[t]  # the square was here in the frame before
        assert uncovered.sum() > 20
        square_colour = np.array([1.0, 0.9, 0.1])
        stale = np.abs(result[t].image[uncovered] - square_colour).sum(axis=-1) < 0.3
        assert not stale.any(), f"frame {t}: {stale.sum()} uncovered pixels show the square's colour"
        own_error = np.abs(alone[t] - truth[t])[uncovered].mean()
        assert np.abs(result[t].image - truth[t])[uncovered].mean() <= own_error + 0.02


def test_a_shadow_moving_over_a_still_texture_leaves_no_trail_in_whole_frames(monkeypatch):
    # the floor holds still (no motion), its shading does not: on a fine checker the 5 x 5 range of the frame's
    # own values spans the shadow, so only the change of the local mean tells the shadow of a neighbour from noise
    from cvr.solvers.temporal import window

    shape, step = (40, 64), 3
    floor = np.clip(checker(shape, square=2) * 0.8 + 0.1, 0.0, 1.0)
    rows, cols = np.indices(shape)
    noise = np.random.default_rng(7)
    truth, shade = [], []
    for t in range(5):
        shadow = np.hypot(rows - 20, cols - (14 + step * t)) < 7
        truth.append(np.where(shadow[..., None], floor * 0.3, floor).astype(np.float32))
        shade.append(shadow)
    seen = [(x + noise.normal(0, 0.003, x.shape)).astype(np.float32) for x in truth]
    whole = [np.ones(shape, dtype=bool)] * 5

    def trail(result):
        worst = 0.0
        for t in range(1, 4):  # the pixels the shadow left or reaches in the next frame: lit in frame t
            lit = (shade[t - 1] | shade[t + 1]) & ~shade[t]
            worst = max(worst, float(np.abs(result[t].image - truth[t])[lit].mean()))
        return worst

    kept = trail(temporal_recover(seen, whole, radius=2, motion=still(shape)))
    assert kept < 0.01, f"the lit floor shows the shadow of the frames beside it: mean error {kept:.3f}"
    monkeypatch.setattr(window, "BETA", np.inf)
    assert trail(temporal_recover(seen, whole, radius=2, motion=still(shape))) > 3 * kept + 0.02, \
        "the neighbourhood range alone should have let the shadow through (the test shows nothing)"


def test_first_and_last_frames_are_whole_and_use_the_side_they_have():
    shape = (24, 32)
    truth = [np.clip(smooth_texture(shape), 0.0, 1.0)] * 5
    rendered = moving_masks(shape, 5)
    result = temporal_recover(per_frame(truth, rendered), rendered, radius=2)
    assert len(result) == 5
    assert result[0].neighbours == (1, 2) and result[-1].neighbours == (-2, -1)
    for frame in result:
        assert frame.image.shape == (*shape, 3) and np.isfinite(frame.image).all()


def test_a_cut_resets_the_window():
    shape = (24, 32)
    first, second = np.clip(smooth_texture(shape, 1), 0, 1), np.clip(smooth_texture(shape, 2), 0, 1)
    truth = [first] * 3 + [second] * 3
    rendered = moving_masks(shape, 6)
    alone = per_frame(truth, rendered)
    named = temporal_recover(alone, rendered, radius=2, cuts=[3])
    assert named[2].neighbours == (-2, -1) and named[3].neighbours == (1, 2)
    assert "cut" in named[3].note
    # unnamed, the other shot disagrees with the frame's own samples and ends the window all the same
    seen = temporal_recover(alone, rendered, radius=2)
    assert all(o < 0 for o in seen[2].neighbours) and all(o > 0 for o in seen[3].neighbours)
    assert "fast motion or a cut" in seen[3].note
    for t in range(6):
        assert solvers.display_psnr(truth[t], seen[t].image) >= solvers.display_psnr(truth[t], alone[t]) - 0.1


def test_the_stream_holds_a_window_and_a_gap_ends_it():
    shape = (16, 20)
    truth = np.clip(smooth_texture(shape), 0, 1)
    rendered = moving_masks(shape, 6)
    alone = per_frame([truth] * 6, rendered)
    items = [(10 + t, alone[t], rendered[t]) for t in range(6)]
    items.insert(3, (13, None, None))  # a gap between frames 12 and 13
    out = dict(temporal_stream(iter(items), radius=2))
    assert sorted(out) == [10, 11, 12, 13, 14, 15]
    assert out[12].neighbours == (-2, -1) and out[13].neighbours == (1, 2)
    whole = temporal_recover(alone, rendered, radius=2, cuts=[3])
    for t in range(6):
        assert np.allclose(out[10 + t].image, whole[t].image, atol=1e-6)


def test_radius_zero_and_bad_input():
    shape = (8, 8)
    frames, rendered = [np.ones((*shape, 3), np.float32)] * 2, moving_masks(shape, 2)
    assert temporal_frame(frames, rendered, 0, radius=0).neighbours == ()
    with pytest.raises(ValueError, match="one mask per frame"):
        temporal_frame(frames, rendered[:1], 0)
    with pytest.raises(ValueError, match="whole number"):
        temporal_frame(frames, rendered, 0, radius=-1)
    with pytest.raises(ValueError, match="not \\(H, W, C\\)"):
        temporal_frame([frames[0], np.ones((4, 4, 3))], rendered, 0)


def test_only_the_colour_channels_are_averaged():
    shape = (16, 16)
    frames = [np.dstack([np.full(shape, 0.2 + 0.1 * t)] * 3 + [np.full(shape, float(t))]).astype(np.float32)
              for t in range(3)]
    out = temporal_frame(frames, moving_masks(shape, 3), 1, colour=[0, 1, 2])
    assert np.allclose(out.image[..., 3], 1.0), "a data channel (an id, a depth) must stay the frame's own"


def test_a_stream_of_whole_frames_averages_their_colour_along_their_vector_pass_and_keeps_every_other_pass():
    shape, step = (48, 64), (2, 2)
    truth = moving_checker(shape, step)
    rendered = moving_masks(shape, 4)
    alone = per_frame(truth, rendered)
    names = ["V.Combined.R", "V.Combined.G", "V.Combined.B", "V.Combined.A", "V.IndexOB.X",
             "V.Vector.X", "V.Vector.Y", "V.Vector.Z", "V.Vector.W", "V.Depth.Z"]
    motion = np.broadcast_to(np.array([-step[1], step[0], -step[1], step[0], 3.0], np.float32), (*shape, 5))
    frames = [np.concatenate([a, np.ones((*shape, 1)), np.full((*shape, 1), 7.0 + t), motion], axis=-1)
              for t, a in enumerate(alone)]
    items = [(10 + t, f, names, m) for t, (f, m) in enumerate(zip(frames, rendered))]
    streamed = dict(temporal_stream_passes(iter(items[:2] + [(12, None, None, None)] + items[2:]), radius=3))
    assert sorted(streamed) == [10, 11, 12, 13]
    before_gap = temporal_recover([f[..., [0, 1, 2, 5, 6, 7, 8, 9]] for f in frames[:2]], rendered[:2], radius=3,
                                  colour=[0, 1, 2], vectors=[3, 4, 5, 6], depth=7)
    assert np.allclose(streamed[10].image[..., :3], before_gap[0].image[..., :3], atol=1e-6)
    assert not np.allclose(streamed[10].image[..., :3], frames[0][..., :3], atol=1e-3)
    for key, frame in zip((10, 11, 12, 13), frames):
        assert np.array_equal(streamed[key].image[..., 3:], frame[..., 3:]), "alpha, ids and motion stay as they were"
        assert "motion from the Vector pass" in streamed[key].note
    # every second frame of an animation: the Vector pass counts one frame, not the step between two given
    stepped = dict(temporal_stream_passes(iter(items), radius=1, step=2))
    notes = [result.note for result in stepped.values()]
    assert not any("Vector pass" in note for note in notes) and any("motion estimated" in note for note in notes)
