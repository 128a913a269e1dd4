"""Figures and the report folder: produced, non-trivial, complete, all or nothing."""

from __future__ import annotations

import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import ibtree
from ibtree.report import page
from ibtree.report.figures import (
    cardinality_figure,
    information_plane_figure,
    map_figure,
    relevant_information_figure,
    save_figure,
)
from ibtree.report.page import write_report
from ibtree.report.runs import ReportRun, summary_records
from ibtree.report.sweep import StepCurve, exact_curves, sweep_betas


class References(HTMLParser):
    """Every ``img src`` and ``a href`` of a page."""

    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])


def references(path) -> References:
    parser = References()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def assert_nontrivial_png(path, min_bytes=2000, min_colours=3):
    assert path.stat().st_size >= min_bytes, path
    with Image.open(path) as image:
        assert image.format == "PNG"
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[0] >= 64 and pixels.shape[1] >= 64
    assert np.unique(pixels.reshape(-1, 3), axis=0).shape[0] >= min_colours, path


@pytest.fixture(scope="module")
def small_sweep():
    rng = np.random.default_rng(3)
    occupancy = np.clip(rng.random((24, 20)) ** 3 * 1.2, 0, 1)
    return sweep_betas(ibtree.Problem.from_occupancy(occupancy), ibtree.log_beta_grid(1, 1e4, 20, include=[math.inf]))


@pytest.mark.parametrize("builder", [cardinality_figure, relevant_information_figure, information_plane_figure])
@pytest.mark.parametrize("with_exact", [False, True])
def test_curve_figures_draw_both_algorithms(builder, with_exact, small_sweep, tmp_path):
    exact = exact_curves(small_sweep.levels) if with_exact else None
    figure = builder(small_sweep, exact=exact, title="test")
    axes = figure.axes[0]
    labels = [line.get_label() for line in axes.get_lines()]
    expected = 4 if with_exact else 2
    assert len(labels) == expected
    assert any("Greedy" in label for label in labels) and any("Q-tree" in label for label in labels)
    if with_exact:
        # The exact curve of Q-tree search passes through one vertex per breakpoint (plus the root).
        line = next(
            drawn
            for drawn in axes.get_lines()
            if drawn.get_label().startswith("Q-tree search (") and "sampled" not in drawn.get_label()
        )
        assert len(line.get_xdata()) >= exact["qtree"].breakpoints.size + 1
    path = tmp_path / "figure.png"
    save_figure(figure, path)
    assert_nontrivial_png(path)


def test_sampled_markers_are_the_sweep_values(small_sweep):
    figure = cardinality_figure(small_sweep)
    line = next(drawn for drawn in figure.axes[0].get_lines() if drawn.get_label() == "Q-tree search")
    finite = np.isfinite(small_sweep.betas)
    np.testing.assert_allclose(line.get_xdata(), small_sweep.betas[finite] / 100)
    np.testing.assert_allclose(line.get_ydata(), small_sweep.curves["qtree"].n_leaves[finite] / small_sweep.n_cells)


def test_exact_step_curve_is_drawn_from_its_breakpoints(small_sweep):
    curve = StepCurve(np.array([5.0, 50.0]), np.array([4, 9]), np.array([1.0, 2.0]), np.array([0.1, 0.2]))
    figure = cardinality_figure(small_sweep, exact={"qtree": curve})
    line = next(drawn for drawn in figure.axes[0].get_lines() if drawn.get_label() == "Q-tree search (exact)")
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    n = small_sweep.n_cells
    # Post steps: root until beta = 5, then 4 leaves until 50, then 9.
    assert y[np.searchsorted(x, 0.02) - 1] == pytest.approx(1 / n)
    assert y[np.searchsorted(x, 0.2) - 1] == pytest.approx(4 / n)
    assert y[np.searchsorted(x, 10.0) - 1] == pytest.approx(9 / n)


def test_map_figure_overlays_the_prior(tmp_path):
    occupancy = ibtree.default_map()
    rgb = ibtree.render_image(ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), math.inf), borders=False)
    prior = ibtree.gaussian_prior(occupancy.shape, [80, 63], 10)
    plain, overlaid = tmp_path / "map.png", tmp_path / "overlay.png"
    save_figure(map_figure(rgb, title="map"), plain)
    save_figure(map_figure(rgb, prior=prior, mean=(80, 63), title="overlay"), overlaid)
    assert_nontrivial_png(plain)
    assert_nontrivial_png(overlaid)
    image = np.asarray(map_figure(rgb, prior=prior).axes[0].get_images()[0].get_array())
    assert image[80, 63].max() < 0.2 and image[10, 10].min() > 0.4  # dark at the mean only


def test_write_report_writes_every_file_and_the_page_references_each(small_sweep, tmp_path):
    prior = np.ones(small_sweep.levels.problem.shape)
    run = ReportRun(
        sweep=small_sweep,
        slug="uniform",
        title="Uniform",
        render_betas=(1000.0, 10000.0),
        prior=prior,
        prior_mean=(5.0, 5.0),
        exact=exact_curves(small_sweep.levels),
    )
    rgb = ibtree.render_image(ibtree.q_tree_search(small_sweep.levels, math.inf), borders=False)
    seen = []
    written = write_report(tmp_path, [run], map_rgb=rgb, title="T", intro="I", on_file=seen.append)
    names = sorted(path.name for path in tmp_path.iterdir())
    assert names == sorted(path.name for path in written) == sorted(seen)
    assert written[-1].name == "report.html"
    page = references(tmp_path / "report.html")
    figures = {name for name in names if name.endswith(".png")}
    assert figures == set(page.images)
    assert "sweep.csv" in page.links
    assert len(figures) == 1 + 1 + 3 + 2 * 2
    for name in figures:
        assert_nontrivial_png(tmp_path / name, min_bytes=500)


def test_write_report_is_all_or_nothing(small_sweep, tmp_path, monkeypatch):
    run = ReportRun(sweep=small_sweep, slug="uniform", title="Uniform", render_betas=(10.0,))
    rgb = ibtree.render_image(ibtree.q_tree_search(small_sweep.levels, math.inf), borders=False)
    calls = []
    original = page.save_figure

    def failing(figure, target):
        calls.append(target)
        if len(calls) == 3:
            raise OSError("disk full")
        original(figure, target)

    monkeypatch.setattr(page, "save_figure", failing)
    with pytest.raises(OSError):
        write_report(tmp_path, [run], map_rgb=rgb, title="T", intro="I")
    assert list(tmp_path.iterdir()) == []


def test_summary_records_are_the_sweep_values_at_the_render_betas(small_sweep):
    run = ReportRun(sweep=small_sweep, slug="u", title="U", render_betas=(10.0,))
    records = summary_records(run)
    assert [(r["algorithm"], r["beta"]) for r in records] == [
        ("greedy", 10.0),
        ("greedy", math.inf),
        ("qtree", 10.0),
        ("qtree", math.inf),
    ]
    tree = ibtree.q_tree_search(small_sweep.levels, 10.0)
    record = records[2]
    assert record["n_leaves"] == tree.n_leaves
    assert record["leaf_ratio"] == pytest.approx(tree.n_leaves / tree.n_cells)
    assert record["relevant_ratio"] == pytest.approx(tree.I_TY / tree.I_XY)
    assert record["compression_ratio"] == pytest.approx(tree.I_TX / tree.H_X)
    assert record["lagrangian"] == tree.lagrangian


def test_figures_cope_with_a_map_without_information(tmp_path):
    sweep = sweep_betas(ibtree.Problem.from_occupancy(np.full((8, 8), 0.3)), [1.0, 10.0, math.inf])
    assert sweep.I_XY == 0.0
    for builder in (cardinality_figure, relevant_information_figure, information_plane_figure):
        figure = builder(sweep, exact=exact_curves(sweep.levels))
        labels = [line.get_label() for line in figure.axes[0].get_lines()]
        assert any("Greedy" in label for label in labels), builder.__name__
        assert any("Q-tree" in label for label in labels), builder.__name__
        save_figure(figure, tmp_path / f"{builder.__name__}.png")
        assert_nontrivial_png(tmp_path / f"{builder.__name__}.png")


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


# -- plan pictures -------------------------------------------------------------------------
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
