"""Which zarr chunks are stored, from the store's listing (``ibtree/io/zarr_chunks.py``): the
chunks a test writes, under every key encoding and sharding; the boxes and ranges they meet,
against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ibtree.io.rasters import open_raster
from ibtree.io.zarr_chunks import boxes_meeting, row_segments, stored_chunk_boxes, uncovered_ranges

zarr = pytest.importorskip("zarr")


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"chunk_key_encoding": {"name": "default", "separator": "."}},
        {"chunk_key_encoding": {"name": "v2", "separator": "/"}},
        {"zarr_format": 2},
        {"shards": (8, 12)},
    ],
    ids=["default", "dot", "v2-keys", "zarr-v2", "sharded"],
)
def test_the_stored_chunks_are_those_written(options, tmp_path):
    root = tmp_path / "m.zarr"
    array = zarr.create_array(store=str(root), shape=(19, 30), chunks=(4, 6), dtype="uint8", **options)
    written = [(0, 0), (3, 4), (4, 1)]  # chunk indices; (4, 1) is cut by the edge
    for i, j in written:
        array[i * 4, j * 6] = 7
    lower, upper = stored_chunk_boxes(array, root)
    grid = np.asarray(options.get("shards", (4, 6)))
    expected = {tuple(np.asarray(c) * np.array([4, 6]) // grid * grid) for c in written}
    assert {tuple(row) for row in lower.tolist()} == expected
    np.testing.assert_array_equal(upper, np.minimum(lower + grid, [19, 30]))


def test_a_group_lists_each_member_apart(tmp_path):
    root = tmp_path / "g.zarr"
    group = zarr.open_group(str(root), mode="w")
    occupancy = group.create_array("occupancy", shape=(8, 8), chunks=(4, 4), dtype="uint8")
    known = group.create_array("known", shape=(8, 8), chunks=(2, 2), dtype="bool", fill_value=True)
    occupancy[5, 5] = 1
    known[0, 0] = False
    assert stored_chunk_boxes(occupancy, root)[0].tolist() == [[4, 4]]
    assert stored_chunk_boxes(known, root)[0].tolist() == [[0, 0]]
    source = open_raster(root)
    assert source.constant_boxes(4).tolist() == [[False, True], [True, False]]
    starts, stops, value = source.constant_rows()
    assert (starts.tolist(), stops.tolist(), value) == ([2], [8], True)


def test_boxes_meeting_and_uncovered_ranges_equal_brute_force():
    rng = np.random.default_rng(2)
    shape, side = (37, 21, 9), 4
    lower = rng.integers(0, shape, size=(25, 3))
    upper = np.minimum(lower + rng.integers(1, 12, size=(25, 3)), shape)
    grid = tuple(-(-n // side) for n in shape)
    expected = np.zeros(grid, dtype=bool)
    for index in itertools.product(*map(range, grid)):
        box_low, box_high = np.array(index) * side, np.minimum((np.array(index) + 1) * side, shape)
        expected[index] = bool(((lower < box_high) & (upper > box_low)).all(axis=1).any())
    np.testing.assert_array_equal(boxes_meeting(lower, upper, shape, side), expected)
    covered = np.zeros(50, dtype=bool)
    for a, b in zip(lower[:, 0], upper[:, 0]):
        covered[a:b] = True
    starts, stops = uncovered_ranges(lower[:, 0], upper[:, 0], 50)
    gaps = np.zeros(50, dtype=bool)
    for a, b in zip(starts, stops):
        gaps[a:b] = True
    np.testing.assert_array_equal(gaps, ~covered)
    assert uncovered_ranges(np.zeros(0, np.int64), np.zeros(0, np.int64), 5)[1].tolist() == [5]


def test_row_segments_cover_the_rows_once_in_order():
    constant = (np.array([3, 20]), np.array([9, 21]), False)
    segments = list(row_segments(25, 4, constant))
    assert segments == [(0, 3, None), (3, 9, False), (9, 13, None), (13, 17, None), (17, 20, None)] + [
        (20, 21, False),
        (21, 25, None),
    ]
