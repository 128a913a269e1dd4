"""The budget kernels (``ibtree/core/budget_kernels.py``): the linear merge of concave vectors
gives the general merge's trees, and plain Python without Numba the same trees."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from ibtree.core.abstraction import abstraction_from_masks
from ibtree.core.budget import best_within_leaves
from withoutnumba import run_without_numba

INF = float("inf")


@pytest.mark.parametrize("seed", range(6))
def test_the_linear_merge_of_concave_vectors_gives_the_general_merges_trees(seed):
    rng = np.random.default_rng(seed)
    side = int(rng.choice([16, 32, 64]))
    occupancy = 1 / (
        1
        + np.exp(
            -np.kron(rng.normal(size=(4, 4)) * 3, np.ones((side // 4, side // 4)))
            - rng.normal(size=(side, side)) * float(rng.choice([0.0, 0.3, 2.0]))
        )
    )
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy[: side - seed, : side - 2 * seed]))
    for max_leaves in (3, 17, 150, 1000):
        fast = abstraction_from_masks(
            levels, best_within_leaves(levels, max_leaves, True), beta=INF, algorithm="budget"
        )
        general = abstraction_from_masks(
            levels, best_within_leaves(levels, max_leaves, False), beta=INF, algorithm="budget"
        )
        assert math.isclose(fast.I_TY, general.I_TY, rel_tol=1e-12, abs_tol=1e-15)
        assert fast.n_leaves == general.n_leaves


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
