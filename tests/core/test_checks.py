"""The checks every input array passes (``ibtree/core/checks.py``): numbers only, a grid of 1 to
3 axes, finite values, probabilities in [0, 1]; each failure one line naming the array and the
first bad entry (found here by a plain loop in C order)."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree import InputError
from ibtree.core.checks import MAX_DIMENSIONS, as_float_array, check_finite, check_grid_shape, check_probabilities


def first_index(array, bad):
    """The first index (C order) whose entry ``bad`` holds for: a plain loop."""
    for index in np.ndindex(array.shape):
        if bad(float(array[index])):
            return index
    return None


@pytest.mark.parametrize("values", [[True, False], [1, 2], np.arange(3, dtype=np.uint8), [0.5]])
def test_numbers_and_bools_become_float64(values):
    array = as_float_array(values, "occupancy")
    assert array.dtype == np.float64
    np.testing.assert_array_equal(array, np.asarray(values, dtype=float))


@pytest.mark.parametrize(
    "values, words",
    [(["a", "b"], "numeric"), (np.array([1, None], dtype=object), "numeric"), ([1 + 2j], "complex")],
)
def test_other_dtypes_are_refused_by_name(values, words):
    with pytest.raises(InputError, match=words) as caught:
        as_float_array(values, "occupancy")
    assert str(caught.value).startswith("occupancy:") and "\n" not in str(caught.value)


@pytest.mark.parametrize("shape, words", [((), "0 dimensions"), ((2, 2, 2, 2), "got 4"), ((3, 0), "empty")])
def test_grids_need_one_to_three_non_empty_axes(shape, words):
    assert MAX_DIMENSIONS == 3
    with pytest.raises(InputError, match=words):
        check_grid_shape(shape, "prior")
    for good in [(1,), (2, 3), (2, 3, 4)]:
        check_grid_shape(good, "prior")


def test_the_first_non_finite_value_is_named():
    array = np.zeros((4, 5))
    array[2, 1], array[3, 0] = np.inf, np.nan
    with pytest.raises(InputError) as caught:
        check_finite(array, "prior")
    assert f"at index {first_index(array, lambda v: not np.isfinite(v))}" in str(caught.value)


@pytest.mark.parametrize("bad", [-0.25, 1.5, np.nan, -np.inf])
def test_the_first_probability_outside_the_unit_interval_is_named_in_plain_numbers(bad):
    rng = np.random.default_rng(0)
    array = rng.random((6, 7))
    array[4, 2] = bad
    array[5, 6] = 2.0
    with pytest.raises(InputError) as caught:
        check_probabilities(array, "occupancy")
    message = str(caught.value)
    expected = first_index(array, lambda v: not (0 <= v <= 1))
    assert message.startswith("occupancy:") and f"at index {expected}" in message
    assert "np.float64" not in message
    check_probabilities(rng.random((6, 7)), "occupancy")  # in range: no error
