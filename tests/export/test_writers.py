"""Writers: JSON with map-frame boxes, GeoJSON, ROS maps, and the all-or-nothing staging."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest
import yaml

import ibtree
from ibtree.errors import InputError
from ibtree.export.abstraction_format import abstraction_document
from ibtree.export.geojson import geojson_document
from ibtree.export.plan_format import plan_document
from ibtree.export.rosmap import ROS_RAW_UNKNOWN, ros_map_image, write_ros_map
from ibtree.export.staging import StagedOutputs
from ibtree.io import Frame, read_ros_map
from ibtree.planning.planner import PlanResult


def two_by_four_tree():
    """A 2 x 4 map whose left half is free and right half alternates: at beta = inf the
    tree (depth 2, padded to 4 x 4) keeps the left 2 x 2 block whole and splits the right."""
    occupancy = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    assert tree.leaves.tolist() == [[1, 0, 0], [2, 0, 2], [2, 0, 3], [2, 1, 2], [2, 1, 3]]
    return tree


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


# -- GeoJSON -------------------------------------------------------------------------------
def test_geojson_polygons_tile_the_map_counter_clockwise():
    tree = two_by_four_tree()
    frame = Frame(0.5, (10.0, -1.0), image_rows=True, shape=(2, 4))
    document = json.loads(json.dumps(geojson_document(tree, frame)))  # strict JSON round trip
    assert document["type"] == "FeatureCollection"
    features = document["features"]
    assert len(features) == tree.n_leaves
    total = 0.0
    for feature in features:
        assert feature["type"] == "Feature" and feature["geometry"]["type"] == "Polygon"
        (ring,) = feature["geometry"]["coordinates"]
        assert len(ring) == 5 and ring[0] == ring[-1]
        xs, ys = np.array(ring).T
        area = 0.5 * np.sum(xs[:-1] * ys[1:] - xs[1:] * ys[:-1])  # shoelace: > 0 is CCW
        assert area > 0
        total += area
    assert total == pytest.approx(2.0 * 1.0)  # 4 x 2 cells of 0.5 m
    assert features[0]["geometry"]["coordinates"] == [
        [[10.0, -1.0], [11.0, -1.0], [11.0, 0.0], [10.0, 0.0], [10.0, -1.0]]
    ]
    assert features[0]["properties"] == {
        "level": 1,
        "p_occupied": 0.0,
        "p_t": 0.5,
        "known_fraction": 1.0,
        "unknown": False,
    }
    assert features[1]["properties"] == {
        "level": 2,
        "p_occupied": 1.0,
        "p_t": 0.125,
        "known_fraction": 1.0,
        "unknown": False,
    }
    assert document["ibtree"]["units"] == "m"


def test_geojson_without_frame_uses_upright_unit_cells():
    document = geojson_document(two_by_four_tree())
    assert document["ibtree"]["units"] == "cells"
    # Cell (0, 3), top right of a 2-high map: x in [3, 4], y in [1, 2].
    assert document["features"][2]["geometry"]["coordinates"][0][0] == [3.0, 1.0]
    assert document["features"][2]["geometry"]["coordinates"][0][2] == [4.0, 2.0]


def test_geojson_unknown_leaves_have_null_p_occupied():
    # The left 2 x 2 block has no mass; the right one is informative, so the root splits.
    occupancy = [[0.3, 0.3, 0.0, 1.0], [0.3, 0.1, 1.0, 0.0]]
    prior = [[0, 0, 1, 1], [0, 0, 1, 1]]
    known = np.array(prior, dtype=bool)
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior, known=known), float("inf"))
    properties = [f["properties"] for f in geojson_document(tree)["features"]]
    assert properties[0] == {"level": 1, "p_occupied": None, "p_t": 0.0, "known_fraction": 0.0, "unknown": True}
    assert properties[1] == {"level": 2, "p_occupied": 0.0, "p_t": 0.25, "known_fraction": 1.0, "unknown": False}
    # Known but weightless (the prior's zeros): still known, shown as the mean of its cells,
    # (0.3 + 0.3 + 0.3 + 0.1) / 4 = 0.25.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), float("inf"))
    properties = [f["properties"] for f in geojson_document(tree)["features"]]
    assert properties[0].pop("p_occupied") == pytest.approx(0.25, abs=1e-15)
    assert properties[0] == {"level": 1, "p_t": 0.0, "known_fraction": 1.0, "unknown": False}


def test_geojson_known_fraction_counts_the_unknown_cells_of_a_leaf():
    # Unknown cells that keep their weight (policy "uncertain"): a leaf mixes both kinds.
    occupancy = np.full((4, 4), 0.5)
    known = np.ones((4, 4), dtype=bool)
    known[0, :3] = False  # 3 of the top-left block's 4 cells... and one of the top-right's
    known[1, 0] = False
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, known=known), float("inf"))
    assert tree.n_leaves == 1  # a constant map: the root alone
    (feature,) = geojson_document(tree)["features"]
    assert feature["properties"]["known_fraction"] == 12 / 16 and feature["properties"]["unknown"] is False


def test_geojson_and_ros_map_refuse_3d():
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((2, 2, 2))), 10.0)
    with pytest.raises(InputError, match="2-D"):
        geojson_document(tree)
    with pytest.raises(InputError, match="2-D"):
        ros_map_image(tree)


# -- ROS map -------------------------------------------------------------------------------
def test_ros_map_pixels_by_hand():
    occupancy = np.array([[0.3, 0.3, 0.254, 0.5], [0.3, 0.3, 0.0, 1.0]])
    prior = np.array([[0, 0, 1, 1], [0, 0, 1, 1]])
    known = prior > 0
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior, known=known), float("inf"))
    pixels = ros_map_image(tree)
    # Raw mode: occupancy in whole percent (25.4 -> 25, 50, 0, 100); the unknown block 255.
    assert ROS_RAW_UNKNOWN == 255
    assert pixels.dtype == np.uint8
    assert pixels.tolist() == [[255, 255, 25, 50], [255, 255, 0, 100]]
    # The same weights on known cells: the weightless block is known, 30 %, never 255.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), float("inf"))
    assert ros_map_image(tree).tolist() == [[30, 30, 25, 50], [30, 30, 0, 100]]


def test_ros_map_unknown_cells_inside_a_known_leaf_stay_unknown():
    # Policy "uncertain": unknown cells keep weight and p = 1/2, so they share leaves with
    # known cells of p = 1/2; the export still marks exactly them, cell by cell.
    occupancy = np.full((4, 4), 0.5)
    occupancy[:, 2:] = [[0.0, 1.0]] * 4
    known = np.ones((4, 4), dtype=bool)
    known[0, 0] = known[3, 1] = False
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, known=known), float("inf"))
    pixels = ros_map_image(tree)
    assert pixels.tolist() == [[255, 50, 0, 100], [50, 50, 0, 100], [50, 50, 0, 100], [50, 255, 0, 100]]


def test_ros_export_read_back_equals_the_render(tmp_path):
    rng = np.random.default_rng(5)
    occupancy = rng.random((37, 50)) ** 3
    known = rng.random((37, 50)) > 0.2
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=known.astype(float), known=known), 300.0)
    assert 1 < tree.n_leaves < 37 * 50
    frame = Frame(0.05, (-3.0, 4.0), yaw=1.5, image_rows=True, shape=(37, 50))
    with StagedOutputs() as staged:
        image_path = write_ros_map(staged, tmp_path / "out.yaml", tree, frame)
    assert image_path == tmp_path / "out.pgm"
    meta = yaml.safe_load((tmp_path / "out.yaml").read_text())
    assert meta == {
        "image": "out.pgm",
        "mode": "raw",
        "resolution": 0.05,
        "origin": [-3.0, 4.0, 1.5],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    # Independently: the PGM's bytes (P5 header, then one byte a pixel) against each cell's leaf.
    cells = tree.cell_values()[..., 1]
    unknown = ~known
    assert not np.isnan(cells[known]).any()  # every known cell has weight: its leaf has mass
    data = (tmp_path / "out.pgm").read_bytes()
    header = b"P5\n50 37\n255\n"
    assert data.startswith(header) and len(data) == len(header) + 37 * 50
    pixels = np.frombuffer(data[len(header) :], dtype=np.uint8).reshape(37, 50)
    np.testing.assert_array_equal(pixels[unknown], 255)
    assert pixels[~unknown].max() <= 100
    assert np.abs(pixels[~unknown] - 100 * cells[~unknown]).max() <= 0.5
    # Through the ROS reader (raw semantics, as map_server): p back to whole percent.
    back = read_ros_map(tmp_path / "out.yaml")
    np.testing.assert_array_equal(back.p_x, (~unknown).astype(float))
    assert np.abs(back.occupancy[~unknown] - cells[~unknown]).max() <= 0.5 / 100 + 1e-12
    assert back.frame == frame


def test_ros_map_needs_a_yaml_name_and_binary_classes(tmp_path):
    tree = two_by_four_tree()
    with pytest.raises(InputError, match="yaml"):
        with StagedOutputs() as staged:
            write_ros_map(staged, tmp_path / "out.pgm", tree)
    semantic = ibtree.q_tree_search(ibtree.Problem.from_conditional(np.full((2, 2, 3), 1 / 3)), 10.0)
    with pytest.raises(InputError, match="K = 3"):
        ros_map_image(semantic)
    assert list(tmp_path.iterdir()) == []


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


# -- staging -------------------------------------------------------------------------------
def test_staged_outputs_refuse_two_writers_for_one_file(tmp_path):
    with pytest.raises(InputError, match="same file"):
        with StagedOutputs() as staged:
            staged.write_json(tmp_path / "a.json", {})
            staged.write_json(tmp_path / "a.json", {})
    assert list(tmp_path.iterdir()) == []


def test_staged_outputs_get_the_usual_permissions(tmp_path):
    with StagedOutputs() as staged:
        staged.write_json(tmp_path / "a.json", {"x": 1})
    current = os.umask(0)
    os.umask(current)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o666 & ~current


def test_write_abstraction_writes_the_same_json_as_the_document(tmp_path):
    from ibtree.export.abstraction_format import write_abstraction
    from ibtree.export.staging import StagedOutputs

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
