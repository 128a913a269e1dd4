"""MovingAI ``.map`` grids in: every real map counted by character, terrain letters, line endings,
bad files, traversable and terrain as variables (``ibtree/io/movingai.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from datafiles import MOVINGAI_MAPS, movingai_map
from handmade import one_line_error
from ibtree.io import movingai_variables, read_map, read_movingai
from ibtree.io.movingai import TERRAIN_CLASSES


# -- MovingAI ------------------------------------------------------------------------------
@pytest.mark.parametrize("stem", MOVINGAI_MAPS)
def test_every_real_movingai_map_counts_its_characters(stem):
    path = movingai_map(stem)
    lines = path.read_text().splitlines()
    height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
    text = "".join(lines[4 : 4 + height])
    data = read_map(path)
    assert data.shape == (height, width)
    assert data.frame is None and data.p_x is None
    assert int(data.occupancy.sum()) == sum(text.count(c) for c in "@OTW")
    # MovingAI (x, y) = (column, row) from the top-left.
    assert data.occupancy[0, 0] == (lines[4][0] in "@OTW")
    assert data.occupancy[height - 1, width - 1] == (lines[3 + height][width - 1] in "@OTW")


def test_movingai_every_terrain_character(tmp_path):
    path = tmp_path / "all.map"
    path.write_text("type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n")
    np.testing.assert_array_equal(read_movingai(path).occupancy, [[0, 0, 0, 1], [1, 1, 1, 0]])


def test_movingai_crlf_and_trailing_blank_lines(tmp_path):
    path = tmp_path / "crlf.map"
    path.write_bytes(b"type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n.@\r\n\r\n")
    np.testing.assert_array_equal(read_map(path).occupancy, [[0, 1]])


@pytest.mark.parametrize(
    "text, words",
    [
        ("type square\nheight 1\nwidth 2\nmap\n..\n", "octile"),
        ("type octile\nheight x\nwidth 2\nmap\n..\n", "height"),
        ("type octile\nwidth 2\nheight 1\nmap\n..\n", "height"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", "row 1 has 2"),
        ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", "3 but there are 2"),
        ("type octile\nheight 1\nwidth 2\nmap\n.X\n", "'X'"),
        ("", "octile"),
    ],
)
def test_movingai_bad_files(tmp_path, text, words):
    path = tmp_path / "bad.map"
    path.write_text(text)
    assert words in one_line_error(path)


def test_movingai_gives_traversable_and_the_terrain_letter_as_a_class(tmp_path):
    path = tmp_path / "m.map"
    path.write_text("type octile\nheight 2\nwidth 4\nmap\n.GST\nWO@.\n")
    variables = movingai_variables(read_map(path))
    # Hand-made expectations from the letters: . G S traversable; classes in TERRAIN_CLASSES order.
    assert variables["traversable"][..., 1].tolist() == [[1, 1, 1, 0], [0, 0, 0, 1]]
    names = list(TERRAIN_CLASSES)
    expected = [["ground", "ground", "swamp", "trees"], ["water", "out of bounds", "out of bounds", "ground"]]
    assert [[names[c] for c in row] for row in variables["terrain"].argmax(axis=-1).tolist()] == expected
    assert variables["terrain"].shape == (2, 4, 5) and np.all(variables["terrain"].sum(axis=-1) == 1)
