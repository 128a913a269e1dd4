"""The node masses of a counted map (``core/count_masses.py``): ``p(t, y)`` of every node, of
listed nodes and by table lookup, against numpy's block sums of the map's own p(x, y); and the
lazily built level of counts."""

from __future__ import annotations

import numpy as np
import pytest

from handmade import discrete_problem
from ibtree.core.count_masses import PENDING, LazyCounts
from ibtree.core.levels import compute_levels


def block_masses(p_xy: np.ndarray, block: int) -> np.ndarray:
    """``p(t, y)`` of the nodes of side ``block``: sums of the map's p(x, y) over each block of
    the grid padded with zeros to a multiple of ``block``. Shape ``(K, rows, cols)``."""
    k, rows, cols = p_xy.shape
    padded = np.zeros((k, -(-rows // block) * block, -(-cols // block) * block))
    padded[:, :rows, :cols] = p_xy
    return padded.reshape(k, padded.shape[1] // block, block, padded.shape[2] // block, block).sum(axis=(2, 4))


@pytest.mark.parametrize(("kind", "n", "k"), [("binary", 2, 2), ("levels", 255, 2), ("labels", 5, 5)])
@pytest.mark.parametrize("shape", [(16, 16), (13, 10)])
def test_masses_are_the_block_sums_of_p_xy(plain_count_kernels, kind, n, k, shape):
    rng = np.random.default_rng(shape[0] + k)
    if kind == "binary":
        values = rng.random(shape) < 0.3
    elif kind == "levels":
        values = rng.integers(0, 256, size=shape).astype(np.uint8)
    else:
        values = rng.integers(0, k, size=shape).astype(np.uint8)
    problem = discrete_problem(values, kind, n)
    counts = compute_levels(problem, counting=True).counts
    # p(x, y) of the map itself, from its values (uniform prior over the cells).
    cells = values.size
    if kind == "labels":
        p_xy = np.stack([(values == y) / cells for y in range(k)])
    else:
        p1 = values.astype(np.float64) if kind == "binary" else values / 255.0
        p_xy = np.stack([(1.0 - p1) / cells, p1 / cells])
    for level in range(counts.depth):
        expected = block_masses(p_xy, 1 << (counts.depth - level))
        rows, cols = counts.level_shape(level)
        np.testing.assert_allclose(counts.masses(level), expected[:, :rows, :cols], rtol=1e-13, atol=1e-300)
        flat = np.array([0, rows * cols - 1, (rows * cols) // 2])
        np.testing.assert_allclose(
            counts.masses_at(level, flat), expected[:, :rows, :cols].reshape(k, -1)[:, flat], rtol=1e-13, atol=1e-300
        )


def test_a_pending_level_is_built_once_on_first_read():
    built = []

    def build(level):
        built.append(level)
        return np.full(3, level)

    counts = LazyCounts([np.zeros(1), PENDING, np.ones(2)], build)
    assert len(counts) == 3 and built == []  # nothing is built before a read
    assert counts[1].tolist() == [1, 1, 1]
    assert counts[1].tolist() == [1, 1, 1]
    assert built == [1]  # the second read takes the stored level
    assert [a.tolist() for a in counts] == [[0.0], [1, 1, 1], [1.0, 1.0]]
