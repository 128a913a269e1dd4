"""GeoJSON out: one polygon per leaf in map-frame metres, counter-clockwise, unknown leaves and
known fractions (``ibtree/export/geojson.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ibtree
from handmade import two_by_four_tree
from ibtree.errors import InputError
from ibtree.export.geojson import geojson_document
from ibtree.export.rosmap import ros_map_image
from ibtree.io import Frame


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
