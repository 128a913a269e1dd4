"""The budget kernels (``ibtree/core/budget_kernels.py``): the Lagrangian bounds bracket the
brute-force optimum (and the upper one is the concave hull of all trees), the pruned knapsack
and the linear merge of concave vectors give the plain knapsack's trees, and plain Python
without Numba the same trees."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from ibtree.core.abstraction import abstraction_from_masks
from ibtree.core.budget import best_within_leaves
from ibtree.core.budget_kernels import KERNELS
from ibtree.core.structure import tree_structure
from oracle import enumerate_trees
from withoutnumba import run_without_numba

INF = float("inf")


def flat_tree(levels):
    """Gain, shift and children (CSR) of the gain nodes numbered top-down, built here from
    the public tree structure."""
    structure = tree_structure(levels)
    starts = np.cumsum([0] + [n.size for n in structure.nodes])
    gain, shift, counts, kids = [], [], [], []
    for k, children in enumerate(structure.children):
        for row in children:
            valid = row[row >= 0] + starts[k + 1]
            kids.extend(valid.tolist())
            counts.append(valid.size)
        gain.extend(structure.gain[k].tolist())
        shift.extend(structure.shift[k].tolist())
    child_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return np.array(gain), np.array(shift, dtype=np.int64), child_start, np.array(kids, dtype=np.int64)


@pytest.mark.parametrize("seed", range(3))
def test_the_lagrange_bounds_bracket_the_optimum_and_the_upper_one_is_the_hull(seed):
    rng = np.random.default_rng(seed)
    occupancy = [rng.random((8, 8)), (rng.random((8, 8)) < 0.3) * 1.0, np.kron(rng.random((4, 4)), np.ones((2, 2)))]
    problem = ibtree.Problem.from_occupancy(occupancy[seed])
    scores, _rebuild = enumerate_trees(np.array(problem.joint), problem.depth)
    counts = scores[:, 2].astype(int)
    best = np.full(counts.max() + 1, -np.inf)
    np.maximum.at(best, counts, scores[:, 0])
    support = np.flatnonzero(best > -np.inf)
    flat = flat_tree(ibtree.compute_levels(problem))
    value, leaves = np.zeros(flat[0].size), np.zeros(flat[0].size, dtype=np.int64)
    for cap in range(1, 65):
        lam, upper, lower, _steps = KERNELS.python.lagrange_bounds(*flat, cap, value, leaves)
        optimum = best[: cap + 1].max()
        # The concave hull of (leaves, best I(T;Y)) over all trees, at cap (the dual's minimum).
        hull = max(
            best[i] + (best[j] - best[i]) * (cap - i) / (j - i) if j > i else best[i]
            for i in support[support <= cap]
            for j in support[support >= cap]
        )
        assert lam >= 0 and lower <= optimum + 1e-12 and optimum <= upper + 1e-12, cap
        assert math.isclose(upper, hull, rel_tol=1e-9, abs_tol=1e-12), cap


@pytest.mark.parametrize("seed", range(6))
def test_the_pruned_and_the_concave_knapsacks_give_the_plain_knapsacks_trees(seed):
    rng = np.random.default_rng(seed)
    side = int(rng.choice([16, 32, 64]))
    occupancy = 1 / (
        1
        + np.exp(
            -np.kron(rng.normal(size=(4, 4)) * 3, np.ones((side // 4, side // 4)))
            - rng.normal(size=(side, side)) * float(rng.choice([0.0, 0.3, 2.0]))
        )
    )
    if seed % 2:  # binary, where the vectors are far from concave
        occupancy = (occupancy > 0.5) * 1.0
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy[: side - seed, : side - 2 * seed]))
    for max_leaves in (3, 17, 150, 1000):
        trees = [
            abstraction_from_masks(
                levels, best_within_leaves(levels, max_leaves, prune, concave), beta=INF, algorithm="budget"
            )
            for prune, concave in ((False, False), (True, True), (False, True), (True, False))
        ]
        for tree in trees[1:]:
            assert math.isclose(tree.I_TY, trees[0].I_TY, rel_tol=1e-12, abs_tol=1e-15)
            assert tree.n_leaves == trees[0].n_leaves


def test_without_numba_the_same_code_gives_the_same_trees():
    occupancy = np.random.default_rng(5).random((13, 11)).round(2)
    (printed,) = run_without_numba(
        f"problem = ibtree.Problem.from_occupancy(np.array({occupancy.tolist()}))\n"
        "trees = [ibtree.best_tree(problem, max_leaves=k).abstraction for k in (4, 30, 200)]\n"
        "trees.append(ibtree.best_tree(problem, max_bits=3.5).abstraction)\n"
        "print(json.dumps([tree.leaves.tolist() for tree in trees]))\n"
    )
    problem = ibtree.Problem.from_occupancy(occupancy)
    trees = [ibtree.best_tree(problem, max_leaves=k).abstraction for k in (4, 30, 200)]
    trees.append(ibtree.best_tree(problem, max_bits=3.5).abstraction)
    assert json.loads(printed) == [tree.leaves.tolist() for tree in trees]
