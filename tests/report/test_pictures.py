"""Raster pictures: a map drawn cell by cell equals the full-resolution tree rendered; plans drawn
on their tree, by hand (``ibtree/report/pictures.py``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image

import ibtree


def test_map_image_equals_the_full_resolution_tree_rendered(tmp_path):
    """Cells coloured directly look exactly like the beta = inf tree rendered without borders
    (an independent path: levels, search, leaves, encoder) wherever the map has mass."""
    from ibtree.io import read_map
    from ibtree.report.pictures import map_image

    occupancy = ibtree.default_map()
    expected = ibtree.render_image(
        ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf")), borders=False
    )
    np.testing.assert_array_equal(map_image(np.stack([1 - occupancy, occupancy], axis=-1)), expected)
    data = read_map(Path(__file__).resolve().parents[1] / "data" / "ros" / "turtlebot3_world.yaml")
    assert (data.p_x == 0).any()
    expected = ibtree.render_image(ibtree.q_tree_search(ibtree.Problem.from_map(data), float("inf")), borders=False)
    drawn = map_image(data.conditional, data.known)
    known = data.p_x > 0
    # Every cell as in the tree: known ones in their leaf's colour, unknown ones blue-grey
    # cell by cell in both (the tree's writers follow the known mask, not the leaves).
    np.testing.assert_array_equal(drawn, expected)
    assert (drawn[~known] == (120, 144, 176)).all() and not (drawn[known] == (120, 144, 176)).all(axis=-1).any()
    cube = np.random.default_rng(0).choice([0.0, 0.4, 1.0], size=(6, 5, 7))
    expected = ibtree.render_image(
        ibtree.q_tree_search(ibtree.Problem.from_occupancy(cube), float("inf")), borders=False
    )
    np.testing.assert_array_equal(map_image(np.stack([1 - cube, cube], axis=-1)), expected)


ORANGE, BLUE, GREEN, MAGENTA = (255, 140, 0), (31, 90, 220), (0, 170, 0), (200, 0, 200)


def corner_obstacle_tree():
    """8 x 8, one obstacle at (7, 7): at beta = inf the root's three free quadrants stay
    whole, the fourth splits down to the obstacle."""
    occupancy = np.zeros((8, 8))
    occupancy[7, 7] = 1.0
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    assert tree.leaves[:3].tolist() == [[1, 0, 0], [1, 0, 1], [1, 1, 0]]
    return tree


def hand_plan(*, start, goal, cells, abstract_leaves, found=True):
    from ibtree.planning.planner import PlanResult

    return PlanResult(
        start=start,
        goal=goal,
        found=found,
        length=float(len(cells)),
        cells=np.array(cells).reshape(-1, 2),
        abstract_leaves=np.array(abstract_leaves, dtype=np.int64),
        abstract_length=1.0,
        n_leaves=10,
        beta=math.inf,
        corridor_cells=64,
        rings=1,
        fallback=False,
    )


def drawn_png(tree, result, tmp_path):
    """plan_image written as PNG and decoded again."""
    from ibtree.export.staging import StagedOutputs
    from ibtree.report.pictures import plan_image

    with StagedOutputs() as staged:
        staged.write_png(tmp_path / "plan.png", plan_image(tree, result))
    return read_rgb(tmp_path / "plan.png")


def read_rgb(path):
    with Image.open(path) as image:
        assert image.format == "PNG"
        return np.asarray(image.convert("RGB"))


def disc(shape, centre, radius):
    rows, columns = np.indices(shape)
    return (rows - centre[0]) ** 2 + (columns - centre[1]) ** 2 <= radius**2


def test_plan_image_draws_both_paths_and_the_end_points_by_hand(tmp_path):
    # 8 x 8 cells at 64 pixels per cell (512 // 8). The abstract path joins the centres of
    # the two top quadrants, pixel row 128 from column 128 to 384, 32 pixels wide; the cell
    # path runs along cell row 6 (pixel row 416) from cell (6, 0) to (6, 5), 33 pixels wide;
    # the start and goal are discs of radius 64 around their cell centres.
    tree = corner_obstacle_tree()
    result = hand_plan(start=(6, 0), goal=(6, 5), cells=[(6, c) for c in range(6)], abstract_leaves=[0, 1])
    pixels = drawn_png(tree, result, tmp_path)
    assert pixels.shape == (512, 512, 3)
    assert (pixels[128, 130:383] == ORANGE).all()
    assert 31 <= (pixels[:, 256] == ORANGE).all(axis=-1).sum() <= 33
    assert (pixels[416, 100:285] == BLUE).all()
    assert 32 <= (pixels[:, 192] == BLUE).all(axis=-1).sum() <= 34
    for centre, colour in (((416, 32), GREEN), ((416, 352), MAGENTA)):
        assert (pixels[disc(pixels.shape[:2], centre, 62)] == colour).all()
        assert not (pixels[~disc(pixels.shape[:2], centre, 66)] == colour).all(axis=-1).any()
    # Nowhere else is anything drawn: away from the paths the picture is the tree's rendering.
    background = ibtree.render_image(tree, scale=64)
    for rows in (slice(0, 100), slice(160, 340), slice(500, 512)):
        np.testing.assert_array_equal(pixels[rows], background[rows])


def test_plan_image_of_a_plan_without_paths_draws_only_the_end_points(tmp_path):
    # Start and goal in one leaf (an abstract path of one leaf: no line) and no cell path.
    tree = corner_obstacle_tree()
    result = hand_plan(start=(0, 0), goal=(3, 3), cells=[], abstract_leaves=[0], found=False)
    pixels = drawn_png(tree, result, tmp_path)
    colours = {tuple(colour) for colour in np.unique(pixels.reshape(-1, 3), axis=0).tolist()}
    assert ORANGE not in colours and BLUE not in colours and {GREEN, MAGENTA} <= colours
    ends = disc(pixels.shape[:2], (32, 32), 66) | disc(pixels.shape[:2], (224, 224), 66)
    np.testing.assert_array_equal(pixels[~ends], ibtree.render_image(tree, scale=64)[~ends])
