"""The wavefront's paths against a heap Dijkstra by hand (``gridpaths``) and scipy's labels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from gridpaths import assert_valid_path, reference_distances
from handmade import random_grid
from ibtree.planning.wavefront import legal_moves, wavefront_path


def padded(free: np.ndarray) -> np.ndarray:
    out = np.zeros((free.shape[0] + 2, free.shape[1] + 2), dtype=bool)
    out[1:-1, 1:-1] = free
    return out


@pytest.mark.parametrize("seed", range(60))
def test_shortest_exactly_when_reachable_with_valid_moves(seed):
    occupied, start, goal = random_grid(seed)
    free = ~occupied
    optimal = reference_distances(free, start)[goal]
    labels, _ = ndimage.label(free)
    assert math.isfinite(optimal) == (labels[start] == labels[goal])
    cells = wavefront_path(padded(free), (start[0] + 1, start[1] + 1), (goal[0] + 1, goal[1] + 1))
    if not math.isfinite(optimal):
        assert cells.shape == (0, 2)
        return
    length = assert_valid_path(free, cells - 1, start, goal)
    assert length == pytest.approx(optimal, abs=1e-9)


def test_legal_moves_by_hand():
    free = padded(np.array([[True, True, False], [True, True, True]]))
    moves = legal_moves(free)
    # Cell (0, 0): down, right and down-right; cell (1, 2): left only (up is blocked, and the
    # diagonal up-left passes the blocked (0, 2)); a blocked cell has no moves.
    assert int(moves[1, 1]) == (1 << 1) | (1 << 3) | (1 << 7)
    assert int(moves[2, 3]) == 1 << 2
    assert int(moves[1, 3]) == 0


def test_a_path_longer_than_the_buckets_is_left_to_the_caller():
    free = padded(np.ones((1, 30), dtype=bool))
    assert wavefront_path(free, (1, 1), (1, 30), buckets=10) is None
    assert wavefront_path(free, (1, 1), (1, 30), buckets=29).shape == (30, 2)
