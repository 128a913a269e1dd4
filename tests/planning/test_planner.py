"""Planning: the grid graph and the planner against an independent plain-Python search."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ibtree
from gridpaths import assert_valid_path, reference_distances
from ibtree.errors import InputError
from ibtree.io import MapData, read_map
from ibtree.io.scenarios import read_scenarios
from ibtree.planning.grid import GridGraph, traversable_cells
from ibtree.planning.planner import Planner, plan

SHARED_DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
MOVINGAI = SHARED_DATA / "movingai"
ROOT2 = math.sqrt(2.0)


def random_grid(seed: int):
    rng = np.random.default_rng(seed)
    shape = tuple(int(v) for v in rng.integers(2, 24, size=2))
    density = float(rng.choice([0.1, 0.25, 0.4]))
    blocky = rng.random() < 0.5
    if blocky:  # rooms and walls: homogeneous blocks give leaves of many sizes
        coarse = rng.random((shape[0] // 4 + 1, shape[1] // 4 + 1)) < density
        occupied = np.repeat(np.repeat(coarse, 4, axis=0), 4, axis=1)[: shape[0], : shape[1]]
        occupied |= rng.random(shape) < density / 4
    else:
        occupied = rng.random(shape) < density
    free_cells = np.argwhere(~occupied)
    if free_cells.shape[0] < 2:
        occupied[0, 0] = occupied[-1, -1] = False
        free_cells = np.argwhere(~occupied)
    start, goal = (tuple(int(v) for v in free_cells[i]) for i in rng.choice(free_cells.shape[0], 2))
    return occupied.astype(np.float64), start, goal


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


@settings(max_examples=150)
@given(
    st.integers(0, 2**31 - 1),
    st.sampled_from([1.0, 3.0, 10.0, 100.0, math.inf]),
    st.sampled_from([0.0, 0.3, 0.5, 1.0]),
    st.sampled_from([0.0, 2.0]),
)
def test_every_budget_gives_a_valid_path_exactly_when_one_exists(seed, beta, threshold, risk_weight):
    occupancy, start, goal = random_grid(seed)
    free = occupancy < 0.5
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
    result = plan(tree, start, goal, traversable=free, threshold=threshold, risk_weight=risk_weight)
    optimal = reference_distances(free, start)[goal]
    assert result.found == math.isfinite(optimal)
    if not result.found:
        assert result.cells.shape == (0, 2) and math.isinf(result.length)
        return
    length = assert_valid_path(free, result.cells, start, goal)
    assert result.length == pytest.approx(length, abs=1e-9)
    assert result.length >= optimal - 1e-9  # ratio >= 1
    if math.isinf(beta):
        assert result.length == pytest.approx(optimal, abs=1e-9)
    assert result.abstract_leaves.size == 0 or (
        result.abstract_leaves[0] == tree.leaf_of([start])[0] and result.abstract_leaves[-1] == tree.leaf_of([goal])[0]
    )


@settings(max_examples=60)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1, 3, 7, 20, 60]))
def test_leaf_budget_trees_give_a_valid_path_exactly_when_one_exists(seed, max_leaves):
    occupancy, start, goal = random_grid(seed)
    free = occupancy < 0.5
    tree = ibtree.best_tree(ibtree.Problem.from_occupancy(occupancy), max_leaves=max_leaves).abstraction
    assert tree.n_leaves <= max_leaves
    result = plan(tree, start, goal, traversable=free)
    optimal = reference_distances(free, start)[goal]
    assert result.found == math.isfinite(optimal)
    assert math.isnan(result.beta) and result.n_leaves == tree.n_leaves  # no beta chose it
    if result.found:
        length = assert_valid_path(free, result.cells, start, goal)
        assert result.length == pytest.approx(length, abs=1e-9) and result.length >= optimal - 1e-9


def test_unreachable_goal_is_not_found_at_any_budget():
    occupancy = np.zeros((8, 8))
    occupancy[:, 4] = 1.0  # a wall cutting the map in two
    for beta in (1.0, 10.0, math.inf):
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
        result = plan(tree, (0, 0), (7, 7), traversable=occupancy < 0.5)
        assert not result.found and result.cells.shape == (0, 2)


def test_a_diagonal_gap_is_not_a_passage():
    # Two obstacles touching at a corner: MovingAI forbids squeezing between them.
    free = np.array([[True, False], [False, True]])
    assert not GridGraph(free).reachable((0, 0), (1, 1))
    assert math.isinf(GridGraph(free).search((0, 0), (1, 1))[0])


def test_bad_cells_raise_input_errors():
    occupancy = np.zeros((4, 4))
    occupancy[1, 1] = 1
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 10)
    with pytest.raises(InputError, match=r"start: cell \(4, 0\) is outside the 4 x 4 grid"):
        plan(tree, (4, 0), (0, 0), traversable=occupancy < 0.5)
    with pytest.raises(InputError, match=r"goal: cell \(1, 1\) is not traversable"):
        plan(tree, (0, 0), (1, 1), traversable=occupancy < 0.5)
    with pytest.raises(InputError, match="grid"):
        plan(tree, (0, 0), (2, 2), traversable=np.ones((5, 4), dtype=bool))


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


# -- the MovingAI benchmark: every scenario's optimal length -----------------------------------
def shared_scenarios():
    if not MOVINGAI.is_dir():
        pytest.skip(f"needs the MovingAI maps in {MOVINGAI} (../shared/data beside the repository)")
    return sorted(MOVINGAI.glob("*.map.scen"))


def check_scenario_file(scen: Path) -> tuple[int, list[str]]:
    """Run every scenario of one .scen file on the full grid: (count, mismatches).

    Each search is A* on the planner's grid graph (``tests/shortestpath_kernels.py``, the
    octile distance to the goal as its bound), stopped beyond the printed length plus its
    precision: a shorter path would show as a smaller length, a longer one as the goal not
    being reached. Every 40th scenario (in order of length) is also searched as the planner
    searches, scipy's Dijkstra bounded at the same length, 16 sources a call, and both must
    give the file's length.
    """
    from scipy.sparse import csgraph

    from ibtree.core.jit import KernelSet

    scenarios = read_scenarios(scen)
    data = read_map(scenarios.map_path())
    scenarios.check_map(data.shape)
    grid = GridGraph(traversable_cells(data))
    graph = grid.graph
    columns = data.shape[1]
    cells = graph.shape[0]
    sources = scenarios.start[:, 0] * columns + scenarios.start[:, 1]
    targets = scenarios.goal[:, 0] * columns + scenarios.goal[:, 1]
    limit = scenarios.optimal + scenarios.tolerance + 1e-9
    kernels = KernelSet("shortestpath_kernels", ("heap_push", "heap_pop", "octile_astar")).compiled()
    found = kernels.octile_astar(
        graph.indptr,
        graph.indices,
        graph.data,
        np.arange(cells) // columns,
        np.arange(cells) % columns,
        sources.astype(np.int64),
        targets.astype(np.int64),
        limit,
        np.full(cells, np.inf),
        np.empty(cells, np.int64),
        np.empty(graph.nnz + 1),
        np.empty(graph.nnz + 1, np.int64),
    )
    wrong = np.flatnonzero(~(np.abs(found - scenarios.optimal) <= scenarios.tolerance))
    mismatches = [f"{scen.name} line {scenarios.line[i]}: {found[i]} != {scenarios.optimal[i]}" for i in wrong]
    sample = np.argsort(scenarios.optimal, kind="stable")[::40]
    for batch in np.array_split(sample, max(1, len(sample) // 16)):
        bound = float(limit[batch].max())
        by_scipy = csgraph.dijkstra(graph, indices=sources[batch], limit=bound)[np.arange(batch.size), targets[batch]]
        wrong = ~(np.abs(by_scipy - scenarios.optimal[batch]) <= scenarios.tolerance[batch])
        mismatches += [
            f"{scen.name} line {scenarios.line[i]} (scipy): {d} != {scenarios.optimal[i]}"
            for i, d in zip(batch[wrong], by_scipy[wrong])
        ]
    return len(scenarios), mismatches


@pytest.mark.slow
def test_full_resolution_reproduces_every_movingai_optimal_length():
    """All 18,492 scenarios: the full-grid graph (what plan searches in its exact stage at
    beta = inf) gives the .scen optimal length, to the digits the file prints; every 40th
    scenario also through scipy's Dijkstra, as plan calls it. The eight files run in two
    worker processes, largest first."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    files = shared_scenarios()
    assert len(files) == 8
    files.sort(key=lambda path: -path.with_suffix("").stat().st_size * len(path.read_bytes()))
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        results = list(pool.map(check_scenario_file, files))
    mismatches = [line for _, lines in results for line in lines]
    assert not mismatches, mismatches[:10]
    # The issue speaks of 18,500; the eight files hold 18,492 scenario lines.
    assert sum(count for count, _ in results) == 18492


@pytest.mark.slow
def test_plan_at_beta_inf_gives_the_optimal_length_on_a_sample_of_every_map():
    """plan() itself at beta = inf (abstract search, corridor, bounded full-grid search) on
    every 100th scenario of every map, plus validity and ratio checks at a coarse budget."""
    for scen in shared_scenarios():
        scenarios = read_scenarios(scen)
        data = read_map(scenarios.map_path())
        grid = GridGraph(traversable_cells(data))
        path = ibtree.beta_path(ibtree.Problem.from_map(data))
        exact = Planner(path.at(math.inf), grid)
        coarse = Planner(path.with_max_leaves(2000), grid)
        for index in range(0, len(scenarios), 100):
            start, goal = scenarios.start[index], scenarios.goal[index]
            optimal, tolerance = scenarios.optimal[index], scenarios.tolerance[index]
            result = exact.plan(start, goal)
            assert abs(result.length - optimal) <= tolerance, (scen.name, int(scenarios.line[index]))
            approximate = coarse.plan(start, goal)
            grid.check_path(approximate.cells, tuple(start), tuple(goal))
            assert approximate.length >= optimal - tolerance


def test_widening_and_fallback_still_find_the_paths_that_exist():
    # With threshold 1 every leaf is traversable, so abstract paths run straight through
    # walls and corridors often hold no path: the widenings and the whole-grid fallback
    # must then find the path (and only paths that exist).
    widened = fallbacks = 0
    for seed in range(300):
        occupancy, start, goal = random_grid(seed)
        free = occupancy < 0.5
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 10.0)
        result = Planner(tree, free, threshold=1.0, rings=1).plan(start, goal)
        optimal = reference_distances(free, start)[goal]
        assert result.found == math.isfinite(optimal)
        if result.found:
            assert assert_valid_path(free, result.cells, start, goal) >= optimal - 1e-9
            widened += result.rings > 1
            fallbacks += result.fallback and tree.n_leaves > 1
    assert widened > 0 and fallbacks > 0
