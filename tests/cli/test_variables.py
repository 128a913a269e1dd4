"""``--relevant`` / ``--private`` on the command line: a several-variable ``.npz`` and a MovingAI
map solved as the library solves them, and bad input one line, exit 2, no file
(``ibtree/cli/variables.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ibtree
from cliutil import run
from oracle import measures_from_encoder


def as_classes(p):
    return np.stack([1.0 - p, p], axis=-1)


@pytest.fixture
def three_variables(tmp_path):
    rng = np.random.default_rng(3)
    occupancy = as_classes((rng.random((24, 20)) < 0.25).astype(float))
    terrain = np.kron(rng.dirichlet(np.ones(3), size=(6, 5)), np.ones((4, 4, 1)))
    zone = np.zeros((24, 20))
    zone[4:14, 6:18] = 1.0
    people = as_classes(zone)
    p_x = rng.random((24, 20))
    path = tmp_path / "three.npz"
    np.savez(path, occupancy=occupancy, terrain=terrain, people=people, p_x=p_x)
    return path, {"occupancy": occupancy, "terrain": terrain, "people": people}, p_x


ARGS = ["--relevant", "occupancy=1", "--relevant", "terrain=0.5", "--private", "people=0.5"]


def test_solve_several_variables_matches_the_library_and_the_encoder(three_variables, tmp_path, capsys):
    path, arrays, p_x = three_variables
    out_json, out_geojson = tmp_path / "t.json", tmp_path / "t.geojson"
    code, out, err = run(
        [
            "solve",
            path,
            "--beta",
            "3000",
            *ARGS,
            "--json",
            out_json,
            "--geojson",
            out_geojson,
            "--png",
            tmp_path / "t.png",
            "--png-variable",
            "people",
        ],
        capsys,
    )
    assert code == 0, err
    problem = ibtree.Problem.from_variables(
        {"occupancy": arrays["occupancy"], "terrain": arrays["terrain"]},
        {"people": arrays["people"]},
        {"terrain": 0.5, "people": 0.5},
        prior=p_x,
    )
    expected = ibtree.q_tree_search(problem, 3000)
    loaded = ibtree.load(out_json)
    assert loaded.leaves.tolist() == expected.leaves.tolist() and expected.n_leaves > 1
    assert loaded.variables.names == ("occupancy", "terrain", "people")
    joint_weight = p_x / p_x.sum()
    for name, array in arrays.items():
        info, _ = measures_from_encoder(array * joint_weight[..., None], np.asarray(loaded.encoder))
        assert loaded.information[name] == pytest.approx(info, abs=1e-11)
        assert f"{name} (weight" in out
    features = json.loads(out_geojson.read_text())["features"]
    assert features[0]["properties"]["p_people"] == pytest.approx(float(loaded.p_v_given_t("people")[0, 1]))
    assert len(features[0]["properties"]["p_terrain"]) == 3
    assert (tmp_path / "t.png").is_file()


def test_solve_movingai_traversable_and_terrain(tmp_path, capsys):
    path = tmp_path / "tiny.map"
    rows = ["..TT....", "..TT.@@.", "WW....@.", "WW..S...", "........", ".@@.....", ".@@..TT.", "......T."]
    path.write_text("type octile\nheight 8\nwidth 8\nmap\n" + "\n".join(rows) + "\n")
    code, out, err = run(
        [
            "solve",
            path,
            "--beta",
            "inf",
            "--relevant",
            "traversable",
            "--relevant",
            "terrain=0.5",
            "--json",
            tmp_path / "t.json",
        ],
        capsys,
    )
    assert code == 0, err
    tree = ibtree.load(tmp_path / "t.json")
    # Every terrain boundary is kept at beta = inf: the terrain of each leaf is pure.
    terrain = tree.p_v_given_t("terrain")
    assert np.allclose(terrain.max(axis=1), 1.0)
    # Without the options the map reads as today: one occupancy variable, no "variables".
    code, out, err = run(["solve", path, "--beta", "inf", "--json", tmp_path / "one.json"], capsys)
    assert code == 0, err
    assert "variables" not in json.loads((tmp_path / "one.json").read_text())


BAD = {
    "different grids": (
        {"a": as_classes(np.zeros((4, 4))), "b": as_classes(np.zeros((4, 5)))},
        ["--relevant", "a", "--relevant", "b"],
        "differs from the grid",
    ),
    "rows not summing to 1": ({"a": np.full((4, 4, 2), 0.6)}, ["--relevant", "a"], "sums to 1.2"),
    "negative weight": (
        {"a": as_classes(np.zeros((4, 4))), "b": as_classes(np.ones((4, 4)))},
        ["--relevant", "a", "--private", "b=-1"],
        "expected a number >= 0",
    ),
    "NaN weight": ({"a": as_classes(np.zeros((4, 4)))}, ["--relevant", "a=nan"], "finite number"),
    "not a number": ({"a": as_classes(np.zeros((4, 4)))}, ["--relevant", "a=x"], "expected NAME=WEIGHT"),
    "unknown name": ({"a": as_classes(np.zeros((4, 4)))}, ["--relevant", "a", "--private", "c"], "no array 'c'"),
    "repeated name": ({"a": as_classes(np.zeros((4, 4)))}, ["--relevant", "a", "--private", "a"], "given twice"),
    "no relevant variable": ({"a": as_classes(np.zeros((4, 4)))}, ["--private", "a"], "at least one relevant"),
    "unknown --png-variable": (
        {"a": as_classes(np.zeros((4, 4)))},
        ["--relevant", "a", "--png-variable", "z"],
        "no variable named 'z'",
    ),
}


BAD["markup in a name"] = (
    {"<script>": as_classes(np.zeros((4, 4)))},
    ["--relevant", "<script>"],
    "expected a non-empty identifier",
)
#: Each command that takes --relevant/--private, with its output option (--png-variable is
#: solve's alone).
COMMANDS = {
    "solve": lambda out: ["--beta", "5", "--json", out],
    "sweep": lambda out: ["--betas", "1:100:3", "--render", "10", "--out", out],
    "view": lambda out: ["--out", out],
}


@pytest.mark.parametrize(
    ("case", "command"),
    [
        (case, command)
        for case in sorted(BAD)
        for command in sorted(COMMANDS)
        if command == "solve" or "--png-variable" not in BAD[case][1]
    ],
)
def test_bad_several_variable_input_is_one_line_exit_2_no_file(case, command, tmp_path, capsys):
    arrays, options, message = BAD[case]
    path = tmp_path / "map.npz"
    np.savez(path, **arrays)
    out = tmp_path / "t.out"
    code, stdout, err = run([command, path, *options, *COMMANDS[command](out)], capsys)
    assert code == 2, err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_several_variables_need_a_npz_or_a_movingai_map(tmp_path, capsys):
    path = tmp_path / "map.npy"
    np.save(path, np.zeros((4, 4)))
    code, _, err = run(["solve", path, "--beta", "5", "--relevant", "a"], capsys)
    assert code == 2 and "from a .npz or a MovingAI .map" in err
