"""The ``ibtree.plan/1`` document: a plan written and read back, by hand
(``ibtree/export/plan_format.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ibtree
from ibtree.export.plan_format import plan_document
from ibtree.export.staging import StagedOutputs
from ibtree.planning.planner import PlanResult


# -- plan JSON -----------------------------------------------------------------------------
def read_strict_json(path):
    """json.loads that refuses NaN and Infinity (not JSON)."""

    def refuse(constant):
        raise AssertionError(f"{constant} in {path.name}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def test_plan_document_by_hand_written_and_read_back(tmp_path):
    # A hard-budget tree (beta nan) whose leaf graph held no path (abstract length inf), so
    # the whole grid was searched; no abstraction given, so no "abstraction" key.
    result = PlanResult(
        start=(0, 0),
        goal=(2, 1),
        found=True,
        length=1.0 + 2**0.5,
        cells=np.array([[0, 0], [1, 0], [2, 1]]),
        abstract_leaves=np.array([], dtype=np.int64),
        abstract_length=float("inf"),
        n_leaves=7,
        beta=float("nan"),
        corridor_cells=12,
        rings=0,
        fallback=True,
        timing={"abstract": 0.25, "refine": 0.5, "total": 0.75},
    )
    expected = {
        "format": "ibtree.plan/1",
        "start": [0, 0],
        "goal": [2, 1],
        "found": True,
        "length": 1.0 + 2**0.5,
        "cells": [[0, 0], [1, 0], [2, 1]],
        "abstract": {"leaves": [], "length": None},
        "n_leaves": 7,
        "beta": None,
        "corridor_cells": 12,
        "fallback": True,
        "timing": {"abstract_s": 0.25, "refine_s": 0.5, "total_s": 0.75},
    }
    document = plan_document(result)
    assert document == expected and list(document) == list(expected)  # the documented key order
    with StagedOutputs() as staged:
        staged.write_json(tmp_path / "plan.json", document)
    assert read_strict_json(tmp_path / "plan.json") == expected


def test_plan_document_of_a_plan_names_its_abstraction_in_bits(tmp_path):
    # 2 x 2, one obstacle at (0, 1), uniform p(x): at beta = inf every cell is a leaf, so
    # I(T;Y) = I(X;Y) = H(1/4) = 0.811278 bits and I(T;X) = H(X) = 2 bits. The diagonal
    # (0, 0) -> (1, 1) would cut the obstacle's corner: the path goes round, length 2.
    occupancy = np.array([[0.0, 1.0], [0.0, 0.0]])
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    result = ibtree.plan(tree, (0, 0), (1, 1), traversable=occupancy == 0)
    with StagedOutputs() as staged:
        staged.write_json(tmp_path / "plan.json", plan_document(result, tree))
    document = read_strict_json(tmp_path / "plan.json")
    assert document["cells"] == [[0, 0], [1, 0], [1, 1]] and document["length"] == 2.0
    assert document["found"] is True and document["beta"] is None and document["n_leaves"] == 4
    assert set(document["abstraction"]) == {"algorithm", "I_TY", "I_TX"}
    assert document["abstraction"]["algorithm"] == "qtree"
    h_quarter = -(0.25 * np.log2(0.25) + 0.75 * np.log2(0.75))
    assert document["abstraction"]["I_TY"] == pytest.approx(h_quarter, rel=1e-12)
    assert document["abstraction"]["I_TX"] == pytest.approx(2.0, rel=1e-12)
    assert list(document)[-1] == "abstraction"
