"""Arrays computed when read (``ibtree/core/lazy_levels.py``): each level built once, on first
access, read-only; a mask that reads only the entries asked for."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree.core.lazy_levels import LazyLevels, LazyMask


def test_each_level_is_computed_once_on_first_read_and_read_only():
    calls = []

    def compute(level):
        calls.append(level)
        return np.full(3, float(level))

    levels = LazyLevels(4, compute)
    assert len(levels) == 4 and calls == []
    assert levels[2].tolist() == [2.0, 2.0, 2.0] and levels[-1][0] == 3.0
    assert levels[2] is levels[2] and calls == [2, 3]
    assert [a[0] for a in levels[1:3]] == [1.0, 2.0] and calls == [2, 3, 1]
    with pytest.raises(ValueError):
        levels[2][0] = 5.0
    with pytest.raises(IndexError):
        levels[4]


def test_a_mask_reads_only_the_entries_asked_for():
    whole = np.arange(12).reshape(3, 4) % 3 == 0
    asked = []

    def at(flat):
        asked.append(flat.tolist())
        return whole.reshape(-1)[flat]

    mask = LazyMask(whole.shape, at, lambda: whole)
    assert mask.shape == (3, 4) and mask.size == 12 and mask.dtype == bool
    assert mask.reshape(-1) is mask
    assert mask.reshape(-1)[[0, 5, 9]].tolist() == [True, False, True] and asked == [[0, 5, 9]]
    np.testing.assert_array_equal(np.asarray(mask), whole)
    np.testing.assert_array_equal(mask.reshape(4, 3), whole.reshape(4, 3))
    assert np.asarray(mask, dtype=np.uint8).dtype == np.uint8
