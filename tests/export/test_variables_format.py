"""Several-variable trees in ibtree's own formats (JSON and .npz), loaded back."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import ibtree
from ibtree.export.path_format import path_document


@pytest.fixture(scope="module")
def several():
    rng = np.random.default_rng(5)
    occupancy = np.eye(2)[(rng.random((13, 11)) < 0.3).astype(int)]
    terrain = np.kron(rng.dirichlet(np.ones(4), size=(4, 3)), np.ones((4, 4, 1)))[:13, :11]
    people = np.eye(2)[np.kron(rng.integers(0, 2, size=(7, 6)), np.ones((2, 2), dtype=int))[:13, :11]]
    known = rng.random((13, 11)) > 0.1
    prior = rng.random((13, 11))
    prior[:3, :] = 0.0  # known cells of weight 0: leaves without mass show the mean of p(v|x)
    problem = ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain},
        {"people": people},
        {"terrain": 0.5, "people": 1.5},
        prior=prior,
        known=known,
    )
    return ibtree.q_tree_search(problem, 60)


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_several_variable_tree_loads_back_equal(several, suffix, tmp_path):
    target = tmp_path / f"tree{suffix}"
    ibtree.save(several, target)
    loaded = ibtree.load(target)
    assert loaded.leaves.tolist() == several.leaves.tolist()
    assert loaded.variables == several.variables
    assert loaded.information == several.information
    assert loaded.information_xv == several.information_xv
    for name in several.variables.names:
        np.testing.assert_array_equal(loaded.p_v_given_t(name), several.p_v_given_t(name))
        np.testing.assert_array_equal(loaded.p_v_given_t(name, display=True), several.p_v_given_t(name, display=True))
    for measure in ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian"):
        assert getattr(loaded, measure) == getattr(several, measure)


def test_the_json_lists_each_variable_with_its_columns_and_bits(several, tmp_path):
    ibtree.save(several, tmp_path / "tree.json")
    document = json.loads((tmp_path / "tree.json").read_text())
    entries = {entry["name"]: entry for entry in document["variables"]}
    assert [entries[n]["columns"] for n in ("occupancy", "terrain", "people")] == [[0, 2], [2, 6], [6, 8]]
    assert entries["people"]["role"] == "private" and entries["people"]["weight"] == 1.5
    rows = [row for row in document["p_y_given_t"] if row is not None and row[0] is not None]  # no mass: null
    for row in rows:  # every variable's block of a leaf is a distribution
        assert math.fsum(row[0:2]) == pytest.approx(1.0) and math.fsum(row[2:6]) == pytest.approx(1.0)


def test_a_document_whose_columns_do_not_fit_is_refused(several, tmp_path):
    ibtree.save(several, tmp_path / "tree.json")
    document = json.loads((tmp_path / "tree.json").read_text())
    document["variables"][1]["columns"] = [2, 5]
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(ibtree.InputError, match="do not lay out"):
        ibtree.load(tmp_path / "bad.json")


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
