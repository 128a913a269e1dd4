"""Checks on read arrays: dtypes refused by kind, messages with plain numbers
(``ibtree/io/values.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from ibtree import InputError
from ibtree.io import read_map


@pytest.mark.parametrize(
    "array, words",
    [
        (np.zeros((3, 3), dtype=np.complex128), "complex numbers"),
        (np.zeros((3, 3), dtype="M8[s]"), "dates"),
        (np.zeros((3, 3), dtype="m8[s]"), "time spans"),
        (np.array([["0.5"]]), "text"),
        (np.array([[b"0.5"]]), "byte strings"),
        (np.zeros(3, dtype=[("p", "<f8")]), "records"),
    ],
)
def test_arrays_are_refused_by_dtype(tmp_path, array, words):
    np.save(tmp_path / "m.npy", array)
    np.savez(tmp_path / "m.npz", p_y_given_x=array)
    for name in ("m.npy", "m.npz"):
        with pytest.raises(InputError, match=words):
            read_map(tmp_path / name)


@pytest.mark.parametrize("value, shown", [(-1.0, "-1.0"), (np.nan, "nan"), (7, "7")])
def test_messages_show_plain_numbers(tmp_path, value, shown):
    array = np.array([[0.0, value]], dtype=np.float32 if isinstance(value, float) else np.int16)
    np.save(tmp_path / "m.npy", array)
    with pytest.raises(InputError) as error:
        read_map(tmp_path / "m.npy")
    message = str(error.value)
    assert f"has {shown} at index (0, 1)" in message and "np." not in message
