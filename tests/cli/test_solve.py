"""`ibtree solve` end to end, and its errors: one line, exit status 2, no output file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import ibtree
from cliutil import run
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
