"""The MovingAI .scen reader: coordinates, precision, malformed files."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree.errors import InputError
from ibtree.io.scenarios import read_scenarios


def write(tmp_path, text, name="m.map.scen"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_coordinates_as_row_column(tmp_path):
    path = write(
        tmp_path, "version 1\n3\tmaps/x/m.map\t5\t4\t1\t2\t4\t3\t3.41421\n7\tmaps/x/m.map\t5\t4\t0\t0\t0\t0\t0\n"
    )
    scenarios = read_scenarios(path)
    # x is the column, y the row.
    assert scenarios.start.tolist() == [[2, 1], [0, 0]]
    assert scenarios.goal.tolist() == [[3, 4], [0, 0]]
    assert scenarios.bucket.tolist() == [3, 7]
    assert scenarios.map_shape == (4, 5)
    assert scenarios.map_path() == tmp_path / "m.map"
    assert scenarios.tolerance[0] == pytest.approx(1e-5 * 3.41421)
    assert scenarios.line.tolist() == [2, 3]
    assert len(scenarios.head(1)) == 1


def test_two_decimal_files_get_the_two_decimal_precision(tmp_path):
    path = write(tmp_path, "version 1.0\n1 m.map 4 4 0 0 3 3 4.24\n1 m.map 4 4 0 0 3 0 3.00\n")
    np.testing.assert_array_equal(read_scenarios(path).tolerance, [0.005, 0.005])


@pytest.mark.parametrize(
    "text, message",
    [
        ("version 2\n", "line 1 should be 'version 1'"),
        ("version 1\n", "no scenario lines"),
        ("version 1\n0 m.map 4 4 0 0 3\n", "line 2 has 7 fields"),
        ("version 1\n0 m.map 4 4 0 0 3 x 1\n", "line 2: bucket, sizes and coordinates must be integers"),
        ("version 1\n0 m.map 4 4 0 0 3 3 nan\n", "line 2: the optimal length must be a finite number"),
        ("version 1\n0 m.map 4 4 0 0 4 3 1\n", r"line 2: goal \(x 4, y 3\) is outside the 4 x 4 map"),
        ("version 1\n0 m.map 4 4 0 0 1 1 1.41421\n0 n.map 4 4 0 0 1 1 1.41421\n", "line 3 names map n.map"),
    ],
)
def test_malformed_files_raise_one_line_errors(tmp_path, text, message):
    with pytest.raises(InputError, match=message) as error:
        read_scenarios(write(tmp_path, text))
    assert "\n" not in str(error.value)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_scenarios(tmp_path / "none.scen")
    path = tmp_path / "b.scen"
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="not ASCII"):
        read_scenarios(path)


def test_check_map_names_both_sizes(tmp_path):
    scenarios = read_scenarios(write(tmp_path, "version 1\n0 m.map 5 4 0 0 1 1 1.41421\n"))
    scenarios.check_map((4, 5))
    with pytest.raises(InputError, match="width 5 and height 4, but m.map is 6 wide and 4 high"):
        scenarios.check_map((4, 6), "m.map")
