"""Option values on the command line: image formats and scale, numbers that overflow, betas, the
first-split hint (``ibtree/cli/options.py``)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import ibtree
from cliutil import run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def map_file(tmp_path):
    occupancy = np.random.default_rng(0).random((30, 21)) ** 3
    path = tmp_path / "map.npy"
    np.save(path, occupancy)
    return path, occupancy


@pytest.mark.parametrize(
    "suffix, pillow_format", [(".gif", "GIF"), (".bmp", "BMP"), (".tif", "TIFF"), (".webp", "WEBP"), (".PNG", "PNG")]
)
def test_png_writes_the_format_of_its_extension(map_file, tmp_path, capsys, suffix, pillow_format):
    path, occupancy = map_file
    out = tmp_path / f"render{suffix}"
    code, _out, err = run(["solve", path, "--beta", "60", "--png", out, "--scale", "3"], capsys)
    assert code == 0, err
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 60)
    with Image.open(out) as image:
        assert image.format == pillow_format
        pixels = np.asarray(image.convert("RGB"))
    np.testing.assert_array_equal(pixels, ibtree.render_image(tree, scale=3))  # lossless in every format


@pytest.mark.parametrize("name", ["out.jpg", "out.jpeg", "out.txt", "out"])
def test_png_refuses_formats_it_cannot_write_well_and_writes_nothing(map_file, tmp_path, capsys, name):
    path, _ = map_file
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code, out, err = run(["solve", path, "--beta", "60", "--json", out_dir / "t.json", "--png", out_dir / name], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("ibtree: error: --png") and repr(Path(name).suffix or "(no extension)") in err
    assert list(out_dir.iterdir()) == []


def test_default_scale_makes_the_long_side_at_least_1024_pixels(tmp_path, capsys):
    # den520d's shape (257 x 256): 4 pixels per cell, 1028 x 1024, where 1 pixel per cell
    # would let the borders hide the leaves of one or two cells.
    np.save(tmp_path / "m.npy", np.random.default_rng(1).random((257, 256)))
    code, _out, err = run(["solve", tmp_path / "m.npy", "--beta", "10", "--png", tmp_path / "m.png"], capsys)
    assert code == 0, err
    with Image.open(tmp_path / "m.png") as image:
        assert image.size == (1024, 1028)
    np.save(tmp_path / "big.npy", np.zeros((1100, 7)))
    code, _out, err = run(["solve", tmp_path / "big.npy", "--beta", "10", "--png", tmp_path / "big.png"], capsys)
    with Image.open(tmp_path / "big.png") as image:
        assert image.size == (7, 1100)  # already over 1024: one pixel per cell


@pytest.mark.parametrize("scale", ["0", "-2", "1.5", "x", "100000"])
def test_bad_scale_is_one_line_exit_2(map_file, tmp_path, capsys, scale):
    path, _ = map_file
    code, _out, err = run(["solve", path, "--beta", "60", "--png", tmp_path / "r.png", "--scale", scale], capsys)
    assert code == 2 and err.startswith("ibtree: error: --scale") and err.count("\n") == 1
    assert not (tmp_path / "r.png").exists()


@pytest.mark.parametrize(
    "argv, option",
    [
        (["solve", "{map}", "--beta", "1e400"], "--beta"),
        (["solve", "{map}", "--max-bits", "1e309"], "--max-bits"),
        (["solve", "{map}", "--beta", "10", "--prior", "gaussian:1e400,3:4"], "--prior"),
        (["sweep", "{map}", "--betas", "1:1e400:5", "--out", "{out}"], "--betas"),
    ],
)
def test_finite_numbers_that_overflow_are_errors_not_infinity(map_file, tmp_path, capsys, argv, option):
    path, _ = map_file
    argv = [a.format(map=path, out=tmp_path / "o") for a in argv]
    code, _out, err = run(argv, capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"ibtree: error: {option}") and "too large" in err


def test_inf_is_still_accepted(map_file, capsys):
    path, _ = map_file
    for text in ("inf", "Infinity", "+inf"):
        code, out, err = run(["solve", path, "--beta", text], capsys)
        assert code == 0 and "beta inf" in out, err


def first_split(out: str) -> tuple[float, int]:
    match = re.search(r"first split is at beta = ([0-9.e+-]+) \((\d+) leaves above it\)", out)
    assert match, out
    return float(match.group(1)), int(match.group(2))


def test_root_alone_prints_where_the_first_split_is(capsys):
    path = ROOT / "tests" / "data" / "ros" / "willow-2010-02-18-0.10.yaml"
    code, out, err = run(["solve", path, "--beta", "100"], capsys)
    assert code == 0, err
    assert "leaves  1 of" in out
    beta, n_leaves = first_split(out)
    assert beta > 100
    # The direct search on either side of the printed value (6 significant digits).
    problem = ibtree.Problem.from_map(ibtree.io.read_map(path))
    levels = ibtree.compute_levels(problem)
    assert ibtree.q_tree_search(levels, beta * (1 - 1e-5)).n_leaves == 1
    assert ibtree.q_tree_search(levels, beta * (1 + 1e-5)).n_leaves == n_leaves > 1


def test_a_budget_the_first_split_overshoots_says_so(tmp_path, capsys):
    # A checkerboard: no block above the cells informs, so Q-tree search opens the whole
    # tree at one beta, from 1 leaf to 64; the beta-path tree within 40 leaves is the root
    # alone (the exact --max-leaves tree is not: it has 40 leaves).
    board = np.indices((8, 8)).sum(axis=0) % 2
    np.save(tmp_path / "board.npy", board.astype(float))
    code, out, err = run(["solve", tmp_path / "board.npy", "--beta-for-leaves", "40"], capsys)
    assert code == 0, err
    assert "leaves  1 of 64" in out and "over the budget" in out
    assert first_split(out)[1] == 64
    code, out, err = run(["solve", tmp_path / "board.npy", "--beta", "inf"], capsys)
    assert code == 0 and "hint" not in out


def test_a_map_without_information_says_no_beta_splits_it(tmp_path, capsys):
    np.save(tmp_path / "flat.npy", np.full((5, 5), 0.3))
    code, out, _err = run(["solve", tmp_path / "flat.npy", "--beta", "inf"], capsys)
    assert code == 0 and "the root alone for every beta" in out
