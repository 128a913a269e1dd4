"""The grid an agent moves on (``ibtree/planning/grid.py``): shortest paths against a plain
Dijkstra, no corner cutting, traversable cells from the free threshold and the unknown policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridpaths import assert_valid_path, reference_distances
from handmade import random_grid
from ibtree.errors import InputError
from ibtree.io import MapData
from ibtree.planning.grid import GridGraph, traversable_cells


@settings(max_examples=120)
@given(st.integers(0, 2**31 - 1))
def test_full_grid_search_matches_a_plain_dijkstra(seed):
    occupancy, start, goal = random_grid(seed)
    free = occupancy < 0.5
    expected = reference_distances(free, start)[goal]
    length, cells = GridGraph(free).search(start, goal)
    if math.isinf(expected):
        assert math.isinf(length) and cells.shape == (0, 2)
    else:
        assert length == pytest.approx(expected, abs=1e-9)
        assert assert_valid_path(free, cells, start, goal) == pytest.approx(expected, abs=1e-9)


def test_a_diagonal_gap_is_not_a_passage():
    # Two obstacles touching at a corner: MovingAI forbids squeezing between them.
    free = np.array([[True, False], [False, True]])
    assert not GridGraph(free).reachable((0, 0), (1, 1))
    assert math.isinf(GridGraph(free).search((0, 0), (1, 1))[0])


def test_traversable_cells_follow_the_free_threshold_and_unknown_policy():
    occupancy = np.array([[0.0, 0.19, 0.2, 1.0]])
    ros = MapData(
        occupancy=occupancy, known=np.array([[True, True, True, False]]), meta={"format": "ros", "free_thresh": 0.196}
    )
    assert traversable_cells(ros).tolist() == [[True, True, False, False]]
    # The unknown cell (occupancy 0 as the reader leaves it) only when asked; a known cell
    # without weight (a prior's zero) is as traversable as any other.
    ros_unknown_free = MapData(
        occupancy=np.array([[0.0, 0.0, 0.0]]),
        p_x=np.array([[1.0, 0.0, 0.0]]),
        known=np.array([[True, False, True]]),
        meta={"format": "ros", "free_thresh": 0.196},
    )
    assert traversable_cells(ros_unknown_free).tolist() == [[True, False, True]]
    assert traversable_cells(ros_unknown_free, unknown_traversable=True).tolist() == [[True, True, True]]
    assert traversable_cells(MapData(occupancy=np.array([[0.49, 0.5]]))).tolist() == [[True, False]]
    with pytest.raises(InputError, match="K = 3"):
        traversable_cells(MapData(p_y_given_x=np.full((2, 2, 3), 1 / 3)))
