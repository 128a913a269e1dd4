"""What every reader returns (``ibtree/io/mapdata.py``): a map's shape and p(y|x), the
unknown-space policies, numeric arrays only, one-line messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ibtree import InputError
from ibtree.io import MapData
from ibtree.io.mapdata import UNKNOWN_POLICIES, apply_unknown, check_numeric, check_unknown, first_line


def test_a_binary_map_gives_both_classes_and_its_grid_shape():
    occupancy = np.array([[0.0, 0.25], [1.0, 0.5]])
    data = MapData(occupancy=occupancy)
    assert data.shape == (2, 2)
    np.testing.assert_array_equal(data.conditional[..., 0], 1 - occupancy)
    np.testing.assert_array_equal(data.conditional[..., 1], occupancy)
    classes = np.full((3, 2, 4), 0.25)
    assert MapData(p_y_given_x=classes).shape == (3, 2) and MapData(p_y_given_x=classes).conditional is classes


def test_a_bool_map_is_kept_at_one_byte_a_cell():
    cells = np.array([[True, False, True]])
    data = MapData(occupancy=cells)
    assert data.occupancy.dtype == bool and data.shape == (1, 3)
    np.testing.assert_array_equal(data.conditional, [[[0, 1], [1, 0], [0, 1]]])


def test_the_unknown_policies():
    assert UNKNOWN_POLICIES == ("ignore", "uncertain")
    for policy in UNKNOWN_POLICIES:
        check_unknown(policy)
    with pytest.raises(InputError, match="unknown: expected one of ignore, uncertain, got 'zero'"):
        check_unknown("zero")


def test_ignore_gives_unknown_cells_no_weight_and_uncertain_keeps_every_weight():
    occupancy = np.array([0.0, 0.5, 1.0])
    known = np.array([True, False, True])
    same, weights = apply_unknown(occupancy, known, "ignore", Path("m.yaml"))
    assert same is occupancy and weights.tolist() == [1.0, 0.0, 1.0]
    assert apply_unknown(occupancy, known, "uncertain", Path("m.yaml"))[1] is None
    assert apply_unknown(occupancy, np.ones(3, bool), "ignore", Path("m.yaml"))[1] is None
    with pytest.raises(InputError, match=r"m.yaml: every cell is unknown.*--unknown uncertain"):
        apply_unknown(occupancy, np.zeros(3, bool), "ignore", Path("m.yaml"))


def test_only_numbers_and_bools_are_read():
    for array in (np.zeros(2), np.zeros(2, np.uint8), np.zeros(2, bool)):
        check_numeric(array, Path("m.npy"))
    for array in (np.array(["a"]), np.array([None], dtype=object), np.array(["2026-01-01"], dtype="datetime64[D]")):
        with pytest.raises(InputError, match=r"^m.npy: occupancy is not numeric"):
            check_numeric(array, Path("m.npy"), "occupancy")


def test_first_line_of_an_error():
    assert first_line(ValueError("one\ntwo")) == "one"
    assert first_line(KeyError()) == "KeyError"
