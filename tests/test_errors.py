"""``InputError`` (``ibtree/errors.py``): a ``ValueError`` with one line that names what is
wrong, raised by every layer for bad input."""

from __future__ import annotations

import math

import pytest

import ibtree
from ibtree import InputError


def bad_inputs(tmp_path):
    """One bad input per layer: a problem, a search, a reader, a loader."""
    (tmp_path / "bad.json").write_text('{"format": "ibtree.abstraction/1"')
    return {
        "problem": lambda: ibtree.Problem.from_occupancy([[0.5, math.nan]]),
        "search": lambda: ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.5, 0.2]]), -1.0),
        "reader": lambda: ibtree.io.read_map(tmp_path / "missing.map"),
        "loader": lambda: ibtree.load(tmp_path / "bad.json"),
    }


def test_input_error_is_a_value_error():
    assert issubclass(InputError, ValueError)
    assert ibtree.InputError is InputError


@pytest.mark.parametrize("layer", ["problem", "search", "reader", "loader"])
def test_every_layer_raises_one_line(layer, tmp_path):
    with pytest.raises(ValueError) as caught:
        bad_inputs(tmp_path)[layer]()
    assert type(caught.value) is InputError
    message = str(caught.value)
    assert message and "\n" not in message and "Traceback" not in message
    assert "np.float64" not in message
