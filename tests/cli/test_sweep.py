"""``ibtree sweep`` end to end (``ibtree/cli/sweep.py``): any map, priors, beta grids and render lists, checked against
direct searches; several variables give one information-plane curve per variable and each variable's I(T;V) in
``sweep.csv``; bad grids one line, exit 2, nothing written."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import ibtree
import ibtree.cli
from cliutil import run, run_cli
from handmade import read_csv
from ibtree.report.sweep import CSV_COLUMNS
from oracle import measures_from_encoder


@pytest.mark.parametrize("betas", ["1:10", "0:10:5", "a:b:c", "10:1:5", "1:10:0", "1:inf:5"])
def test_a_bad_beta_grid_is_one_line_and_exit_2(tmp_path, betas):
    np.save(tmp_path / "map.npy", np.eye(4))
    code, stdout, stderr = run_cli(["sweep", tmp_path / "map.npy", "--betas", betas, "--out", tmp_path / "out"])
    assert code == 2
    assert stderr.startswith("ibtree: error: --betas") and stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_bad_render_list_or_out_file_is_exit_2(tmp_path):
    np.save(tmp_path / "map.npy", np.eye(4))
    code, _out, stderr = run_cli(["sweep", tmp_path / "map.npy", "--render", "10,x", "--out", tmp_path / "o"])
    assert code == 2 and stderr.startswith("ibtree: error: --render") and stderr.count("\n") == 1
    (tmp_path / "file").write_text("x")
    code, _out, stderr = run_cli(["sweep", tmp_path / "map.npy", "--out", tmp_path / "file"])
    assert code == 2 and stderr.count("\n") == 1


def test_sweep_on_any_map_with_a_gaussian_prior(tmp_path):
    occupancy = np.clip(np.random.default_rng(5).random((20, 30)) ** 4 * 1.5, 0, 1)
    np.save(tmp_path / "map.npy", occupancy)
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(
        [
            "sweep",
            tmp_path / "map.npy",
            "--prior",
            "gaussian:10,12:9",
            "--betas",
            "1:1000:7",
            "--render",
            "20,200",
            "--out",
            out,
        ]
    )
    assert code == 0, stderr
    names = {path.name for path in out.iterdir()}
    assert names == {
        "map.png",
        "map_prior_gaussian.png",
        "cardinality_gaussian.png",
        "relevant_information_gaussian.png",
        "information_plane_gaussian.png",
        "budget_gaussian.png",
        "sweep.csv",
        "report.html",
        "render_gaussian_qtree_beta20.png",
        "render_gaussian_greedy_beta20.png",
        "render_gaussian_qtree_beta200.png",
        "render_gaussian_greedy_beta200.png",
    }
    header, records = read_csv(out / "sweep.csv")
    assert tuple(header) == CSV_COLUMNS
    assert len(records) == 2 * (7 + 2 + 1)
    assert {record["prior"] for record in records} == {"gaussian:10,12:9"}
    prior = ibtree.gaussian_prior(occupancy.shape, [10, 12], 9)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    for record in records:
        search = ibtree.q_tree_search if record["algorithm"] == "qtree" else ibtree.greedy_search
        assert int(record["n_leaves"]) == search(problem, float(record["beta"])).n_leaves
    assert "Q-tree search" in stdout


def test_sweep_with_the_default_grid_and_uniform_prior(tmp_path):
    np.save(tmp_path / "map.npy", np.kron(np.eye(4), np.ones((4, 4))) * 0.9)
    code, _stdout, stderr = run_cli(["sweep", tmp_path / "map.npy", "--out", tmp_path / "o"])
    assert code == 0, stderr
    _header, records = read_csv(tmp_path / "o" / "sweep.csv")
    assert len(records) == 2 * (61 + 3 + 1)  # 1:1e5:61, the render betas 50, 400, 15000 (100 is on it), inf
    assert {record["prior"] for record in records} == {"uniform"}
    assert not (tmp_path / "o" / "map_prior_uniform.png").exists()


def as_classes(p):
    return np.stack([1.0 - p, p], axis=-1)


def test_sweep_several_variables_writes_each_variables_curve(tmp_path, capsys):
    rng = np.random.default_rng(4)
    occupancy = as_classes((rng.random((16, 16)) < 0.3).astype(float))
    terrain = np.kron(rng.dirichlet(np.ones(3), size=(4, 4)), np.ones((4, 4, 1)))
    zone = np.zeros((16, 16))
    zone[2:9, 3:12] = 1.0
    path = tmp_path / "three.npz"
    np.savez(path, occupancy=occupancy, terrain=terrain, people=as_classes(zone))
    out = tmp_path / "sweep"
    options = ["--relevant", "occupancy", "--relevant", "terrain=0.5", "--private", "people=0.3"]
    code, stdout, err = run(["sweep", path, *options, "--betas", "1:1e3:4", "--render", "30", "--out", out], capsys)
    assert code == 0, err
    assert (out / "variable_plane_uniform.png").stat().st_size > 0
    assert "variable_plane_uniform.png" in (out / "report.html").read_text(encoding="utf-8")
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    joints = {
        "occupancy": occupancy / occupancy[..., :1].size,
        "terrain": terrain / 256,
        "people": as_classes(zone) / 256,
    }
    problem = ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain}, {"people": as_classes(zone)}, {"terrain": 0.5, "people": 0.3}
    )
    checked = 0
    for row in rows:
        if row["algorithm"] != "qtree":
            continue
        tree = ibtree.q_tree_search(problem, float(row["beta"]))
        assert int(row["n_leaves"]) == tree.n_leaves
        for name, joint in joints.items():  # each variable's bits, scored from the encoder by scipy
            expected = measures_from_encoder(joint, np.asarray(tree.encoder))[0]
            assert float(row[f"I_TV:{name}"]) == pytest.approx(expected, abs=1e-9)
        checked += 1
    assert checked >= 5  # the sampled betas, the rendered one and inf
