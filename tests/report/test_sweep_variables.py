"""A sweep of a several-variable problem: one curve per variable, in the CSV and the figure."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import ibtree
from ibtree.report.figures import save_figure, variable_plane_figure
from oracle import measures_from_encoder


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
