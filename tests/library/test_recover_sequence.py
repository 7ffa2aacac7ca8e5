"""`cvr recover` over a sequence when the disk it writes to fills up (cvr_addon/recover_sequence.py).

The disk is a small tmpfs mounted in a private user and mount namespace (tests/helpers/full_disk.py):
writes beyond its size fail with ENOSPC, as on a full shared volume.
"""

import math

import numpy as np
import pytest

import full_disk
from commands import CVR, cvr
from cvr.solvers import masks, synthetic
from cvr.solvers.io import image_io
from cvr.solvers.io.sparse_file import write_sparse

SHAPE = (120, 160)


@pytest.fixture
def sequence(tmp_path):
    folder = tmp_path / "sparse"
    folder.mkdir()
    mask = masks.lps_mask(SHAPE, 0.3)
    for frame in (1, 2, 3):
        pixels = np.where(mask[..., None], synthetic.volume_image(SHAPE, seed=frame), 0).astype(np.float32)
        write_sparse(folder / f"s_{frame:04d}.sparse.exr", pixels, ["L.Combined.R", "L.Combined.G", "L.Combined.B"],
                     mask, {"frame": frame, "method": "ss"})
    clean = tmp_path / "clean"
    clean.mkdir()
    result = cvr("recover", folder / "s_####.sparse.exr", "-o", clean / "s_####.exr", "--jobs", 1)
    assert result.returncode == 0, result.stderr
    return folder, clean


def test_a_full_disk_names_itself_keeps_written_frames_and_a_rerun_finishes(tmp_path, sequence):
    reason = full_disk.available()
    if reason:
        pytest.skip(f"no private filesystem to fill: {reason}")
    folder, clean = sequence
    frame_bytes = max(p.stat().st_size for p in clean.glob("s_*.exr"))
    pages = math.ceil(frame_bytes / 4096)  # tmpfs counts whole pages
    disk, out = tmp_path / "disk", tmp_path / "out"
    disk.mkdir()
    out.mkdir()
    # room for 3.5 frames, 2 of them taken by another file: frame 1 fits, 2 and 3 do not; freeing the file
    # leaves room for both
    script = " ; ".join([
        f"head -c {2 * pages * 4096} /dev/zero > '{disk}/other_job.bin'",
        f"'{CVR}' recover '{folder}/s_####.sparse.exr' -o '{disk}/s_####.exr' --jobs 1 > '{out}/1.out' "
        f"2> '{out}/1.err'; echo $? > '{out}/1.rc'",
        f"ls -a '{disk}' > '{out}/1.ls'",
        f"rm '{disk}/other_job.bin'",
        f"'{CVR}' recover '{folder}/s_####.sparse.exr' -o '{disk}/s_####.exr' --jobs 1 > '{out}/2.out' "
        f"2> '{out}/2.err'; echo $? > '{out}/2.rc'",
        f"ls -a '{disk}' > '{out}/2.ls'",
        f"cp '{disk}'/s_*.exr '{out}/'",
    ])
    ran = full_disk.run(math.ceil(3.5 * pages) * 4, disk, script)
    assert ran.returncode == 0, ran.stderr

    first_errors = [line for line in (out / "1.err").read_text().splitlines() if "error" in line]
    assert (out / "1.rc").read_text().strip() == "2"
    assert len(first_errors) == 2, first_errors
    for frame, line in zip((2, 3), sorted(first_errors)):
        assert f"s_{frame:04d}" in line
        assert f"the disk holding {disk} is full" in line
    listed = set((out / "1.ls").read_text().split())
    assert "s_0001.exr" in listed
    assert not listed & {"s_0002.exr", "s_0003.exr"}
    assert not [name for name in listed if "partial" in name]  # nothing half-written left behind

    assert (out / "2.rc").read_text().strip() == "0", (out / "2.err").read_text()
    assert "skipped" in (out / "2.err").read_text()  # frame 1 is not recovered again
    assert not [name for name in (out / "2.ls").read_text().split() if "partial" in name]
    for frame in (1, 2, 3):
        written, _, _ = image_io.read_image(out / f"s_{frame:04d}.exr")
        expected, _, _ = image_io.read_image(clean / f"s_{frame:04d}.exr")
        assert np.array_equal(written, expected), frame


def test_a_frame_on_disk_always_has_its_preview(sequence, tmp_path, monkeypatch):
    """The preview is written before the frame: a recovery killed between the two writes leaves no frame
    that a rerun would skip without its preview."""
    from cvr.cvr_addon import recover_sequence

    folder, _ = sequence
    written = []
    real_write = image_io.write_image

    def write_and_note(path, *args, **kwargs):
        written.append(path.suffix)
        return real_write(path, *args, **kwargs)

    monkeypatch.setattr(image_io, "write_image", write_and_note)
    target = tmp_path / "out" / "s_0001.exr"
    target.parent.mkdir()
    recover_sequence.recover_file(folder / "s_0001.sparse.exr", target, preview=True)
    assert written == [".png", ".exr"]
    assert recover_sequence.preview_path(target).is_file() and target.is_file()
