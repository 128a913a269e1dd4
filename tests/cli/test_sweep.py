"""``ibtree sweep`` (``ibtree/cli/sweep.py``): several variables on the command line give one
information-plane curve per variable and each variable's I(T;V) in ``sweep.csv``."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import ibtree
from cliutil import run
from oracle import measures_from_encoder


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
