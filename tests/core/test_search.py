"""Q-tree search and Greedy against a brute-force oracle and the paper's theorems."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import Phase, find, given, settings
from hypothesis import strategies as st
from scipy.stats import entropy

import ibtree
from oracle import encoder_from_leaves, enumerate_trees, measures_from_encoder, mutual_information_xy, padded_joint
from strategies import betas, problems

INF = float("inf")


def interior_set(tree) -> set[tuple[int, ...]]:
    return set(map(tuple, tree.interior.tolist()))


def lagrangian(info: float, cost: float, beta: float) -> float:
    return info if math.isinf(beta) else info - cost / beta


def encoder_measures(problem, tree):
    """(I(T;Y), H(T)) of ``tree`` computed from its encoder with scipy (no node sums)."""
    joint = padded_joint(problem)[tuple(slice(0, s) for s in problem.shape)]
    return measures_from_encoder(joint, np.asarray(tree.encoder))


# -- the brute-force oracle -----------------------------------------------------------------
def _graded_padded(rng):
    occupancy = rng.choice([0.0, 0.2, 0.5, 0.9], size=(7, 5))
    prior = rng.random(occupancy.shape)
    prior[0, :] = 0.0  # a zero-mass strip as well as the padding
    return ibtree.Problem.from_occupancy(occupancy, prior=prior)


def _three_classes(rng):
    # K = 3, a non-power-of-two shape and a zero-prior block: one-hot patches (homogeneous
    # blocks, exact ties) next to Dirichlet cells.
    conditional = np.eye(3)[np.kron(rng.integers(0, 3, size=(4, 4)), np.ones((2, 2), dtype=int))][:7, :6]
    conditional[4:, :3] = rng.dirichlet(np.ones(3), size=(3, 3))
    prior = rng.random((7, 6))
    prior[:2, 4:] = 0.0
    return ibtree.Problem.from_conditional(conditional, prior=prior)


ORACLE_MAPS = {
    "random 8x8": lambda rng: ibtree.Problem.from_occupancy(rng.random((8, 8))),
    "blocks 8x8": lambda rng: ibtree.Problem.from_occupancy(
        np.kron(rng.random((2, 2)) > 0.5, np.ones((4, 4))) * 0.9 + 0.05 * (rng.random((8, 8)) < 0.1)
    ),
    "sparse obstacles 8x8": lambda rng: ibtree.Problem.from_occupancy((rng.random((8, 8)) < 0.15).astype(float)),
    "graded 7x5 (padded)": _graded_padded,
    "3 classes 7x6 (padded, zero prior)": _three_classes,
}


@pytest.fixture(scope="module", params=sorted(ORACLE_MAPS))
def oracle_case(request):
    rng = np.random.default_rng(sorted(ORACLE_MAPS).index(request.param))
    problem = ORACLE_MAPS[request.param](rng)
    scores, rebuild = enumerate_trees(padded_joint(problem), problem.depth)
    return problem, scores, rebuild


def test_oracle_enumerates_every_pruned_tree_of_depth_three(oracle_case):
    _problem, scores, _rebuild = oracle_case
    assert scores.shape[0] == 83_522  # f(k) = 1 + f(k-1)**4, f(0) = 1


def test_oracle_scores_agree_with_encoders_of_rebuilt_trees(oracle_case):
    problem, scores, rebuild = oracle_case
    joint = padded_joint(problem)
    for j in np.random.default_rng(1).integers(0, scores.shape[0], size=25):
        encoder = encoder_from_leaves(rebuild(int(j)), problem.depth, problem.padded_shape)
        info, cost = measures_from_encoder(joint, encoder)
        assert info == pytest.approx(scores[j, 0], abs=1e-12)
        assert cost == pytest.approx(scores[j, 1], abs=1e-12)


@pytest.mark.parametrize("beta", [0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e5, INF])
def test_q_tree_search_reaches_the_brute_force_maximum(oracle_case, beta):
    problem, scores, _rebuild = oracle_case
    values = scores[:, 0] if math.isinf(beta) else scores[:, 0] - scores[:, 1] / beta
    best = values.max()
    tree = ibtree.q_tree_search(problem, beta)
    info, cost = encoder_measures(problem, tree)
    assert lagrangian(info, cost, beta) == pytest.approx(best, abs=1e-10)
    assert tree.lagrangian == pytest.approx(best, abs=1e-10)


@pytest.mark.parametrize("beta", [0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e5, INF])
def test_q_tree_search_is_the_minimal_optimum(oracle_case, beta):
    problem, scores, rebuild = oracle_case
    values = scores[:, 0] if math.isinf(beta) else scores[:, 0] - scores[:, 1] / beta
    optimal = values >= values.max() - 1e-10
    tree = ibtree.q_tree_search(problem, beta)
    # Leaves in the padding are not reported but do exist in the enumerated trees.
    fewest_nodes = scores[optimal, 2].min()
    n_children = 1 << problem.ndim
    total_leaves = 1 + (n_children - 1) * tree.interior.shape[0]
    assert total_leaves == fewest_nodes
    # The minimal optimum is unique, and it is the very tree Q-tree search returns: the same
    # leaves once those lying wholly in the padding are dropped.
    (minimal,) = np.flatnonzero(optimal & (scores[:, 2] == fewest_nodes))
    inside = [
        leaf
        for leaf in rebuild(int(minimal))
        if all((i << (problem.depth - leaf[0])) < n for i, n in zip(leaf[1:], problem.shape))
    ]
    assert sorted(inside) == sorted(map(tuple, tree.leaves.tolist()))


@pytest.mark.parametrize("beta", [0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e5, INF])
def test_greedy_does_not_beat_the_brute_force_maximum(oracle_case, beta):
    problem, scores, _rebuild = oracle_case
    values = scores[:, 0] if math.isinf(beta) else scores[:, 0] - scores[:, 1] / beta
    tree = ibtree.greedy_search(problem, beta)
    info, cost = encoder_measures(problem, tree)
    assert lagrangian(info, cost, beta) <= values.max() + 1e-12


@pytest.mark.parametrize(
    "shape, ndim_name",
    [
        ((16,), "1-D binary tree, depth 4"),
        ((4, 4, 4), "3-D octree, depth 2"),
        ((3, 4, 2), "3-D padded"),
        ((11,), "1-D padded, zero prior"),
        ((4, 3, 4), "3-D padded, zero prior"),
    ],
)
def test_q_tree_search_reaches_the_maximum_in_1d_and_3d(shape, ndim_name):
    rng = np.random.default_rng(len(ndim_name))
    prior = None
    if "zero prior" in ndim_name:
        prior = rng.random(shape)
        prior[:2] = 0.0  # a massless slab at the start of axis 0, besides the padding
    problem = ibtree.Problem.from_occupancy(rng.choice([0.0, 0.1, 0.7, 1.0], size=shape), prior=prior)
    scores, _rebuild = enumerate_trees(padded_joint(problem), problem.depth)
    for beta in (0.5, 2.0, 8.0, 40.0, 1e4, INF):
        values = scores[:, 0] if math.isinf(beta) else scores[:, 0] - scores[:, 1] / beta
        tree = ibtree.q_tree_search(problem, beta)
        info, cost = encoder_measures(problem, tree)
        assert lagrangian(info, cost, beta) == pytest.approx(values.max(), abs=1e-10)
        greedy = ibtree.greedy_search(problem, beta)
        info, cost = encoder_measures(problem, greedy)  # scored from its encoder, not its node sums
        assert lagrangian(info, cost, beta) <= values.max() + 1e-12


def test_greedy_can_be_strictly_worse_than_q_tree_search():
    # Two diagonal obstacles: no single split of the root pays at beta = 10, two levels do.
    occupancy = np.zeros((4, 4))
    occupancy[0, 0] = occupancy[3, 3] = 1.0
    problem = ibtree.Problem.from_occupancy(occupancy)
    greedy, qtree = ibtree.greedy_search(problem, 10), ibtree.q_tree_search(problem, 10)
    assert greedy.n_leaves == 1 and qtree.n_leaves == 10
    assert qtree.lagrangian > greedy.lagrangian + 0.1


# -- the paper's statements as properties ------------------------------------------------------
def _greedy_strictly_worse(problem, beta):
    levels = ibtree.compute_levels(problem)
    return ibtree.q_tree_search(levels, beta).lagrangian > ibtree.greedy_search(levels, beta).lagrangian + 1e-6


def _splits_through_a_massless_child(problem, beta):
    # An interior node of the optimum with a child of zero mass inside the grid (not padding).
    tree = ibtree.q_tree_search(problem, beta)
    p_x = np.array(problem.p_x)
    inside = np.zeros(problem.padded_shape, dtype=bool)
    inside[tuple(slice(0, n) for n in problem.shape)] = True
    for level, *index in tree.interior.tolist():
        size = 1 << (problem.depth - level - 1)
        for offset in itertools.product((0, 1), repeat=problem.ndim):
            block = tuple(slice((2 * i + o) * size, (2 * i + o + 1) * size) for i, o in zip(index, offset))
            if inside[block].all() and p_x[block].sum() == 0:
                return True
    return False


def _homogeneous_block_with_mass(problem, beta):
    levels = ibtree.compute_levels(problem)
    return any(((a == 0) & (b > 0)).any() for a, b in zip(levels.a[:-1], levels.b[:-1]))


STRATEGY_CASES = {
    "Greedy strictly worse than Q-tree search": _greedy_strictly_worse,
    "an optimum splitting next to a p(x) = 0 block": _splits_through_a_massless_child,
    "an informative K = 3 map in 3-D, padded": lambda problem, beta: (
        problem.n_classes == 3
        and problem.ndim == 3
        and problem.shape != problem.padded_shape
        and ibtree.q_tree_search(problem, beta).n_leaves > 2
    ),
    "an informative 1-D map, padded": lambda problem, beta: (
        problem.ndim == 1 and problem.shape != problem.padded_shape and ibtree.q_tree_search(problem, beta).n_leaves > 2
    ),
    "a homogeneous block with mass above the cells": _homogeneous_block_with_mass,
    "a partial tree: neither the root nor full resolution": lambda problem, beta: (
        1 < ibtree.q_tree_search(problem, beta).n_leaves < problem.n_cells // 2
    ),
}


@pytest.mark.parametrize("case", sorted(STRATEGY_CASES))
def test_the_random_maps_contain_the_cases_the_properties_are_about(case):
    # The properties below would pass vacuously if ``problems`` / ``betas`` never produced
    # these cases; ``find`` fails with NoSuchExample if they do not appear in 150 examples.
    predicate = STRATEGY_CASES[case]
    find(
        st.tuples(problems(), betas),
        lambda drawn: predicate(*drawn),
        settings=settings(max_examples=150, derandomize=True, database=None, phases=[Phase.generate]),
    )


@given(problem=problems(), beta=betas)
def test_greedy_tree_is_a_subtree_of_q_tree_search(problem, beta):
    levels = ibtree.compute_levels(problem)
    greedy = ibtree.greedy_search(levels, beta)
    qtree = ibtree.q_tree_search(levels, beta)
    assert interior_set(greedy) <= interior_set(qtree)
    assert qtree.lagrangian >= greedy.lagrangian - 1e-12


@given(problem=problems(), beta=betas, algorithm=st.sampled_from(["qtree", "greedy"]))
def test_node_sums_equal_the_measures_of_the_encoder(problem, beta, algorithm):
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    tree = search(problem, beta)
    info, cost = encoder_measures(problem, tree)
    assert tree.I_TY == pytest.approx(info, abs=1e-11)
    assert tree.I_TX == pytest.approx(cost, abs=1e-11)
    assert tree.lagrangian == pytest.approx(lagrangian(info, cost, beta), abs=1e-9)


@given(problem=problems(), beta=betas)
def test_data_processing_inequality(problem, beta):
    tree = ibtree.q_tree_search(problem, beta)
    joint = padded_joint(problem)
    assert tree.I_XY == pytest.approx(mutual_information_xy(joint), abs=1e-11)
    p_x = joint.sum(axis=-1).reshape(-1)
    assert tree.H_X == pytest.approx(entropy(p_x, base=2), abs=1e-11)
    assert tree.I_TY <= tree.I_XY + 1e-12
    assert tree.I_TX <= tree.H_X + 1e-12


@given(problem=problems(), low=betas, high=betas, algorithm=st.sampled_from(["qtree", "greedy"]))
def test_trees_are_nested_in_beta(problem, low, high, algorithm):
    low, high = sorted([low, high])
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    levels = ibtree.compute_levels(problem)
    small, large = search(levels, low), search(levels, high)
    assert interior_set(small) <= interior_set(large)
    assert small.n_leaves <= large.n_leaves


@given(problem=problems(), beta=betas, algorithm=st.sampled_from(["qtree", "greedy"]))
def test_zero_mass_blocks_are_never_expanded(problem, beta, algorithm):
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    tree = search(problem, beta)
    p_x = np.array(problem.p_x)
    for level, *index in tree.interior.tolist():
        size = 1 << (problem.depth - level)
        block = tuple(slice(i * size, (i + 1) * size) for i in index)
        assert p_x[block].sum() > 0


@given(problem=problems(), beta=betas)
def test_leaves_partition_the_grid(problem, beta):
    tree = ibtree.q_tree_search(problem, beta)
    lower, upper = tree.leaf_boxes()
    covered = np.zeros(problem.shape, dtype=int)
    for lo, hi in zip(lower, upper):
        covered[tuple(slice(a, b) for a, b in zip(lo, hi))] += 1
    assert (covered == 1).all()
    # The encoder agrees with the boxes.
    for number, (lo, hi) in enumerate(zip(lower, upper)):
        assert (tree.encoder[tuple(slice(a, b) for a, b in zip(lo, hi))] == number).all()
    assert tree.p_t.sum() == pytest.approx(1.0, abs=1e-12)


@given(
    shape=st.sampled_from([(16,), (8, 8), (5, 7), (4, 4, 4), (3, 2, 4)]),
    seed=st.integers(0, 2**32 - 1),
    algorithm=st.sampled_from(["qtree", "greedy"]),
)
def test_full_resolution_when_every_block_is_informative_at_beta_inf(shape, seed, algorithm):
    # Continuous random occupancies: no two sibling blocks have equal means (almost surely),
    # so every split gains. (Distinct cell values alone are not enough: the pairs (0.1, 0.9)
    # and (0.4, 0.6) have equal means and their parent's split gains nothing.)
    rng = np.random.default_rng(seed)
    occupancy = 0.02 + 0.96 * rng.random(shape)
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    tree = search(ibtree.Problem.from_occupancy(occupancy), INF)
    assert tree.n_leaves == tree.n_cells
    assert tree.I_TY == pytest.approx(tree.I_XY, abs=1e-12)


@given(
    shape=st.sampled_from([(1,), (16,), (8, 8), (5, 7), (4, 4, 4), (128, 128)]),
    value=st.sampled_from([0.0, 0.123456789, 0.5, 1 / 3, 1.0]),
    beta=betas,
    prior_kind=st.sampled_from(["uniform", "random"]),
    algorithm=st.sampled_from(["qtree", "greedy"]),
)
def test_constant_map_gives_the_root_alone(shape, value, beta, prior_kind, algorithm):
    prior = None if prior_kind == "uniform" else np.random.default_rng(0).random(shape)
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    tree = search(ibtree.Problem.from_occupancy(np.full(shape, value), prior=prior), beta)
    assert tree.n_leaves == 1 and tree.interior.shape[0] == 0
    assert tree.I_TY == 0.0 and tree.I_TX == 0.0 and tree.I_XY == 0.0


def test_constant_three_class_map_gives_the_root_alone():
    conditional = np.tile([0.2, 0.3, 0.5], (6, 6, 1))
    tree = ibtree.q_tree_search(ibtree.Problem.from_conditional(conditional), INF)
    assert tree.n_leaves == 1


def test_hand_computed_two_by_two_example():
    # Cells (uniform p(x) = 1/4): occupancies 0, 1, 0, 0. Splitting the root:
    # I(T;Y) = I(X;Y) = H(Y) = h(1/4) and I(T;X) = H(X) = 2 bits.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 10)
    h = -(0.25 * math.log2(0.25) + 0.75 * math.log2(0.75))
    assert tree.leaves.tolist() == [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    assert tree.I_TY == pytest.approx(h, abs=1e-15)
    assert tree.I_TX == pytest.approx(2.0, abs=1e-15)
    assert tree.lagrangian == pytest.approx(h - 0.2, abs=1e-15)
    # Below beta = 2 / h the split costs more than it gains: the root alone.
    assert ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 0.99 * 2 / h).n_leaves == 1
    assert ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 1.01 * 2 / h).n_leaves == 4


def test_three_class_map_splits_where_classes_differ():
    conditional = np.zeros((4, 4, 3))
    conditional[:2, :, 0] = 1.0
    conditional[2:, :2, 1] = 1.0
    conditional[2:, 2:, 2] = 1.0
    tree = ibtree.q_tree_search(ibtree.Problem.from_conditional(conditional), INF)
    assert tree.leaves.tolist() == [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    np.testing.assert_allclose(tree.p_y_given_t, [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    # I(T;Y) = H(Y) = H(1/2, 1/4, 1/4) = 1.5 bits: T determines Y.
    assert tree.I_TY == pytest.approx(1.5, abs=1e-15)


def test_non_power_of_two_shape_reports_no_padding_leaves():
    occupancy = np.random.default_rng(3).random((5, 3))
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), INF)
    assert tree.depth == 3 and tree.n_leaves == 15
    assert tree.encoder.shape == (5, 3)
    assert sorted(tree.encoder.reshape(-1).tolist()) == list(range(15))


@pytest.mark.parametrize("beta", [0, -1.0, float("nan"), "10", None, True])
def test_invalid_beta_is_rejected(beta):
    problem = ibtree.Problem.from_occupancy([0.0, 1.0])
    with pytest.raises(ibtree.InputError, match="beta"):
        ibtree.q_tree_search(problem, beta)
    with pytest.raises(ibtree.InputError, match="beta"):
        ibtree.greedy_search(problem, beta)


def test_search_does_not_mutate_the_levels():
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(np.random.default_rng(0).random((8, 8))))
    before = [a.copy() for a in levels.a]
    ibtree.q_tree_search(levels, INF)
    ibtree.greedy_search(levels, INF)
    for old, new in zip(before, levels.a):
        np.testing.assert_array_equal(old, new)
    assert not levels.a[0].flags.writeable


def test_compiled_q_pass_gives_the_numpy_values_bit_for_bit(monkeypatch):
    pytest.importorskip("numba")
    from ibtree.core import search
    from ibtree.core.kernels import KERNELS

    KERNELS.compiled()
    rng = np.random.default_rng(12)
    occupancy = np.clip(
        np.kron(rng.random((76, 65)), np.ones((8, 8)))[:601, :517] + 0.05 * rng.random((601, 517)), 0, 1
    )
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy, prior=rng.random((601, 517))))
    betas_here = (30.0, 300.0, 3000.0, 3e4, INF)
    compiled = [ibtree.q_tree_search(levels, beta) for beta in betas_here]
    monkeypatch.setattr(search, "_COMPILED_FROM", 1 << 62)  # the numpy expression everywhere
    plain = [ibtree.q_tree_search(levels, beta) for beta in betas_here]
    assert any(1 < tree.n_leaves < compiled[-1].n_leaves for tree in compiled)
    for mine, theirs in zip(compiled, plain):
        np.testing.assert_array_equal(mine.leaves, theirs.leaves)
        assert mine.I_TY == theirs.I_TY and mine.I_TX == theirs.I_TX
    path = ibtree.beta_path(levels)
    for beta in betas_here:
        np.testing.assert_array_equal(path.at(beta).leaves, ibtree.q_tree_search(levels, beta).leaves)
