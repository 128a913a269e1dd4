"""ROS maps out: pixels by hand, unknown cells kept at 255 cell by cell on every real ROS map, read
back equal to the render (``ibtree/export/rosmap.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

import ibtree
import ibtree.cli
from cliutil import run
from datafiles import REPO_DATA, ROS_MAPS, ros_yaml
from decoders import read_pgm_by_hand
from handmade import two_by_four_tree, unknown_by_hand
from ibtree.errors import InputError
from ibtree.export.rosmap import ROS_RAW_UNKNOWN, ros_map_image, write_ros_map
from ibtree.export.staging import StagedOutputs
from ibtree.io import Frame, read_map, read_ros_map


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


#: Betas each ROS map is exported at: coarse (the root or a few leaves), middling, finest.
EXPORT_BETAS = (30.0, 1000.0, math.inf)


@pytest.mark.parametrize("stem", ROS_MAPS)
def test_every_ros_map_exported_keeps_exactly_its_unknown_cells_at_255(stem, tmp_path, capsys):
    path = ros_yaml(stem)
    unknown = unknown_by_hand(path)
    # Through the command line once (reader, prior, solve, writer) ...
    code, out, err = run(["solve", path, "--beta", "200", "--ros-map", tmp_path / "cli.yaml"], capsys)
    assert code == 0, err
    written = read_pgm_by_hand(tmp_path / "cli.pgm")
    np.testing.assert_array_equal(written == 255, unknown)
    # ... and through the library at several betas, under both unknown-space policies.
    for policy in ("ignore", "uncertain"):
        data = read_map(path, unknown=policy)
        levels = ibtree.compute_levels(ibtree.Problem.from_map(data))
        for beta in EXPORT_BETAS if policy == "ignore" else (300.0,):
            tree = ibtree.q_tree_search(levels, beta).with_frame(data.frame)
            target = tmp_path / f"{policy}_{beta:g}.yaml"
            with StagedOutputs() as staged:
                write_ros_map(staged, target, tree)
            written = read_pgm_by_hand(target.with_suffix(".pgm"))
            np.testing.assert_array_equal(written == 255, unknown, err_msg=f"{stem} {policy} beta {beta}")
            assert written[~unknown].max() <= 100


def test_leaves_that_mix_known_and_unknown_cells_are_split_in_the_export_cell_by_cell():
    # willow at a small beta: leaves hold both kinds of cell, and the export still follows the
    # input pixel by pixel (the old writer painted each leaf's p(y|t) over its unknown cells).
    path = REPO_DATA / "ros" / "willow-2010-02-18-0.10.yaml"
    unknown = unknown_by_hand(path)
    tree = ibtree.q_tree_search(ibtree.Problem.from_map(read_map(path)), 100.0)
    counts = tree.leaf_known_cells
    mixed = (counts > 0) & (counts < tree.leaf_cells)
    assert mixed.sum() > 0
    pixels = ros_map_image(tree)
    np.testing.assert_array_equal(pixels == 255, unknown)
