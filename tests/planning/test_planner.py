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
from handmade import random_grid
from ibtree.errors import InputError
from ibtree.io import read_map
from ibtree.io.scenarios import read_scenarios
from ibtree.planning.grid import GridGraph, traversable_cells
from ibtree.planning.planner import CorridorPlanner, plan

SHARED_DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


MOVINGAI = SHARED_DATA / "movingai"


@settings(max_examples=80)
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


# -- the MovingAI benchmark: every scenario's optimal length -----------------------------------
def shared_scenarios():
    if not MOVINGAI.is_dir():
        pytest.skip(f"needs the MovingAI maps in {MOVINGAI} (../shared/data beside the repository)")
    return sorted(MOVINGAI.glob("*.map.scen"))


@pytest.mark.slow
def test_plan_at_beta_inf_gives_the_optimal_length_on_a_sample_of_every_map():
    """plan() itself at beta = inf (abstract search, corridor, bounded full-grid search) on
    every 500th scenario of every map (from short to long), plus validity and ratio checks at a
    coarse budget. The compiled Planner is checked on all of them in test_engine.py."""
    for scen in shared_scenarios():
        scenarios = read_scenarios(scen)
        data = read_map(scenarios.map_path())
        grid = GridGraph(traversable_cells(data))
        path = ibtree.beta_path(ibtree.Problem.from_map(data))
        exact = CorridorPlanner(path.at(math.inf), grid)
        coarse = CorridorPlanner(path.with_max_leaves(2000), grid)
        for index in range(0, len(scenarios), 500):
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
        result = CorridorPlanner(tree, free, threshold=1.0, rings=1).plan(start, goal)
        optimal = reference_distances(free, start)[goal]
        assert result.found == math.isfinite(optimal)
        if result.found:
            assert assert_valid_path(free, result.cells, start, goal) >= optimal - 1e-9
            widened += result.rings > 1
            fallbacks += result.fallback and tree.n_leaves > 1
    assert widened > 0 and fallbacks > 0
