"""Checks on a live update's patch (``ibtree/live/patches.py``): a bad patch, known mask or prior
is refused in one line and the live state is unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from handmade import assert_fresh
from ibtree import InputError, Problem
from ibtree.live import LiveAbstraction
from ibtree.live.patches import changed_cells


@pytest.mark.parametrize(
    "corner, patch, message",
    [
        ((3, 0), np.zeros((2, 2)), "outside the grid"),
        ((0, -1), np.zeros((2, 2)), "outside the grid"),
        ((0, 0), np.zeros(2), "2 dimensions"),
        ((0, 0), np.full((1, 1), 1.5), "not a probability"),
        ((0, 0), np.array([[0.5, np.nan]]), "not a probability"),
        ((0, 0), np.array([[-0.1]]), "not a probability"),
        ((0,), np.zeros((1, 1)), "2 integers"),
    ],
)
def test_a_bad_patch_is_refused_and_changes_nothing(corner, patch, message):
    occupancy = np.array([[0.0, 0.2, 0.9], [0.1, 0.0, 1.0], [0.7, 0.7, 0.0], [0.0, 0.5, 0.5]])
    live = LiveAbstraction(Problem.from_occupancy(occupancy), beta=30)
    before = live.abstraction
    with pytest.raises(InputError, match=message):
        live.update(corner, patch)
    assert (live.abstraction.leaves == before.leaves).all()
    assert (live.problem.occupancy == occupancy).all()
    assert_fresh(live)


def test_a_patch_taking_away_all_weight_is_refused():
    live = LiveAbstraction.from_occupancy(np.zeros((2, 2)), np.array([[1.0, 0.0], [0.0, 0.0]]), beta=5)
    with pytest.raises(InputError, match="weight"):
        live.update((0, 0), np.zeros((1, 1)), prior=np.zeros((1, 1)))
    assert live.prior_total == 1.0
    assert_fresh(live)


def test_a_bad_known_patch_or_prior_is_refused():
    live = LiveAbstraction(Problem.from_occupancy(np.zeros((4, 4))), beta=5)
    with pytest.raises(InputError, match="known"):
        live.update((0, 0), np.zeros((2, 2)), known=np.ones((2, 2)))
    with pytest.raises(InputError, match="prior"):
        live.update((0, 0), np.zeros((2, 2)), prior=-np.ones((2, 2)))


def test_changed_cells_are_those_whose_values_or_weights_differ():
    now = np.array([[0.0, 0.5, 1.0]])
    new = np.array([[0.0, 0.25, 1.0]])
    assert changed_cells(now, new, None, None, classes=False)[..., 0].tolist() == [[False, True, False]]
    weights, prior = np.array([[1.0, 1.0, 1.0]]), np.array([[1.0, 1.0, 0.0]])
    assert changed_cells(now, new, weights, prior, classes=False)[..., 0].tolist() == [[False, True, True]]
    # K classes: a cell changes if any class's p(y|x) does; the class axis goes first.
    three = np.stack([1.0 - now, now, np.zeros_like(now)])
    other = three.copy()
    other[2, 0, 0], other[0, 0, 0] = 0.5, 0.5
    assert changed_cells(three, other, None, None, classes=True)[..., 0].tolist() == [[True, False, False]]
