"""Readers of several variables: the several-variable .npz and MovingAI traversable/terrain."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from ibtree.io import movingai_variables, read_map, read_npz_variables
from ibtree.io.movingai import TERRAIN_CLASSES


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
