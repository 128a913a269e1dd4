"""The 0/1 program of the hard budgets (``ibtree/core/milp.py``): HiGHS's optimum equals the
dynamic program's, within leaves and within bits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import LinearConstraint, milp
from scipy.sparse import coo_matrix
from scipy.special import xlogy

import ibtree
from handmade import encoder_measures


# -- a MILP of the same problem, built here ---------------------------------------------------------
def node_quantities(problem):
    """Per interior node of T_W (levels 0 .. depth-1, C order within a level): ``a``, ``b``
    (bits), the change in the number of leaves meeting the grid on expanding it, and the
    parent's index (-1 for the root). From block sums of the padded joint."""
    joint = np.array(problem.joint)
    depth, ndim, n_classes = problem.depth, problem.ndim, joint.shape[-1]
    assert ndim == 2
    side = 1 << depth

    def block_sums(level):
        size = side >> level
        return joint.reshape(1 << level, size, 1 << level, size, n_classes).sum(axis=(1, 3))

    def e_and_g(mass):
        p_t = mass.sum(axis=-1)
        return xlogy(mass, mass).sum(axis=-1) - xlogy(p_t, p_t), xlogy(p_t, p_t)

    def inside(level):
        index = np.arange(1 << level) << (depth - level)
        return (index[:, None] < problem.shape[0]) & (index[None, :] < problem.shape[1])

    gains, costs, leaf_changes, parents = [], [], [], []
    start = 0
    for level in range(depth):
        e_here, g_here = e_and_g(block_sums(level))
        e_below, g_below = e_and_g(block_sums(level + 1))
        n = 1 << level

        def children_sum(values, n=n):
            return values.reshape(n, 2, n, 2).sum(axis=(1, 3))

        gains.append(((children_sum(e_below) - e_here) / math.log(2)).reshape(-1))
        costs.append(((g_here - children_sum(g_below)) / math.log(2)).reshape(-1))
        leaf_changes.append((children_sum(inside(level + 1).astype(int)) - inside(level)).reshape(-1))
        rows, cols = np.divmod(np.arange(n * n), n)
        parent = (rows // 2) * (n // 2) + cols // 2 + start - (n // 2) ** 2 if level else np.array([-1])
        parents.append(parent)
        start += n * n
    gain = np.clip(np.concatenate(gains), 0, None)
    gain[gain < 1e-13] = 0.0
    cost = np.clip(np.concatenate(costs), 0, None)
    return gain, cost, np.concatenate(leaf_changes), np.concatenate(parents)


def milp_optimum(quantities, *, max_leaves=None, max_bits=None) -> float:
    """``max sum a x`` s.t. ``x_child <= x_parent`` and the budget, over binary x (HiGHS via
    scipy)."""
    gain, cost, leaf_change, parent = quantities
    count = gain.size
    child = np.flatnonzero(parent >= 0)
    precedence = coo_matrix(
        (
            np.concatenate([np.ones(child.size), -np.ones(child.size)]),
            (np.concatenate([np.arange(child.size)] * 2), np.concatenate([child, parent[child]])),
        ),
        shape=(child.size, count),
    )
    if max_leaves is not None:
        budget = LinearConstraint(leaf_change[None, :].astype(float), -np.inf, max_leaves - 1)
    else:
        budget = LinearConstraint(cost[None, :], -np.inf, max_bits)
    # HiGHS stops within an absolute gap of 1e-6 of the objective: scale it to ~1e4.
    scale = 1e4 / max(gain.sum(), 1e-300)
    result = milp(
        -gain * scale,
        integrality=np.ones(count),
        bounds=(0, 1),
        constraints=[LinearConstraint(precedence, -np.inf, 0), budget],
        options={"mip_rel_gap": 0.0, "presolve": True},
    )
    assert result.status == 0, result.message
    return -float(result.fun) / scale


def demo_64():
    """The demo map at half resolution (2 x 2 means), 64 x 64."""
    return ibtree.default_map().reshape(64, 2, 64, 2).mean(axis=(1, 3))


#: Map, leaf budgets, bit budgets (bits; HiGHS proves these within a second each).
MILP_CASES = {
    "demo map 128x128": (lambda: ibtree.default_map(), [2, 30, 200, 1000], [2.1, 2.5, 10.0]),
    "demo map 64x64": (demo_64, [4, 60, 400], [2.5, 4.0, 6.0, 9.0]),
    "smooth 64x64": (
        lambda: (
            1
            / (
                1
                + np.exp(
                    -np.kron(np.random.default_rng(3).normal(size=(8, 8)) * 3, np.ones((8, 8)))
                    - 0.3 * np.random.default_rng(4).normal(size=(64, 64))
                )
            )
        ),
        [7, 100, 1500],
        [2.5, 4.0, 6.0, 9.0],
    ),
}


@pytest.fixture(scope="module", params=sorted(MILP_CASES))
def milp_case(request):
    build, leaf_budgets, bit_budgets = MILP_CASES[request.param]
    problem = ibtree.Problem.from_occupancy(build())
    return problem, ibtree.compute_levels(problem), node_quantities(problem), leaf_budgets, bit_budgets


def test_max_leaves_equals_the_milp_optimum(milp_case):
    problem, levels, quantities, budgets, _bits = milp_case
    for max_leaves in budgets:
        tree = ibtree.best_tree(levels, max_leaves=max_leaves).abstraction
        assert tree.n_leaves <= max_leaves
        optimum = milp_optimum(quantities, max_leaves=max_leaves)
        assert math.isclose(tree.I_TY, optimum, rel_tol=1e-7, abs_tol=1e-10), max_leaves
        info, _cost = encoder_measures(problem, tree)
        assert math.isclose(info, tree.I_TY, rel_tol=1e-9, abs_tol=1e-12)


def test_max_bits_bound_holds_and_exact_equals_the_milp_optimum(milp_case):
    problem, levels, quantities, _budgets, bit_budgets = milp_case
    for max_bits in bit_budgets:
        optimum = milp_optimum(quantities, max_bits=max_bits)
        result = ibtree.best_tree(levels, max_bits=max_bits)
        assert result.abstraction.I_TX <= max_bits * (1 + 1e-12)
        assert result.abstraction.I_TY <= optimum + 1e-9
        assert result.upper_bound >= optimum - 1e-9
        exact = ibtree.best_tree(levels, max_bits=max_bits, exact=True)
        assert exact.abstraction.I_TX <= max_bits + 1e-9
        assert math.isclose(exact.abstraction.I_TY, optimum, rel_tol=1e-7, abs_tol=1e-10), max_bits
        assert exact.gap == 0.0
