"""The leaf budget's array program against brute force and the compiled program.

Independent references: the oracle enumerates every pruned tree of a tiny grid and scores it
from its leaves' own distributions (``oracle.enumerate_trees``, scipy); the compiled program
runs unpruned (``prune=False``: every node's whole vector, by other code); the Lagrangian
levels are checked against the kernel module's plain-Python pass node by node."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from datafiles import data_path
from handmade import encoder_measures
from ibtree.core.abstraction import abstraction_from_masks
from ibtree.core.budget import SPLIT_TOLERANCE, TIE_TOLERANCE, best_within_leaves
from ibtree.core.budget_arrays import leaf_budget_interior, level_lagrangian
from ibtree.core.budget_kernels import lagrangian
from ibtree.core.structure import masks_from_flat, tree_structure
from oracle import enumerate_trees


def array_tree(levels, max_leaves):
    structure = tree_structure(levels)
    masks = masks_from_flat(structure, leaf_budget_interior(structure, max_leaves, TIE_TOLERANCE))
    return abstraction_from_masks(levels, masks, beta=math.inf, algorithm="budget", hard_budget=True)


@pytest.mark.parametrize("kind", ["random 8x8", "obstacles 8x8", "blocks 8x8"])
def test_every_budget_equals_brute_force(kind):
    """Blocks of 2 x 2 equal cells: the level above the cells has no gain node."""
    rng = np.random.default_rng(3)
    occupancy = {
        "random 8x8": lambda: rng.random((8, 8)),
        "obstacles 8x8": lambda: rng.random((8, 8)) < 0.3,
        "blocks 8x8": lambda: np.kron(rng.choice([0.0, 0.5, 1.0], (4, 4)), np.ones((2, 2))),
    }[kind]()
    problem = ibtree.Problem.from_occupancy(occupancy.astype(float))
    scores, _rebuild = enumerate_trees(np.array(problem.joint), problem.depth)
    levels = ibtree.compute_levels(problem)
    for max_leaves in range(1, 66, 3):
        tree = array_tree(levels, max_leaves)
        within = scores[:, 2] <= max_leaves
        best = scores[within, 0].max()
        info, _cost = encoder_measures(problem, tree)
        assert tree.n_leaves <= max_leaves
        assert math.isclose(info, best, rel_tol=1e-9, abs_tol=1e-12), max_leaves
        ties = within & (scores[:, 0] >= best - 1e-9 * max(best, 1e-300) - 1e-12)
        assert tree.n_leaves == scores[ties, 2].min(), max_leaves


@pytest.mark.parametrize("shape", [(40, 56), (9, 13), (6, 6, 6)])
def test_the_same_optimum_as_the_compiled_program(shape):
    rng = np.random.default_rng(len(shape))
    occupancy = np.kron(rng.random(tuple(s // 4 + 1 for s in shape)) < 0.3, np.ones((4,) * len(shape)))
    occupancy = occupancy[tuple(slice(0, s) for s in shape)] * 0.9 + 0.05 * rng.random(shape)
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    for max_leaves in (2, 7, 40, 150, 10**6):
        tree = array_tree(levels, max_leaves)
        masks = best_within_leaves(levels, max_leaves, prune=False)
        compiled = abstraction_from_masks(levels, masks, beta=math.inf, algorithm="budget", hard_budget=True)
        assert tree.n_leaves == compiled.n_leaves <= max_leaves
        assert tree.I_TY == pytest.approx(compiled.I_TY, rel=1e-12, abs=1e-15)


def test_lagrangian_levels_equal_the_plain_kernel_node_by_node():
    rng = np.random.default_rng(5)
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(rng.random((12, 10))))
    structure = tree_structure(levels)
    sizes = [g.size for g in structure.gain]
    starts = np.concatenate([[0], np.cumsum(sizes)])
    rows = [
        np.where(c >= 0, c + (starts[k + 1] if k + 1 < len(sizes) else 0), -1) for k, c in enumerate(structure.children)
    ]
    kids = np.concatenate(rows)
    child_start = np.concatenate([[0], np.cumsum((kids >= 0).sum(axis=1))])
    for lam in (0.0, 1e-3, 0.05):
        value, leaves = np.zeros(starts[-1]), np.zeros(starts[-1], dtype=np.int64)
        lagrangian(
            np.concatenate(structure.gain),
            np.concatenate(structure.shift),
            child_start,
            kids[kids >= 0],
            lam,
            value,
            leaves,
        )
        mine_value, mine_leaves = level_lagrangian(structure, lam)
        np.testing.assert_array_equal(np.concatenate(mine_value), value)
        np.testing.assert_array_equal(np.concatenate(mine_leaves), leaves)


def tiled_rooms() -> np.ndarray:
    """Four equal rooms of two occupied cells: equal gains, so that a budget short of
    expanding every room has many optima (which rooms, which of their quadrants)."""
    room = np.zeros((4, 4))
    room[0, 0] = room[2, 3] = 1.0
    return np.tile(room, (2, 2))


def test_optima_that_are_not_unique_are_one_tree_in_both_programs():
    """Ties between equal rooms: the array program, the compiled one (pruned and concave,
    pruned with the general merge, unpruned) all return the same tree, an optimum by brute
    force with the fewest leaves among the optima."""
    problem = ibtree.Problem.from_occupancy(tiled_rooms())
    levels = ibtree.compute_levels(problem)
    scores, _rebuild = enumerate_trees(np.array(problem.joint), problem.depth)
    best_within_leaves(levels, 1)  # a process's first pruned budget may be the array program's
    structure = tree_structure(levels)
    tied = 0
    for max_leaves in range(1, 30):
        arrays = masks_from_flat(structure, leaf_budget_interior(structure, max_leaves, TIE_TOLERANCE, SPLIT_TOLERANCE))
        for options in ({}, {"concave": False}, {"prune": False}):
            compiled = best_within_leaves(levels, max_leaves, **options)
            assert all(np.array_equal(a, c) for a, c in zip(arrays, compiled, strict=True)), (max_leaves, options)
        tree = abstraction_from_masks(levels, arrays, beta=math.inf, algorithm="budget", hard_budget=True)
        within = scores[:, 2] <= max_leaves
        best = scores[within, 0].max()
        info, _cost = encoder_measures(problem, tree)
        assert math.isclose(info, best, rel_tol=1e-9, abs_tol=1e-12), max_leaves
        ties = within & (scores[:, 0] >= best - 1e-9 * max(best, 1e-300) - 1e-12)
        assert tree.n_leaves == scores[ties, 2].min(), max_leaves
        tied += int((ties & (scores[:, 2] == tree.n_leaves)).sum()) > 1
    assert tied >= 10  # the optimum is not unique at most of these budgets


@pytest.mark.parametrize(("name", "max_leaves"), [("16room_000", 16000), ("den520d", 4000)])
def test_a_shared_map_s_tied_optimum_is_one_tree_in_both_programs(name, max_leaves):
    """Shared maps whose optimum is not unique at these budgets (rooms alike, obstacles
    alike): before one tie rule the two programs' interior masks differed at 1,590 nodes
    (16room_000) and 426 (den520d)."""
    from ibtree.io.read import read_map

    levels = ibtree.compute_levels(ibtree.Problem.from_map(read_map(data_path(f"movingai/{name}.map"))))
    best_within_leaves(levels, 1)  # a process's first pruned budget may be the array program's
    structure = tree_structure(levels)
    arrays = masks_from_flat(structure, leaf_budget_interior(structure, max_leaves, TIE_TOLERANCE, SPLIT_TOLERANCE))
    compiled = best_within_leaves(levels, max_leaves)
    assert sum(int(a.sum()) for a in arrays) > 1000
    assert all(np.array_equal(a, c) for a, c in zip(arrays, compiled, strict=True))
