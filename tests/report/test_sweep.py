"""The paper's claims (section 5) on the shipped map, checked along a beta sweep.

Each claim is checked against computations independent of the code under test: direct
searches at every beta, node sets compared as Python sets, the exact step curves of
:mod:`ibtree.path` against the sampled points."""

from __future__ import annotations

import csv
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import ibtree
from ibtree.errors import InputError
from ibtree.report.demo import PAPER_BETAS
from ibtree.report.figures import save_figure, variable_plane_figure
from ibtree.report.sweep import (
    CSV_COLUMNS,
    PAPER_GAUSSIAN_COV,
    PAPER_GAUSSIAN_MEAN,
    StepCurve,
    exact_curves,
    is_subtree,
    log_beta_grid,
    sweep_betas,
    write_sweep_csv,
)
from oracle import measures_from_encoder

ROOT = Path(__file__).resolve().parents[2]


HOUSE_PGM = ROOT / "tests" / "data" / "ros" / "aws_small_house.pgm"  # MIT-0, in the repository


PAPER_VALUES = sorted({*PAPER_BETAS["uniform"], *PAPER_BETAS["gaussian"]})


BETAS = log_beta_grid(1.0, 1e5, 61, include=[*PAPER_VALUES, math.inf])


@pytest.fixture(scope="module")
def occupancy():
    return ibtree.default_map()


@pytest.fixture(scope="module", params=["uniform", "gaussian"])
def sweep(request, occupancy):
    prior = None
    if request.param == "gaussian":
        prior = ibtree.gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    return sweep_betas(ibtree.Problem.from_occupancy(occupancy, prior=prior), BETAS, label=request.param)


# -- the default environment ---------------------------------------------------------------
def test_default_map_is_a_graded_128_by_128_occupancy_grid(occupancy):
    assert occupancy.shape == (128, 128) and occupancy.dtype == np.float64
    assert occupancy.min() == 0.0 and occupancy.max() == 1.0
    graded = (occupancy > 0) & (occupancy < 1) & (occupancy != 0.5)
    assert graded.sum() > 200, "block averages should give graded probabilities"
    assert ibtree.default_map() is not ibtree.default_map()  # a new array each call


def test_the_paper_gaussian_sits_on_structure_not_on_empty_floor(occupancy):
    prior = ibtree.gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    near = prior > prior.max() * np.exp(-2)  # within 2 standard deviations of the mean
    values = occupancy[near]
    assert values.min() == 0.0 and values.max() >= 0.9, "free and occupied cells under the prior"


def test_the_shipped_map_is_rebuilt_exactly_by_the_script():
    from PIL import Image

    spec = importlib.util.spec_from_file_location("make_default_map", ROOT / "scripts" / "make_default_map.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with Image.open(HOUSE_PGM) as image:
        rebuilt = module.build(np.asarray(image.convert("L")))
    np.testing.assert_array_equal(rebuilt, ibtree.default_map())


def test_a_block_gets_the_occupied_fraction_of_its_known_pixels():
    spec = importlib.util.spec_from_file_location("make_default_map", ROOT / "scripts" / "make_default_map.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    pixels = np.full((500, 500), 205, dtype=np.uint8)  # all unknown
    pixels[40:43, 60:63] = [[0, 254, 205], [254, 254, 205], [205, 205, 205]]  # 1 occupied of 4 known
    pixels[43:46, 60:63] = 0  # all occupied
    occupancy = module.build(pixels)
    assert occupancy[0, 0] == 0.25 and occupancy[1, 0] == 1.0
    assert occupancy[0, 1] == 0.5  # no known pixel: unknown


# -- the beta grid -------------------------------------------------------------------------
def test_the_demo_grid_has_61_log_spaced_values_and_each_paper_value_once():
    finite = BETAS[np.isfinite(BETAS)]
    assert finite[0] == 1.0 and finite[-1] == 1e5 and BETAS[-1] == math.inf
    assert np.all(np.diff(BETAS) > 0)
    for value in PAPER_VALUES:
        assert np.count_nonzero(BETAS == value) == 1
    # 61 grid points, one of which (100) coincides with a paper value.
    assert BETAS.size == 61 + len(PAPER_VALUES) - 1 + 1
    grid = np.geomspace(1, 1e5, 61)
    assert np.isclose(BETAS[:, None], grid[None, :], rtol=1e-9).any(axis=0).all()


@pytest.mark.parametrize(
    "low, high, count",
    [(0, 10, 5), (-1, 10, 5), (10, 1, 5), (1, math.inf, 5), (1, 10, 0), (1, 10, 2.5), (1, 1, 3), (math.nan, 1, 3)],
)
def test_bad_beta_grids_are_input_errors(low, high, count):
    with pytest.raises(InputError):
        log_beta_grid(low, high, count)


# -- the paper's claims --------------------------------------------------------------------
def test_the_sweep_records_exactly_what_direct_searches_return(sweep):
    levels = sweep.levels
    for position, beta in enumerate(sweep.betas):
        for name, search in (("greedy", ibtree.greedy_search), ("qtree", ibtree.q_tree_search)):
            tree = search(levels, beta)
            curve = sweep.curves[name]
            assert curve.n_leaves[position] == tree.n_leaves
            assert curve.I_TY[position] == tree.I_TY and curve.I_TX[position] == tree.I_TX
            assert curve.lagrangian[position] == tree.lagrangian


def test_leaf_count_is_non_decreasing_in_beta_for_both_algorithms(sweep):
    for curve in sweep.curves.values():
        assert np.all(np.diff(curve.n_leaves) >= 0), curve.algorithm
        assert np.all(np.diff(curve.I_TX) >= -1e-12) and np.all(np.diff(curve.I_TY) >= -1e-12)
    # It does grow: from the root alone at beta = 1 to a fine tree.
    assert sweep.curves["qtree"].n_leaves[0] == 1 and sweep.curves["qtree"].n_leaves[-1] > 1000


def test_q_tree_search_lagrangian_is_at_least_greedys_at_every_beta(sweep):
    greedy, qtree = sweep.curves["greedy"], sweep.curves["qtree"]
    assert np.all(qtree.lagrangian >= greedy.lagrangian - 1e-12)
    assert np.any(qtree.lagrangian > greedy.lagrangian + 1e-3), "Greedy is strictly worse somewhere"


def test_greedys_tree_is_a_subtree_of_q_tree_searchs_at_every_beta(sweep):
    assert sweep.greedy_is_subtree.all()
    for beta in sweep.betas[::4]:
        greedy = {tuple(row) for row in sweep.solve("greedy", beta).interior.tolist()}
        qtree = {tuple(row) for row in sweep.solve("qtree", beta).interior.tolist()}
        assert greedy <= qtree, beta


def test_is_subtree_detects_a_node_outside_the_other_tree(occupancy):
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    small, large = ibtree.q_tree_search(levels, 50), ibtree.q_tree_search(levels, 400)
    assert is_subtree(small, large) and not is_subtree(large, small)


def test_relevant_information_rises_to_i_xy_and_never_exceeds_it(sweep):
    qtree = sweep.curves["qtree"]
    assert np.all(qtree.I_TY <= sweep.I_XY * (1 + 1e-12))
    assert np.all(sweep.curves["greedy"].I_TY <= sweep.I_XY * (1 + 1e-12))
    assert sweep.betas[-1] == math.inf
    assert abs(qtree.I_TY[-1] - sweep.I_XY) <= 1e-9
    # The approach is monotone and already close at the largest finite beta.
    assert qtree.I_TY[-2] / sweep.I_XY > 0.999


def test_i_xy_and_h_x_match_an_independent_computation(occupancy):
    from scipy.stats import entropy

    prior = ibtree.gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    result = sweep_betas(ibtree.Problem.from_occupancy(occupancy, prior=prior), [10.0])
    p_x = (prior / prior.sum()).ravel()
    joint = np.stack([p_x * (1 - occupancy.ravel()), p_x * occupancy.ravel()], axis=1)
    p_y = joint.sum(axis=0)
    i_xy = entropy(p_y, base=2) - sum(p * entropy(row, base=2) for p, row in zip(p_x, joint / p_x[:, None]) if p > 0)
    assert result.H_X == pytest.approx(entropy(p_x, base=2), rel=1e-12)
    assert result.I_XY == pytest.approx(i_xy, rel=1e-9)


def test_exact_step_curves_agree_with_the_sampled_points(sweep):
    exact = exact_curves(sweep.levels)
    finite = np.isfinite(sweep.betas)
    for name, curve in exact.items():
        assert np.all(np.diff(curve.breakpoints) > 0)
        sampled = sweep.curves[name]
        np.testing.assert_array_equal(curve.at("n_leaves", sweep.betas[finite]), sampled.n_leaves[finite])
        np.testing.assert_allclose(curve.at("I_TY", sweep.betas[finite]), sampled.I_TY[finite], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(curve.at("I_TX", sweep.betas[finite]), sampled.I_TX[finite], rtol=1e-9, atol=1e-12)


def test_step_curve_values_start_at_the_root():
    curve = StepCurve(np.array([2.0, 5.0]), np.array([4, 7]), np.array([1.0, 2.0]), np.array([0.5, 0.75]))
    assert curve.at("n_leaves", [1.0, 2.0, 3.0, 5.0, 6.0]).tolist() == [1, 1, 4, 4, 7]
    assert curve.at("I_TY", [1.0, 10.0]).tolist() == [0.0, 0.75]


# -- CSV -----------------------------------------------------------------------------------
def test_csv_has_one_row_per_prior_algorithm_and_beta_and_round_trips(tmp_path, occupancy):
    problem = ibtree.Problem.from_occupancy(occupancy)
    result = sweep_betas(problem, [1.0, 123.456789012345, math.inf], label="uniform")
    path = tmp_path / "sweep.csv"
    write_sweep_csv(path, [result])
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 1 + 2 * 3
    records = [dict(zip(rows[0], row)) for row in rows[1:]]
    assert [r["algorithm"] for r in records] == ["greedy"] * 3 + ["qtree"] * 3
    assert [r["beta"] for r in records[:3]] == ["1.0", "123.456789012345", "inf"]
    for record in records:
        tree = (
            ibtree.greedy_search(problem, float(record["beta"]))
            if record["algorithm"] == "greedy"
            else (ibtree.q_tree_search(problem, float(record["beta"])))
        )
        assert int(record["n_leaves"]) == tree.n_leaves and int(record["n_cells"]) == 128 * 128
        assert float(record["I_TY"]) == tree.I_TY and float(record["I_TX"]) == tree.I_TX
        assert float(record["lagrangian"]) == tree.lagrangian
        assert float(record["I_XY"]) == tree.I_XY and float(record["H_X"]) == tree.H_X


@pytest.fixture(scope="module")
def problem_and_joints():
    rng = np.random.default_rng(11)
    occupancy = np.eye(2)[(rng.random((16, 16)) < 0.3).astype(int)]
    terrain = np.kron(rng.dirichlet(np.ones(3), size=(4, 4)), np.ones((4, 4, 1)))
    people = np.eye(2)[np.kron(rng.integers(0, 2, size=(2, 2)), np.ones((8, 8), dtype=int))]
    problem = ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain}, {"people": people}, {"terrain": 0.5, "people": 0.7}
    )
    joints = {"occupancy": occupancy / 256, "terrain": terrain / 256, "people": people / 256}
    return problem, joints


def test_sweep_keeps_one_curve_per_variable(problem_and_joints, tmp_path):
    problem, joints = problem_and_joints
    betas = [1.0, 10.0, 100.0, float("inf")]
    sweep = ibtree.sweep_betas(problem, betas)
    for name in ("greedy", "qtree"):
        curve = sweep.curves[name]
        assert set(curve.information) == {"occupancy", "terrain", "people"}
        for position, beta in enumerate(sweep.betas):
            tree = sweep.solve(name, beta)
            for variable, joint in joints.items():
                info, _ = measures_from_encoder(joint, np.asarray(tree.encoder))
                assert curve.information[variable][position] == pytest.approx(info, abs=1e-11)
    ibtree.write_sweep_csv(tmp_path / "sweep.csv", [sweep])
    with open(tmp_path / "sweep.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * len(betas)
    last = [row for row in rows if row["algorithm"] == "qtree"][-1]
    assert float(last["I_TV:people"]) == pytest.approx(sweep.curves["qtree"].information["people"][-1])
    assert float(last["I_XV:terrain"]) == pytest.approx(
        measures_from_encoder(joints["terrain"], np.arange(256).reshape(16, 16))[0]
    )
    figure = variable_plane_figure(sweep, exact=ibtree.beta_path(sweep.levels))
    assert len(figure.axes[0].get_legend().get_texts()) == 3
    save_figure(figure, tmp_path / "plane.png")
    assert (tmp_path / "plane.png").stat().st_size > 0


def test_a_one_variable_sweep_csv_is_unchanged(tmp_path):
    sweep = ibtree.sweep_betas(ibtree.Problem.from_occupancy(np.eye(4)), [1.0, 10.0])
    ibtree.write_sweep_csv(tmp_path / "sweep.csv", [sweep])
    header = (tmp_path / "sweep.csv").read_text().splitlines()[0]
    assert header == "prior,algorithm,beta,n_leaves,n_cells,I_TX,I_TY,I_XY,H_X,lagrangian"
