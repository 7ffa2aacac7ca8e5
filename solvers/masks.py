"""Pixel distributions: which M of the N = H x W pixels are rendered (Sec. 4.1).

Every function returns a boolean ``(H, W)`` mask with exactly the requested
number of ``True`` pixels, ``M = round(fraction * N)`` (at least one), except
:func:`grid_mask` and :func:`lattice_mask`, whose count is fixed by the lattice.

- :func:`random_mask` -- M distinct pixels drawn uniformly (seeded).
- :func:`lps_order` / :func:`lps_mask` -- Anderson's linear pixel shuffle: a
  low-discrepancy *ordering* of all pixels; the mask for M pixels is the first M
  of it, so a render can be refined by rendering the next pixels of the same
  ordering without re-rendering any.
- :func:`poisson_mask` -- blue noise (Poisson disk), very even, not progressive.
- :func:`grid_mask` -- a regular lattice, one pixel per ``factor x factor`` block,
  the layout of an upscaled low-resolution frame.
- :func:`lattice_mask` -- a union of shifted copies of that lattice (``m`` of the
  ``factor^2`` pixels of every block: 1/2 and 3/4 with ``factor = 2``, 2/9, ...):
  each copy is a proper low-resolution image, which a denoiser can work on.
- :func:`moving_lattice` -- for animations, the lattice of frame ``t`` moves through
  the block in an ordered-dither order, so every ``factor^2 / m`` consecutive
  frames render every pixel once (checkerboard rendering).
"""

from __future__ import annotations

from fractions import Fraction
from typing import NamedTuple

import numpy as np

from .memory import check_mask

DISTRIBUTIONS = ("lps", "random", "poisson", "grid")


def _check_shape(shape, distribution: str | None = None) -> tuple[int, int]:
    """``(h, w)`` of a valid shape; with ``distribution``, also refuse a mask too large for memory."""
    try:
        h, w = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (height, width), got {shape!r}") from None
    if h < 1 or w < 1:
        raise ValueError(f"image size must be at least 1 x 1, got {w} x {h}")
    if distribution is not None:
        check_mask((h, w), distribution)
    return h, w


def pixel_count(shape, fraction: float) -> int:
    """Number of pixels a mask of ``fraction`` keeps: ``round(fraction * N)``, at least 1."""
    h, w = _check_shape(shape)
    fraction = float(fraction)
    if not (0.0 < fraction <= 1.0) or not np.isfinite(fraction):
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    return max(1, min(h * w, int(round(fraction * h * w))))


def random_mask(shape, fraction: float, *, seed: int = 0) -> np.ndarray:
    """Exactly ``pixel_count(shape, fraction)`` distinct pixels, uniformly at random."""
    h, w = _check_shape(shape, "random")
    m = pixel_count(shape, fraction)
    rng = np.random.default_rng(seed)
    chosen = rng.choice(h * w, size=m, replace=False)
    mask = np.zeros(h * w, dtype=bool)
    mask[chosen] = True
    return mask.reshape(h, w)


def narayana_numbers(limit: int) -> list[int]:
    """G0=0, G1=1, G2=1, G(n+1) = G(n) + G(n-2), up to the first term >= ``limit``."""
    g = [0, 1, 1]
    while g[-1] < limit:
        g.append(g[-1] + g[-3])
    return g


def lps_order(shape, *, offset: int = 0) -> np.ndarray:
    """Anderson's linear pixel shuffle: every pixel's flat index, in visiting order.

    On the ``G x G`` square, ``G = G(n)`` the smallest term of the sequence
    G(n+1) = G(n) + G(n-2) with ``G >= max(H, W)``, pixel ``(p, q)`` gets the
    rank ``T = (p G(n-2) + q G(n-1)) mod G``. Each rank class is a shifted
    rank-1 lattice, and the classes ``T < t`` together are evenly spread for
    every ``t`` (the multipliers are consecutive terms of a sequence whose ratio
    tends to the supergolden ratio, so no short lattice vector exists). Ties
    within a class are broken by the second, equally spread key
    ``(p G(n-1)) mod G``, a one-dimensional shuffle of the class. Pixels outside
    ``H x W`` are skipped. ``offset`` rotates the ranks (a different but equally
    good ordering, e.g. one per animation frame).

    Returns
    -------
    order : (H*W,) int64 array
        ``order[:M]`` are the pixels of the M-pixel mask, for every M.
    """
    h, w = _check_shape(shape, "lps")
    g = narayana_numbers(max(h, w, 3))
    n = len(g) - 1
    size, a, b = g[n], g[n - 2], g[n - 1]
    p, q = np.meshgrid(np.arange(h, dtype=np.int64), np.arange(w, dtype=np.int64), indexing="ij")
    rank = (p * a + q * b + int(offset)) % size
    tie = (p * b) % size
    # lexsort sorts by the last key first; the flat index makes the order total
    flat = np.arange(h * w, dtype=np.int64)
    return flat[np.lexsort((flat, tie.ravel(), rank.ravel()))]


def lps_mask(shape, fraction: float | None = None, *, count: int | None = None, offset: int = 0) -> np.ndarray:
    """The first M pixels of :func:`lps_order` (give ``fraction`` or ``count``).

    Parameters
    ----------
    shape : (int, int)
        ``(H, W)`` of the frame.
    fraction : float, optional
        Share of the pixels, in (0, 1]: ``M = pixel_count(shape, fraction)``.
    count : int, optional
        ``M`` itself, in ``[1, H W]``.
    offset : int, optional
        Rotates the ordering's ranks (:func:`lps_order`).

    Returns
    -------
    (H, W) bool array
        Exactly ``M`` pixels True. The mask of a larger ``M`` (same ``offset``)
        contains this one: a render can be refined without rendering a pixel
        twice.
    """
    h, w = _check_shape(shape, "lps")
    if (fraction is None) == (count is None):
        raise ValueError("give exactly one of fraction and count")
    m = pixel_count(shape, fraction) if count is None else int(count)
    if not 1 <= m <= h * w:
        raise ValueError(f"count must be in [1, {h * w}], got {m}")
    mask = np.zeros(h * w, dtype=bool)
    mask[lps_order(shape, offset=offset)[:m]] = True
    return mask.reshape(h, w)


def mask_from_order(order: np.ndarray, shape, count: int) -> np.ndarray:
    """Mask of the first ``count`` entries of a pixel ordering."""
    h, w = _check_shape(shape)
    mask = np.zeros(h * w, dtype=bool)
    mask[np.asarray(order)[:count]] = True
    return mask.reshape(h, w)


def _maximal_poisson_set(shape, radius: float, rng: np.random.Generator) -> np.ndarray:
    """A maximal set of pixels no two closer than ``radius`` (parallel dart throwing).

    Each round draws candidates among the still-free pixels in a random order,
    keeps the candidates that no earlier-ranked candidate of the round is near,
    and blocks the disk around the kept ones; rounds go on until no pixel is free.
    """
    from scipy import ndimage  # here, as cKDTree: solvers._numerics.filters says why
    from scipy.spatial import cKDTree  # here: at the top it would add to every command's start-up

    h, w = shape
    reach = int(np.ceil(radius)) - 1
    yy, xx = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    disk = (yy ** 2 + xx ** 2) < radius ** 2
    chosen = np.zeros((h, w), dtype=bool)
    free = np.ones((h, w), dtype=bool)
    batch = max(64, int(h * w / max(radius, 1.0) ** 2 / 4))
    while True:
        candidates = np.flatnonzero(free)
        if candidates.size == 0:
            return chosen
        candidates = rng.permutation(candidates)[:batch]
        points = np.column_stack(np.unravel_index(candidates, (h, w))).astype(float)
        pairs = cKDTree(points).query_pairs(radius - 1e-9, output_type="ndarray")
        rejected = np.zeros(len(candidates), dtype=bool)
        # a candidate loses to any earlier-ranked neighbour (conservative, parallel)
        if len(pairs):
            rejected[pairs.max(axis=1)] = True
        keep = candidates[~rejected]
        new = np.zeros(h * w, dtype=bool)
        new[keep] = True
        new = new.reshape(h, w)
        chosen |= new
        free &= ~ndimage.binary_dilation(new, structure=disk) if reach > 0 else ~new


def _poisson_exact(shape, m: int, rng: np.random.Generator) -> np.ndarray:
    from scipy import ndimage  # here: solvers._numerics.filters says why
    from scipy.spatial import cKDTree

    h, w = shape
    n = h * w
    # the densest random packing of radius r holds about 0.7 n / (pi r^2 / 4) points
    radius = max(1.0, float(np.sqrt(0.7 * n / (np.pi / 4 * m))))
    mask = _maximal_poisson_set(shape, radius, rng)
    for _ in range(6):
        count = int(mask.sum())
        if abs(count - m) <= 0.02 * m:
            break
        radius = max(1.0, radius * np.sqrt(count / m))
        mask = _maximal_poisson_set(shape, radius, rng)
    count = int(mask.sum())
    if count > m:
        # drop the most crowded points first: smallest distance to a neighbour
        pts = np.argwhere(mask)
        dist, _ = cKDTree(pts).query(pts, k=2)
        crowd = dist[:, 1] + rng.random(len(pts)) * 1e-3
        drop = pts[np.argsort(crowd)[: count - m]]
        mask[drop[:, 0], drop[:, 1]] = False
    while count < m:
        # fill the largest voids: pixels farthest from every chosen pixel
        far = ndimage.distance_transform_edt(~mask)
        far = far + rng.random(far.shape) * 1e-3
        need = m - count
        step = max(1, min(need, int(0.25 * need) + 1))
        picks = np.argpartition(far.ravel(), -step)[-step:]
        mask.ravel()[picks] = True
        count = int(mask.sum())
    return mask


def poisson_mask(shape, fraction: float, *, seed: int = 0) -> np.ndarray:
    """Blue-noise (Poisson disk) mask with exactly ``pixel_count(shape, fraction)`` pixels.

    A maximal Poisson-disk set is drawn on the pixel grid with the radius that
    yields about M points, then trimmed (most crowded points first) or filled
    (largest voids first) to exactly M. Above half the pixels the *missing*
    pixels are drawn as the Poisson-disk set, so the holes are spread evenly.
    Not progressive: masks of different fractions are unrelated.
    """
    h, w = _check_shape(shape, "poisson")
    m = pixel_count(shape, fraction)
    rng = np.random.default_rng(seed)
    n = h * w
    if m == n:
        return np.ones((h, w), dtype=bool)
    if m > n // 2:
        return ~_poisson_exact((h, w), n - m, rng)
    return _poisson_exact((h, w), m, rng)


def grid_mask(shape, factor: int) -> np.ndarray:
    """One pixel per ``factor x factor`` block: rows and columns ``k * factor + (factor - 1) // 2``.

    For a frame ``factor`` times the size of a low-resolution one this is where
    the low-resolution pixels land (for even factors their centres lie half a
    pixel up-left of the chosen pixels' centres); other sizes keep the lattice
    points that fall inside.
    """
    h, w = _check_shape(shape, "grid")
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"grid factor must be a positive integer, got {factor}")
    mask = np.zeros((h, w), dtype=bool)
    o = (factor - 1) // 2
    rows = np.arange(min(o, h - 1), h, factor)
    cols = np.arange(min(o, w - 1), w, factor)
    mask[np.ix_(rows, cols)] = True
    return mask


class Lattice(NamedTuple):
    """``m`` of the ``factor^2`` pixel positions of every ``factor x factor`` block.

    ``offsets`` are ``(row, column)`` positions inside the block, the first the
    centred one of :func:`grid_mask`.
    """

    factor: int
    offsets: tuple

    @property
    def fraction(self) -> float:
        return len(self.offsets) / self.factor ** 2


#: the largest lattice factor a grid fraction is made of (each shifted lattice is one low-resolution render)
MAX_LATTICE_FACTOR = 4


def lattice_offsets(factor: int, count: int) -> tuple:
    """``count`` positions in a ``factor x factor`` block, spread out: the centred one of
    :func:`grid_mask` first, then each time the one farthest (on the torus the lattice tiles) from those
    chosen, so the union stays as even as it can (1/2 with ``factor = 2``: a quincunx)."""
    factor, count = int(factor), int(count)
    if factor < 1 or not 1 <= count <= factor ** 2:
        raise ValueError(f"a {factor}x{factor} block has 1 to {factor ** 2} positions, not {count}")
    centre = (factor - 1) // 2
    chosen = [(centre, centre)]
    cells = [(r, c) for r in range(factor) for c in range(factor)]

    def torus_distance(a, b):
        dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
        return min(dr, factor - dr) ** 2 + min(dc, factor - dc) ** 2

    while len(chosen) < count:
        free = [cell for cell in cells if cell not in chosen]
        chosen.append(max(free, key=lambda cell: min(torus_distance(cell, other) for other in chosen)))
    return tuple(chosen)


def lattice_for_fraction(fraction: float, *, tolerance: float = 0.02) -> Lattice:
    """The union of shifted lattices that keeps ``fraction`` of the pixels: ``m / k^2`` with the smallest
    ``k`` (up to :data:`MAX_LATTICE_FACTOR`) within ``tolerance`` (relative)."""
    fraction = float(fraction)
    if not (0.0 < fraction <= 1.0):
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    for k in range(1, MAX_LATTICE_FACTOR + 1):
        m = int(round(fraction * k * k))
        if m >= 1 and abs(m / k ** 2 - fraction) <= tolerance * fraction:
            return Lattice(k, lattice_offsets(k, m))
    options = sorted({Fraction(m, k * k) for k in range(2, 4) for m in range(1, k * k)}, reverse=True)
    raise ValueError(f"a grid keeps m/k^2 of the pixels (k up to {MAX_LATTICE_FACTOR}); {fraction} is none of "
                     f"{', '.join(map(str, options))}, ... (m/16)")


def lattice_mask(shape, factor: int, offsets) -> np.ndarray:
    """The pixels at ``offsets`` (``(row, column)`` in each ``factor x factor`` block) of every block."""
    h, w = _check_shape(shape, "grid")
    mask = np.zeros((h, w), dtype=bool)
    for row, col in offsets:
        if not (0 <= row < factor and 0 <= col < factor):
            raise ValueError(f"offset {(row, col)} is outside a {factor}x{factor} block")
        mask[row::factor, col::factor] = True
    return mask


def phase_order(factor: int) -> tuple:
    """The ``factor^2`` positions of a ``factor x factor`` block in the order frames visit them.

    Powers of two follow the ordered-dither (Bayer) matrix, whose first ``2^j`` entries are evenly spread for
    every ``j`` (2 x 2: one diagonal, then the other); other factors step through the ``factor^2`` positions
    by the integer nearest ``factor^2 / golden ratio`` that is coprime to it (a rank-1 lattice). The cycle starts
    at the still's centred position (:func:`grid_mask`) and any ``factor^2`` consecutive entries are every
    position once.
    """
    factor = int(factor)
    if factor < 1:
        raise ValueError(f"a lattice factor is a positive integer, not {factor}")
    n = factor * factor
    if factor & (factor - 1) == 0:
        bayer = np.zeros((1, 1), dtype=np.int64)
        while bayer.shape[0] < factor:
            bayer = np.block([[4 * bayer, 4 * bayer + 2], [4 * bayer + 3, 4 * bayer + 1]])
        cells = [tuple(int(v) for v in np.argwhere(bayer == i)[0]) for i in range(n)]
    else:
        step = min((q for q in range(1, n) if np.gcd(q, n) == 1), key=lambda q: abs(q - n / 1.6180339887))
        cells = [divmod(i * step % n, factor) for i in range(n)]
    centre = (factor - 1) // 2
    return tuple(((r + centre) % factor, (c + centre) % factor) for r, c in cells)


def moving_lattice(factor: int, count: int, frame: int) -> tuple:
    """The ``count`` block positions frame ``frame`` renders of a lattice that moves with the frame.

    Frame ``t`` takes entries ``t count ... t count + count - 1`` (cyclically) of :func:`phase_order`, so
    every ``factor^2 / count`` consecutive frames together render every pixel (where ``count`` divides
    ``factor^2``; otherwise any ``ceil(factor^2 / count)`` do). Frame 0 of a single lattice is the still's.
    """
    factor, count = int(factor), int(count)
    if factor < 1 or not 1 <= count <= factor ** 2:
        raise ValueError(f"a {factor}x{factor} block has 1 to {factor ** 2} positions, not {count}")
    order = phase_order(factor)
    start = int(frame) * count
    return tuple(order[(start + i) % len(order)] for i in range(count))


def lattice_in(mask) -> tuple[int, int, int] | None:
    """``(factor, row, column)`` of a complete lattice of ``mask`` (every ``factor``-th pixel from ``(row, column)``
    on, in both directions, rendered), the one through its first rendered pixel; None if it holds none (LPS,
    random and Poisson masks; lattices under 4 pixels a side do not count). A union of shifted lattices holds
    each of them; this is the one of the smallest factor."""
    mask = np.asarray(mask, dtype=bool)
    found = np.argwhere(mask)
    if len(found) == 0:
        return None
    row, column = (int(v) for v in found[0])
    for factor in range(2, MAX_LATTICE_FACTOR + 1):
        row0, column0 = row % factor, column % factor
        lattice = mask[row0::factor, column0::factor]
        if lattice.all() and min(lattice.shape) >= 4:
            return factor, row0, column0
    return None


def make_mask(shape, fraction: float, distribution: str = "lps", *, seed: int = 0) -> np.ndarray:
    """The pixels to render: a boolean ``(H, W)`` mask of ``fraction`` of the frame, by ``distribution``.

    Parameters
    ----------
    shape : (int, int)
        ``(H, W)`` of the frame.
    fraction : float
        Share of the pixels rendered, in (0, 1].
    distribution : {"lps", "random", "poisson", "grid"}, optional
        One of :data:`DISTRIBUTIONS`: :func:`lps_mask` (default; progressive),
        :func:`random_mask`, :func:`poisson_mask`, or a union of shifted
        lattices (:func:`lattice_for_fraction`, :func:`grid_mask`,
        :func:`lattice_mask`), which takes only fractions ``m / k^2``.
    seed : int, optional
        The random and Poisson draws' seed; the LPS ordering's offset.

    Returns
    -------
    (H, W) bool array
        True where a pixel is rendered: exactly :func:`pixel_count` pixels,
        except for ``"grid"``, whose count the lattice fixes.

    Raises
    ------
    ValueError
        An unknown distribution, a fraction outside (0, 1], a grid fraction
        that is no ``m / k^2``, a shape that is not ``(H, W)`` of at least
        1 x 1, or a frame whose mask would not fit in the memory available
        (:class:`solvers.memory.FrameTooLarge`).

    Examples
    --------
    >>> from cvr import solvers
    >>> mask = solvers.make_mask((48, 64), 0.25)
    >>> mask.shape, int(mask.sum())
    ((48, 64), 768)
    >>> int(solvers.make_mask((48, 64), 0.5, "grid").sum())
    1536
    """
    if distribution == "lps":
        return lps_mask(shape, fraction, offset=seed)
    if distribution == "random":
        return random_mask(shape, fraction, seed=seed)
    if distribution == "poisson":
        return poisson_mask(shape, fraction, seed=seed)
    if distribution == "grid":
        lattice = lattice_for_fraction(fraction)
        if len(lattice.offsets) == 1:
            return grid_mask(shape, lattice.factor)  # also on frames the factor does not divide
        return lattice_mask(shape, *lattice)
    raise ValueError(f"unknown distribution {distribution!r}; choose one of {', '.join(DISTRIBUTIONS)}")
