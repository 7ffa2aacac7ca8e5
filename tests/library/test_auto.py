"""The default method, auto: SS, triharmonic, hybrid or TV, chosen by held-out samples; its properties."""
import numpy as np
import pytest

from cvr import solvers
from cvr.solvers.methods import auto
from cvr.solvers import masks, noise, perceptual, synthetic


def choice(values, mask, **options):
    seen = []
    out = solvers.recover(values, mask, "auto", report=lambda method, errors: seen.append((method, errors)),
                          **options)
    (method, errors), = seen
    return out, method, errors


def piecewise_constant(shape=(96, 128)):
    image = np.full(shape + (3,), 0.15, np.float32)
    image[20:70, 30:90] = (0.8, 0.6, 0.3)
    image[60:, :40] = (0.3, 0.5, 0.9)
    return image


def test_auto_is_the_default():
    assert solvers.method_options("auto")["lam"] == "auto"
    volume = synthetic.volume_image((64, 80), seed=2)
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    sparse = np.where(mask[..., None], volume, 0)
    np.testing.assert_array_equal(solvers.recover(sparse, mask), solvers.recover(sparse, mask, "auto"))


def test_smooth_noise_free_volume_gets_the_triharmonic_and_never_pays_for_tv():
    volume = synthetic.volume_image((160, 160), seed=1)
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    sparse = np.where(mask[..., None], volume, 0)
    out, method, errors = choice(sparse, mask)
    assert method == "triharmonic"
    assert "tv" not in errors
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask, "triharmonic"))
    assert solvers.display_psnr(volume, out) > solvers.display_psnr(volume, solvers.recover(sparse, mask, "ss")) + 1


def test_noisy_samples_keep_the_smoothing_spline():
    """An exact interpolator keeps the noise of every sample: it is not scored where SS smooths."""
    volume = synthetic.volume_image((160, 160), seed=1)
    noisy = volume * (1 + 0.2 * np.random.default_rng(3).standard_normal(volume.shape)).astype(np.float32)
    mask = masks.lps_mask(volume.shape[:2], 0.25)
    sparse = np.where(mask[..., None], noisy, 0)
    assert noise.gcv_lambda(perceptual.encode(np.moveaxis(sparse, -1, 0)), mask) > auto.EXACT_UP_TO
    out, method, errors = choice(sparse, mask)
    assert method == "ss"
    assert "triharmonic" not in errors
    assert solvers.display_psnr(volume, out) > solvers.display_psnr(
        volume, solvers.recover(sparse, mask, "triharmonic")) + 1


def test_noise_free_samples_keep_their_values_and_noisy_ones_are_smoothed():
    """Where GCV's weight counts the samples noise-free, the result keeps them, SS's spline included."""
    volume = synthetic.volume_image((120, 140), seed=4)
    mask = masks.lps_mask(volume.shape[:2], 0.5)
    sparse = np.where(mask[..., None], volume, 0)
    out, method, _ = choice(sparse, mask, candidates=("ss",), perceptual=False)
    spline = solvers.recover(sparse, mask, "ss", perceptual=False)
    assert method == "ss"
    assert np.abs(spline[mask] - volume[mask]).max() > 1e-4  # the spline itself is off them
    np.testing.assert_array_equal(out[mask], sparse[mask])
    np.testing.assert_array_equal(out[~mask], spline[~mask])
    assert solvers.psnr(volume, out) > solvers.psnr(volume, spline)

    noisy = volume * (1 + 0.2 * np.random.default_rng(3).standard_normal(volume.shape)).astype(np.float32)
    sparse = np.where(mask[..., None], noisy, 0)
    out, _, _ = choice(sparse, mask, candidates=("ss",), perceptual=False)
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask, "ss", perceptual=False))
    assert np.abs(out[mask] - noisy[mask]).max() > 1e-2  # smoothed, noise and all


def test_hard_edges_get_tv_and_its_result():
    image = piecewise_constant()
    mask = masks.lps_mask(image.shape[:2], 0.25)
    sparse = np.where(mask[..., None], image, 0)
    out, method, errors = choice(sparse, mask)
    assert method == "tv"
    assert errors["tv"] < 0.95 * min(errors["ss"], errors["hybrid"])
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask, "tv"))
    assert solvers.psnr(image, out) > solvers.psnr(image, solvers.recover(sparse, mask, "ss")) + 3


def test_choice_loses_little_against_the_best_candidate_on_average():
    """Held-out samples are few on small frames: a wrong choice happens, but costs little on average.

    The triharmonic is 1-6 dB ahead of the others on these noise-free volumes; where GCV (2304 samples) takes
    two of them for noisy, it is not scored, and those two cost 1.8 and 5.7 dB of the mean loss.
    """
    losses, gains = [], []
    for seed in (1, 2, 3, 4, 5, 7):
        for fraction in (0.2, 0.3, 0.5):
            image = synthetic.volume_image((80, 96), seed=seed)
            mask = masks.lps_mask(image.shape[:2], fraction)
            sparse = np.where(mask[..., None], image, 0)
            best = max(solvers.display_psnr(image, solvers.recover(sparse, mask, m))
                       for m in auto.candidate_names())
            chosen = solvers.display_psnr(image, solvers.recover(sparse, mask))
            losses.append(best - chosen)
            gains.append(chosen - solvers.display_psnr(image, solvers.recover(sparse, mask, "ss")))
    # below 0 by a little where SS is chosen on samples that count as noise-free: it keeps them exactly
    assert min(losses) > -0.05
    assert np.mean(losses) < 0.5
    assert np.median(losses) == 0
    assert np.mean(gains) > 2
    assert min(gains) > -0.5


def test_ramp_exact_constants_kept_rendered_pixels_honoured():
    i, j = np.mgrid[0:50, 0:70]
    ramp = np.stack([0.2 + 0.004 * i + 0.002 * j, 0.5 - 0.003 * j, 0.1 + 0.001 * (i + j)], axis=-1)
    mask = masks.lps_mask(ramp.shape[:2], 0.25)
    sparse = np.where(mask[..., None], ramp, 0)
    out, method, _ = choice(sparse, mask, perceptual=False)
    # neither spline has energy on a ramp (test_recover: exact at a tight tolerance): auto keeps one of them
    assert method in ("ss", "triharmonic")
    assert np.abs(out - ramp).max() < 2e-3
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask, method, perceptual=False))
    flat = np.full((40, 50, 3), 0.37, np.float32)
    flat[..., 2] = 0.9  # channels differ, so the frame is solved, not filled as a constant
    flat_mask = masks.lps_mask(flat.shape[:2], 0.2)
    np.testing.assert_allclose(solvers.recover(np.where(flat_mask[..., None], flat, 0), flat_mask), flat, atol=1e-4)
    image = piecewise_constant()
    mask = masks.lps_mask(image.shape[:2], 0.4)
    out = solvers.recover(np.where(mask[..., None], image, 0), mask)
    assert np.abs(out[mask] - image[mask]).max() < 1e-5  # TV, the choice here, keeps them exactly


def test_large_frames_are_scored_on_windows_inside_the_frame():
    assert auto.windows((300, 400), 192, 4) == [(slice(0, 300), slice(0, 400))]
    boxes = auto.windows((1080, 1920), 192, 4)
    assert len(boxes) == 4
    for rows, columns in boxes:
        assert rows.stop - rows.start == 192
        assert columns.stop - columns.start == 192
        assert 0 < rows.start
        assert rows.stop < 1080
        assert 0 < columns.start
        assert columns.stop < 1920  # no corner
    assert len({(r.start, c.start) for r, c in boxes}) == 4
    narrow = auto.windows((100, 3000), 192, 4)
    assert [rows for rows, _ in narrow] == [slice(0, 100)] * 4


def test_walk_stops_at_the_first_candidate_that_does_not_pay():
    scored = []

    def score(name):
        scored.append(name)
        return {"ss": 1.0, "hybrid": 0.97, "tv": 0.1}[name]

    walk = ("ss", "hybrid", "tv")
    assert auto.choose_method(score, walk) == ("ss", {"ss": 1.0, "hybrid": 0.97})  # 3% is within the 5% margin
    assert scored == ["ss", "hybrid"]
    assert auto.choose_method(lambda n: {"ss": 1.0, "hybrid": 0.5, "tv": 0.49}[n], walk)[0] == "hybrid"
    assert auto.choose_method(lambda n: {"ss": 1.0, "hybrid": 0.5, "tv": 0.2}[n], walk)[0] == "tv"
    assert auto.choose_method(lambda n: None) == ("ss", {})


def test_alternatives_of_a_level_are_all_scored_and_do_not_end_the_walk():
    errors = {"ss": 1.0, "triharmonic": 0.99, "hybrid": 0.5, "tv": 0.6}
    scored = []
    assert auto.choose_method(lambda n: scored.append(n) or errors[n]) == ("hybrid", errors)
    assert scored == ["ss", "triharmonic", "hybrid", "tv"]  # 1% better than SS is no reason to stop
    errors.update(triharmonic=0.5, hybrid=0.49)
    assert auto.choose_method(lambda n: errors[n])[0] == "triharmonic"  # the hybrid must beat it by 5%
    errors.update(triharmonic=0.99, hybrid=0.97)
    assert auto.choose_method(lambda n: errors[n]) == ("triharmonic", {"ss": 1.0, "triharmonic": 0.99,
                                                                       "hybrid": 0.97})  # no margin within a level
    assert auto.candidate_names() == ["ss", "triharmonic", "hybrid", "tv"]


def test_stop_while_scoring_recovers_with_the_cheapest_candidate():
    image = piecewise_constant()
    mask = masks.lps_mask(image.shape[:2], 0.25)
    sparse = np.where(mask[..., None], image, 0)
    stop = lambda *args: True  # noqa: E731  (a cancel: the frame would get TV otherwise)
    out = solvers.recover(sparse, mask, "auto", callback=stop)
    np.testing.assert_array_equal(out, solvers.recover(sparse, mask, "ss", callback=stop))


def test_bad_options_are_refused():
    image = piecewise_constant((30, 40))
    mask = masks.lps_mask(image.shape[:2], 0.3)
    with pytest.raises(ValueError, match="candidates"):
        solvers.recover(image, mask, "auto", candidates=("ss", "nope"))
    with pytest.raises(ValueError, match="candidates"):
        solvers.recover(image, mask, "auto", candidates=("auto",))
    with pytest.raises(ValueError, match="held_fraction"):
        solvers.recover(image, mask, "auto", held_fraction=1.5)


def test_the_few_largest_held_out_errors_are_trimmed():
    """On the path-traced room the ten largest of 2400 held-out errors were 76-96% of each score."""
    i, j = np.mgrid[0:120, 160:280]
    values = np.stack([0.2 + 0.002 * i + 0.001 * j] * 3).astype(np.float32)
    mask = masks.lps_mask(values.shape[1:], 0.3)
    held = mask & (np.random.default_rng(0).random(mask.shape) < 0.1)
    spike = tuple(np.argwhere(held)[len(np.argwhere(held)) // 2])
    values[:, spike[0], spike[1]] = 50.0  # one held-out sample no neighbour predicts
    boxes = auto.windows(mask.shape, 192, 4)
    whole = auto.held_out_error("ss", values, mask, held, boxes, options={"lam": 1e-2})
    trimmed = auto.held_out_error("ss", values, mask, held, boxes, options={"lam": 1e-2}, trim=0.005)
    assert held.sum() > 200
    assert whole > 1.0
    assert trimmed < 1e-3


def _on_lattice(image, factor=2):
    mask = masks.grid_mask(image.shape[:2], factor)
    return np.where(mask[..., None], image, 0).astype(np.float32), mask


def test_on_a_lattice_the_candidates_are_scored_on_upsampling_a_lattice_of_it():
    """Denoised samples on a lattice: held out is all but every other pixel of the lattice itself, so each
    candidate answers the upsampling by two it is asked for; hard edges get TV there, a smooth volume the spline
    or the triharmonic."""
    hard, mask = _on_lattice(piecewise_constant((96, 128)))
    out, method, errors = choice(hard, mask, hold_out="lattice", lam=noise.LAMBDA_CANDIDATES[0])
    assert method == "tv"
    np.testing.assert_array_equal(out, solvers.recover(hard, mask, "tv"))
    smooth, mask = _on_lattice(synthetic.volume_image((96, 128)))
    _, method, _ = choice(smooth, mask, hold_out="lattice", lam=noise.LAMBDA_CANDIDATES[0])
    assert method in ("ss", "triharmonic")


def test_the_lattice_hold_out_falls_back_to_random_where_the_mask_holds_no_lattice():
    image = piecewise_constant((60, 80))
    mask = masks.lps_mask(image.shape[:2], 0.25)
    sparse = np.where(mask[..., None], image, 0)
    assert masks.lattice_in(mask) is None
    _, method, errors = choice(sparse, mask, hold_out="lattice")
    _, same, same_errors = choice(sparse, mask)
    assert (method, errors) == (same, same_errors)
    with pytest.raises(ValueError, match="hold_out"):
        solvers.recover(sparse, mask, "auto", hold_out="corners")
