"""`ibtree solve` on real maps: readers by extension, map-frame outputs, clean failures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import ibtree
from cliutil import run
from datafiles import MOVINGAI_MAPS, REPO_DATA, ROS_MAPS, data_path, movingai_map, ros_yaml
from ibtree.io import read_map

REAL_MAPS = [f"ros/{stem}.yaml" for stem in ROS_MAPS] + [f"movingai/{stem}.map" for stem in MOVINGAI_MAPS]
OCTOMAP = REPO_DATA / "octomap" / "geb079.bt"


@pytest.mark.parametrize("relative", REAL_MAPS)
def test_every_real_2d_map_solves_with_every_output(relative, tmp_path, capsys):
    path = data_path(relative)
    outputs = {
        "json": tmp_path / "t.json",
        "geojson": tmp_path / "t.geojson",
        "ros-map": tmp_path / "t.yaml",
        "png": tmp_path / "render.png",
    }
    argv = ["solve", path, "--beta", "200"] + [x for key, out in outputs.items() for x in (f"--{key}", out)]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    document = json.loads(outputs["json"].read_text())
    n_leaves = document["metrics"]["n_leaves"]
    assert f"leaves  {n_leaves} of" in out
    assert len(json.loads(outputs["geojson"].read_text())["features"]) == n_leaves
    assert ("frame" in document) == (path.suffix == ".yaml")
    with Image.open(tmp_path / "t.pgm") as image:
        assert image.format == "PPM" and image.mode == "L"
        assert image.size == tuple(reversed(document["shape"]))


def test_turtlebot_json_and_geojson_corners_by_hand(tmp_path, capsys):
    # turtlebot3_world: 384 x 384, resolution 0.05, origin (-10, -10): the map covers
    # [-10, 9.2] x [-10, 9.2]; the root at beta -> 0 is one leaf covering all of it.
    path = ros_yaml("turtlebot3_world")
    code, _, err = run(
        ["solve", path, "--beta", "1e-9", "--json", tmp_path / "t.json", "--geojson", tmp_path / "t.geojson"], capsys
    )
    assert code == 0, err
    document = json.loads((tmp_path / "t.json").read_text())
    assert document["leaves"] == [[0, 0, 0]]
    assert document["frame"] == {"resolution": 0.05, "origin": [-10.0, -10.0, 0.0], "axes": ["-y", "x"]}
    np.testing.assert_allclose(document["leaf_boxes"], [[-10.0, -10.0, 9.2, 9.2]], atol=1e-9)
    (ring,) = json.loads((tmp_path / "t.geojson").read_text())["features"][0]["geometry"]["coordinates"]
    np.testing.assert_allclose(ring, [[-10, -10], [9.2, -10], [9.2, 9.2], [-10, 9.2], [-10, -10]], atol=1e-9)


def test_willow_leaf_boxes_match_the_yaml_for_every_leaf(tmp_path, capsys):
    # willow: 566 wide, 608 high, resolution 0.1, origin (0, 0). A leaf (k, i, j) of a
    # depth-10 tree covers rows [i s, (i+1) s) and columns [j s, (j+1) s), s = 2**(10-k),
    # cropped to the map: x = 0.1 * column, y = 0.1 * (608 - row).
    path = ros_yaml("willow-2010-02-18-0.10")
    code, _, err = run(["solve", path, "--beta", "500", "--json", tmp_path / "w.json"], capsys)
    assert code == 0, err
    document = json.loads((tmp_path / "w.json").read_text())
    assert document["depth"] == 10
    leaves = np.array(document["leaves"])
    size = 2 ** (10 - leaves[:, 0])
    rows0, cols0 = leaves[:, 1] * size, leaves[:, 2] * size
    rows1, cols1 = np.minimum(rows0 + size, 608), np.minimum(cols0 + size, 566)
    expected = np.column_stack([0.1 * cols0, 0.1 * (608 - rows1), 0.1 * cols1, 0.1 * (608 - rows0)])
    np.testing.assert_allclose(document["leaf_boxes"], expected, atol=1e-9)


def test_ros_export_of_a_real_map_reads_back_as_the_abstraction(tmp_path, capsys):
    path = ros_yaml("aws_small_house")
    code, _, err = run(["solve", path, "--beta", "300", "--ros-map", tmp_path / "house.yaml"], capsys)
    assert code == 0, err
    data = read_map(path)
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(data), 300.0)
    cells = tree.cell_values()[..., 1]
    unknown = ~data.known  # exactly the input's unknown cells, whatever the leaves
    assert unknown.any() and (~unknown).any() and not np.isnan(cells[~unknown]).any()
    back = read_map(tmp_path / "house.yaml")
    np.testing.assert_array_equal(back.known, data.known)
    np.testing.assert_array_equal(back.p_x, (~unknown).astype(float))
    assert np.abs(back.occupancy[~unknown] - cells[~unknown]).max() <= 0.5 / 100 + 1e-12
    assert back.frame.origin == data.frame.origin and back.frame.resolution == data.frame.resolution
    saved = yaml.safe_load((tmp_path / "house.yaml").read_text())
    assert saved["origin"] == [-12.5, -12.5, 0.0] and saved["image"] == "house.pgm"
    assert saved["mode"] == "raw"


def test_unknown_uncertain_changes_the_problem(tmp_path, capsys):
    # turtlebot3_world is 94 % unknown: ignored, those cells get p(x) = 0 (H(X) is the log of
    # the number of known cells); uncertain, they keep their weight with p(y=1|x) = 1/2
    # (H(X) = log2 of all 384 * 384 cells).
    path = ros_yaml("turtlebot3_world")
    documents = {}
    for policy in ("ignore", "uncertain"):
        out = tmp_path / f"{policy}.json"
        code, _, err = run(["solve", path, "--beta", "inf", "--unknown", policy, "--json", out], capsys)
        assert code == 0, err
        documents[policy] = json.loads(out.read_text())
    meta = yaml.safe_load(path.read_text())
    with Image.open(path.parent / meta["image"]) as image:
        p = (255.0 - np.asarray(image, dtype=np.float64)) / 255.0
    known = (p > meta["occupied_thresh"]) | (p < meta["free_thresh"])
    assert 0 < known.sum() < known.size
    assert documents["ignore"]["metrics"]["H_X"] == pytest.approx(np.log2(known.sum()), abs=1e-9)
    assert documents["uncertain"]["metrics"]["H_X"] == pytest.approx(np.log2(known.size), abs=1e-9)
    assert documents["ignore"]["leaves"] != documents["uncertain"]["leaves"]
    for policy, document in documents.items():
        tree = ibtree.q_tree_search(ibtree.Problem.from_map(read_map(path, unknown=policy)), math.inf)
        assert document["leaves"] == tree.leaves.tolist(), policy


def test_octomap_solves_at_a_coarser_depth(tmp_path, capsys):
    code, out, err = run(["solve", OCTOMAP, "--beta", "100", "--depth", "15", "--json", tmp_path / "o.json"], capsys)
    assert code == 0, err
    assert out.startswith("grid 244x94x20")
    document = json.loads((tmp_path / "o.json").read_text())
    assert document["frame"]["resolution"] == pytest.approx(0.16)
    np.testing.assert_allclose(document["frame"]["origin"], [-8.0, -7.52, -0.32], atol=1e-9)
    assert len(document["leaf_boxes"][0]) == 6


def test_octomap_refuses_2d_only_outputs(tmp_path, capsys):
    code, _, err = run(
        [
            "solve",
            OCTOMAP,
            "--beta",
            "10",
            "--depth",
            "12",
            "--json",
            tmp_path / "o.json",
            "--geojson",
            tmp_path / "o.geojson",
        ],
        capsys,
    )
    assert code == 2 and "2-D" in err
    assert list(tmp_path.iterdir()) == []


def test_verbose_prints_the_time_split(capsys):
    code, _, err = run(["solve", movingai_map("arena"), "--beta", "10", "--verbose"], capsys)
    assert code == 0
    assert err.startswith("time    read ") and " solve " in err and " write " in err


def corrupt_inputs(folder: Path) -> dict[str, Path]:
    ros = REPO_DATA / "ros"
    cases = {}
    (folder / "truncated.pgm").write_bytes((ros / "turtlebot3_world.pgm").read_bytes()[:3000])
    good = yaml.safe_load((ros / "turtlebot3_world.yaml").read_text())
    for name, change in {
        "truncated_image": {"image": "truncated.pgm"},
        "missing_key": {"resolution": None},
        "image_nowhere": {"image": "nowhere.pgm"},
    }.items():
        document = {**good, "image": str(ros / good["image"]), **change}
        document = {k: v for k, v in document.items() if v is not None}
        cases[name] = folder / f"{name}.yaml"
        cases[name].write_text(yaml.safe_dump(document))
    cases["malformed_yaml"] = folder / "malformed.yaml"
    cases["malformed_yaml"].write_text("image: [unclosed\nresolution: 0.05\n")
    cases["bad_header_map"] = folder / "header.map"
    cases["bad_header_map"].write_text("type octile\nheight 2\nwidth 2\n..\n..\n")
    cases["ragged_map"] = folder / "ragged.map"
    cases["ragged_map"].write_text("type octile\nheight 2\nwidth 3\nmap\n...\n..\n")
    cases["corrupt_bt"] = folder / "corrupt.bt"
    cases["corrupt_bt"].write_bytes(OCTOMAP.read_bytes()[:100_000])
    return cases


BAD_FILE_MESSAGES = {
    "truncated_image": "truncated.pgm: truncated or corrupt image",
    "missing_key": "missing_key.yaml: map YAML is missing 'resolution'",
    "image_nowhere": "nowhere.pgm' does not exist",
    "malformed_yaml": "malformed.yaml: malformed YAML at line 2",
    "bad_header_map": "header.map: not a MovingAI octile map",
    "ragged_map": "ragged.map: row 1 has 2 characters, the header says width 3",
    "corrupt_bt": "corrupt.bt: corrupt OctoMap file",
}


@pytest.mark.parametrize("case", sorted(BAD_FILE_MESSAGES))
def test_bad_files_give_one_line_exit_2_and_no_output(case, tmp_path, capfd):
    inputs = tmp_path / "in"
    inputs.mkdir()
    path = corrupt_inputs(inputs)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code, out, err = run(
        [
            "solve",
            path,
            "--beta",
            "10",
            "--json",
            out_dir / "a.json",
            "--geojson",
            out_dir / "a.geojson",
            "--ros-map",
            out_dir / "a.yaml",
            "--png",
            out_dir / "r.png",
        ],
        capfd,  # file-descriptor capture: the OctoMap binding's own messages show up too
    )
    assert code == 2
    assert err.startswith("ibtree: error: ") and err.count("\n") == 1
    assert BAD_FILE_MESSAGES[case] in err, err  # the error names the file and what is wrong
    assert out == ""
    assert list(out_dir.iterdir()) == []


def test_depth_on_a_2d_map_is_refused(tmp_path, capsys):
    code, _, err = run(["solve", movingai_map("arena"), "--beta", "10", "--depth", "3"], capsys)
    assert code == 2 and "--depth" in err
