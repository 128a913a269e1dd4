"""Map frames: cell indices to map-frame metres, and the frame of a map without one."""

from __future__ import annotations

import numpy as np

from ibtree.io.frame import Frame, cell_frame


def test_cell_frame_puts_row_zero_at_the_top_in_unit_cells():
    frame = cell_frame((3, 4))
    lower, upper = frame.boxes(np.array([[0, 0], [2, 3]]), np.array([[1, 1], [3, 4]]))
    # Row 0 is the top row: y from 2 to 3; the last row (2) is y 0 to 1; columns are x.
    assert lower.tolist() == [[0.0, 2.0], [3.0, 0.0]]
    assert upper.tolist() == [[1.0, 3.0], [4.0, 1.0]]


def test_a_metric_frame_scales_and_shifts_by_hand():
    frame = Frame(0.5, (2.0, 3.0), image_rows=True, shape=(1, 2))
    lower, upper = frame.boxes(np.array([[0, 1]]), np.array([[1, 2]]))
    assert lower.tolist() == [[2.5, 3.0]] and upper.tolist() == [[3.0, 3.5]]


def test_frame_boxes_without_flip_follow_the_array_axes():
    frame = Frame(0.25, (1.0, 2.0, 3.0), shape=(4, 4, 4))
    lower, upper = frame.boxes([[1, 2, 3]], [[2, 4, 4]])
    np.testing.assert_allclose(lower, [[1.25, 2.5, 3.75]])
    np.testing.assert_allclose(upper, [[1.5, 3.0, 4.0]])
    assert frame.to_document() == {"resolution": 0.25, "origin": [1.0, 2.0, 3.0], "axes": ["x", "y", "z"]}
