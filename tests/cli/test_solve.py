"""`ibtree solve` end to end, and its errors: one line, exit status 2, no output file."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import ibtree
from cliutil import run
from datafiles import MOVINGAI_MAPS, REPO_DATA, ROS_MAPS, data_path, movingai_map, ros_yaml
from ibtree.io import read_map
from oracle import measures_from_encoder


@pytest.fixture
def occupancy_file(tmp_path):
    occupancy = np.random.default_rng(0).random((12, 10))
    path = tmp_path / "map.npy"
    np.save(path, occupancy)
    return path, occupancy


def test_solve_writes_json_and_png_matching_the_library(occupancy_file, tmp_path, capsys):
    path, occupancy = occupancy_file
    code, out, err = run(
        ["solve", path, "--beta", "50", "--json", tmp_path / "t.json", "--png", tmp_path / "t.png"], capsys
    )
    assert code == 0 and err == ""
    document = json.loads((tmp_path / "t.json").read_text())
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 50)
    assert document["format"] == "ibtree.abstraction/1"
    assert document["algorithm"] == "qtree" and document["beta"] == 50.0
    assert document["shape"] == [12, 10] and document["depth"] == 4
    assert document["leaves"] == sorted(document["leaves"]) == tree.leaves.tolist()
    assert set(document["metrics"]) == {"I_TX", "I_TY", "I_XY", "H_X", "lagrangian", "n_leaves", "n_cells"}
    # The JSON's leaves alone determine the measures: recompute them from an encoder.
    encoder = np.zeros((16, 16), dtype=int)
    for number, (level, i, j) in enumerate(document["leaves"]):
        size = 1 << (4 - level)
        encoder[i * size : (i + 1) * size, j * size : (j + 1) * size] = number
    joint = np.stack([1 - occupancy, occupancy], axis=-1) / occupancy.size
    info, cost = measures_from_encoder(joint, encoder[:12, :10])
    assert document["metrics"]["I_TY"] == pytest.approx(info, abs=1e-12)
    assert document["metrics"]["I_TX"] == pytest.approx(cost, abs=1e-12)
    assert document["metrics"]["n_leaves"] == len(document["leaves"])
    with Image.open(tmp_path / "t.png") as png:
        assert png.mode == "P"  # a binary map fits a palette
        image = np.asarray(png.convert("RGB"))
    # Default scale: the long side at least 1024 pixels, ceil(1024 / 12) = 86 per cell.
    assert image.shape == (12 * 86, 10 * 86, 3)
    np.testing.assert_array_equal(image, ibtree.render_image(tree, scale=86))
    assert f"leaves  {tree.n_leaves} of 120 cells" in out


def test_solve_beta_inf_and_greedy(tmp_path, capsys):
    # A 16x16 map (no padding) of continuous random occupancies: every split informs, so
    # even Greedy reaches full resolution at beta = inf.
    path = tmp_path / "square.npy"
    np.save(path, np.random.default_rng(0).random((16, 16)))
    code, out, _ = run(["solve", path, "--beta", "inf", "--algorithm", "greedy", "--json", tmp_path / "g.json"], capsys)
    document = json.loads((tmp_path / "g.json").read_text())
    assert code == 0 and document["beta"] is None and document["algorithm"] == "greedy"
    assert document["metrics"]["n_leaves"] == 256
    assert "beta inf" in out


def test_greedy_stops_where_all_mass_sits_in_one_child(occupancy_file, tmp_path, capsys):
    # 12x10 padded to 16x16: the node of rows 8-15, columns 8-15 has mass only in its
    # child of rows 8-11, columns 8-11, so its own split gains nothing (dL = 0) and Greedy
    # stops there; Q-tree search looks through it and splits all 120 cells.
    path, _ = occupancy_file
    run(["solve", path, "--beta", "inf", "--algorithm", "greedy", "--json", tmp_path / "g.json"], capsys)
    run(["solve", path, "--beta", "inf", "--json", tmp_path / "q.json"], capsys)
    greedy, qtree = (json.loads((tmp_path / n).read_text()) for n in ("g.json", "q.json"))
    assert qtree["metrics"]["n_leaves"] == 120
    assert [1, 1, 1] in greedy["leaves"]  # the level-1 node stayed a leaf
    assert greedy["metrics"]["n_leaves"] == 120 - 8 + 1  # its 2x4 cells became one leaf


def test_solve_gaussian_prior_and_npy_prior_agree(occupancy_file, tmp_path, capsys):
    path, occupancy = occupancy_file
    prior = ibtree.gaussian_prior(occupancy.shape, [6, 4], 2.0)
    np.save(tmp_path / "prior.npy", prior)
    run(["solve", path, "--beta", "30", "--prior", "gaussian:6,4:2", "--json", tmp_path / "a.json"], capsys)
    run(["solve", path, "--beta", "30", "--prior", tmp_path / "prior.npy", "--json", tmp_path / "b.json"], capsys)
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a["leaves"] == b["leaves"]
    expected = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 30)
    assert a["leaves"] == expected.leaves.tolist()


def test_solve_reads_npz_with_three_classes_and_p_x(tmp_path, capsys):
    rng = np.random.default_rng(5)
    conditional = rng.dirichlet(np.ones(3), size=(6, 6))
    p_x = rng.random((6, 6))
    np.savez(tmp_path / "m.npz", p_y_given_x=conditional, p_x=p_x)
    code, _, _ = run(["solve", tmp_path / "m.npz", "--beta", "20", "--json", tmp_path / "m.json"], capsys)
    expected = ibtree.q_tree_search(ibtree.Problem.from_conditional(conditional, prior=p_x), 20)
    assert code == 0
    assert json.loads((tmp_path / "m.json").read_text())["leaves"] == expected.leaves.tolist()


def test_solve_reads_greyscale_images_as_one_minus_v_over_255(tmp_path, capsys):
    pixels = np.array(
        [[0, 255, 255, 255], [255, 255, 255, 255], [128, 128, 255, 255], [128, 128, 255, 255]], dtype=np.uint8
    )
    for suffix in (".png", ".pgm"):
        Image.fromarray(pixels).save(tmp_path / f"m{suffix}")
        code, _, _ = run(["solve", tmp_path / f"m{suffix}", "--beta", "inf", "--json", tmp_path / "m.json"], capsys)
        document = json.loads((tmp_path / "m.json").read_text())
        expected = ibtree.q_tree_search(ibtree.Problem.from_occupancy(1 - pixels / 255.0), float("inf"))
        assert code == 0 and document["leaves"] == expected.leaves.tolist()
        # Top-left quadrant splits (one black pixel), bottom-left stays one grey leaf.
        assert [1, 1, 0] in document["leaves"] and [2, 0, 0] in document["leaves"]


def _write(tmp_path, name, content):
    path = tmp_path / name
    if isinstance(content, np.ndarray):
        np.save(path, content)
    elif isinstance(content, bytes):
        path.write_bytes(content)
    else:
        content(path)
    return path


def _truncated_png(path):
    Image.fromarray((np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)).save(
        path.with_suffix(".full.png")
    )
    data = path.with_suffix(".full.png").read_bytes()
    path.write_bytes(data[: len(data) // 2])


BAD_MAPS = {
    "missing file": (None, "no such file"),
    "unknown format": ("m.txt", "unknown map format"),
    "corrupt npy": ("m.npy", "not a valid .npy array"),
    "nan": (np.array([0.5, np.nan]), "has nan at index \\(1,\\)"),
    "inf": (np.array([[0.5, np.inf]]), "has inf at index \\(0, 1\\)"),
    "outside [0, 1]": (np.array([0.5, 1.5]), "outside \\[0, 1\\]"),
    "0 dimensions": (np.array(0.5), "needs 1 to 3 dimensions, got shape \\(\\)"),
    "4 dimensions": (np.zeros((2, 2, 2, 2)), "needs 1 to 3 dimensions, got shape \\(2, 2, 2, 2\\)"),
    "empty grid": (np.zeros((0, 4)), "empty"),
    "non-numeric": (np.array(["a", "b"]), "holds text"),
    "object array": ("o.npy", "holds Python objects"),
    "truncated image": ("t.png", "truncated"),
    "not an image": ("x.png", "not an image"),
    "npz without p_y_given_x": ("n.npz", "needs an array 'p_y_given_x'"),
    "rows not summing to 1": ("r.npz", "sums to"),
}


@pytest.mark.parametrize("case", sorted(BAD_MAPS))
def test_bad_maps_give_one_line_exit_2_and_no_output(case, tmp_path, capsys):
    content, message = BAD_MAPS[case]
    if content is None:
        path = tmp_path / "absent.npy"
    elif isinstance(content, np.ndarray):
        path = _write(tmp_path, "bad.npy", content)
    elif content == "m.txt":
        path = _write(tmp_path, "m.txt", b"0.5 0.5\n")
    elif content == "m.npy":
        path = _write(tmp_path, "m.npy", b"\x93NUMPY garbage")
    elif content == "o.npy":
        path = _write(tmp_path, "o.npy", lambda p: np.save(p, np.array([None, 1], dtype=object), allow_pickle=True))
    elif content == "t.png":
        path = _write(tmp_path, "t.png", _truncated_png)
    elif content == "x.png":
        path = _write(tmp_path, "x.png", b"this is not a png")
    elif content == "n.npz":
        path = _write(tmp_path, "n.npz", lambda p: np.savez(p, other=np.zeros(3)))
    else:
        path = _write(tmp_path, "r.npz", lambda p: np.savez(p, p_y_given_x=np.array([[0.5, 0.6]])))
    out_json, out_png = tmp_path / "out.json", tmp_path / "out.png"
    code, out, err = run(["solve", path, "--beta", "10", "--json", out_json, "--png", out_png], capsys)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("ibtree: error: ")
    assert __import__("re").search(message, err), err
    assert "Traceback" not in err
    assert not out_json.exists() and not out_png.exists()
    assert not list(tmp_path.glob(".out.*"))  # no staged leftovers


BAD_OPTIONS = {
    "beta zero": (["--beta", "0"], "--beta"),
    "beta negative": (["--beta", "-3"], "--beta"),
    "beta nan": (["--beta", "nan"], "--beta"),
    "beta not a number": (["--beta", "lots"], "--beta"),
    "beta missing": ([], "--beta"),
    "negative prior": (["--beta", "1", "--prior", "NEG"], "negative weight"),
    "all-zero prior": (["--beta", "1", "--prior", "ZERO"], "all weights are zero"),
    "prior shape": (["--beta", "1", "--prior", "SHAPE"], "does not match"),
    "prior missing": (["--beta", "1", "--prior", "nowhere.npy"], "no such file"),
    "prior text": (["--beta", "1", "--prior", "gaussian:1:2"], "mean has 1 coordinates"),
    "prior variance": (["--beta", "1", "--prior", "gaussian:1,1:-2"], "variance"),
    "prior kind": (["--beta", "1", "--prior", "cauchy"], "expected 'uniform'"),
    "algorithm": (["--beta", "1", "--algorithm", "astar"], "astar"),
    "output folder": (["--beta", "1", "--json", "NOFOLDER"], "does not exist"),
}


@pytest.mark.parametrize("case", sorted(BAD_OPTIONS))
def test_bad_options_give_one_line_exit_2_and_no_output(case, occupancy_file, tmp_path, capsys):
    path, _ = occupancy_file
    options, message = BAD_OPTIONS[case]
    priors = {"NEG": -np.ones((12, 10)), "ZERO": np.zeros((12, 10)), "SHAPE": np.ones((3, 3))}
    argv = []
    for option in options:
        if option in priors:
            np.save(tmp_path / f"{option}.npy", priors[option])
            option = tmp_path / f"{option}.npy"
        elif option == "NOFOLDER":
            option = tmp_path / "missing" / "x.json"
        argv.append(option)
    out_json = tmp_path / "out.json"
    if "--json" not in options:
        argv += ["--json", out_json]
    code, _out, err = run(["solve", path, *argv], capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out_json.exists()


def test_console_script_prints_no_traceback(tmp_path):
    script = Path(sys.executable).with_name("ibtree")
    result = subprocess.run(
        [str(script), "solve", str(tmp_path / "none.npy"), "--beta", "1"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"ibtree: error: {tmp_path / 'none.npy'}: no such file"]


def test_help_exits_zero(capsys):
    code, out, _ = run(["solve", "--help"], capsys)
    assert code == 0 and "--beta" in out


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
