"""How output documents encode values (``ibtree/export/encoding.py``): JSON numbers, masks as
run lengths (against a plain loop), JSON from outside, documents of a named format."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis.extra import numpy as hnp

import ibtree
from ibtree import InputError
from ibtree.export.encoding import (
    json_number,
    leaf_boxes_in_frame,
    loads_json,
    mask_from_runs,
    mask_runs,
    read_json_document,
    require_2d,
)
from ibtree.io import Frame


def runs_by_loop(flat):
    """Run lengths of a flat bool sequence, one entry at a time."""
    runs = [1]
    for previous, value in zip(flat[:-1], flat[1:]):
        if value == previous:
            runs[-1] += 1
        else:
            runs.append(1)
    return runs


def test_json_numbers_are_none_for_inf_and_nan():
    assert [json_number(v) for v in (1.5, np.float64(2.0), np.inf, -np.inf, np.nan)] == [1.5, 2.0, None, None, None]
    assert type(json_number(np.float64(2.0))) is float


@given(hnp.arrays(bool, hnp.array_shapes(min_dims=1, max_dims=3, max_side=6)))
def test_mask_runs_are_the_run_lengths_and_read_back(mask):
    document = mask_runs(mask)
    if mask.all():
        assert document is None
    else:
        flat = mask.reshape(-1).tolist()
        assert document == {"encoding": "runs", "order": "C", "first": flat[0], "runs": runs_by_loop(flat)}
        json.dumps(document)  # plain Python numbers
    np.testing.assert_array_equal(mask_from_runs(document, mask.shape), mask)


@pytest.mark.parametrize(
    "document, words",
    [
        ({"encoding": "runs", "first": True, "runs": [2, 1]}, "cover 3 cells"),
        ({"encoding": "runs", "first": True, "runs": [2, -1, 3]}, "known.runs"),
        ({"encoding": "bits", "first": True, "runs": [4]}, "expected run lengths"),
        ({"encoding": "runs", "first": 1, "runs": [4]}, "expected run lengths"),
        ([4], "expected run lengths"),
    ],
)
def test_bad_runs_are_refused_naming_known(document, words):
    with pytest.raises(InputError, match=words) as caught:
        mask_from_runs(document, (2, 2))
    assert str(caught.value).startswith("known")


def test_json_from_outside_is_bounded():
    assert loads_json('{"a": [1, 2.5, null]}') == {"a": [1, 2.5, None]}
    for text in [b"[" * 5000 + b"]" * 5000, b"{", b"[1e999999x]", b"[" + b"9" * 400 + b"]"]:
        with pytest.raises(InputError, match="not a JSON file"):
            loads_json(text)


def test_documents_must_exist_be_json_and_have_the_format(tmp_path):
    good = tmp_path / "a.json"
    good.write_text('{"format": "ibtree.path/1", "x": 1}')
    assert read_json_document(good, ("ibtree.path/1",))["x"] == 1
    cases = {
        tmp_path / "missing.json": "no such file",
        tmp_path: "no such file",
        tmp_path / "b.json": "not a JSON file",
        tmp_path / "c.json": "format 'other/1' is not 'ibtree.path/1'",
    }
    (tmp_path / "b.json").write_text("{")
    (tmp_path / "c.json").write_text('{"format": "other/1"}')
    for path, words in cases.items():
        with pytest.raises(InputError, match=words) as caught:
            read_json_document(path, ("ibtree.path/1",))
        assert str(caught.value).startswith(str(path))


def test_leaf_boxes_need_a_frame_of_the_abstractions_grid():
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.random.default_rng(0).random((4, 6))), 10.0)
    frame = Frame(origin=(1.0, 2.0), resolution=0.5)
    low, high = leaf_boxes_in_frame(tree, frame)
    lower, upper = tree.leaf_boxes()
    np.testing.assert_allclose(high - low, (upper - lower) * 0.5)
    with pytest.raises(InputError, match="2-D frame for a 3-D"):
        leaf_boxes_in_frame(ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((2, 2, 2))), 1.0), frame)
    with pytest.raises(InputError, match="GeoJSON needs a 2-D map; this one has 1"):
        require_2d(ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros(4)), 1.0), "GeoJSON")


def test_the_collector_is_paused_while_a_document_is_built_and_restored_after():
    import gc

    from ibtree.export.encoding import without_cyclic_gc

    @without_cyclic_gc
    def failing():
        assert not gc.isenabled()
        raise ValueError("inside")

    with pytest.raises(ValueError, match="inside"):
        failing()
    assert gc.isenabled()
    gc.disable()
    try:
        without_cyclic_gc(lambda: None)()
        assert not gc.isenabled()  # a caller's own pause is kept
    finally:
        gc.enable()
