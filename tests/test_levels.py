"""Node quantities a(t), b(t) against direct entropies (scipy) and dit."""

from __future__ import annotations

import itertools
import math

import dit
import numpy as np
import pytest
from hypothesis import given
from scipy.spatial.distance import jensenshannon
from scipy.stats import entropy

import ibtree
from ibtree.levels import ZERO_TOLERANCE, compute_levels
from oracle import block_sums, mutual_information_xy
from strategies import problems


@given(problem=problems())
def test_a_and_b_match_weighted_jensen_shannon_and_split_entropy(problem):
    """a(t) = p(t) JS_Pi(p(y|c)) and b(t) = p(t) H(Pi), computed directly per node."""
    levels = compute_levels(problem)
    joint = np.array(problem.joint)
    for level in range(problem.depth):
        parents = block_sums(joint, problem.depth, level)
        children = block_sums(joint, problem.depth, level + 1)
        for index in itertools.product(range(1 << level), repeat=problem.ndim):
            kids = np.array([
                children[tuple(2 * i + o for i, o in zip(index, off))]
                for off in itertools.product((0, 1), repeat=problem.ndim)
            ])
            p_t = parents[index].sum()
            if p_t == 0:
                expected_a = expected_b = 0.0
            else:
                weights = kids.sum(axis=1) / p_t
                cond = kids[weights > 0] / kids[weights > 0].sum(axis=1, keepdims=True)
                mixture = weights[weights > 0] @ cond
                # JS_Pi = H(mixture) - sum_i Pi_i H(p_i)
                js = entropy(mixture, base=2) - sum(
                    w * entropy(c, base=2) for w, c in zip(weights[weights > 0], cond)
                )
                expected_a = p_t * js
                expected_b = p_t * entropy(weights, base=2)
            assert levels.a[level][index] == pytest.approx(expected_a, abs=1e-12)
            assert levels.b[level][index] == pytest.approx(expected_b, abs=1e-12)
            assert levels.a[level][index] >= 0 and levels.b[level][index] >= 0


def test_two_children_a_matches_scipy_jensen_shannon_distance():
    # Two cells, equal weights: a(root) = JS divergence = jensenshannon(...)**2 in bits.
    problem = ibtree.Problem.from_conditional([[0.9, 0.1], [0.3, 0.7]])
    levels = compute_levels(problem)
    js = jensenshannon([0.9, 0.1], [0.3, 0.7], base=2) ** 2
    assert levels.a[0][0] == pytest.approx(js, abs=1e-14)
    assert levels.b[0][0] == pytest.approx(1.0, abs=1e-15)


@given(problem=problems())
def test_totals_are_mutual_information_and_entropy_of_the_prior(problem):
    levels = compute_levels(problem)
    joint = np.array(problem.joint)
    assert levels.mutual_information == pytest.approx(mutual_information_xy(joint), abs=1e-11)
    assert levels.entropy == pytest.approx(entropy(joint.sum(axis=-1).reshape(-1), base=2), abs=1e-11)


@pytest.mark.parametrize("seed", range(5))
def test_mutual_information_agrees_with_dit(seed):
    rng = np.random.default_rng(seed)
    conditional = rng.dirichlet(np.ones(3), size=(4, 4))
    prior = rng.random((4, 4))
    problem = ibtree.Problem.from_conditional(conditional, prior=prior)
    joint = np.array(problem.joint).reshape(-1, 3)
    outcomes = [(x, y) for x in range(16) for y in range(3)]
    distribution = dit.Distribution(outcomes, joint.reshape(-1).tolist())
    expected = dit.shannon.mutual_information(distribution, [0], [1])
    assert compute_levels(problem).mutual_information == pytest.approx(expected, abs=1e-10)
    assert compute_levels(problem).entropy == pytest.approx(dit.shannon.entropy(distribution, [0]), abs=1e-10)


def test_homogeneous_blocks_have_exactly_zero_a_despite_rounding():
    # 1/3 and a prior with awkward weights make the phi sums disagree in the last bits.
    occupancy = np.full((64, 64), 1 / 3)
    prior = np.random.default_rng(0).random((64, 64)) + 0.1
    levels = compute_levels(ibtree.Problem.from_occupancy(occupancy, prior=prior))
    assert all((a == 0).all() for a in levels.a)
    assert all((b > 0).all() for b in levels.b)


def test_zero_mass_nodes_give_exactly_zero():
    prior = np.zeros((8, 8))
    prior[:2, :2] = 1.0
    levels = compute_levels(ibtree.Problem.from_occupancy(np.random.default_rng(0).random((8, 8)), prior=prior))
    # Every level-2 node but (0, 0) holds no mass: exactly 0, not a rounding residue.
    massless = np.ones((4, 4), dtype=bool)
    massless[0, 0] = False
    assert (levels.a[2][massless] == 0).all() and (levels.b[2][massless] == 0).all()
    assert levels.a[2][0, 0] > 0 and levels.b[2][0, 0] == pytest.approx(2.0, abs=1e-15)  # 4 equal cells
    # Level 1 and the root: the mass sits in one child, so splitting gains and costs nothing.
    assert (levels.a[1] == 0).all() and (levels.b[1] == 0).all()
    assert levels.a[0][0, 0] == 0.0 and levels.b[0][0, 0] == 0.0


def test_tolerance_is_tiny_relative_to_real_information():
    # A genuine but small difference (1e-6 in occupancy) is kept.
    occupancy = np.full((2,), 0.5)
    occupancy[1] += 1e-6
    a = compute_levels(ibtree.Problem.from_occupancy(occupancy)).a[0][0]
    # Second-order expansion of the equal-weight JS divergence around p(y) = (1/2, 1/2):
    # JS ~ (1/8) sum_y delta_y**2 / p_y / ln 2 = delta**2 / (2 ln 2), and p(root) = 1.
    expected = (1e-6) ** 2 / (2 * math.log(2))
    assert a == pytest.approx(expected, rel=1e-3)
    assert ZERO_TOLERANCE <= 1e-12


def test_levels_shapes_and_single_cell():
    levels = compute_levels(ibtree.Problem.from_occupancy(np.zeros((5, 6, 7))))
    assert [a.shape for a in levels.a] == [(1, 1, 1), (2, 2, 2), (4, 4, 4)]
    assert [m.shape for m in levels.mass] == [(2, 1, 1, 1), (2, 2, 2, 2), (2, 4, 4, 4), (2, 8, 8, 8)]
    single = compute_levels(ibtree.Problem.from_occupancy([0.3]))
    assert single.a == () and single.mutual_information == 0.0
    tree = ibtree.q_tree_search(single, float("inf"))
    assert tree.n_leaves == 1 and tree.p_y_given_t.tolist() == [[0.7, 0.3]]


def test_no_warnings_with_zeros_everywhere(recwarn):
    compute_levels(ibtree.Problem.from_occupancy(np.zeros((16, 16)), prior=np.eye(16)))
    assert len(recwarn) == 0


def test_phi_equals_scipy_xlogy_to_a_few_ulp_and_is_exact_at_zero(recwarn):
    from scipy.special import xlogy

    from ibtree.levels import _phi

    values = np.concatenate([[0.0, 1.0, 5e-324, 1e-300], np.random.default_rng(0).random(10_000) ** 8])
    expected = xlogy(values, values)
    got = _phi(values)
    assert got[0] == 0.0 and got[1] == 0.0
    np.testing.assert_allclose(got, expected, rtol=8 * np.finfo(float).eps, atol=0)
    assert len(recwarn) == 0
