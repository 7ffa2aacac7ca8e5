import numpy as np
import pytest
from scipy.spatial import cKDTree

from cvr.solvers import masks


def block_count_spread(mask, block=8):
    h, w = mask.shape
    counts = mask[: h // block * block, : w // block * block].reshape(h // block, block, w // block, block)
    return counts.sum(axis=(1, 3)).std()


@pytest.mark.parametrize("shape", [(37, 53), (64, 64), (1, 17), (120, 31)])
@pytest.mark.parametrize("fraction", [0.01, 0.2, 0.5, 0.8, 1.0])
@pytest.mark.parametrize("distribution", ["lps", "random", "poisson"])
def test_exact_counts(shape, fraction, distribution):
    mask = masks.make_mask(shape, fraction, distribution, seed=3)
    assert mask.shape == shape
    assert mask.dtype == bool
    assert mask.sum() == max(1, round(fraction * shape[0] * shape[1]))


def test_lps_order_is_a_permutation_and_progressive():
    shape = (45, 70)
    order = masks.lps_order(shape)
    assert np.array_equal(np.sort(order), np.arange(shape[0] * shape[1]))
    for small, large in [(0.1, 0.2), (0.2, 0.5), (0.5, 0.9)]:
        a, b = masks.lps_mask(shape, small), masks.lps_mask(shape, large)
        assert not (a & ~b).any(), "a smaller LPS mask must be a prefix of a larger one"


@pytest.mark.parametrize("fraction", [0.05, 0.2, 0.25, 0.5])
def test_lps_is_more_even_than_random(fraction):
    shape = (128, 96)
    lps = masks.lps_mask(shape, fraction)
    rnd = masks.random_mask(shape, fraction, seed=0)
    assert block_count_spread(lps) < 0.5 * block_count_spread(rnd)
    lps_gap = cKDTree(np.argwhere(lps)).query(np.argwhere(lps), k=2)[0][:, 1].min()
    rnd_gap = cKDTree(np.argwhere(rnd)).query(np.argwhere(rnd), k=2)[0][:, 1].min()
    assert lps_gap >= rnd_gap


def test_poisson_is_blue_noise():
    shape = (96, 96)
    poisson = masks.poisson_mask(shape, 0.1, seed=1)
    rnd = masks.random_mask(shape, 0.1, seed=1)
    assert block_count_spread(poisson) < 0.6 * block_count_spread(rnd)


def test_random_is_seeded():
    assert np.array_equal(masks.random_mask((30, 40), 0.3, seed=5), masks.random_mask((30, 40), 0.3, seed=5))
    assert not np.array_equal(masks.random_mask((30, 40), 0.3, seed=5), masks.random_mask((30, 40), 0.3, seed=6))


def test_grid_mask_is_the_lattice():
    mask = masks.grid_mask((9, 10), 3)
    assert mask.sum() == 3 * 3  # rows 1, 4, 7 and columns 1, 4, 7
    assert mask[1, 1]
    assert mask[4, 7]
    assert not mask[0, 0]
    assert masks.lattice_for_fraction(0.25) == masks.Lattice(2, ((0, 0),))
    with pytest.raises(ValueError, match="m/k"):
        masks.lattice_for_fraction(0.2)


@pytest.mark.parametrize("fraction, factor, count", [(1 / 4, 2, 1), (1 / 2, 2, 2), (3 / 4, 2, 3), (1 / 9, 3, 1),
                                                     (2 / 9, 3, 2), (1 / 3, 3, 3), (1 / 8, 4, 2), (1.0, 1, 1)])
def test_grid_fractions_are_unions_of_shifted_lattices(fraction, factor, count):
    lattice = masks.lattice_for_fraction(fraction)
    assert (lattice.factor, len(lattice.offsets)) == (factor, count)
    assert lattice.offsets[0] == ((factor - 1) // 2,) * 2  # the single lattice's position comes first
    shape = (6 * factor, 5 * factor)
    mask = masks.make_mask(shape, fraction, "grid")
    assert mask.sum() == round(fraction * mask.size)
    # every lattice of the union is a full low-resolution image: each block holds the same positions
    blocks = mask.reshape(6, factor, 5, factor).transpose(0, 2, 1, 3)
    np.testing.assert_array_equal(blocks, np.broadcast_to(blocks[0, 0], blocks.shape))
    if count == 1:
        assert np.array_equal(mask, masks.grid_mask(shape, factor))


def test_shifted_lattices_spread_out():
    # half of a 2x2 block: the quincunx, not two neighbours in a row
    assert set(masks.lattice_offsets(2, 2)) == {(0, 0), (1, 1)}
    # every count keeps the positions distinct, and more positions never drop one chosen before
    for count in range(1, 10):
        offsets = masks.lattice_offsets(3, count)
        assert len(set(offsets)) == count
        assert offsets[: count - 1] == masks.lattice_offsets(3, max(count - 1, 1))[: count - 1]
    with pytest.raises(ValueError, match="m/k"):
        masks.lattice_for_fraction(0.2)
    with pytest.raises(ValueError, match="positions"):
        masks.lattice_offsets(2, 5)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_bad_fractions(bad):
    with pytest.raises(ValueError, match="fraction"):
        masks.lps_mask((10, 10), bad)


@pytest.mark.parametrize("factor", [2, 3, 4])
def test_a_lattice_is_found_in_grid_masks_and_unions_and_not_in_lps(factor):
    shape = (40, 52)
    grid = masks.grid_mask(shape, factor)
    found = masks.lattice_in(grid)
    assert found is not None and found[0] == factor
    k, row, column = found
    assert grid[row::k, column::k].all()
    union = masks.lattice_mask(shape, factor, masks.lattice_offsets(factor, 2))
    k, row, column = masks.lattice_in(union)
    assert k == factor and union[row::k, column::k].all()
    assert masks.lattice_in(masks.lps_mask(shape, 1 / factor ** 2)) is None
    assert masks.lattice_in(np.zeros(shape, bool)) is None
