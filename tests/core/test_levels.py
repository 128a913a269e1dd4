"""Node quantities a(t), b(t) against direct entropies (scipy) and dit."""

from __future__ import annotations

import itertools
import math

import dit
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.distance import jensenshannon
from scipy.stats import entropy

import ibtree
from ibtree.core.levels import ZERO_TOLERANCE, compute_levels
from ibtree.core.problem import Problem
from oracle import block_sums, mutual_information_xy, padded_joint
from strategies import betas, problems


@given(problem=problems())
def test_a_and_b_match_weighted_jensen_shannon_and_split_entropy(problem):
    """a(t) = p(t) JS_Pi(p(y|c)) and b(t) = p(t) H(Pi), computed directly per node."""
    levels = compute_levels(problem)
    joint = padded_joint(problem)
    for level in range(problem.depth):
        parents = block_sums(joint, problem.depth, level)
        children = block_sums(joint, problem.depth, level + 1)
        size = 2 ** (problem.depth - level)
        # Only the nodes meeting the grid exist; those of the cube that do not hold no mass.
        assert levels.a[level].shape == tuple(math.ceil(s / size) for s in problem.shape)
        assert levels.mass[level].shape == (problem.n_classes,) + levels.a[level].shape
        for index in itertools.product(range(1 << level), repeat=problem.ndim):
            if any(i * size >= s for i, s in zip(index, problem.shape)):
                assert parents[index].sum() == 0
                continue
            np.testing.assert_allclose(
                levels.mass[level][(slice(None),) + index], parents[index], rtol=1e-12, atol=1e-18
            )
            kids = np.array(
                [
                    children[tuple(2 * i + o for i, o in zip(index, off))]
                    for off in itertools.product((0, 1), repeat=problem.ndim)
                ]
            )
            p_t = parents[index].sum()
            if p_t == 0:
                expected_a = expected_b = 0.0
            else:
                weights = kids.sum(axis=1) / p_t
                cond = kids[weights > 0] / kids[weights > 0].sum(axis=1, keepdims=True)
                mixture = weights[weights > 0] @ cond
                # JS_Pi = H(mixture) - sum_i Pi_i H(p_i)
                js = entropy(mixture, base=2) - sum(w * entropy(c, base=2) for w, c in zip(weights[weights > 0], cond))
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
    joint = padded_joint(problem)
    assert levels.mutual_information == pytest.approx(mutual_information_xy(joint), abs=1e-11)
    assert levels.entropy == pytest.approx(entropy(joint.sum(axis=-1).reshape(-1), base=2), abs=1e-11)


@pytest.mark.parametrize("seed", range(5))
def test_mutual_information_agrees_with_dit(seed):
    rng = np.random.default_rng(seed)
    conditional = rng.dirichlet(np.ones(3), size=(4, 4))
    prior = rng.random((4, 4))
    problem = ibtree.Problem.from_conditional(conditional, prior=prior)
    joint = padded_joint(problem).reshape(-1, 3)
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
    # Cropped to the nodes meeting the 5 x 6 x 7 grid: ceil(5/2), ceil(6/2), ceil(7/2) at level 2.
    assert [a.shape for a in levels.a] == [(1, 1, 1), (2, 2, 2), (3, 3, 4)]
    assert [m.shape for m in levels.mass] == [(2, 1, 1, 1), (2, 2, 2, 2), (2, 3, 3, 4), (2, 5, 6, 7)]
    single = compute_levels(ibtree.Problem.from_occupancy([0.3]))
    assert single.a == () and single.mutual_information == 0.0
    tree = ibtree.q_tree_search(single, float("inf"))
    assert tree.n_leaves == 1 and tree.p_y_given_t.tolist() == [[0.7, 0.3]]


def test_no_warnings_with_zeros_everywhere(recwarn):
    compute_levels(ibtree.Problem.from_occupancy(np.zeros((16, 16)), prior=np.eye(16)))
    assert len(recwarn) == 0


def test_a_thin_map_allocates_what_its_cells_need():
    # 3 x 2049 has depth 12: padded, every level would be up to 4096 x 4096 (256 MiB of p(x, y)).
    problem = ibtree.Problem.from_occupancy(np.random.default_rng(0).random((3, 2049)))
    levels = compute_levels(problem)
    expected = [(-(-3 // 2 ** (12 - k)), -(-2049 // 2 ** (12 - k))) for k in range(12)]
    assert problem.depth == 12 and [a.shape for a in levels.a] == expected
    assert expected[:3] == [(1, 1), (1, 2), (1, 3)] and expected[-1] == (2, 1025)
    stored = sum(array.nbytes for array in (*levels.mass, *levels.a, *levels.b))
    assert stored < 4 * problem.joint_by_class.nbytes  # the levels above the cells add < 1x
    assert problem.conditional.shape == (2, 3, 2049) and problem.joint_by_class.shape == (2, 3, 2049)


def embedded(problem: Problem) -> Problem:
    """The same p(y|x), p(x) written into the cube of side 2**depth, zero weight outside.

    Built with the dataclass constructor so that the cells' numbers are bit for bit the
    problem's own (a constructor would renormalise the prior over a differently shaped sum).
    Outside the grid p(y|x) is uniform (any distribution: its weight is 0).
    """
    side = 1 << problem.depth
    cube = (side,) * problem.ndim
    inside = tuple(slice(0, s) for s in problem.shape)
    conditional = np.full((problem.n_classes,) + cube, 1.0 / problem.n_classes)
    conditional[(slice(None),) + inside] = problem.conditional
    weight = np.zeros(cube)
    weight[inside] = problem.weight
    return Problem(
        shape=cube, depth=problem.depth, conditional=conditional, weight=weight, known=np.ones(cube, dtype=bool)
    )


def inside_rows(tree, shape) -> np.ndarray:
    """Rows of ``tree.leaves`` whose node has a cell of the grid ``shape``."""
    size = 1 << (tree.depth - tree.leaves[:, 0])
    return ((tree.leaves[:, 1:] * size[:, None]) < np.asarray(shape)).all(axis=1)


def assert_same_tree(cropped, padded, shape):
    keep = inside_rows(padded, shape)
    np.testing.assert_array_equal(cropped.leaves, padded.leaves[keep])
    np.testing.assert_allclose(cropped.p_t, padded.p_t[keep], rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(cropped.p_y_given_t, padded.p_y_given_t[keep], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(
        cropped.encoder,
        np.unique(padded.encoder[tuple(slice(0, s) for s in shape)], return_inverse=True)[1].reshape(shape),
    )
    for name in ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian"):
        assert getattr(cropped, name) == pytest.approx(getattr(padded, name), rel=1e-12, abs=1e-13), name
    # Interior nodes of the padded tree all meet the grid: zero-mass nodes are never expanded.
    np.testing.assert_array_equal(cropped.interior, padded.interior)


@given(problem=problems(), beta=betas)
def test_searches_equal_the_zero_prior_cube(problem, beta):
    cube = embedded(problem)
    for search in (ibtree.q_tree_search, ibtree.greedy_search):
        assert_same_tree(search(problem, beta), search(cube, beta), problem.shape)


@given(problem=problems(), algorithm=st.sampled_from(["qtree", "greedy"]))
def test_beta_path_equals_the_zero_prior_cube(problem, algorithm):
    path = ibtree.beta_path(problem, algorithm=algorithm)
    reference = ibtree.beta_path(embedded(problem), algorithm=algorithm)
    for level, values in enumerate(path.beta_star):
        crop = reference.beta_star[level][tuple(slice(0, s) for s in values.shape)]
        np.testing.assert_allclose(values, crop, rtol=1e-12)
        # The cube's nodes that hold no cell are never expanded.
        outside = np.ones(reference.beta_star[level].shape, dtype=bool)
        outside[tuple(slice(0, s) for s in values.shape)] = False
        assert np.isinf(reference.beta_star[level][outside]).all()
    np.testing.assert_allclose(path.breakpoints.beta, reference.breakpoints.beta, rtol=1e-12)
    np.testing.assert_allclose(path.breakpoints.I_TX, reference.breakpoints.I_TX, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(path.breakpoints.I_TY, reference.breakpoints.I_TY, rtol=1e-12, atol=1e-13)
    # The cropped path counts the leaves that meet the grid; count them in the cube's trees.
    for j in range(len(path.breakpoints)):
        above = path.breakpoints.beta[j + 1] if j + 1 < len(path.breakpoints) else math.inf
        tree = reference.at(above if math.isfinite(above) else math.inf)
        assert path.breakpoints.n_leaves[j] == inside_rows(tree, problem.shape).sum()


@pytest.mark.parametrize("shape", [(3, 37), (37, 3), (5, 6, 7), (2, 9, 3), (13,), (1, 17)])
def test_thin_and_odd_maps_equal_the_zero_prior_cube(shape):
    rng = np.random.default_rng(len(shape) * 100 + shape[0])
    occupancy = np.kron(rng.random(tuple(-(-s // 2) for s in shape)) < 0.4, np.ones((2,) * len(shape)))
    occupancy = np.clip(occupancy[tuple(slice(0, s) for s in shape)] + 0.1 * rng.random(shape), 0, 1)
    problem = Problem.from_occupancy(occupancy, prior=rng.random(shape) + 0.2)
    cube = embedded(problem)
    path, reference = ibtree.beta_path(problem), ibtree.beta_path(cube)
    assert len(path.breakpoints) > 2
    for beta in [*path.breakpoints.beta[1:] * (1 + 1e-9), 3.0, 50.0, math.inf]:
        assert_same_tree(ibtree.q_tree_search(problem, beta), ibtree.q_tree_search(cube, beta), shape)
        assert_same_tree(path.at(beta), reference.at(beta), shape)
        assert_same_tree(ibtree.greedy_search(problem, beta), ibtree.greedy_search(cube, beta), shape)
