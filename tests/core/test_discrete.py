"""Discrete maps kept as integers (``ibtree/core/discrete.py``): bool, grey-level and label
problems, and their bad input in one line."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from ibtree.core.problem import Problem


def test_discrete_problem_api():
    grid = np.array([[0, 255], [51, 102]], dtype=np.uint8)
    problem = Problem.from_occupancy(grid, levels=255)
    assert problem.n_classes == 2 and problem.discrete is not None
    np.testing.assert_array_equal(problem.occupancy, grid / 255.0)
    np.testing.assert_allclose(problem.joint_at(slice(None))[1], grid / 255.0 / 4, rtol=1e-15)
    labels = np.array([[0, 2, 2], [1, 0, 2]], dtype=np.uint16)
    problem = Problem.from_labels(labels, 3)
    assert problem.n_classes == 3 and problem.shape == (2, 3)
    np.testing.assert_array_equal(problem.conditional[:, 0, 1], [0.0, 0.0, 1.0])
    bits = Problem.from_occupancy(np.array([True, False, False, True]))
    assert bits.discrete.levels == 1
    np.testing.assert_array_equal(bits.occupancy, [1.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: Problem.from_labels(np.array([0, 3, 1]), 3), r"labels: class 3 at index \(1,\) outside 0 \.\. 2"),
        (lambda: Problem.from_labels(np.array([0.0, 1.0]), 2), "labels: expected integer class labels"),
        (lambda: Problem.from_labels(np.array([0, 1]), 1), "n_classes"),
        (
            lambda: Problem.from_occupancy(np.array([0, 300], dtype=np.uint16), levels=255),
            r"occupancy: level 300 at index \(1,\) above levels = 255",
        ),
        (
            lambda: Problem.from_occupancy(np.array([0.0, 0.5]), levels=255),
            "levels = 255 needs an unsigned integer grid",
        ),
        (lambda: Problem.from_occupancy(np.array([0, 1], dtype=np.uint8), levels=0), "levels"),
    ],
)
def test_discrete_input_errors(call, message):
    with pytest.raises(ibtree.InputError, match=message):
        call()
