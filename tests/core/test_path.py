"""The beta-path against the direct searches, the paper's theorems and a brute-force oracle.

Independent code paths: ``BetaPath.at`` reads critical values computed once by group merging
(Q-tree) or a running max (Greedy); ``q_tree_search`` and ``greedy_search`` recompute the tree
from ``a - b / beta`` at each beta; the oracle enumerates every pruned tree and scores it from
its leaves' own distributions with scipy.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ibtree
from datafiles import movingai_map
from oracle import enumerate_trees, measures_from_encoder, padded_joint
from strategies import problems
from withoutnumba import run_without_numba

INF = float("inf")
SEARCHES = {"qtree": ibtree.q_tree_search, "greedy": ibtree.greedy_search}
#: Relative distance from a breakpoint at which the direct searches are probed.
NEAR = 1e-9


# -- helpers ------------------------------------------------------------------------------------
def assert_same_tree(from_path, direct):
    """Same leaves and interior nodes, same labels, measures within 1e-12 relative."""
    assert from_path.algorithm == direct.algorithm
    assert from_path.beta == direct.beta
    np.testing.assert_array_equal(from_path.leaves, direct.leaves)
    np.testing.assert_array_equal(from_path.interior, direct.interior)
    for name in ("I_TX", "I_TY", "lagrangian", "I_XY", "H_X"):
        assert math.isclose(getattr(from_path, name), getattr(direct, name), rel_tol=1e-12, abs_tol=1e-15), name
    np.testing.assert_allclose(from_path.p_t, direct.p_t, rtol=1e-12, atol=0)


def probe_betas(path, rng, n_random):
    """Random log-uniform betas over the breakpoint range, inf, and beta*(1 +- 1e-9)."""
    table = path.breakpoints.beta
    positive = table[table > 0]
    low = positive.min() / 10 if positive.size else 0.1
    high = positive.max() * 10 if positive.size else 1e3
    betas = list(np.exp(rng.uniform(np.log(low), np.log(high), n_random))) + [INF]
    for beta in table:
        if beta > 0:
            betas += [beta * (1 + NEAR), beta * (1 - NEAR)]
    return betas


def arena_occupancy() -> np.ndarray:
    """The MovingAI 'arena' map (49 x 49): '.' free (0), '@' / 'T' occupied (1)."""
    # MovingAI maps are GPL: only in the shared data folder (skips, naming it, when absent).
    lines = movingai_map("arena").read_text().splitlines()
    assert lines[3] == "map"
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    rows = lines[4 : 4 + height]
    grid = np.array([list(row[:width]) for row in rows])
    assert grid.shape == (height, width)
    return np.isin(grid, ["@", "T"]).astype(float)


def real_problems():
    occupancy = arena_occupancy()
    blurred = occupancy.copy()
    for axis in (0, 1):  # a soft version: a 3-cell box blur per axis
        blurred = (np.roll(blurred, 1, axis) + blurred + np.roll(blurred, -1, axis)) / 3
    return {
        "arena": ibtree.Problem.from_occupancy(occupancy),
        "arena blurred": ibtree.Problem.from_occupancy(np.clip(blurred, 0, 1)),
    }


# -- at(beta) equals the direct search -------------------------------------------------------------
@settings(max_examples=60)
@given(problem=problems(), seed=st.integers(0, 2**32 - 1))
def test_at_equals_direct_search_on_random_maps(problem, seed):
    rng = np.random.default_rng(seed)
    levels = ibtree.compute_levels(problem)
    for algorithm, search in SEARCHES.items():
        path = ibtree.beta_path(levels, algorithm=algorithm)
        for beta in probe_betas(path, rng, n_random=12):
            assert_same_tree(path.at(beta), search(levels, beta))


@pytest.mark.parametrize("algorithm", sorted(SEARCHES))
@pytest.mark.parametrize("name", ["random 64x48", "ramp 64x64", "smooth 3-D 16^3", "arena", "arena blurred"])
def test_at_equals_direct_search_at_200_random_betas_and_around_every_breakpoint(name, algorithm):
    rng = np.random.default_rng(7)
    if name == "random 64x48":
        problem = ibtree.Problem.from_occupancy(rng.random((64, 48)) ** 3)
    elif name == "ramp 64x64":  # hundreds of breakpoints for Greedy as well
        ramp = (np.arange(64) / 63.0) ** 2
        problem = ibtree.Problem.from_occupancy(np.clip(ramp + 0.1 * rng.random((64, 64)), 0, 1))
    elif name == "smooth 3-D 16^3":
        grid = np.indices((16, 16, 16)).sum(axis=0) / 45.0
        problem = ibtree.Problem.from_occupancy(np.clip(grid + 0.05 * rng.random(grid.shape), 0, 1))
    else:
        problem = real_problems()[name]
    levels = ibtree.compute_levels(problem)
    path = ibtree.beta_path(levels, algorithm=algorithm)
    search = SEARCHES[algorithm]
    betas = probe_betas(path, rng, n_random=200)
    assert len(betas) >= 201 + 2 * (len(path.breakpoints) - 1)
    for beta in betas:
        assert_same_tree(path.at(beta), search(levels, beta))


# -- the breakpoints are the exact step functions --------------------------------------------------
def check_breakpoints_against_direct_search(path, levels, search):
    table = path.breakpoints
    assert np.all(np.diff(table.beta) > 0) and (len(table) == 0 or table.beta[0] >= 0)
    # Ties split by rounding are joined: distinct breakpoints are more than 1e-12 apart.
    assert np.all(table.beta[1:] > table.beta[:-1] * (1 + ibtree.core.path.TIE_TOLERANCE))
    assert np.all(np.diff(table.n_leaves) >= 0)
    assert np.all(np.diff(table.I_TX) >= 0) and np.all(np.diff(table.I_TY) >= 0)
    # Probe each breakpoint at a relative NEAR, or a quarter of the gap to its neighbour.
    gaps = np.diff(np.concatenate([[0.0], table.beta, [INF]])) / np.concatenate([table.beta, [1.0]])
    previous = None
    for j, beta in enumerate(table.beta):
        if beta > 0:
            above = search(levels, beta * (1 + min(NEAR, gaps[j + 1] / 4)))
        else:  # a split without cost: the tree above 0 holds up to the next breakpoint
            above = search(levels, table.beta[1] / 2 if len(table) > 1 else 1.0)
        assert above.n_leaves == table.n_leaves[j]
        assert math.isclose(above.I_TX, table.I_TX[j], rel_tol=1e-12, abs_tol=1e-15)
        assert math.isclose(above.I_TY, table.I_TY[j], rel_tol=1e-12, abs_tol=1e-15)
        if beta > 0:
            below = search(levels, beta * (1 - min(NEAR, gaps[j] / 4)))
            # The tree really changes at every breakpoint ...
            assert set(map(tuple, below.interior.tolist())) < set(map(tuple, above.interior.tolist()))
            # ... and not between two of them.
            if previous is not None:
                np.testing.assert_array_equal(below.interior, previous.interior)
            else:
                assert below.n_leaves == 1 and below.I_TX == 0
        previous = above
    if previous is not None:
        np.testing.assert_array_equal(search(levels, INF).interior, previous.interior)


@settings(max_examples=60)
@given(problem=problems())
def test_breakpoints_are_where_the_direct_search_changes(problem):
    levels = ibtree.compute_levels(problem)
    for algorithm, search in SEARCHES.items():
        check_breakpoints_against_direct_search(ibtree.beta_path(levels, algorithm=algorithm), levels, search)


@pytest.mark.parametrize("algorithm", sorted(SEARCHES))
def test_breakpoints_of_the_arena_map(algorithm):
    levels = ibtree.compute_levels(real_problems()["arena blurred"])
    path = ibtree.beta_path(levels, algorithm=algorithm)
    # Greedy opens the blurred arena all at once: the root's own split pays last.
    assert len(path.breakpoints) > (15 if algorithm == "qtree" else 0)
    check_breakpoints_against_direct_search(path, levels, SEARCHES[algorithm])


# -- theorems on the critical values -----------------------------------------------------------------
@given(problem=problems())
def test_beta_star_of_a_child_is_at_least_its_parents_and_greedy_opens_later(problem):
    qtree = ibtree.beta_path(problem)
    greedy = ibtree.beta_path(problem, algorithm="greedy")
    assert len(qtree.beta_star) == problem.depth
    for level in range(problem.depth):
        # Only the nodes meeting the grid: ceil(side / node size) on every axis.
        size = 2 ** (problem.depth - level)
        assert qtree.beta_star[level].shape == tuple(math.ceil(s / size) for s in problem.shape)
        assert (qtree.beta_star[level] >= 0).all()
        if level > 0:
            parent = tuple(index // 2 for index in np.indices(qtree.beta_star[level].shape))
            assert (qtree.beta_star[level] >= qtree.beta_star[level - 1][parent]).all()
            assert (greedy.beta_star[level] >= greedy.beta_star[level - 1][parent]).all()
        # Greedy's tree is a subtree of Q-tree search's (Theorem Q_search_and_greedy_soln).
        assert (greedy.beta_star[level] >= qtree.beta_star[level]).all()


def test_greedy_critical_value_is_the_running_max_of_b_over_a_by_hand():
    # One free and one occupied cell: a = b = 1 bit at the root, so beta* = 1.
    path = ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 1.0]), algorithm="greedy")
    assert path.beta_star[0].tolist() == [1.0]
    nodes, beta_star = path.node_table()
    assert nodes.tolist() == [[0, 0]] and beta_star.tolist() == [1.0]


def test_a_constant_map_is_never_split():
    path = ibtree.beta_path(ibtree.Problem.from_occupancy(np.full((5, 7), 0.3)))
    assert len(path.breakpoints) == 0
    assert all(np.isinf(level).all() for level in path.beta_star)
    assert path.at(INF).n_leaves == 1
    tree = path.with_max_leaves(10)
    assert tree.n_leaves == 1 and tree.beta == INF
    assert path.with_max_bits(0).n_leaves == 1


def test_a_single_cell_has_an_empty_path():
    path = ibtree.beta_path(ibtree.Problem.from_occupancy([0.4]))
    assert path.beta_star == () and len(path.breakpoints) == 0
    assert path.at(3.0).n_leaves == 1 and path.node_table()[0].shape == (0, 2)


def test_levels_and_problem_give_the_same_path():
    problem = ibtree.Problem.from_occupancy(np.random.default_rng(3).random((9, 13)))
    from_problem = ibtree.beta_path(problem)
    from_levels = ibtree.beta_path(ibtree.compute_levels(problem))
    for mine, theirs in zip(from_problem.beta_star, from_levels.beta_star):
        np.testing.assert_array_equal(mine, theirs)


def test_node_table_lists_every_interior_node_of_the_complete_tree():
    problem = ibtree.Problem.from_occupancy(np.random.default_rng(4).random((5, 6)))
    path = ibtree.beta_path(problem)
    nodes, beta_star = path.node_table()
    # Depth 3; the nodes meeting the 5 x 6 grid: 1, ceil(5/4) * ceil(6/4) = 4, ceil(5/2) * ceil(6/2) = 9.
    assert nodes.shape == (1 + 4 + 9, 3)
    for (level, *index), value in zip(nodes.tolist(), beta_star.tolist()):
        assert path.beta_star[level][tuple(index)] == value


# -- budgets -------------------------------------------------------------------------------------------
def budget_cases():
    rng = np.random.default_rng(11)
    yield "random 16x16", ibtree.Problem.from_occupancy(rng.random((16, 16)))
    yield (
        "padded 13x10 with zero prior strip",
        ibtree.Problem.from_occupancy(
            rng.choice([0.0, 0.3, 1.0], size=(13, 10)),
            prior=np.where(np.arange(13)[:, None] < 2, 0.0, rng.random((13, 10))),
        ),
    )
    yield "3 classes 1-D", ibtree.Problem.from_conditional(rng.dirichlet([0.3] * 3, size=40))


@pytest.mark.parametrize("algorithm", sorted(SEARCHES))
@pytest.mark.parametrize("case", list(budget_cases()), ids=lambda case: case[0])
def test_budget_answers_are_the_best_among_the_breakpoints(case, algorithm):
    _name, problem = case
    levels = ibtree.compute_levels(problem)
    path = ibtree.beta_path(levels, algorithm=algorithm)
    search = SEARCHES[algorithm]
    table = path.breakpoints
    # Trees on offer: the root alone below the first breakpoint, then one per breakpoint.
    offered_leaves = [1] + table.n_leaves.tolist()
    offered_bits = [0.0] + table.I_TX.tolist()
    upper = table.beta.tolist() + [INF]  # the largest beta giving each offered tree

    for max_leaves in sorted({1, 2, 3, 5, 8, *offered_leaves, *(n + 1 for n in offered_leaves)}):
        tree = path.with_max_leaves(max_leaves)
        best = max(j for j, n in enumerate(offered_leaves) if n <= max_leaves)  # linear scan
        assert tree.n_leaves == offered_leaves[best] <= max_leaves
        assert tree.beta == upper[best]
        # The direct search at that beta gives this tree; just above it, too many leaves.
        if math.isinf(tree.beta):
            assert_same_tree(tree, search(levels, INF))
        else:
            np.testing.assert_array_equal(tree.leaves, search(levels, tree.beta * (1 - NEAR)).leaves)
            assert search(levels, tree.beta * (1 + NEAR)).n_leaves > max_leaves

    for max_bits in sorted({0.0, 0.5, *offered_bits, *(x * (1 + 1e-6) + 1e-9 for x in offered_bits)}):
        tree = path.with_max_bits(max_bits)
        best = max(j for j, x in enumerate(offered_bits) if x <= max_bits)
        assert tree.beta == upper[best]
        assert tree.I_TX <= max_bits * (1 + 1e-12)
        if not math.isinf(tree.beta):
            assert search(levels, tree.beta * (1 + NEAR)).I_TX > max_bits


def test_budget_input_errors():
    path = ibtree.beta_path(ibtree.Problem.from_occupancy([[0.0, 1.0], [0.2, 0.4]]))
    for bad in (0, -3, 1.5, True, "4", None):
        with pytest.raises(ibtree.InputError, match="max leaves"):
            path.with_max_leaves(bad)
    for bad in (-0.1, float("nan"), "1", None, False):
        with pytest.raises(ibtree.InputError, match="max bits"):
            path.with_max_bits(bad)
    with pytest.raises(ibtree.InputError, match="beta"):
        path.at(0)
    with pytest.raises(ibtree.InputError, match="algorithm"):
        ibtree.beta_path(path.levels, algorithm="exhaustive")
    assert path.with_max_leaves(np.int64(4)).n_leaves == 4
    assert path.with_max_bits(INF).n_leaves == 4


# -- brute force: every pruned tree of a tiny grid -------------------------------------------------------
ORACLE_MAPS = {
    "ramp 8x8": lambda rng: (np.clip((np.arange(8) / 7.0) ** 2 + 0.1 * rng.random((8, 8)), 0, 1), None),
    "blocks 8x8": lambda rng: (
        np.kron(rng.random((2, 2)), np.ones((4, 4))) * 0.8 + 0.2 * rng.random((8, 8)) ** 4,
        None,
    ),
    "obstacles 8x8": lambda rng: ((rng.random((8, 8)) < 0.2).astype(float), None),
    "padded 6x7, zero-prior row": lambda rng: (
        np.clip((np.arange(7) / 6.0) + 0.2 * rng.random((6, 7)), 0, 1),
        np.where(np.arange(6)[:, None] == 0, 0.0, 0.5 + rng.random((6, 7))),
    ),
    "1-D 16": lambda rng: (rng.random(16) ** 2, None),
}


@pytest.fixture(scope="module", params=sorted(ORACLE_MAPS))
def oracle(request):
    rng = np.random.default_rng(len(request.param))
    occupancy, prior = ORACLE_MAPS[request.param](rng)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    joint = padded_joint(problem)
    scores, rebuild = enumerate_trees(joint, problem.depth)
    return problem, scores, rebuild


def inside_leaf_count(leaves, problem) -> int:
    """Leaves with at least one cell in the original grid (padding leaves are not counted)."""
    return sum(
        all((i << (problem.depth - level)) < size for i, size in zip(index, problem.shape)) for level, *index in leaves
    )


def minimal_optimal(scores, beta, tol=1e-12) -> int:
    """The optimal tree at ``beta`` with the fewest leaves (the minimal optimum)."""
    values = scores[:, 0] - scores[:, 1] / beta
    candidates = np.flatnonzero(values >= values.max() - tol)
    return int(candidates[np.argmin(scores[candidates, 2])])


def encoder_lagrangian(problem, tree) -> float:
    joint = padded_joint(problem)[tuple(slice(0, s) for s in problem.shape)]
    info, cost = measures_from_encoder(joint, np.asarray(tree.encoder))
    return info if math.isinf(tree.beta) else info - cost / tree.beta


def test_breakpoints_are_exact_ties_of_the_brute_force_optimum(oracle):
    problem, scores, _rebuild = oracle
    table = ibtree.beta_path(problem).breakpoints
    assert len(table) >= 1
    info = [0.0] + table.I_TY.tolist()
    cost = [0.0] + table.I_TX.tolist()
    for j, beta in enumerate(table.beta):
        best = (scores[:, 0] - scores[:, 1] / beta).max()
        # At beta_j the trees below and above it are both optimal (the optimum's slope changes).
        assert math.isclose(info[j] - cost[j] / beta, best, rel_tol=1e-9, abs_tol=1e-12)
        assert math.isclose(info[j + 1] - cost[j + 1] / beta, best, rel_tol=1e-9, abs_tol=1e-12)


def test_max_leaves_against_brute_force(oracle):
    problem, scores, rebuild = oracle
    path = ibtree.beta_path(problem)
    most = path.at(INF).n_leaves
    for max_leaves in range(1, most + 2):
        tree = path.with_max_leaves(max_leaves)
        assert tree.n_leaves <= max_leaves
        # Optimal at the beta it reports, scored from its own encoder ...
        best = scores[:, 0] - (scores[:, 1] / tree.beta if math.isfinite(tree.beta) else 0)
        assert encoder_lagrangian(problem, tree) >= best.max() - 1e-12
        # ... and at any larger beta the minimal optimal tree has more than K leaves.
        if math.isfinite(tree.beta):
            for factor in (1 + 1e-6, 1.5, 10.0):
                above = rebuild(minimal_optimal(scores, tree.beta * factor))
                assert inside_leaf_count(above, problem) > max_leaves
            below = rebuild(minimal_optimal(scores, tree.beta * (1 - 1e-6)))
            assert inside_leaf_count(below, problem) == tree.n_leaves


def test_max_bits_against_brute_force(oracle):
    problem, scores, rebuild = oracle
    path = ibtree.beta_path(problem)
    h_x = path.at(INF).H_X
    for max_bits in np.linspace(0, h_x, 25):
        tree = path.with_max_bits(max_bits)
        joint = padded_joint(problem)[tuple(slice(0, s) for s in problem.shape)]
        _info, cost = measures_from_encoder(joint, np.asarray(tree.encoder))
        assert cost <= max_bits + 1e-12
        if math.isfinite(tree.beta):
            for factor in (1 + 1e-6, 2.0):
                above = minimal_optimal(scores, tree.beta * factor)
                assert scores[above, 1] > max_bits


# -- the pure-Python fallback ----------------------------------------------------------------------------
def test_without_numba_the_same_code_gives_the_same_path():
    occupancy = np.random.default_rng(5).random((6, 5)).round(2)
    beta_star_text, rows_text = run_without_numba(
        f"path = ibtree.beta_path(ibtree.Problem.from_occupancy(np.array({occupancy.tolist()})))\n"
        "print(json.dumps([level.tolist() for level in path.beta_star]))\n"
        "print(json.dumps(path.breakpoints.rows()))\n"
    )
    # Here the compiled kernels, also for a map this small (used once Numba is loaded).
    assert ibtree.core.kernels.KERNELS.compiled().with_numba
    path = ibtree.beta_path(ibtree.Problem.from_occupancy(occupancy))
    assert json.loads(beta_star_text) == json.loads(json.dumps([level.tolist() for level in path.beta_star]))
    assert json.loads(rows_text) == path.breakpoints.rows()


def test_small_maps_do_not_load_numba_and_large_ones_do():
    # Loading Numba costs about a second per process even with cached machine code: below
    # COMPILE_FROM nodes the same kernels run as Python.
    script = (
        "import sys, numpy as np, ibtree\n"
        "ibtree.beta_path(ibtree.Problem.from_occupancy(np.random.default_rng(0).random((40, 30))))\n"
        "print('numba' in sys.modules)\n"
        "ibtree.beta_path(ibtree.Problem.from_occupancy(np.random.default_rng(0).random((512, 512))))\n"
        "print('numba' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["False", "True"]
