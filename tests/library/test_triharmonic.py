"""Triharmonic interpolation: the third-order model's properties, and where it beats the spline."""
import numpy as np

from cvr import solvers
from cvr.solvers import masks, synthetic
from cvr.solvers.methods import triharmonic


def test_energy_operator_is_symmetric_and_has_no_energy_on_ramps():
    rng = np.random.default_rng(0)
    u, v = rng.standard_normal((2, 2, 40, 50)).astype(np.float32)
    # dots in float64: a float32 sum's rounding depends on the CPU's vector width (failed on an AMD EPYC)
    forward = np.vdot(triharmonic.energy_operator(u).astype(np.float64), v.astype(np.float64))
    backward = np.vdot(u.astype(np.float64), triharmonic.energy_operator(v).astype(np.float64))
    assert abs(forward - backward) <= 1e-6 * abs(forward)  # the float32 operator's rounding: 8e-8
    assert np.vdot(u, triharmonic.energy_operator(u)) > 0
    i, j = np.mgrid[0:40, 0:50].astype(np.float32)
    ramp = np.stack([0.3 + 0.01 * i - 0.02 * j, np.full_like(i, 0.7)])
    assert np.abs(triharmonic.energy_operator(ramp)).max() < 1e-4  # none at the border either


def test_adjoint_of_the_second_differences():
    rng = np.random.default_rng(1)
    x, z = rng.standard_normal((2, 3, 20, 30))
    assert np.isclose(np.vdot(triharmonic.second_differences(x), z),
                      np.vdot(x, triharmonic.second_differences_adjoint(z)))


def test_threads_do_not_change_the_operator():
    x = np.random.default_rng(2).standard_normal((3, 300, 200)).astype(np.float32)
    np.testing.assert_array_equal(triharmonic.energy_operator(x, workers=1), triharmonic.energy_operator(x, workers=3))


def test_ramp_reproduced_up_to_the_border_and_rendered_pixels_kept():
    i, j = np.mgrid[0:90, 0:120].astype(np.float32)
    ramp = np.stack([0.01 * i + 0.002 * j, 0.5 - 0.004 * j, 0.003 * i + 0.1])
    mask = masks.lps_mask(ramp.shape[1:], 0.25)
    out = triharmonic.triharmonic_recover(np.where(mask, ramp, 0), mask, tol=1e-7, maxiter=500)
    assert np.abs(out - ramp).max() < 1e-4
    assert np.array_equal(out[:, mask], ramp[:, mask].astype(np.float32))


def test_beats_the_spline_on_a_smooth_noise_free_volume():
    volume = synthetic.volume_image((120, 140), seed=1)
    mask = masks.lps_mask(volume.shape[:2], 0.2)
    sparse = np.where(mask[..., None], volume, 0)
    ss = solvers.display_psnr(volume, solvers.recover(sparse, mask, "ss", lam=1e-2))
    assert solvers.display_psnr(volume, solvers.recover(sparse, mask, "triharmonic")) > ss + 1


def test_stops_at_its_tolerance_and_reports_steps():
    volume = synthetic.volume_image((64, 80), seed=3)
    mask = masks.lps_mask(volume.shape[:2], 0.3)
    steps = []
    solvers.recover(np.where(mask[..., None], volume, 0), mask, "triharmonic", tol=1e-3, maxiter=500,
                    callback=lambda k, relative: steps.append((k, relative)) and False)
    assert steps
    assert steps[-1][1] <= 1e-3
    assert [(k, r) for k, r in steps[:-1] if r <= 1e-3] == []  # none settled before the last
    assert [k for k, _ in steps] == list(range(1, len(steps) + 1))
