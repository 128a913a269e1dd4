"""GeoJSON and ROS maps streamed from a chunked solve equal the in-memory writers' output.

The reference is :func:`ibtree.export.geojson_document` and
:func:`ibtree.export.rosmap.ros_map_image` on the in-memory solve of the same map (the PGM
decoded by Pillow, independently of the writer).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

import ibtree
from ibtree.export.geojson import geojson_document
from ibtree.export.rosmap import ros_map_image
from ibtree.io.frame import Frame
from ibtree.io.rasters import ArraySource
from ibtree.io.synthetic import synthetic_block
from ibtree.scale.solve import solve_chunked
from ibtree.scale.writers import GeoJsonWriter, RosMapWriter


@pytest.fixture(scope="module")
def map_with_unknown():
    shape = (48, 80)
    rng = np.random.default_rng(5)
    occupancy = synthetic_block(shape, (0, 0), shape, seed=9) / 255.0
    occupancy[rng.random(shape) < 0.02] = 1.0
    prior = rng.random(shape)
    prior[:16, 48:] = 0.0  # known cells without weight: shown with their leaf's mean
    known = rng.random(shape) > 0.05
    known[30:, :20] = False
    problem = ibtree.Problem.from_occupancy(occupancy, prior=np.where(known, prior, 0.0), known=known)
    return ArraySource(occupancy, prior, known), problem


def feature_key(feature):
    ring = feature["geometry"]["coordinates"][0]
    return (feature["properties"]["level"], tuple(map(tuple, ring)))


@pytest.mark.parametrize("frame", [None, Frame(0.25, (3.0, -2.0), yaw=0.5)])
@pytest.mark.parametrize("side", [8, 32])
def test_streamed_geojson_has_the_in_memory_features(map_with_unknown, tmp_path, side, frame):
    source, problem = map_with_unknown
    beta = 400.0
    direct = ibtree.q_tree_search(problem, beta)
    target = tmp_path / "m.geojson"
    solve_chunked(source, beta, chunk_side=side, sink=GeoJsonWriter(target, frame))
    mine = json.loads(target.read_text())
    theirs = geojson_document(direct, frame)
    assert mine["type"] == "FeatureCollection" and mine["ibtree"] == json.loads(json.dumps(theirs["ibtree"]))
    assert len(mine["features"]) == len(theirs["features"]) == direct.n_leaves
    by_key = {feature_key(f): f for f in mine["features"]}
    assert len(by_key) == direct.n_leaves
    for feature in theirs["features"]:
        other = by_key[feature_key(feature)]  # same geometry
        assert other["geometry"] == json.loads(json.dumps(feature["geometry"]))
        for name, value in feature["properties"].items():
            got = other["properties"][name]
            if isinstance(value, float) and not isinstance(value, bool):
                assert math.isclose(got, value, rel_tol=1e-9, abs_tol=1e-15), name
            else:
                assert got == value, name


@pytest.mark.parametrize(
    "frame", [None, Frame(0.5, (0.0, 0.0)), Frame(0.5, (1.0, 2.0), image_rows=True, shape=(48, 80))]
)
def test_streamed_ros_map_has_the_in_memory_pixels(map_with_unknown, tmp_path, frame):
    source, problem = map_with_unknown
    beta = 400.0
    direct = ibtree.q_tree_search(problem, beta)
    target = tmp_path / "m.yaml"
    source.frame = frame
    try:
        solve_chunked(source, beta, chunk_side=16, sink=RosMapWriter(target, source, frame))
    finally:
        del source.frame
    pixels = np.asarray(Image.open(tmp_path / "m.pgm"))
    expected = ros_map_image(direct, frame)
    assert pixels.shape == expected.shape and pixels.dtype == np.uint8
    # Equal, up to one percent where 100 p lies within rounding of a half.
    assert np.abs(pixels.astype(int) - expected).max() <= 1
    assert np.mean(pixels == expected) > 0.999
    np.testing.assert_array_equal(pixels == 255, expected == 255)
    assert "mode: raw" in target.read_text() and "image: m.pgm" in target.read_text()


def test_writers_refuse_what_they_cannot_write_and_leave_nothing(tmp_path):
    source = ArraySource(np.random.default_rng(1).random((8, 8, 8)))
    with pytest.raises(ibtree.InputError, match="GeoJSON needs a 2-D map"):
        solve_chunked(source, 10.0, chunk_side=4, sink=GeoJsonWriter(tmp_path / "m.geojson"))
    with pytest.raises(ibtree.InputError, match="a ROS map needs a 2-D map"):
        solve_chunked(source, 10.0, chunk_side=4, sink=RosMapWriter(tmp_path / "m.yaml", source))
    with pytest.raises(ibtree.InputError, match=r"\.yaml file"):
        RosMapWriter(tmp_path / "m.png", source)
    with pytest.raises(ibtree.InputError, match="does not exist"):
        GeoJsonWriter(tmp_path / "missing" / "m.geojson")
    assert list(tmp_path.iterdir()) == []
