"""The tree of a counted 2-D map (``ibtree/core/count_tree.py``) against the generic
assembly :func:`~ibtree.core.abstraction.abstraction_from_masks` over the same interior
masks (whole-array steps: boolean selection, sorted children, ``p(t, y)`` then
quotients), and its children listing against a brute-force one."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from ibtree.core.abstraction import abstraction_from_masks
from ibtree.core.count_kernels import KERNELS
from ibtree.core.count_tree import counted_tree
from ibtree.core.levels import compute_levels

pytestmark = pytest.mark.usefixtures("plain_count_kernels")


def coarse_values(shape, top, block, seed):
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, top, size=tuple(-(-s // block) for s in shape))
    for axis in range(len(shape)):
        coarse = np.repeat(coarse, block, axis=axis)
    return coarse[tuple(slice(0, s) for s in shape)].astype(np.uint8)


def problem_of(kind, shape, block, seed):
    if kind == "binary":
        return ibtree.Problem.from_occupancy(coarse_values(shape, 2, block, seed).astype(bool))
    if kind == "levels":
        return ibtree.Problem.from_occupancy(coarse_values(shape, 256, block, seed), levels=255)
    return ibtree.Problem.from_labels(coarse_values(shape, 5, block, seed), 5)


@pytest.mark.parametrize("kind", ["binary", "levels", "labels"])
@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (6, 5), (16, 16), (37, 23)])
@pytest.mark.parametrize("block", [1, 4])
def test_counted_tree_is_the_generic_assembly(kind, shape, block):
    levels = compute_levels(problem_of(kind, shape, block, seed=sum(shape)), counting=True)
    for beta in (0.5, 20.0, math.inf):
        masks = levels.counts.q_values(beta)
        mine = counted_tree(levels, masks, beta=beta, algorithm="qtree")
        theirs = abstraction_from_masks(levels, masks, beta=beta, algorithm="qtree")
        np.testing.assert_array_equal(mine.leaves, theirs.leaves)
        np.testing.assert_array_equal(mine.interior, theirs.interior)
        # The same products and quotients: the same bits.
        np.testing.assert_array_equal(mine.p_t, theirs.p_t)
        np.testing.assert_array_equal(mine.p_y_given_t, theirs.p_y_given_t)
        assert mine.I_TY == pytest.approx(theirs.I_TY, rel=1e-13, abs=1e-300)
        assert mine.I_TX == pytest.approx(theirs.I_TX, rel=1e-13, abs=1e-300)
        assert mine.lagrangian == pytest.approx(theirs.lagrangian, rel=1e-12, abs=1e-15)
        assert (mine.I_XY, mine.H_X) == (theirs.I_XY, theirs.H_X)


def test_other_maps_take_the_generic_assembly():
    """A 3-D map and a map with a support (prior zero on some cells): the generic one."""
    grid = coarse_values((5, 6, 3), 2, 1, seed=1).astype(bool)
    for problem in (
        ibtree.Problem.from_occupancy(grid),
        ibtree.Problem.from_occupancy(grid[:, :, 0], prior=grid[:, :, 1].astype(float)),
    ):
        levels = compute_levels(problem, counting=True)
        assert levels.counts.ndim == 3 or levels.counts.support is not None
        masks = levels.counts.q_values(5.0)
        mine = counted_tree(levels, masks, beta=5.0, algorithm="qtree")
        theirs = abstraction_from_masks(levels, masks, beta=5.0, algorithm="qtree")
        np.testing.assert_array_equal(mine.leaves, theirs.leaves)
        assert mine.I_TY == theirs.I_TY


@pytest.mark.parametrize("below", [(8, 8), (7, 8), (8, 7), (7, 7), (1, 5)])
def test_children_in_order_without_a_sort(below):
    """The children that meet the grid of a sorted subset of parents, against a brute-force
    listing sorted by numpy."""
    rows, cols = below
    parent_shape = (-(-rows // 2), -(-cols // 2))
    rng = np.random.default_rng(rows * cols)
    parents = np.flatnonzero(rng.random(parent_shape) < 0.6)
    expected = sorted(
        (2 * (p // parent_shape[1]) + di) * cols + 2 * (p % parent_shape[1]) + dj
        for p in parents
        for di in (0, 1)
        for dj in (0, 1)
        if 2 * (p // parent_shape[1]) + di < rows and 2 * (p % parent_shape[1]) + dj < cols
    )
    out = np.empty(4 * parents.size, dtype=np.int64)
    count = KERNELS.python.children_2d(parents, parent_shape[1], rows, cols, out)
    assert out[:count].tolist() == expected


@pytest.mark.parametrize("kind", ["binary", "labels"])
def test_the_per_leaf_arrays_wait_for_their_first_read(kind):
    """A counted tree holds its leaves' indices, not their rows, p(t) and p(y|t): the
    measures and ``n_leaves`` are there without them; the first read (from any thread, or
    by pickling) builds them once, equal to the generic assembly's."""
    import pickle
    import threading

    from ibtree.core.deferred import Deferred, stored

    levels = compute_levels(problem_of(kind, (37, 23), 4, seed=3), counting=True)
    masks = levels.counts.q_values(20.0)
    theirs = abstraction_from_masks(levels, masks, beta=20.0, algorithm="qtree")
    mine = counted_tree(levels, masks, beta=20.0, algorithm="qtree")
    names = ("leaves", "interior", "p_t", "p_y_given_t", "p_y_given_t_display")
    assert all(isinstance(stored(mine, name), Deferred) for name in names)
    assert mine.n_leaves == theirs.n_leaves and mine.I_TY == pytest.approx(theirs.I_TY, rel=1e-13)
    assert isinstance(stored(mine, "leaves"), Deferred)  # n_leaves computed nothing
    seen = []
    threads = [threading.Thread(target=lambda: seen.append(mine.p_y_given_t)) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert all(array is seen[0] for array in seen)
    assert mine.p_y_given_t_display is mine.p_y_given_t and not mine.p_y_given_t.flags.writeable
    copy = pickle.loads(pickle.dumps(counted_tree(levels, masks, beta=20.0, algorithm="qtree")))
    for name in names:
        np.testing.assert_array_equal(getattr(copy, name), getattr(theirs, name))
        assert getattr(copy, name).dtype == getattr(theirs, name).dtype


@pytest.mark.parametrize("kind", ["binary", "levels", "labels"])
def test_the_per_leaf_arrays_in_pieces_among_threads(kind):
    """Many leaves of a level are written in pieces among the threads, each a sorted run of
    the level's leaves at its own offset: the generic assembly's arrays (pieces from 16
    leaves up, so that a small map splits them)."""
    import dataclasses

    from ibtree.core.counting import LevelCounts

    levels = compute_levels(problem_of(kind, (45, 38), 2, seed=5), counting=True)
    counts = levels.counts
    options = {"n_classes": counts.n_classes} if counts.is_labels else {"levels": counts.levels}
    pieces = LevelCounts(counts.values, threads=2, parallel_from=16, **options)
    masks = counts.q_values(100.0)
    theirs = abstraction_from_masks(levels, masks, beta=100.0, algorithm="qtree")
    mine = counted_tree(
        dataclasses.replace(levels, counts=pieces), pieces.q_values(100.0), beta=100.0, algorithm="qtree"
    )
    assert mine.n_leaves > 64  # leaves enough for pieces on more than one level
    for name in ("leaves", "interior", "p_t", "p_y_given_t"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), err_msg=name)
