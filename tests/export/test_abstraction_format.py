"""Save and load: abstractions (.npz, .json) and beta-paths (.json) read back equal."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ibtree
from handmade import two_by_four_tree
from ibtree.cli import main
from ibtree.export.abstraction_format import abstraction_document, interior_of_leaves
from ibtree.export.path_format import path_document
from ibtree.export.staging import StagedOutputs
from ibtree.io import Frame
from strategies import betas, problems


def with_known(problem: ibtree.Problem, seed: int, style: str) -> ibtree.Problem:
    """The same problem with a known mask: all known, random, or unknown exactly where p(x) = 0."""
    rng = np.random.default_rng(seed)
    if style == "all":
        known = None
    elif style == "random":
        known = rng.random(problem.shape) < 0.7
    else:
        known = problem.weight > 0
    return ibtree.Problem.from_conditional(np.moveaxis(problem.conditional, 0, -1), prior=problem.weight, known=known)


@st.composite
def frames_for(draw, shape):
    """None, or a frame of the grid's dimension (ROS-like image order for 2-D, or axis order)."""
    if draw(st.booleans()):
        return None
    ndim = len(shape)
    resolution = draw(st.sampled_from([0.05, 0.1, 1.0, 0.0504, 2.5]))
    origin = tuple(draw(st.floats(-1e3, 1e3, allow_nan=False)) for _ in range(ndim))
    yaw = draw(st.sampled_from([0.0, 3.14, -1.5]))
    image_rows = ndim == 2 and draw(st.booleans())
    return Frame(resolution, origin, yaw=yaw, image_rows=image_rows, shape=draw(st.sampled_from([None, shape])))


def assert_equal_abstractions(loaded, saved):
    assert type(loaded) is ibtree.Abstraction
    for name in ("shape", "depth", "algorithm", "I_TX", "I_TY", "I_XY", "H_X", "lagrangian", "frame"):
        assert getattr(loaded, name) == getattr(saved, name), name
    assert loaded.beta == saved.beta or (math.isnan(loaded.beta) and math.isnan(saved.beta))
    for name in ("leaves", "interior", "p_t", "p_y_given_t", "p_y_given_t_display", "known", "encoder"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(saved, name), err_msg=name)
    assert loaded.metrics == saved.metrics
    np.testing.assert_array_equal(ibtree.render_image(loaded, scale=2), ibtree.render_image(saved, scale=2))
    if saved.ndim == 2 and saved.p_y_given_t.shape[1] == 2:
        from ibtree.export.geojson import geojson_document
        from ibtree.export.rosmap import ros_map_image

        np.testing.assert_array_equal(ros_map_image(loaded), ros_map_image(saved))
        assert geojson_document(loaded) == geojson_document(saved)


@settings(max_examples=60)
@given(
    problem=problems(),
    seed=st.integers(0, 2**32 - 1),
    style=st.sampled_from(["all", "random", "weight"]),
    beta=betas,
    algorithm=st.sampled_from(["qtree", "greedy"]),
    data=st.data(),
)
def test_save_then_load_gives_an_equal_abstraction(tmp_path_factory, problem, seed, style, beta, algorithm, data):
    problem = with_known(problem, seed, style)
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    tree = search(problem, beta).with_frame(data.draw(frames_for(problem.shape)))
    folder = tmp_path_factory.mktemp("saved")
    for suffix in (".npz", ".json"):
        ibtree.save(tree, folder / f"tree{suffix}")
        assert_equal_abstractions(ibtree.load(folder / f"tree{suffix}"), tree)
    # The JSON is strict JSON (no NaN, no Infinity) that any parser reads.
    json.loads((folder / "tree.json").read_text(), parse_constant=lambda name: pytest.fail(name))


@settings(max_examples=30)
@given(problem=problems(), seed=st.integers(0, 2**32 - 1), data=st.data())
def test_a_loaded_beta_path_gives_every_tree(tmp_path_factory, problem, seed, data):
    from ibtree.export.staging import StagedOutputs

    problem = with_known(problem, seed, "random")
    algorithm = data.draw(st.sampled_from(["qtree", "greedy"]))
    path = ibtree.beta_path(problem, algorithm=algorithm)
    target = tmp_path_factory.mktemp("path") / "path.json"
    with StagedOutputs() as staged:
        staged.write_json(target, path_document(path))
    loaded = ibtree.load_path(target)
    assert isinstance(loaded, ibtree.BetaPath) and loaded.algorithm == algorithm
    for original, back in zip(path.beta_star, loaded.beta_star):
        np.testing.assert_array_equal(back, original)
    np.testing.assert_array_equal(loaded.breakpoints.beta, path.breakpoints.beta)
    np.testing.assert_array_equal(loaded.breakpoints.n_leaves, path.breakpoints.n_leaves)
    rng = np.random.default_rng(seed)
    probes = [math.inf, *(10.0 ** rng.uniform(-1, 5, size=5))]
    probes += [b * (1 + 1e-9) for b in path.breakpoints.beta if b > 0]
    for beta in probes:
        expected, got = path.at(beta), loaded.at(beta)
        np.testing.assert_array_equal(got.leaves, expected.leaves)
        np.testing.assert_array_equal(got.known, expected.known)
        # The problem is rebuilt from its saved p(y|x) and p(x): measures agree to rounding.
        for name in ("I_TX", "I_TY", "I_XY", "H_X"):
            assert math.isclose(getattr(got, name), getattr(expected, name), rel_tol=1e-12, abs_tol=1e-14), name
        np.testing.assert_allclose(got.p_t, expected.p_t, rtol=1e-12, atol=1e-16)
    for budget in (1, 3, 10):
        assert loaded.with_max_leaves(budget).leaves.tolist() == path.with_max_leaves(budget).leaves.tolist()


def test_interior_nodes_are_the_ancestors_of_the_leaves_on_a_real_tree():
    occupancy = np.random.default_rng(2).random((23, 17)) ** 3
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 80.0)
    assert 10 < tree.n_leaves < 23 * 17
    np.testing.assert_array_equal(interior_of_leaves(tree.leaves, 2), tree.interior)


def test_the_cli_json_and_path_outputs_load_back(tmp_path, capsys):
    occupancy = np.random.default_rng(1).random((20, 9)) ** 2
    np.save(tmp_path / "map.npy", occupancy)
    for argv in (
        ["solve", tmp_path / "map.npy", "--beta", "40", "--json", tmp_path / "t.json"],
        ["path", tmp_path / "map.npy", "--json", tmp_path / "p.json"],
    ):
        with pytest.raises(SystemExit) as exited:
            main([str(a) for a in argv])
        assert exited.value.code == 0, capsys.readouterr().err
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 40.0)
    assert_equal_abstractions(ibtree.load(tmp_path / "t.json"), tree)
    path = ibtree.load_path(tmp_path / "p.json")
    assert path.at(40.0).leaves.tolist() == tree.leaves.tolist()


def test_load_refuses_bad_files_with_one_message(tmp_path):
    cases = {
        "missing.npz": None,
        "text.json": "not json",
        "other.json": json.dumps({"format": "something/1"}),
        "old_path.json": json.dumps(
            {"format": "ibtree.path/1", "shape": [2], "depth": 1, "nodes": [], "breakpoints": []}
        ),
        "broken.npz": "PK not a zip",
        "tree.txt": "x",
    }
    expected = {
        "missing.npz": "no such file",
        "text.json": "not a JSON file",
        "other.json": "is not 'ibtree.abstraction/1'",
        "old_path.json": "read it with ibtree.load_path",
        "broken.npz": "cannot read .npz",
        "tree.txt": "reads .npz and .json",
    }
    for name, content in cases.items():
        if content is not None:
            (tmp_path / name).write_text(content)
        with pytest.raises(ibtree.InputError, match=expected[name]):
            ibtree.load(tmp_path / name)
    # A beta-path document goes to load_path; one written before the problem member was added
    # cannot give trees, and another format is refused there too.
    with pytest.raises(ibtree.InputError, match="no 'problem' member"):
        ibtree.load_path(tmp_path / "old_path.json")
    with pytest.raises(ibtree.InputError, match="is not 'ibtree.path/1'"):
        ibtree.load_path(tmp_path / "other.json")
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([0.0, 1.0]), 1.0)
    with pytest.raises(ibtree.InputError, match=r"\.npz or \.json"):
        ibtree.save(tree, tmp_path / "tree.csv")
    assert not (tmp_path / "tree.csv").exists()


def test_a_frame_made_for_another_grid_is_refused():
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((2, 3))), 1.0)
    with pytest.raises(ValueError, match="shape"):
        tree.with_frame(Frame(1.0, (0.0, 0.0), image_rows=True, shape=(3, 2)))
    with pytest.raises(ValueError, match="3-D frame"):
        tree.with_frame(Frame(1.0, (0.0, 0.0, 0.0)))
    assert tree.with_frame(Frame(1.0, (0.0, 0.0))).frame.shape == (2, 3)


# -- JSON ----------------------------------------------------------------------------------
def test_json_leaf_boxes_in_metres_by_hand():
    tree = two_by_four_tree()
    frame = Frame(0.5, (10.0, -1.0), yaw=0.25, image_rows=True, shape=(2, 4))
    document = abstraction_document(tree, frame)
    assert document["frame"] == {"resolution": 0.5, "origin": [10.0, -1.0, 0.25], "axes": ["-y", "x"]}
    # The map spans x in [10, 12], y in [-1, 0]; row 0 is the top (y in [-0.5, 0]).
    assert document["leaf_boxes"] == [
        [10.0, -1.0, 11.0, 0.0],  # level-1 block: rows 0-1, columns 0-1
        [11.0, -0.5, 11.5, 0.0],  # cell (0, 2)
        [11.5, -0.5, 12.0, 0.0],  # cell (0, 3)
        [11.0, -1.0, 11.5, -0.5],  # cell (1, 2)
        [11.5, -1.0, 12.0, -0.5],  # cell (1, 3)
    ]


def test_json_without_frame_has_no_frame_keys():
    document = abstraction_document(two_by_four_tree())
    assert "frame" not in document and "leaf_boxes" not in document


def test_json_3d_boxes_have_six_numbers():
    occupancy = np.zeros((2, 2, 2))
    occupancy[1, 1, 1] = 1.0
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    document = abstraction_document(tree, Frame(0.1, (0.0, 1.0, 2.0), shape=(2, 2, 2)))
    boxes = np.array(document["leaf_boxes"])
    assert boxes.shape == (8, 6)
    last = tree.leaves.tolist().index([1, 1, 1, 1])
    np.testing.assert_allclose(boxes[last], [0.1, 1.1, 2.1, 0.2, 1.2, 2.2])


def test_write_abstraction_writes_the_same_json_as_the_document(tmp_path):
    from ibtree.export.abstraction_format import write_abstraction

    occupancy = np.random.default_rng(4).random((20, 12))
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 200)
    frame = Frame(0.05, (-1.5, 2.25), image_rows=True, shape=(20, 12))
    with StagedOutputs() as staged:
        write_abstraction(staged, tmp_path / "fast.json", tree, frame)
    written = (tmp_path / "fast.json").read_text()
    # The standard library's serialisation of the list document, independently.
    expected = json.dumps(abstraction_document(tree, frame), separators=(",", ":"), allow_nan=False)
    assert json.loads(written) == json.loads(expected)
    assert written == expected + "\n"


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


@pytest.mark.parametrize("rows_per_block", [1, 3, 1000])
def test_streamed_json_is_the_whole_documents_json(rows_per_block):
    """Block by block, the same bytes orjson writes for the whole document."""
    import io

    import orjson

    from ibtree.export.abstraction_format import write_json_streamed

    rng = np.random.default_rng(rows_per_block)
    table = rng.random((10, 2))
    table[[2, 7]] = np.nan
    document = {"format": "x", "leaves": rng.integers(0, 9, (10, 3)), "p_y": table, "empty": np.empty((0, 2)), "n": 4}
    file = io.BytesIO()
    write_json_streamed(file, document, rows_per_block=rows_per_block)
    whole = orjson.dumps(document, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE)
    assert file.getvalue() == whole
