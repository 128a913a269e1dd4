"""Problem construction: padding, priors, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

import ibtree
import ibtree.cli
from datafiles import REPO_DATA
from handmade import unknown_by_hand
from ibtree.core.problem import Problem
from ibtree.export.image import UNKNOWN_RGB
from ibtree.export.rosmap import ros_map_image
from ibtree.io import read_map


@pytest.mark.parametrize(
    "shape, depth, padded",
    [
        ((1,), 0, (1,)),
        ((2,), 1, (2,)),
        ((5,), 3, (8,)),
        ((3, 7), 3, (8, 8)),
        ((128, 128), 7, (128, 128)),
        ((2, 3, 5), 3, (8, 8, 8)),
        ((1, 1), 0, (1, 1)),
    ],
)
def test_the_tree_covers_a_power_of_two_cube_but_nothing_is_padded(shape, depth, padded):
    problem = Problem.from_occupancy(np.full(shape, 0.5))
    assert problem.shape == shape
    assert problem.depth == depth
    assert problem.padded_shape == padded
    assert problem.joint.shape == shape + (2,)
    assert problem.conditional.shape == (2,) + shape and problem.weight.shape == shape
    assert problem.known.shape == shape and problem.known.dtype == bool and problem.known.all()


def test_joint_is_conditional_times_weight_and_sums_to_one():
    occupancy = np.random.default_rng(0).random((3, 5))
    prior = np.random.default_rng(1).random((3, 5))
    problem = Problem.from_occupancy(occupancy, prior=prior)
    joint = np.array(problem.joint)
    assert joint.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(joint[..., 1], occupancy * prior / prior.sum(), rtol=1e-15)
    np.testing.assert_allclose(joint[..., 0], (1 - occupancy) * prior / prior.sum(), rtol=1e-15)
    np.testing.assert_allclose(problem.conditional[1], occupancy, rtol=0)
    np.testing.assert_allclose(problem.weight, prior / prior.sum(), rtol=1e-15)
    uniform = Problem.from_occupancy(occupancy)
    np.testing.assert_allclose(uniform.weight, np.full((3, 5), 1 / 15), rtol=1e-15)


def test_conditional_is_renormalised_and_kept_for_zero_weight_cells():
    conditional = np.array([[0.2, 0.3, 0.5 + 1e-7], [1.0, 0.0, 0.0]])
    problem = Problem.from_conditional(conditional, prior=[1.0, 0.0])
    np.testing.assert_allclose(problem.conditional.sum(axis=0), 1.0, rtol=1e-15)
    np.testing.assert_allclose(problem.conditional[:, 0], conditional[0] / conditional[0].sum(), rtol=1e-15)
    assert problem.conditional[:, 1].tolist() == [1.0, 0.0, 0.0] and problem.weight.tolist() == [1.0, 0.0]


def test_known_mask_is_kept_read_only_and_validated():
    known = np.array([[True, False], [True, True]])
    problem = Problem.from_occupancy(np.full((2, 2), 0.5), known=known)
    assert problem.known.tolist() == known.tolist() and not problem.known.flags.writeable
    known[0, 0] = False  # a copy: the caller's array does not change the problem
    assert problem.known[0, 0]
    with pytest.raises(ibtree.InputError, match="known: shape"):
        Problem.from_conditional(np.full((2, 2, 2), 0.5), known=np.ones((2, 3), dtype=bool))
    with pytest.raises(ibtree.InputError, match="known: expected a bool"):
        Problem.from_occupancy(np.full((2, 2), 0.5), known=np.ones((2, 2)))


def test_prior_is_normalised_and_multiplies_the_conditional():
    occupancy = np.array([[0.2, 0.4], [0.6, 1.0]])
    prior = np.array([[1.0, 0.0], [2.0, 1.0]])
    joint = np.array(Problem.from_occupancy(occupancy, prior=prior).joint)
    np.testing.assert_allclose(joint[..., 1], occupancy * prior / 4)
    np.testing.assert_allclose(joint.sum(axis=-1), prior / 4)


def test_from_conditional_matches_from_occupancy_for_two_classes():
    occupancy = np.random.default_rng(1).random((6, 3))
    prior = np.random.default_rng(2).random((6, 3))
    a = Problem.from_occupancy(occupancy, prior=prior)
    b = Problem.from_conditional(np.stack([1 - occupancy, occupancy], axis=-1), prior=prior)
    np.testing.assert_allclose(a.joint, b.joint, rtol=1e-15, atol=1e-18)


def test_inputs_are_not_mutated_and_the_joint_is_read_only():
    occupancy = np.random.default_rng(0).random((4, 4))
    prior = np.ones((4, 4))
    saved = occupancy.copy(), prior.copy()
    problem = Problem.from_occupancy(occupancy, prior=prior)
    np.testing.assert_array_equal(occupancy, saved[0])
    np.testing.assert_array_equal(prior, saved[1])
    with pytest.raises(ValueError):
        problem.joint_by_class[0, 0, 0] = 1.0


def test_gaussian_prior_matches_scipy_density():
    shape, mean, cov = (20, 30), [12.0, 7.5], np.array([[10.0, 3.0], [3.0, 6.0]])
    rows, cols = np.meshgrid(np.arange(20), np.arange(30), indexing="ij")
    density = multivariate_normal(mean, cov).pdf(np.stack([rows, cols], axis=-1))
    np.testing.assert_allclose(ibtree.gaussian_prior(shape, mean, cov), density / density.sum(), rtol=1e-10)


def test_gaussian_prior_axis_convention_is_array_order():
    prior = ibtree.gaussian_prior((128, 128), [80, 63], 10 * np.eye(2))
    assert np.unravel_index(prior.argmax(), prior.shape) == (80, 63)
    prior3 = ibtree.gaussian_prior((8, 9, 10), [1, 2, 3], 0.5)
    assert np.unravel_index(prior3.argmax(), prior3.shape) == (1, 2, 3)


def test_uniform_prior_sums_to_one():
    prior = ibtree.uniform_prior((3, 7))
    assert prior.shape == (3, 7) and prior.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(prior, np.full((3, 7), 1 / 21), rtol=1e-15)
    # It is the default: passing it explicitly changes nothing.
    occupancy = np.random.default_rng(0).random((3, 7))
    np.testing.assert_allclose(
        Problem.from_occupancy(occupancy, prior=prior).joint,
        Problem.from_occupancy(occupancy).joint,
        rtol=1e-15,
        atol=0,
    )


@pytest.mark.parametrize(
    "values, message",
    [
        (np.array([0.5, np.nan]), "NaN or infinite value at index \\(1,\\)"),
        (np.array([[0.5, np.inf]]), "NaN or infinite"),
        (np.array([0.5, 1.5]), "outside \\[0, 1\\]"),
        (np.array([-0.1, 0.5]), "outside \\[0, 1\\]"),
        (np.float64(0.5), "0 dimensions"),
        (np.zeros((2, 2, 2, 2)), "got 4"),
        (np.zeros((0, 3)), "empty"),
        (np.array(["a", "b"]), "numeric"),
        (np.array([1 + 1j]), "complex"),
        (np.array([None, 1.0], dtype=object), "numeric"),
    ],
)
def test_bad_occupancy_is_rejected_with_a_message(values, message):
    with pytest.raises(ibtree.InputError, match=message):
        Problem.from_occupancy(values)


@pytest.mark.parametrize(
    "values, message",
    [
        (np.array([[0.5, 0.6]]), "sums to 1.1"),
        (np.array([[1.0]]), "K >= 2"),
        (np.array([0.5, 0.5]), "\\(\\*grid, K\\)"),
        (np.array([[0.5, np.nan]]), "NaN"),
        (np.array([[1.5, -0.5]]), "outside"),
    ],
)
def test_bad_conditional_is_rejected_with_a_message(values, message):
    with pytest.raises(ibtree.InputError, match=message):
        Problem.from_conditional(values)


@pytest.mark.parametrize(
    "prior, message",
    [
        (np.array([1.0, -1.0]), "negative weight"),
        (np.zeros(2), "all weights are zero"),
        (np.ones(3), "does not match"),
        (np.array([1.0, np.nan]), "NaN"),
    ],
)
def test_bad_prior_is_rejected_with_a_message(prior, message):
    with pytest.raises(ibtree.InputError, match=message):
        Problem.from_occupancy(np.array([0.1, 0.2]), prior=prior)


@pytest.mark.parametrize(
    "mean, cov, message",
    [
        ([1.0], 1.0, "expected 2 values"),
        ([1.0, 1.0], -1.0, "positive definite"),
        ([1.0, 1.0], [[1.0, 2.0], [0.0, 1.0]], "symmetric"),
        ([1.0, np.nan], 1.0, "NaN"),
    ],
)
def test_bad_gaussian_prior_is_rejected(mean, cov, message):
    with pytest.raises(ibtree.InputError, match=message):
        ibtree.gaussian_prior((4, 4), mean, cov)


def test_input_error_messages_are_one_line():
    with pytest.raises(ibtree.InputError) as caught:
        Problem.from_occupancy(np.array([[0.5, 7.0]]))
    assert "\n" not in str(caught.value)


def test_prior_whose_sum_overflows_is_still_normalised():
    prior = np.array([1e308, 1e308, 0.0, 5e307])
    problem = Problem.from_occupancy(np.full(4, 0.5), prior=prior)
    np.testing.assert_allclose(problem.weight, [0.4, 0.4, 0.0, 0.2], rtol=1e-15)


# -- a problem from occupancy keeps p(y=1|x) alone ------------------------------------------------
def test_occupancy_is_a_read_only_copy_and_defines_the_conditional_on_first_read():
    from ibtree.core.deferred import Deferred, stored

    occupancy = np.random.default_rng(4).random((5, 6))
    problem = Problem.from_occupancy(occupancy)
    assert isinstance(stored(problem, "conditional"), Deferred)  # nothing built yet
    assert problem.n_classes == 2
    occupancy_before = occupancy.copy()
    occupancy[0, 0] = 0.123  # a copy: the caller's array does not change the problem
    assert problem.occupancy[0, 0] == occupancy_before[0, 0] and not problem.occupancy.flags.writeable
    conditional = problem.conditional
    assert not conditional.flags.writeable and problem.conditional is conditional  # built once
    np.testing.assert_array_equal(conditional[1], occupancy_before)
    np.testing.assert_array_equal(conditional[0], np.subtract(1.0, occupancy_before))
    # A read-only C-contiguous float64 array (a memory map opened read-only, say) is kept
    # as it is; a read-only one of another layout is copied.
    frozen = occupancy_before.copy()
    frozen.flags.writeable = False
    assert Problem.from_occupancy(frozen).occupancy is frozen
    assert not np.shares_memory(Problem.from_occupancy(frozen.T).occupancy, frozen)


def test_levels_and_searches_never_build_the_conditional_of_an_occupancy_map():
    from ibtree.core.deferred import Deferred, stored

    rng = np.random.default_rng(5)
    occupancy = np.where(rng.random((40, 24)) < 0.5, 0.0, rng.random((40, 24)))
    problem = Problem.from_occupancy(occupancy, prior=rng.random((40, 24)), known=rng.random((40, 24)) < 0.9)
    levels = ibtree.compute_levels(problem)
    ibtree.q_tree_search(levels, 50.0)
    ibtree.greedy_search(levels, 50.0)
    ibtree.beta_path(levels).at(50.0)
    assert isinstance(stored(problem, "conditional"), Deferred)


@pytest.mark.parametrize("prior", [None, "random"])
def test_cells_of_p_x_y_and_p_y_given_x_by_index_match_the_whole_arrays(prior):
    rng = np.random.default_rng(6)
    occupancy = rng.random((4, 5, 3))
    weights = rng.random((4, 5, 3)) if prior else None
    classes = np.stack([1.0 - occupancy, occupancy], axis=-1)
    expected_joint = classes * (weights / weights.sum() if prior else np.full((4, 5, 3), 1 / 60))[..., None]
    flat = np.array([59, 0, 17, 17, 33])
    for problem in (Problem.from_occupancy(occupancy, prior=weights), Problem.from_conditional(classes, prior=weights)):
        np.testing.assert_allclose(problem.joint_of_cells(flat), expected_joint.reshape(-1, 2)[flat].T, rtol=1e-15)
        np.testing.assert_allclose(problem.conditional_at(slice(1, 3)), np.moveaxis(classes[1:3], -1, 0), rtol=1e-15)
        np.testing.assert_allclose(problem.joint_at(slice(1, 3)), np.moveaxis(expected_joint[1:3], -1, 0), rtol=1e-15)
        np.testing.assert_allclose(
            problem.joint_at((slice(None), 2)), np.moveaxis(expected_joint[:, 2], -1, 0), rtol=1e-15
        )
        mask = occupancy > 0.5
        np.testing.assert_allclose(problem.conditional_at(mask), classes[mask].T, rtol=1e-15)


def test_truncated_gaussian_keeps_the_cells_exactly_on_the_cut_off():
    # Covariance 10 I, 3 deviations: d2 = (di^2 + dj^2) / 10 is exactly 9 at (+-9, +-3) and
    # (+-3, +-9) from the mean; those 8 cells are within the cut-off, the next ones out not.
    prior = ibtree.gaussian_prior((40, 40), [20, 20], 10.0, truncate=3)
    rows, columns = np.indices((40, 40))
    squared = ((rows - 20) ** 2 + (columns - 20) ** 2) / 10
    assert (squared == 9).sum() == 8
    np.testing.assert_array_equal(prior > 0, squared <= 9)
    density = np.where(squared <= 9, np.exp(-squared / 2), 0.0)
    np.testing.assert_allclose(prior, density / density.sum(), rtol=1e-12, atol=0)


def test_an_unknown_cell_keeps_its_weight_under_uncertain_but_stays_unknown():
    path = REPO_DATA / "ros" / "turtlebot3_world.yaml"
    unknown = unknown_by_hand(path)
    data = read_map(path, unknown="uncertain")
    problem = ibtree.Problem.from_map(data)
    assert (problem.weight > 0).all()  # every cell weighs: the search sees p = 1/2 there
    np.testing.assert_array_equal(problem.known, ~unknown)
    tree = ibtree.q_tree_search(problem, math.inf)
    np.testing.assert_array_equal(ros_map_image(tree) == 255, unknown)
    image = ibtree.render_image(tree, borders=False)
    np.testing.assert_array_equal((image == UNKNOWN_RGB[0]).all(axis=-1), unknown)


def test_problem_known_is_checked_and_independent_of_the_weight():
    problem = ibtree.Problem.from_occupancy([[0.0, 1.0]], prior=[[0.0, 1.0]], known=[[True, False]])
    assert problem.known.tolist() == [[True, False]] and problem.weight.tolist() == [[0.0, 1.0]]
    assert not problem.known.flags.writeable
    with pytest.raises(ibtree.InputError, match="known: shape"):
        ibtree.Problem.from_occupancy([[0.0, 1.0]], known=[True, False])
    with pytest.raises(ibtree.InputError, match="bool"):
        ibtree.Problem.from_occupancy([0.0, 1.0], known=[0.5, 1.0])
