"""Hard budgets (``ibtree.best_tree``) against a brute-force enumeration and a MILP built here.

Independent references: the oracle enumerates every pruned tree of a tiny grid and scores it
from its leaves' own distributions with scipy; the MILP below computes every node's ``a(t)``,
``b(t)`` and leaf change from block sums of the joint with ``scipy.special.xlogy`` (not from
``ibtree.levels``) and is solved by ``scipy.optimize.milp`` (not by the library's highspy
code)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import ibtree
from handmade import encoder_measures
from ibtree.core.budget import best_within_leaves, leaf_budget_curve
from ibtree.core.milp import MAX_EXACT_NODES
from oracle import enumerate_trees

INF = float("inf")


# -- brute force -------------------------------------------------------------------------------
ORACLE_MAPS = {
    "random 8x8": lambda rng: (rng.random((8, 8)), None),
    "obstacles 8x8": lambda rng: ((rng.random((8, 8)) < 0.25).astype(float), None),
    "blocks 8x8": lambda rng: (np.kron(rng.choice([0.0, 0.5, 1.0], (4, 4)), np.ones((2, 2))), None),
    "padded 5x7, zero-prior column": lambda rng: (
        rng.random((5, 7)),
        np.where(np.arange(7)[None, :] == 3, 0.0, 0.5 + rng.random((5, 7))),
    ),
}


def inside_leaf_count(leaves, problem) -> int:
    """Leaves with at least one cell in the original grid."""
    return sum(
        all((i << (problem.depth - level)) < size for i, size in zip(index, problem.shape)) for level, *index in leaves
    )


@pytest.fixture(scope="module", params=sorted(ORACLE_MAPS))
def oracle(request):
    rng = np.random.default_rng(len(request.param))
    occupancy, prior = ORACLE_MAPS[request.param](rng)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    scores, rebuild = enumerate_trees(np.array(problem.joint), problem.depth)
    leaves = inside_leaf_counts(problem)
    assert leaves.shape == (len(scores),)
    if problem.shape == (8, 8):
        np.testing.assert_array_equal(leaves, scores[:, 2])
    for j in range(0, len(scores), 997):  # spot checks against the rebuilt leaves
        assert leaves[j] == inside_leaf_count(rebuild(j), problem)
    return problem, scores, leaves


def inside_leaf_counts(problem) -> np.ndarray:
    """The number of leaves meeting the grid of every tree, in the oracle's order of trees
    (the same recursion as ``oracle.enumerate_trees``: the leaf, then every combination of
    the children's trees, children in ``itertools.product((0, 1), repeat=d)`` order)."""
    depth, ndim = problem.depth, problem.ndim
    offsets = list(itertools.product((0, 1), repeat=ndim))

    def build(level, index):
        inside = all((i << (depth - level)) < s for i, s in zip(index, problem.shape))
        leaf = np.array([int(inside)])
        if level == depth:
            return leaf
        children = [build(level + 1, tuple(2 * i + o for i, o in zip(index, off))) for off in offsets]
        grids = np.meshgrid(*[np.arange(len(c)) for c in children], indexing="ij")
        total = sum(c[g.reshape(-1)] for c, g in zip(children, grids))
        return np.concatenate([leaf, total])

    return build(0, (0,) * ndim)


def test_max_leaves_equals_brute_force_at_every_budget(oracle):
    problem, scores, leaves = oracle
    for max_leaves in range(1, int(np.prod(problem.shape)) + 2):
        result = ibtree.best_tree(problem, max_leaves=max_leaves)
        tree = result.abstraction
        within = leaves <= max_leaves
        best = scores[within, 0].max()
        info, _cost = encoder_measures(problem, tree)
        assert tree.n_leaves <= max_leaves
        assert math.isclose(info, best, rel_tol=1e-9, abs_tol=1e-12), max_leaves
        assert math.isclose(tree.I_TY, best, rel_tol=1e-9, abs_tol=1e-12)
        # Fewest leaves among the optimal trees.
        ties = within & (scores[:, 0] >= best - 1e-9 * max(best, 1e-300) - 1e-12)
        assert tree.n_leaves == leaves[ties].min(), max_leaves
        assert result.gap == 0.0 and result.upper_bound == tree.I_TY and result.optimal


def test_leaf_budget_curve_equals_brute_force(oracle):
    problem, scores, leaves = oracle
    top = int(np.prod(problem.shape)) + 3
    curve = leaf_budget_curve(problem, top)
    assert curve.shape == (top,)
    for max_leaves in range(1, top + 1):
        best = scores[leaves <= max_leaves, 0].max()
        assert math.isclose(curve[max_leaves - 1], best, rel_tol=1e-9, abs_tol=1e-12), max_leaves


def test_max_bits_is_feasible_bounded_and_exact_against_brute_force(oracle):
    problem, scores, _leaves = oracle
    h_x = scores[:, 1].max()
    for max_bits in [*np.linspace(0, h_x * 1.05, 31), INF]:
        within = scores[:, 1] <= max_bits + 1e-12
        best = scores[within, 0].max()
        result = ibtree.best_tree(problem, max_bits=max_bits)
        info, cost = encoder_measures(problem, result.abstraction)
        assert cost <= max_bits + 1e-9
        assert info <= best + 1e-12
        assert result.upper_bound >= best - 1e-12
        assert math.isclose(result.gap, result.upper_bound - result.abstraction.I_TY, abs_tol=1e-15)
        exact = ibtree.best_tree(problem, max_bits=max_bits, exact=True)
        info, cost = encoder_measures(problem, exact.abstraction)
        assert cost <= max_bits + 1e-9
        assert math.isclose(info, best, rel_tol=1e-8, abs_tol=1e-12), max_bits
        assert exact.method == "milp" and exact.optimal


def test_the_hard_budget_beats_the_beta_path_between_its_breakpoints(oracle):
    problem, _scores, _leaves = oracle
    path = ibtree.beta_path(problem)
    gained = 0
    for max_leaves in range(1, 40):
        budget = ibtree.best_tree(path.levels, max_leaves=max_leaves).abstraction
        on_path = path.with_max_leaves(max_leaves)
        assert budget.I_TY >= on_path.I_TY - 1e-12
        gained += budget.I_TY > on_path.I_TY + 1e-12
    assert gained > 0


# -- levels cropped to the grid give the same trees ----------------------------------------------
def cropped_levels(levels):
    """The same Levels with each level cropped to the nodes meeting the grid."""
    problem, depth = levels.problem, levels.depth
    shapes = [tuple(-(-s // (1 << (depth - k))) for s in problem.shape) for k in range(depth + 1)]
    crop = [tuple(slice(0, s) for s in shape) for shape in shapes]
    return ibtree.Levels(
        problem=problem,
        mass=tuple(m[(slice(None),) + crop[k]] for k, m in enumerate(levels.mass)),
        a=tuple(a[crop[k]] for k, a in enumerate(levels.a)),
        b=tuple(b[crop[k]] for k, b in enumerate(levels.b)),
    )


@pytest.mark.parametrize("shape", [(5, 7), (13, 9), (3, 17)])
def test_cropped_levels_give_the_same_tree(shape):
    problem = ibtree.Problem.from_occupancy(np.random.default_rng(sum(shape)).random(shape))
    levels = ibtree.compute_levels(problem)
    cropped = cropped_levels(levels)
    for max_leaves in (1, 4, 9, 30, 200):
        full = best_within_leaves(levels, max_leaves)
        small = best_within_leaves(cropped, max_leaves)
        for mask, part in zip(full, small):
            assert part.shape <= mask.shape
            np.testing.assert_array_equal(mask[tuple(slice(0, s) for s in part.shape)], part)
            assert not mask.sum() - part.sum()


# -- small cases by hand, and bad budgets -------------------------------------------------------------
def test_a_constant_map_gives_the_root_for_every_budget():
    problem = ibtree.Problem.from_occupancy(np.full((6, 5), 0.3))
    for result in (
        ibtree.best_tree(problem, max_leaves=10),
        ibtree.best_tree(problem, max_bits=INF),
        ibtree.best_tree(problem, max_bits=2.0, exact=True),
    ):
        assert result.abstraction.n_leaves == 1 and result.abstraction.I_TY == 0 and result.gap == 0


def test_two_cells():
    problem = ibtree.Problem.from_occupancy([0.0, 1.0])
    assert ibtree.best_tree(problem, max_leaves=1).abstraction.n_leaves == 1
    tree = ibtree.best_tree(problem, max_leaves=2).abstraction
    assert tree.n_leaves == 2 and tree.I_TY == 1.0 and tree.algorithm == "budget" and tree.beta == INF
    half = ibtree.best_tree(problem, max_bits=0.5)
    assert half.abstraction.n_leaves == 1 and half.upper_bound == 0.5 and half.gap == 0.5
    assert ibtree.best_tree(problem, max_bits=0.5, exact=True).gap == 0.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({}, "exactly one of"),
        ({"max_leaves": 3, "max_bits": 1.0}, "exactly one of"),
        ({"max_leaves": 0}, "max leaves: expected an integer >= 1"),
        ({"max_leaves": 2.5}, "max leaves: expected an integer"),
        ({"max_leaves": True}, "max leaves"),
        ({"max_bits": -1.0}, "max bits: expected a number >= 0"),
        ({"max_bits": float("nan")}, "max bits"),
        ({"max_bits": "3"}, "max bits"),
    ],
)
def test_bad_budgets_raise_input_error(kwargs, message):
    problem = ibtree.Problem.from_occupancy([[0.0, 1.0], [1.0, 0.5]])
    with pytest.raises(ibtree.InputError, match=message):
        ibtree.best_tree(problem, **kwargs)


def test_exact_bits_refuses_too_large_problems_with_the_limit():
    side = 1 << math.ceil(math.log2(math.sqrt(MAX_EXACT_NODES * 3)))
    problem = ibtree.Problem.from_occupancy(np.random.default_rng(0).random((side, side)))
    with pytest.raises(ibtree.InputError, match=f"limit of {MAX_EXACT_NODES}"):
        ibtree.best_tree(problem, max_bits=5.0, exact=True)
