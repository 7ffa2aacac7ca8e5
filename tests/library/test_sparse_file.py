"""Sparse-render files (solvers/io/sparse_file.py): a damaged file never becomes a recovered frame."""

import numpy as np
import pytest

from commands import cvr
from cvr.solvers import masks, synthetic
from cvr.solvers.io import image_io
from cvr.solvers.io.sparse_file import DIGEST, SparseFileError, pixels_digest, read_sparse, write_sparse

CHANNELS = ["L.Combined.R", "L.Combined.G", "L.Combined.B"]


def write_frame(path, shape=(48, 64), seed=1):
    mask = masks.lps_mask(shape, 0.3)
    pixels = np.where(mask[..., None], synthetic.volume_image(shape, seed=seed), 0).astype(np.float32)
    return write_sparse(path, pixels, CHANNELS, mask, {"frame": 1, "method": "ss"}), pixels, mask


def test_the_digest_travels_in_the_header_and_is_checked_on_reading(tmp_path):
    path, pixels, mask = write_frame(tmp_path / "f.sparse.exr")
    _, names, attributes = image_io.read_image(path)
    assert attributes["cvr/" + DIGEST].startswith("blake2b-128:")
    sparse = read_sparse(path)
    assert np.array_equal(sparse.pixels, pixels)
    assert np.array_equal(sparse.mask, mask)
    assert DIGEST not in sparse.settings  # the file's own bookkeeping, not a recovery setting


def test_the_digest_does_not_depend_on_channel_order():
    rng = np.random.default_rng(0)
    pixels = rng.random((4, 5, 3)).astype(np.float32)
    assert pixels_digest(pixels, ["a", "b", "c"]) == pixels_digest(pixels[..., [2, 0, 1]], ["c", "a", "b"])
    assert pixels_digest(pixels, ["a", "b", "c"]) != pixels_digest(pixels, ["b", "a", "c"])


def test_changed_pixels_under_an_intact_header_are_refused(tmp_path):
    """What the EXR layer cannot see: the file is well formed, one value differs from what was rendered."""
    path, _, _ = write_frame(tmp_path / "f.sparse.exr")
    stored, names, attributes = image_io.read_image(path)
    stored[10, 20, 0] += 1e-3
    image_io.write_image(path, stored, names, attributes)
    with pytest.raises(SparseFileError, match=r"f\.sparse\.exr: damaged"):
        read_sparse(path)


@pytest.mark.parametrize("where", [0.3, 0.5, 0.7, 0.9])
def test_flipped_bytes_inside_the_file_are_never_read_as_a_frame(tmp_path, where):
    path, _, _ = write_frame(tmp_path / "f.sparse.exr")
    data = bytearray(path.read_bytes())
    at = int(where * len(data))
    for k in range(at, at + 8):
        data[k] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(image_io.ImageIOError) as refused:  # SparseFileError is one
        read_sparse(path)
    assert "f.sparse.exr" in str(refused.value)


def test_files_written_before_the_digest_are_still_read(tmp_path):
    path, pixels, _ = write_frame(tmp_path / "f.sparse.exr")
    stored, names, attributes = image_io.read_image(path)
    del attributes["cvr/" + DIGEST]
    image_io.write_image(path, stored, names, attributes)
    assert np.array_equal(read_sparse(path).pixels, pixels)


def test_cvr_recover_names_the_damaged_frame_and_recovers_the_others(tmp_path):
    for frame in (1, 2, 3):
        write_frame(tmp_path / f"s_{frame:04d}.sparse.exr", seed=frame)
    damaged = tmp_path / "s_0002.sparse.exr"
    stored, names, attributes = image_io.read_image(damaged)
    stored[5, 5, 1] = 0.5
    image_io.write_image(damaged, stored, names, attributes)
    result = cvr("recover", tmp_path / "s_####.sparse.exr", "--jobs", 1)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1, result.stderr
    assert "s_0002.sparse.exr" in errors[0]
    assert "damaged" in errors[0]
    assert (tmp_path / "s_0001.exr").is_file()
    assert (tmp_path / "s_0003.exr").is_file()
    assert not (tmp_path / "s_0002.exr").exists()
