"""The planner's compiled kernels (``ibtree/planning/search_kernels.py``): on larger grids against
a plain Dijkstra, and as plain Python (no Numba) with the same paths."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridpaths import assert_valid_path, reference_distances
from handmade import tree_for
from ibtree.planning.engine import FAST_WEIGHT, Planner


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, 1.02, 1.5, 3.0]))
def test_compiled_search_on_larger_grids_matches_the_plain_dijkstra(seed, weight):
    # 300 x 300 cells: past the size from which the compiled kernels run.
    rng = np.random.default_rng(seed)
    occupied = rng.random((300, 300)) < float(rng.choice([0.05, 0.2, 0.35]))
    occupied[:150, 100] |= rng.random() < 0.5  # sometimes a wall half across
    free_cells = np.argwhere(~occupied)
    planner = Planner(tree_for(occupied, 200), ~occupied, weight=weight, landmarks=4)
    start = tuple(int(v) for v in free_cells[rng.integers(free_cells.shape[0])])
    distances = reference_distances(~occupied, start)
    for goal in free_cells[rng.choice(free_cells.shape[0], 3)]:
        goal = tuple(int(v) for v in goal)
        for exact in (True, False):
            result = planner.plan(start, goal, exact=exact)
            assert result.found == math.isfinite(distances[goal])
            if result.found:
                length = assert_valid_path(~occupied, result.cells, start, goal)
                assert length == pytest.approx(result.length, abs=1e-9)
                bound = 1.0 if exact else weight
                assert distances[goal] - 1e-9 <= length <= bound * distances[goal] + 1e-9


def test_the_plain_python_kernels_give_the_same_paths():
    """Without Numba the kernels run as plain Python: the same lengths as the reference."""
    from withoutnumba import run_without_numba

    lines = run_without_numba(
        "rng = np.random.default_rng(5)\n"
        "occupied = rng.random((14, 17)) < 0.3\n"
        "occupied[0, 0] = occupied[13, 16] = False\n"
        "tree = ibtree.best_tree(ibtree.Problem.from_occupancy(occupied * 1.0), max_leaves=12).abstraction\n"
        "from ibtree.planning.search_kernels import KERNELS\n"
        "print(json.dumps([KERNELS.compiled().with_numba, occupied.tolist()]))\n"
        "for table in (False, True):\n"
        "    planner = ibtree.Planner(tree, ~occupied, landmarks=2, path_table=table)\n"
        "    for exact in (True, False):\n"
        "        r = planner.plan((0, 0), (13, 16), exact=exact)\n"
        "        print(json.dumps([r.found, r.length, r.cells.tolist()]))\n"
    )
    with_numba, occupied = json.loads(lines[0])
    assert with_numba is False
    free = ~np.array(occupied)
    optimal = reference_distances(free, (0, 0))[13, 16]
    for line, bound in zip(lines[1:], (1.0, FAST_WEIGHT, 1.0, 1.0), strict=True):
        found, length, cells = json.loads(line)
        assert found == math.isfinite(optimal)
        if found:
            assert assert_valid_path(free, np.array(cells), (0, 0), (13, 16)) == pytest.approx(length)
            assert optimal - 1e-9 <= length <= bound * optimal + 1e-9


def test_legal_moves_follow_the_movingai_rules():
    """Each cell's bits against the rules written per step with array slices: the step's
    cell free and, for a diagonal, both cells beside it free (plain-Python kernel)."""
    from ibtree.planning.search_kernels import KERNELS

    rng = np.random.default_rng(5)
    free = rng.random((7, 9)) < 0.7
    padded = np.zeros((9, 11), dtype=np.uint8)
    padded[1:-1, 1:-1] = free
    moves = np.full(padded.size, 77, dtype=np.uint8)
    KERNELS.python.legal_moves(padded.ravel(), 11, moves)
    moves = moves.reshape(padded.shape)
    assert (moves[padded == 0] == 0).all()  # blocked cells and the ring of padding
    # East, west, south, north, then south-east, south-west, north-east, north-west.
    steps = [(0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    inner = padded.astype(bool)
    for k, (dr, dc) in enumerate(steps):

        def shifted(r, c):
            return np.roll(inner, (-r, -c), axis=(0, 1))[1:-1, 1:-1]

        expected = free & shifted(dr, dc)
        if dr and dc:
            expected &= shifted(dr, 0) & shifted(0, dc)
        assert np.array_equal((moves[1:-1, 1:-1] >> k) & 1 == 1, expected), k
