"""Arrays in: the several-variable ``.npz`` with its prior and known mask
(``ibtree/io/arrays.py``)."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from ibtree.io import read_npz_variables


def test_read_npz_variables_reads_the_named_arrays_prior_and_known(tmp_path):
    a, b = np.full((3, 4, 2), 0.5), np.eye(3)[np.zeros((3, 4), dtype=int)]
    known = np.ones((3, 4), dtype=bool)
    known[0, 0] = False
    np.savez(tmp_path / "m.npz", a=a, b=b, p_x=np.arange(12.0).reshape(3, 4), known=known)
    arrays, p_x, read_known = read_npz_variables(tmp_path / "m.npz", ["b", "a"])
    assert list(arrays) == ["b", "a"] and np.array_equal(arrays["a"], a) and np.array_equal(arrays["b"], b)
    assert p_x[2, 3] == 11.0 and read_known.tolist() == known.tolist()
    with pytest.raises(ibtree.InputError, match="no array 'c'"):
        read_npz_variables(tmp_path / "m.npz", ["c"])
    np.savez(tmp_path / "bad.npz", a=a, p_x=np.ones((2, 2)))
    with pytest.raises(ibtree.InputError, match="p_x has shape"):
        read_npz_variables(tmp_path / "bad.npz", ["a"])
