"""OpenImageDenoise through Blender's compositor, on each Blender's compositor API."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from cvr.operators.denoise import denoise  # noqa: E402


def test_denoise_removes_noise_and_leaves_nothing_behind():
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:48, 0:64] / 64.0
    clean = np.stack([0.2 + 0.5 * x, 0.3 + 0.4 * y, np.full_like(x, 0.5)], axis=-1).astype(np.float32)
    noisy = (clean + rng.normal(0.0, 0.05, clean.shape)).astype(np.float32)
    counts = {kind: len(getattr(bpy.data, kind)) for kind in ("scenes", "images", "node_groups")}
    result = denoise(noisy)
    assert result.shape == clean.shape
    assert np.abs(result - clean).mean() < 0.5 * np.abs(noisy - clean).mean()
    assert counts == {kind: len(getattr(bpy.data, kind)) for kind in ("scenes", "images", "node_groups")}
