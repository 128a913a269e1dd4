"""The query engine (ibtree.Planner): found exactly when reachable, MovingAI moves, exact lengths,
the fast mode's bound; against a plain heapq Dijkstra and scipy's connected components."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

import ibtree
from datafiles import MOVINGAI_MAPS, movingai_map
from gridpaths import assert_valid_path, reference_distances
from handmade import random_grid, tree_for
from ibtree.errors import InputError
from ibtree.io import read_map
from ibtree.io.scenarios import read_scenarios
from ibtree.planning.engine import FAST_WEIGHT, Planner
from ibtree.planning.grid import traversable_cells


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**31 - 1),
    st.sampled_from([1, 4, 30, 10**6]),
    st.sampled_from([0, 1, 3, 16]),
    st.sampled_from([None, False]),
)
def test_found_exactly_when_reachable_exact_lengths_and_valid_moves(seed, budget, landmarks, path_table):
    occupied, start, goal = random_grid(seed)
    free = ~occupied
    planner = Planner(tree_for(occupied, budget), free, landmarks=landmarks, path_table=path_table)
    optimal = reference_distances(free, start)[goal]
    # Reachability by scipy's 4-connected labels: with no corner cutting, a diagonal step
    # joins nothing that two straight ones do not.
    labels, _ = ndimage.label(free)
    assert math.isfinite(optimal) == (labels[start] == labels[goal])
    # A new planner answers its first query before it builds its guides: each mode comes
    # first (octile distance alone) in half of the examples, second (guided) in the others.
    for exact in (True, False) if seed % 2 else (False, True):
        result = planner.plan(start, goal, exact=exact)
        assert result.found == math.isfinite(optimal)
        if not result.found:
            assert result.cells.shape == (0, 2) and math.isinf(result.length)
            continue
        length = assert_valid_path(free, result.cells, start, goal)
        assert result.length == pytest.approx(length, abs=1e-9)
        if exact:
            assert result.length == pytest.approx(optimal, abs=1e-9)
        else:
            # Weighted A* with a consistent heuristic: at most the weight times the shortest.
            assert optimal - 1e-9 <= result.length <= FAST_WEIGHT * optimal + 1e-9


def test_queries_across_a_wall_and_on_the_spot():
    occupied = np.zeros((9, 9), dtype=bool)
    occupied[:, 4] = True  # two halves
    planner = Planner(tree_for(occupied, 10), ~occupied)
    across = planner.plan((0, 0), (8, 8))
    assert not across.found and across.cells.shape == (0, 2) and math.isinf(across.length)
    here = planner.plan((3, 3), (3, 3), exact=True)
    assert here.found and here.length == 0.0 and here.cells.tolist() == [[3, 3]]
    # A diagonal gap between two obstacles touching at a corner is no passage.
    corner = Planner(tree_for(np.array([[False, True], [True, False]]), 4), [[True, False], [False, True]])
    assert not corner.plan((0, 0), (1, 1)).found


def test_abstract_leaves_are_the_leaves_the_path_crosses():
    occupied = np.zeros((16, 16), dtype=bool)
    occupied[4:12, 8] = True
    tree = tree_for(occupied, 12)
    result = Planner(tree, ~occupied).plan((8, 0), (8, 15), exact=True)
    leaves = tree.leaf_of(result.cells)
    expected = [int(leaf) for i, leaf in enumerate(leaves) if i == 0 or leaf != leaves[i - 1]]
    assert result.abstract_leaves.tolist() == expected
    assert math.isnan(result.beta)  # a hard-budget tree: no beta chose it


def test_bad_input_raises_one_line_input_errors():
    occupied = np.zeros((4, 4), dtype=bool)
    occupied[1, 1] = True
    tree = tree_for(occupied, 4)
    planner = Planner(tree, ~occupied)
    with pytest.raises(InputError, match=r"start: cell \(4, 0\) is outside the 4 x 4 grid"):
        planner.plan((4, 0), (0, 0))
    with pytest.raises(InputError, match=r"goal: cell \(1, 1\) is not traversable"):
        planner.plan((0, 0), (1, 1))
    with pytest.raises(InputError, match=r"the abstraction's grid \(4, 4\) is not the map's \(5, 4\)"):
        Planner(tree, np.ones((5, 4), dtype=bool))
    with pytest.raises(InputError, match="weight must be a finite number >= 1"):
        Planner(tree, ~occupied, weight=0.5)
    with pytest.raises(InputError, match="landmarks must be an integer >= 0"):
        Planner(tree, ~occupied, landmarks=-1)
    with pytest.raises(InputError, match="path_table must be True, False or None"):
        Planner(tree, ~occupied, path_table="yes")
    with pytest.raises(InputError, match=r"start: expected a cell \(row, column\), got 3"):
        planner.plan(3, (0, 0))


def test_unknown_cells_are_not_crossed_unless_asked(tmp_path):
    from ibtree.io import MapData

    # A corridor whose middle cell is unknown: impassable by default, passable when asked.
    occupancy = np.zeros((1, 5))
    known = np.array([[True, True, False, True, True]])
    data = MapData(occupancy=occupancy, known=known, meta={"format": "ros", "free_thresh": 0.196})
    tree = tree_for(np.zeros((1, 5), dtype=bool), 5)
    assert not Planner(tree, traversable_cells(data)).plan((0, 0), (0, 4)).found
    crossing = Planner(tree, traversable_cells(data, unknown_traversable=True)).plan((0, 0), (0, 4), exact=True)
    assert crossing.found and crossing.length == 4.0


# -- the MovingAI maps ---------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("stem", MOVINGAI_MAPS)
def test_fast_mode_cost_ratio_on_the_longer_half_of_every_map(stem):
    """Every 40th of the longer half of the scenarios, at 4000 leaves: exact lengths equal the
    file's, fast ones stay within the bound, median within 1 %, every path valid."""
    path = movingai_map(stem)
    scenarios = read_scenarios(path.with_name(path.name + ".scen"))
    data = read_map(path)
    free = traversable_cells(data)
    tree = ibtree.best_tree(ibtree.compute_levels(ibtree.Problem.from_map(data)), max_leaves=4000).abstraction
    planner = Planner(tree, free)
    order = np.argsort(scenarios.optimal, kind="stable")
    ratios = []
    for index in order[len(order) // 2 :: 40]:
        start, goal = scenarios.start[index], scenarios.goal[index]
        optimal, tolerance = scenarios.optimal[index], scenarios.tolerance[index]
        exact = planner.plan(start, goal, exact=True)
        assert abs(exact.length - optimal) <= tolerance, (stem, int(scenarios.line[index]))
        fast = planner.plan(start, goal, exact=False)
        length = assert_valid_path(free, fast.cells, tuple(start), tuple(goal))
        assert optimal - tolerance <= length <= FAST_WEIGHT * optimal + tolerance
        ratios.append(length / optimal)
    assert np.median(ratios) <= 1.01 and np.percentile(ratios, 95) <= 1.05


def check_scenario_file(scen) -> tuple[int, list[str]]:
    """Every scenario of one .scen file in exact mode: (count, mismatches). Each path is
    checked move by move with array operations (independently of the planner)."""
    scenarios = read_scenarios(scen)
    data = read_map(scenarios.map_path())
    scenarios.check_map(data.shape)
    free = traversable_cells(data)
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(data), math.inf)
    planner = Planner(tree, free)
    mismatches = []
    for index in range(len(scenarios)):
        start, goal = scenarios.start[index], scenarios.goal[index]
        cells = planner.plan(start, goal, exact=True).cells
        step = np.diff(cells, axis=0)
        diagonal = (step != 0).all(axis=1)
        beside = free[cells[:-1, 0] + step[:, 0], cells[:-1, 1]] & free[cells[:-1, 0], cells[:-1, 1] + step[:, 1]]
        valid = (
            (cells[0] == start).all()
            and (cells[-1] == goal).all()
            and free[cells[:, 0], cells[:, 1]].all()
            and (np.abs(step).max(axis=1) == 1).all()
            and (beside | ~diagonal).all()
        )
        length = (~diagonal).sum() + diagonal.sum() * math.sqrt(2.0)
        if not valid or abs(length - scenarios.optimal[index]) > scenarios.tolerance[index]:
            mismatches.append(
                f"{scen.name} line {scenarios.line[index]}: {length} != {scenarios.optimal[index]}"
                + ("" if valid else " (invalid moves)")
            )
    return len(scenarios), mismatches


@pytest.mark.slow
def test_exact_mode_reproduces_every_movingai_optimal_length():
    """All 18,492 scenarios of the eight .scen files: the exact mode's path is valid and as
    long as the file's optimal length, to the digits it prints. Two worker processes,
    largest files first."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    files = [movingai_map(stem).with_suffix(".map.scen") for stem in MOVINGAI_MAPS]
    files.sort(key=lambda path: -path.with_suffix("").stat().st_size * len(path.read_bytes()))
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        results = list(pool.map(check_scenario_file, files))
    mismatches = [line for _, lines in results for line in lines]
    assert not mismatches, mismatches[:10]
    assert sum(count for count, _ in results) == 18492


# -- a map that changes ----------------------------------------------------------------------------
def changing_map(seed: int):
    """A random grid of scattered obstacles and blocks, and a stream of random patches, each
    blocking or freeing a rectangle (or scattering both)."""
    rng = np.random.default_rng(seed)
    shape = tuple(int(v) for v in rng.integers(6, 22, size=2))
    occupied = rng.random(shape) < float(rng.choice([0.1, 0.3]))
    patches = []
    for _ in range(6):
        height, width = (int(rng.integers(1, 1 + s // 2)) for s in shape)
        corner = (int(rng.integers(0, shape[0] - height + 1)), int(rng.integers(0, shape[1] - width + 1)))
        kind = rng.choice(["block", "free", "scatter"])
        patch = np.full((height, width), kind == "block") if kind != "scatter" else rng.random((height, width)) < 0.4
        patches.append((corner, patch))
    return rng, occupied, patches


def check_queries(planner: Planner, free: np.ndarray, rng, starts: int = 2, goals: int = 12) -> None:
    """Random queries against the plain Dijkstra: found exactly when reachable, valid moves,
    exact lengths in exact mode, within the weight in fast mode."""
    cells = np.argwhere(free)
    if cells.size == 0:
        return
    for start in cells[rng.integers(0, cells.shape[0], starts)]:
        start = tuple(int(v) for v in start)
        distances = reference_distances(free, start)
        for goal in cells[rng.integers(0, cells.shape[0], goals)]:
            goal = tuple(int(v) for v in goal)
            optimal = distances[goal]
            for exact in (True, False):
                result = planner.plan(start, goal, exact=exact)
                assert result.found == math.isfinite(optimal)
                if result.found:
                    length = assert_valid_path(free, result.cells, start, goal)
                    assert result.length == pytest.approx(length, abs=1e-9)
                    bound = 1.0 if exact else FAST_WEIGHT
                    assert optimal - 1e-9 <= length <= bound * optimal + 1e-9


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([(4, False), (0, False), (16, None)]), st.booleans())
def test_update_after_a_live_abstraction_keeps_planning_valid(seed, guides, with_changes):
    landmarks, path_table = guides
    rng, occupied, patches = changing_map(seed)
    live = ibtree.LiveAbstraction.from_occupancy(occupied.astype(np.float64), max_leaves=40)
    planner = Planner(live.abstraction, ~occupied, landmarks=landmarks, path_table=path_table)
    for corner, patch in patches:
        changes = live.update(corner, patch.astype(np.float64))
        box = tuple(slice(c, c + s) for c, s in zip(corner, patch.shape, strict=True))
        freed = bool((occupied[box] & ~patch).any())
        stale_before = not planner.guides_current
        occupied[box] = patch
        planner.update(live.abstraction, ~occupied, changes if with_changes else None)
        if freed and (landmarks or path_table is None):
            assert not planner.guides_current  # they would overestimate: not used until rebuilt
        elif not stale_before and not (path_table is None and patch.size):
            assert planner.guides_current
        check_queries(planner, ~occupied, rng)
    planner.refresh()
    assert planner.guides_current
    check_queries(planner, ~occupied, rng)


def test_a_new_planner_builds_its_guides_after_its_first_queries():
    """The landmarks (or the path database) wait for the query after the first
    ``GUIDES_AFTER``, or for ``refresh``; the lengths are the shortest before and after, and
    their build joins ``preprocessing_s``. Nothing to build: current at once."""
    from ibtree.planning.engine import GUIDES_AFTER

    occupied = np.zeros((12, 40), dtype=bool)
    occupied[:10, 20] = True  # a wall with a gap at the bottom
    tree = tree_for(occupied, 30)
    around = reference_distances(~occupied, (0, 19))[0, 21]
    for landmarks, path_table in ((4, False), (0, None), (0, True)):
        planner = Planner(tree, ~occupied, landmarks=landmarks, path_table=path_table)
        constructed = planner.preprocessing_s
        for _ in range(GUIDES_AFTER):
            assert not planner.guides_current
            assert planner.plan((0, 19), (0, 21), exact=True).length == pytest.approx(around, abs=1e-9)
        assert not planner.guides_current and planner.preprocessing_s == constructed
        assert planner.plan((0, 19), (0, 21), exact=True).length == pytest.approx(around, abs=1e-9)
        assert planner.guides_current and planner.preprocessing_s > constructed
    fresh = Planner(tree, ~occupied, landmarks=4, path_table=False)
    fresh.refresh()
    assert fresh.guides_current
    assert fresh.plan((0, 19), (0, 21), exact=True).length == pytest.approx(around, abs=1e-9)
    assert Planner(tree, ~occupied, landmarks=0, path_table=False).guides_current


def test_stale_landmarks_are_rebuilt_after_enough_queries():
    from ibtree.planning.engine import REBUILD_AFTER

    occupied = np.zeros((12, 40), dtype=bool)
    occupied[:10, 20] = True  # a wall with a gap at the bottom
    tree = tree_for(occupied, 30)
    planner = Planner(tree, ~occupied, landmarks=4, path_table=False)
    around = reference_distances(~occupied, (0, 19))[0, 21]
    assert planner.plan((0, 19), (0, 21), exact=True).length == pytest.approx(around, abs=1e-9)
    occupied[0, 20] = False  # a gap at the top: the landmarks' bounds are now too high there
    planner.update(tree_for(occupied, 30), ~occupied)
    assert not planner.guides_current
    for _ in range(REBUILD_AFTER):
        assert planner.plan((0, 19), (0, 21), exact=True).length == 2.0
    assert not planner.guides_current
    assert planner.plan((0, 19), (0, 21), exact=True).length == 2.0
    assert planner.guides_current
    occupied[5, :] = True  # blocking only: the landmarks stay lower bounds and are kept
    planner.update(tree_for(occupied, 30), ~occupied)
    assert planner.guides_current
    assert not planner.plan((0, 0), (11, 0)).found
    with pytest.raises(InputError, match=r"the changed map's grid \(12, 41\) is not the planner's \(12, 40\)"):
        planner.update(tree_for(np.zeros((12, 41), dtype=bool), 30), np.ones((12, 41), dtype=bool))


def test_path_table_and_search_give_the_same_lengths():
    rng = np.random.default_rng(3)
    occupied = rng.random((30, 37)) < 0.3
    tree = tree_for(occupied, 50)
    table = Planner(tree, ~occupied, path_table=True)
    search = Planner(tree, ~occupied, path_table=False, landmarks=3)
    cells = np.argwhere(~occupied)
    start = tuple(int(v) for v in cells[0])
    distances = reference_distances(~occupied, start)
    for goal in cells[rng.choice(cells.shape[0], 40)]:
        goal = tuple(int(v) for v in goal)
        a, b = table.plan(start, goal, exact=False), search.plan(start, goal, exact=True)
        assert a.found == b.found == math.isfinite(distances[goal])
        if a.found:
            assert assert_valid_path(~occupied, a.cells, start, goal) == pytest.approx(distances[goal], abs=1e-9)
            assert a.length == pytest.approx(b.length, abs=1e-9)
            assert a.abstract_leaves.tolist() == [
                int(leaf)
                for i, leaf in enumerate(tree.leaf_of(a.cells))
                if i == 0 or leaf != tree.leaf_of(a.cells)[i - 1]
            ]


class _NotCompiledYet:
    """The search kernels as a process that has not compiled them sees them."""

    is_compiled = False

    @staticmethod
    def compiled():
        from ibtree.planning.search_kernels import KERNELS

        return KERNELS.compiled()


@pytest.mark.parametrize("seed", range(12))
def test_a_first_query_without_the_compiled_search_and_the_next_with_it(seed, monkeypatch):
    from ibtree.planning import engine

    monkeypatch.setattr(engine, "KERNELS", _NotCompiledYet)
    occupied, start, goal = random_grid(seed, largest=40)
    free = ~occupied
    planner = Planner(tree_for(occupied, 30), free, landmarks=2)
    optimal = reference_distances(free, start)[goal]
    for exact in (False, True):  # the plain first query, then the compiled search's first
        result = planner.plan(start, goal, exact=exact)
        assert result.found == math.isfinite(optimal)
        if result.found:
            assert assert_valid_path(free, result.cells, start, goal) == pytest.approx(optimal, abs=1e-9)
            assert result.length == pytest.approx(optimal, abs=1e-9)
            leaves = planner.abstraction.encoder[tuple(result.cells.T)]
            assert result.abstract_leaves.tolist() == [v for i, v in enumerate(leaves) if i == 0 or v != leaves[i - 1]]
        else:
            assert result.cells.shape == (0, 2) and math.isinf(result.length)
    assert planner.guides_current  # built with the compiled search, on the second query


def serpentine(rows: int, columns: int) -> np.ndarray:
    """Occupied cells: walls across every other row with a gap at alternate ends, one
    corridor whose path is about ``rows * columns / 2`` long (a maze's, on a small map)."""
    occupied = np.zeros((rows, columns), dtype=bool)
    for row in range(1, rows, 2):
        occupied[row, :-1] = True
        if row % 4 == 3:
            occupied[row, -1], occupied[row, 0] = True, False
    return occupied


def test_a_plain_first_query_past_the_wavefront_s_reach_is_scipy_s_shortest_path(monkeypatch):
    """A path longer than the wavefront goes: the first query falls back to scipy's Dijkstra,
    still a shortest path."""
    from ibtree.planning import engine

    monkeypatch.setattr(engine, "KERNELS", _NotCompiledYet)
    monkeypatch.setattr(engine, "PLAIN_BUCKETS", 256)  # a short reach, for a small map
    occupied = serpentine(41, 60)
    free = ~occupied
    start, goal = (0, 0), (40, 59)
    optimal = reference_distances(free, start)[goal]
    assert optimal > engine.plain_buckets((41 + 2) * (60 + 2))  # past the wavefront's reach
    searches = []
    whole_grid_search = engine.GridGraph.search
    monkeypatch.setattr(engine.GridGraph, "search", lambda *a, **k: searches.append(1) or whole_grid_search(*a, **k))
    planner = Planner(tree_for(occupied, 30), free, landmarks=2)
    result = planner.plan(start, goal)
    assert searches == [1]  # scipy's, not the compiled search
    assert result.length == pytest.approx(optimal, abs=1e-9)
    assert assert_valid_path(free, result.cells, start, goal) == pytest.approx(optimal, abs=1e-9)
    leaves = planner.abstraction.encoder[tuple(result.cells.T)]
    assert result.abstract_leaves.tolist() == [v for i, v in enumerate(leaves) if i == 0 or v != leaves[i - 1]]


def test_a_plain_first_query_follows_a_maze_s_long_path_by_the_wavefront(monkeypatch):
    """A maze's path (1,200 long on 41 x 60 cells, thousands on 512 x 512) costs the wavefront
    less than scipy's import: the first query is the wavefront's shortest path, neither
    scipy's search nor the compiled one."""
    from ibtree.planning import engine

    calls = []

    class Recorded(_NotCompiledYet):
        @staticmethod
        def compiled():
            calls.append("compiled")
            return _NotCompiledYet.compiled()

    monkeypatch.setattr(engine, "KERNELS", Recorded)
    whole_grid_search = engine.GridGraph.search
    monkeypatch.setattr(engine.GridGraph, "search", lambda *a, **k: calls.append("scipy") or whole_grid_search(*a, **k))
    occupied = serpentine(41, 60)
    free = ~occupied
    tree = tree_for(occupied, 30)
    for start, goal in (((0, 0), (40, 59)), ((40, 0), (2, 30))):
        optimal = reference_distances(free, start)[goal]
        assert optimal > 1024  # past the wavefront's reach on a small map before
        result = Planner(tree, free, landmarks=2).plan(start, goal)
        assert result.found
        assert assert_valid_path(free, result.cells, start, goal) == pytest.approx(optimal, abs=1e-9)
        assert result.length == pytest.approx(optimal, abs=1e-9)
    assert calls == []


def test_a_fresh_process_answers_its_first_query_without_numba():
    script = (
        "import sys, numpy as np, ibtree\n"
        "occupied = np.zeros((40, 50), dtype=bool); occupied[5:35, 20] = True\n"
        "problem = ibtree.Problem.from_occupancy(occupied.astype(float))\n"
        "tree = ibtree.best_tree(ibtree.compute_levels(problem), max_leaves=60).abstraction\n"
        "result = ibtree.Planner(tree, ~occupied).plan((20, 0), (20, 49))\n"
        "print(result.found, round(result.length, 6), 'numba' in sys.modules, 'scipy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.split()
    occupied = np.zeros((40, 50), dtype=bool)
    occupied[5:35, 20] = True
    assert out == ["True", str(round(reference_distances(~occupied, (20, 0))[20, 49], 6)), "False", "False"]


def test_an_update_or_refresh_before_the_plain_first_query_builds_the_compiled_search(monkeypatch):
    from ibtree.planning import engine

    monkeypatch.setattr(engine, "KERNELS", _NotCompiledYet)
    occupied = np.zeros((12, 40), dtype=bool)
    occupied[:10, 20] = True  # a wall with a gap at the bottom
    free = ~occupied
    planner = Planner(tree_for(occupied, 30), free, landmarks=2)
    occupied[10:, 20] = True  # the gap closes: the two halves are cut apart
    planner.update(tree_for(occupied, 30), ~occupied)
    assert not planner.plan((0, 19), (0, 21), exact=True).found
    refreshed = Planner(tree_for(occupied, 30), free, landmarks=2)
    refreshed.refresh()
    assert refreshed.guides_current
    result = refreshed.plan((0, 19), (0, 21), exact=True)
    assert result.length == pytest.approx(reference_distances(free, (0, 19))[0, 21], abs=1e-9)
