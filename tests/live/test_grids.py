"""ROS grid messages: their meaning to a search, and the live abstraction of a stream of them."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ibtree import InputError, Problem, q_tree_search
from ibtree.io import read_map
from ibtree.io.bags import GridInfo
from ibtree.live import LiveGrid, abstraction_values, grid_problem_arrays, leaf_outlines, solve_grid
from ibtree.live import kernels as live_kernels
from ibtree.live.grids import paint_leaves

INFO = GridInfo(resolution=0.05, width=0, height=0, origin=(1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 1.0))


def info_for(data) -> GridInfo:
    height, width = np.shape(data)
    return GridInfo(INFO.resolution, width, height, INFO.origin)


def test_cells_are_percent_occupancy_row_zero_at_the_bottom():
    occupancy, known, prior = grid_problem_arrays(np.array([[0, 100, -1], [25, -1, 50]], dtype=np.int8))
    assert occupancy.tolist() == [[0.25, 0.0, 0.5], [0.0, 1.0, 0.0]]
    assert known.tolist() == [[True, False, True], [True, True, False]]
    assert prior.tolist() == [[1.0, 0.0, 1.0], [1.0, 1.0, 0.0]]
    occupancy, known, prior = grid_problem_arrays(np.array([[-1, 40]], dtype=np.int8), "uncertain")
    assert occupancy.tolist() == [[0.5, 0.4]] and prior is None


def save_raw_map(path, data, resolution=0.05):
    """A map as map_saver writes it in raw mode: the value as the pixel, 255 unknown, the
    image's row 0 the map's top row (written here from the message's rows directly)."""
    data = np.asarray(data)
    pixels = np.where(data < 0, 255, data).astype(np.uint8)[::-1]
    Image.fromarray(pixels, mode="L").save(path.with_suffix(".pgm"))
    path.with_suffix(".yaml").write_text(
        f"image: {path.with_suffix('.pgm').name}\nmode: raw\nresolution: {resolution}\n"
        "origin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return path.with_suffix(".yaml")


@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_a_message_is_solved_as_its_saved_map_is(tmp_path, unknown):
    rng = np.random.default_rng(1)
    data = rng.integers(0, 101, size=(21, 34)).astype(np.int8)
    data[rng.random(data.shape) < 0.3] = -1
    saved = read_map(save_raw_map(tmp_path / "m", data), unknown=unknown)
    tree = q_tree_search(Problem.from_map(saved), 25)
    # The saved map is read top row first: the tree's grid, flipped, is the message's.
    values = tree.cell_display_values()[..., 1]
    expected = np.where(np.isnan(values), -1, np.rint(100 * np.nan_to_num(values))).astype(np.int8)[::-1]
    assert (solve_grid(data, 25, unknown=unknown) == expected).all()


def random_stream(rng, unknown: str):
    height, width = (int(v) for v in rng.integers(1, 45, size=2))
    truth = rng.integers(0, 101, size=(height, width)).astype(np.int8)
    if rng.random() < 0.5:
        truth = np.where(rng.random((height, width)) < 0.3, 100, 0).astype(np.int8)
    grid = np.where(rng.random((height, width)) < 0.5, truth, -1).astype(np.int8)
    grid[0, 0] = truth[0, 0]
    return truth, grid


@pytest.mark.parametrize("engine", ["auto", "numpy"])
@pytest.mark.parametrize("unknown", ["ignore", "uncertain"])
def test_every_message_equals_a_fresh_solve_and_updates_cover_exactly_the_changes(unknown, engine):
    rng = np.random.default_rng((7 if unknown == "ignore" else 8) + (engine == "numpy"))
    for _ in range(9):
        truth, grid = random_stream(rng, unknown)
        height, width = grid.shape
        beta = float(rng.choice([3, 30, 300]))
        live = LiveGrid(beta, unknown=unknown, engine=engine)
        out = live.grid(info_for(grid), grid)
        assert out.fresh and (out.data == solve_grid(grid, beta, unknown=unknown)).all()
        for step in range(20):
            previous = live.values.copy()
            if step % 7 == 6:  # a whole grid of the same geometry: an update of what changed
                grid = np.where(rng.random(grid.shape) < 0.1, truth, grid).astype(np.int8)
                out = live.grid(info_for(grid), grid)
                assert not out.fresh
                assert (out.data == solve_grid(grid, beta, unknown=unknown)).all()
                continue
            h, w = int(rng.integers(1, height + 1)), int(rng.integers(1, width + 1))
            y, x = int(rng.integers(0, height - h + 1)), int(rng.integers(0, width - w + 1))
            patch = np.where(rng.random((h, w)) < 0.7, truth[y : y + h, x : x + w], -1).astype(np.int8)
            rest = grid >= 0
            rest[y : y + h, x : x + w] = False
            if unknown == "ignore" and not (patch >= 0).any() and not rest.any():
                continue  # would leave no known cell
            out = live.update(x, y, patch)
            grid[y : y + h, x : x + w] = patch
            expected = solve_grid(grid, beta, unknown=unknown)
            assert (live.values == expected).all()
            changed = np.nonzero(previous != expected)
            if changed[0].size:
                y0, x0 = changed[0].min(), changed[1].min()
                y1, x1 = changed[0].max() + 1, changed[1].max() + 1
                assert (out.x, out.y, out.data.shape) == (x0, y0, (y1 - y0, x1 - x0))
                assert (out.data == expected[y0:y1, x0:x1]).all()
            else:
                assert out.data.shape == (0, 0)


def test_a_new_geometry_is_solved_afresh():
    live = LiveGrid(10)
    small = np.array([[0, 100], [0, 0]], dtype=np.int8)
    assert live.grid(info_for(small), small).fresh
    assert not live.grid(info_for(small), small).fresh
    moved = GridInfo(0.05, 2, 2, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    assert live.grid(moved, small).fresh
    large = np.zeros((3, 5), dtype=np.int8)
    assert live.grid(info_for(large), large).fresh
    assert live.full_solves == 3


def test_an_update_outside_the_grid_or_before_one_is_refused():
    live = LiveGrid(10)
    with pytest.raises(InputError, match="before any grid"):
        live.update(0, 0, np.zeros((1, 1), dtype=np.int8))
    live.grid(info_for(np.zeros((4, 4))), np.zeros((4, 4), dtype=np.int8))
    with pytest.raises(InputError, match="outside the 4 x 4 grid"):
        live.update(3, 0, np.zeros((1, 2), dtype=np.int8))


def unit_edges_of_leaves(tree) -> set:
    """Every unit edge of every leaf's border, in cells, in ROS coordinates (y up)."""
    lower, upper = tree.leaf_boxes()
    height = tree.shape[0]
    edges = set()
    for (r0, c0), (r1, c1) in zip(lower.tolist(), upper.tolist(), strict=True):
        y0, y1 = height - r1, height - r0
        for x in range(c0, c1):
            edges |= {("h", x, y0), ("h", x, y1)}
        for y in range(y0, y1):
            edges |= {("v", c0, y), ("v", c1, y)}
    return edges


@pytest.mark.parametrize("shuffled", [False, True])
def test_leaf_outlines_trace_every_leaf_border_once(shuffled):
    """Every unit edge of a leaf border once, in segments joined as far as they go, whatever
    the order of the leaves (shuffled, they take the other sort)."""
    rng = np.random.default_rng(3)
    occupancy = rng.random((13, 22))
    tree = q_tree_search(Problem.from_occupancy(occupancy), 40)
    leaves = rng.permutation(tree.leaves) if shuffled else tree.leaves
    info = GridInfo(resolution=0.5, width=22, height=13, origin=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    segments = leaf_outlines(leaves, tree.depth, tree.shape, info) / 0.5
    traced, ends = [], set()
    for x0, y0, x1, y1 in np.rint(segments).astype(int).tolist():
        if y0 == y1:
            traced += [("h", x, y0) for x in range(min(x0, x1), max(x0, x1))]
            ends |= {("h", min(x0, x1), y0, "start"), ("h", max(x0, x1), y0, "stop")}
        else:
            assert x0 == x1
            traced += [("v", x0, y) for y in range(min(y0, y1), max(y0, y1))]
            ends |= {("v", x0, min(y0, y1), "start"), ("v", x0, max(y0, y1), "stop")}
    assert len(traced) == len(set(traced))  # never drawn twice
    assert set(traced) == unit_edges_of_leaves(tree)
    # Joined: no segment starts where another on its line stops.
    assert not {end[:3] for end in ends if end[3] == "start"} & {end[:3] for end in ends if end[3] == "stop"}


def test_leaf_outlines_follow_the_origin_pose():
    info = GridInfo(
        resolution=2.0, width=1, height=1, origin=(10.0, 20.0, 0.0, 0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4))
    )  # yaw 90 degrees
    segments = leaf_outlines(np.array([[0, 0, 0]]), 0, (1, 1), info)
    # The cell's corner (2, 0) in the grid frame is (10, 22) in the map frame.
    ends = {tuple(np.round(p, 9)) for p in segments.reshape(-1, 2).tolist()}
    assert ends == {(10.0, 20.0), (10.0, 22.0), (8.0, 20.0), (8.0, 22.0)}


def test_abstraction_values_mark_unknown_cells():
    problem = Problem.from_occupancy([[0.0, 1.0], [0.5, 0.5]], known=np.array([[True, False], [True, True]]))
    assert abstraction_values(q_tree_search(problem, 100)).tolist() == [[50, 50], [0, -1]]


def test_numpy_painting_equals_the_painting_kernel():
    """Leaves of every size, partly past the grid's edge, over known and unknown cells: the
    values written and the box of changed cells are the plain-Python kernel's."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        height, width, depth = int(rng.integers(1, 40)), int(rng.integers(1, 40)), 6
        cells = np.where(rng.random((height, width)) < 0.3, -1, 50).astype(np.int8)
        start = rng.integers(-1, 101, size=(height, width)).astype(np.int8)
        levels = rng.integers(1, depth + 1, size=12)
        rows = np.array([rng.integers(0, -(-height // (1 << (depth - k)))) for k in levels])
        cols = np.array([rng.integers(0, -(-width // (1 << (depth - k)))) for k in levels])
        keep = np.unique(np.column_stack([levels, rows, cols]), axis=0, return_index=True)[1]
        levels, rows, cols = levels[keep], rows[keep], cols[keep]
        values = rng.integers(0, 101, size=levels.size).astype(np.int8)
        expected, got = start.copy(), start.copy()
        box = live_kernels.paint_leaves(levels, rows, cols, values, cells, expected, depth)
        assert paint_leaves(levels, rows, cols, values, cells, got, depth) == box
        assert (got == expected).all()
