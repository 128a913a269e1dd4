"""The ``ibtree.path/1`` document: a several-variable beta-path written and loaded back
(``ibtree/export/path_format.py``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from ibtree.export.path_format import path_document


def test_a_several_variable_path_document_loads_back_with_its_variables(tmp_path):
    path = ibtree.beta_path(_problem_of_several())
    (tmp_path / "path.json").write_text(json.dumps(path_document(path)))
    loaded = ibtree.load_path(tmp_path / "path.json")
    assert loaded.levels.problem.variables == path.levels.problem.variables
    for beta in list(path.breakpoints.beta[:10] * (1 + 1e-9)) + [math.inf]:
        expected, got = path.at(beta), loaded.at(beta)
        assert got.leaves.tolist() == expected.leaves.tolist()
        assert got.information == pytest.approx(expected.information, rel=1e-12, abs=1e-15)


def _problem_of_several():
    rng = np.random.default_rng(8)
    occupancy = np.eye(2)[(rng.random((9, 12)) < 0.3).astype(int)]
    terrain = rng.dirichlet(np.ones(3), size=(9, 12))
    people = np.eye(2)[(rng.random((9, 12)) < 0.5).astype(int)]
    return ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain}, {"people": people}, {"people": 0.3}
    )
