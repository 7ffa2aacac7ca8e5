"""Image files (solvers.io.image_io): EXR, PNG and TIFF round trips, masks, and unreadable files."""
import numpy as np
import pytest

from cvr import solvers
from cvr.solvers.io import image_io


def test_exr_round_trip_keeps_values_and_channel_names(tmp_path, rng):
    pixels = rng.standard_normal((13, 17, 5)).astype(np.float32) * 10
    names = ["Combined.R", "Combined.G", "Combined.B", "Depth.Z", "AO.R"]
    path = image_io.write_image(tmp_path / "x.exr", pixels, names)
    back, back_names, _ = image_io.read_image(path)
    assert sorted(back_names) == sorted(names)  # EXR stores channels in its own order
    for k, name in enumerate(names):
        np.testing.assert_array_equal(back[..., back_names.index(name)], pixels[..., k])
    assert not list(tmp_path.glob(".*partial*"))


def test_a_write_removes_what_killed_writes_of_the_same_file_left(tmp_path, rng):
    """A writer killed between opening its temporary file and the rename leaves that file; the next
    write of the same target removes it, and leaves the temporary files of other targets alone."""
    pixels = rng.random((6, 7, 3)).astype(np.float32)
    left = [tmp_path / ".000003.partial-4242.exr", tmp_path / ".000003.partial-77.exr"]
    other = tmp_path / ".000004.partial-4242.exr"
    for path in (*left, other):
        path.write_bytes(b"half an EXR")
    image_io.write_image(tmp_path / "000003.exr", pixels)
    assert not any(path.exists() for path in left)
    assert other.exists()
    np.testing.assert_array_equal(image_io.read_image(tmp_path / "000003.exr")[0], pixels)


def test_png_round_trip_is_linear(tmp_path, volume):
    path = image_io.write_image(tmp_path / "x.png", volume)
    back, names, _ = image_io.read_image(path)
    assert names == ["R", "G", "B"]
    encoded = image_io.linear_to_srgb(volume)
    np.testing.assert_allclose(image_io.linear_to_srgb(back), encoded, atol=0.5 / 255 + 1e-6)
    # the file holds sRGB-encoded values, not linear ones
    assert np.abs(back - volume).max() < 0.01
    sixteen = image_io.write_image(tmp_path / "y.tif", volume, bit_depth=16)
    np.testing.assert_allclose(image_io.read_image(sixteen)[0], volume, atol=1e-4)


def test_mask_round_trip(tmp_path):
    mask = solvers.lps_mask((20, 30), 0.3)
    image_io.write_mask(tmp_path / "m.png", mask)
    np.testing.assert_array_equal(image_io.read_mask(tmp_path / "m.png"), mask)


def test_unreadable_files(tmp_path):
    with pytest.raises(image_io.ImageIOError, match="no such file"):
        image_io.read_image(tmp_path / "missing.exr")
    (tmp_path / "bad.exr").write_bytes(b"not an image")
    with pytest.raises(image_io.ImageIOError, match="cannot read"):
        image_io.read_image(tmp_path / "bad.exr")
