"""Q(t; beta) from the counts of a discrete map (``ibtree/core/count_queries.py``), against
``Q(t) = max(a(t) - b(t) / beta + sum_c Q(c), 0)`` computed here with numpy from the float
pass's a(t) and b(t); the lazily computed levels give the same interior masks, whatever the
slab size."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from ibtree.core import count_queries
from ibtree.core.counting import LevelCounts
from ibtree.core.tree_arrays import sum_children

pytestmark = pytest.mark.usefixtures("plain_count_kernels")


def reference_q(levels, beta):
    """Q of every level from the float pass's a and b, bottom-up, in numpy."""
    q, below = [None] * levels.depth, None
    for level in range(levels.depth - 1, -1, -1):
        gain = levels.a[level] - (0.0 if math.isinf(beta) else levels.b[level] / beta)
        if below is not None:
            gain = gain + sum_children(below, levels.ndim)
        q[level] = below = np.maximum(gain, 0.0)
    return q


def blocky_map(shape, seed):
    rng = np.random.default_rng(seed)
    coarse = rng.random(tuple(s // 4 + 1 for s in shape)) < 0.4
    for axis in range(len(shape)):
        coarse = np.repeat(coarse, 4, axis=axis)
    return coarse[tuple(slice(0, s) for s in shape)] ^ (rng.random(shape) < 0.02)


def assert_q_agrees(counts, reference):
    for level, (mine, theirs) in enumerate(zip(counts, reference)):
        mine = np.asarray(mine)
        clear = np.abs(theirs) > 1e-9 * max(1.0, float(np.abs(theirs).max()))  # no rounding ties
        if mine.dtype == bool:  # a lazily computed level: the interior mask Q > 0
            np.testing.assert_array_equal(mine[clear], theirs[clear] > 0, err_msg=f"level {level}")
        else:
            np.testing.assert_allclose(mine, theirs, rtol=1e-9, atol=1e-12, err_msg=f"level {level}")


@pytest.mark.parametrize("shape", [(97, 130), (64, 64), (300,), (9, 12, 7)])
@pytest.mark.parametrize("beta", [2.0, 40.0, math.inf])
def test_q_of_the_counts_is_the_float_pass_q(shape, beta):
    grid = blocky_map(shape, seed=len(shape))
    floated = ibtree.compute_levels(ibtree.Problem.from_occupancy(grid.astype(np.float64)), counting=False)
    assert_q_agrees(LevelCounts(grid, levels=1).q_values(beta), reference_q(floated, beta))


def test_slabs_of_any_size_give_the_same_levels(monkeypatch):
    grid = blocky_map((203, 150), seed=3)
    whole = LevelCounts(grid, levels=1).q_values(25.0)
    monkeypatch.setattr(count_queries, "SLAB_NODES", 16)
    sliced = LevelCounts(grid, levels=1).q_values(25.0)
    for mine, theirs in zip(sliced, whole):
        np.testing.assert_array_equal(np.asarray(mine), np.asarray(theirs))


def coarse_values(shape, top, block, seed):
    """Values ``0 .. top - 1`` constant on ``block``-sided squares: homogeneous nodes (Q = 0
    by the tolerance) beside informative ones."""
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, top, size=tuple(-(-s // block) for s in shape))
    for axis in range(len(shape)):
        coarse = np.repeat(coarse, block, axis=axis)
    return coarse[tuple(slice(0, s) for s in shape)].astype(np.uint8)


@pytest.mark.parametrize("shape", [(40, 37), (16, 16), (5, 3), (2, 9)])
@pytest.mark.parametrize("block", [1, 2, 4])
@pytest.mark.parametrize("beta", [10.0, math.inf])
def test_grey_levels_and_labels_give_the_float_pass_q(shape, block, beta):
    """The fused kernels of the two levels above the cells of 2-D grey-level and label
    maps (and the generic ones above) against numpy over the float pass's a and b."""
    grey = coarse_values(shape, 256, block, seed=block)
    floated = ibtree.compute_levels(ibtree.Problem.from_occupancy(grey / 255.0), counting=False)
    assert_q_agrees(LevelCounts(grey, levels=255).q_values(beta), reference_q(floated, beta))
    labels = coarse_values(shape, 4, block, seed=block + 7)
    one_hot = np.eye(4)[labels]
    floated = ibtree.compute_levels(ibtree.Problem.from_conditional(one_hot), counting=False)
    assert_q_agrees(LevelCounts(labels, n_classes=4).q_values(beta), reference_q(floated, beta))


@pytest.mark.parametrize("shape", [(37, 43), (33, 16)])
def test_the_2d_label_kernels_give_the_generic_kernels_values(shape):
    """The row-by-row kernels of a 2-D label map (partition tables for the level above the
    cells, class by class over a row above it) take each node's terms in the generic
    kernel's order, except that level ``depth - 3`` takes each child's own ``phi`` sum as one
    term: the same map as 3-D with a last axis of one cell (the generic kernel) has the same
    Q within 1e-13 relative (the same zeros), and the same masks."""
    rng = np.random.default_rng(sum(shape))
    labels = coarse_values(shape, 5, 3, seed=shape[0]) ^ (rng.random(shape) < 0.05).astype(np.uint8)
    labels %= 5
    flat, deep = LevelCounts(labels, n_classes=5), LevelCounts(labels[..., None], n_classes=5)
    assert flat.block_keys is not None and deep.block_keys is None
    for beta in (7.0, math.inf):
        for level, (mine, theirs) in enumerate(zip(flat.q_values(beta), deep.q_values(beta))):
            mine, theirs = np.asarray(mine), np.asarray(theirs).reshape(np.shape(mine))
            if mine.dtype == bool:  # the level above the cells, kept as its mask Q > 0
                theirs = theirs > 0.0
                np.testing.assert_array_equal(mine, theirs, err_msg=f"level {level}")
            else:
                np.testing.assert_array_equal(mine == 0.0, theirs == 0.0, err_msg=f"level {level}")
                np.testing.assert_allclose(mine, theirs, rtol=1e-13, atol=0.0, err_msg=f"level {level}")
    assert flat.sums() == pytest.approx(deep.sums(), rel=1e-13)


@pytest.mark.parametrize("shape", [(3, 4), (5, 7), (16, 16), (37, 43), (33, 16)])
def test_the_label_q_pass_measures_the_tree_the_walk_makes(shape):
    """A 2-D label map's Q pass sums, bottom-up, the interior nodes' a and b of the tree
    under every node and counts its nodes: at the root, the tree the frontier walk makes
    (the same n_leaves and interior nodes, I(T;Y) and I(T;X) within 1e-13), from two to
    more levels of nodes, cut and whole."""
    from ibtree.core.count_tree import counted_tree
    from ibtree.core.levels import compute_levels

    rng = np.random.default_rng(shape[0] * shape[1])
    labels = coarse_values(shape, 6, 2, seed=shape[1]) ^ (rng.random(shape) < 0.1).astype(np.uint8)
    labels %= 6
    levels = compute_levels(ibtree.Problem.from_labels(labels, 6), counting=True)
    for beta in (0.5, 7.0, math.inf):
        masks = levels.counts.q_values(beta)
        assert isinstance(masks, count_queries.QLevels) and masks.tree is not None
        i_ty, i_tx, n_interior, n_leaves = masks.tree
        walked = counted_tree(levels, list(masks), beta=beta, algorithm="qtree")  # a plain list: walked
        assert (n_leaves, n_interior) == (walked.n_leaves, len(walked.interior))
        assert i_ty == pytest.approx(walked.I_TY, rel=1e-13, abs=1e-300)
        assert i_tx == pytest.approx(walked.I_TX, rel=1e-13, abs=1e-300)
        # The generic assembly (numpy over the masks) agrees on the nodes and measures.
        generic = ibtree.core.abstraction.abstraction_from_masks(levels, list(masks), beta=beta, algorithm="qtree")
        assert n_leaves == generic.n_leaves and n_interior == len(generic.interior)
        assert i_ty == pytest.approx(generic.I_TY, rel=1e-12, abs=1e-300)
