"""Sizes that cannot fit are refused in one line, before anything is allocated (solvers/memory.py)."""

import tracemalloc

import numpy as np
import pytest

from commands import cvr
from cvr import solvers
from cvr.solvers import memory

SHAPE = (384, 512)


def peak_bytes(work) -> int:
    """The peak of numpy's and Python's allocations while ``work`` runs."""
    tracemalloc.start()
    try:
        work()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("distribution", solvers.DISTRIBUTIONS)
def test_mask_model_bounds_the_real_peak(distribution):
    peak = peak_bytes(lambda: solvers.make_mask(SHAPE, 0.25, distribution))
    model = memory.MASK_BYTES_PER_PIXEL[distribution] * SHAPE[0] * SHAPE[1]
    assert peak <= model, f"{distribution}: {peak / model:.2f} of the model"


@pytest.mark.parametrize("method", list(solvers.METHODS))
def test_recovery_model_bounds_the_real_peak(volume, method):
    image = solvers.synthetic.volume_image(SHAPE).astype(np.float32)
    mask = solvers.make_mask(SHAPE, 0.25)
    values = np.where(mask[..., None], image, np.nan).astype(np.float32)
    options = {"maxiter": 30} if method in ("tv", "cs-wavelet", "cs-gradient") else {}
    peak = peak_bytes(lambda: solvers.recover(values, mask, method, **options))
    model = memory.RECOVERY_BYTES_PER_VALUE[method] * values.size
    assert peak <= model, f"{method}: {peak / model:.2f} of the model"
    assert peak >= model / 4, f"{method}: the model is {model / peak:.1f} times the peak, too loose to be useful"


def test_check_fits_names_the_size_and_the_memory():
    with pytest.raises(memory.FrameTooLarge) as refused:
        memory.check_fits((1000, 2000), 100.0, "the test", available=10**8)
    message = str(refused.value)
    assert message.startswith("2000x1000 is too large for the test")
    assert "191 MiB of memory" in message  # 2e8 bytes
    assert "95 MiB available" in message
    memory.check_fits((1000, 2000), 100.0, "the test", available=2 * 10**8)  # exactly fits


def test_more_pixels_than_any_frame_are_refused_whatever_the_memory():
    with pytest.raises(memory.FrameTooLarge, match="65536x65536"):
        memory.check_fits((70000, 70000), 1.0, "the test", available=10**15)


def test_a_huge_upscale_is_refused_before_the_lattice_is_allocated():
    low = np.zeros((1000, 1000, 3), np.float32)
    errors = []

    def work():
        try:
            solvers.upscale(low, 60)
        except memory.FrameTooLarge as error:
            errors.append(str(error))

    assert peak_bytes(work) < 10**6
    assert len(errors) == 1
    assert errors[0].startswith("60000x60000 is too large for recovering 3 channels with auto")


def test_a_huge_recovery_is_refused_before_its_work_starts(monkeypatch):
    mask = solvers.make_mask((200, 300), 0.25)
    monkeypatch.setattr(memory, "available_bytes", lambda: 10**6)
    with pytest.raises(memory.FrameTooLarge, match=r"300x200 is too large for recovering 3 channels with ss"):
        solvers.recover(np.zeros((200, 300, 3), np.float32), mask, "ss")


@pytest.mark.parametrize("size", ["200000x200000", "60000x60000"])
def test_cvr_mask_refuses_a_size_in_one_line(tmp_path, size):
    result = cvr("mask", "--size", size, "--fraction", 0.25, "-o", tmp_path / "mask.png", timeout=60)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"cvr mask: error: {size} is too large for a mask (lps)")
    assert "65536x65536" in lines[0] or "GiB of memory" in lines[0]
    assert not (tmp_path / "mask.png").exists()
