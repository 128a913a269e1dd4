"""``ibtree demo`` end to end (``ibtree/cli/demo.py``): every figure, the CSV and the report,
checked against the library's searches and the paper's betas."""

from __future__ import annotations

import base64
import html
import io
import math
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

import ibtree
import ibtree.cli
from handmade import read_csv
from ibtree.report.demo import DEMO_TITLE, EXPLORATION_FRAMES, PAPER_BETAS, demo_intro, demo_specs
from ibtree.report.sweep import CSV_COLUMNS, PAPER_GAUSSIAN_COV, PAPER_GAUSSIAN_MEAN

#: The demo's priors and the betas each is rendered at; the truncated Gaussian (zero beyond
#: 3 standard deviations) is rendered at the paper's Gaussian betas.
DEMO_RENDER_BETAS = {**PAPER_BETAS, "gaussian_truncated": PAPER_BETAS["gaussian"]}


def demo_prior(name):
    """The demo's p(x) of each prior, built here from the library's Gaussian."""
    shape = ibtree.default_map().shape
    if name == "gaussian":
        return ibtree.gaussian_prior(shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    if name == "gaussian_truncated":
        return ibtree.gaussian_prior(shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV, truncate=3)
    return None


DEMO_BETAS = 61 + 7 - 1 + 1  # grid + paper values (100 is on the grid) + inf


class References(HTMLParser):
    def __init__(self):
        super().__init__()
        self.targets: set[str] = set()
        self.images: set[str] = set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.add(attrs["src"])
            self.targets.add(attrs["src"])
        elif tag == "a":
            self.targets.add(attrs["href"])


@pytest.fixture(scope="module")
def demo(demo_run):
    out, code, stdout, stderr = demo_run  # one run for the session (tests/conftest.py)
    assert code == 0, stderr
    return out, stdout, stderr


def expected_demo_files():
    names = {"map.png", "map_prior_gaussian.png", "map_prior_gaussian_truncated.png", "sweep.csv", "report.html"}
    names.add("exploration.html")  # the exploration strip
    for prior in DEMO_RENDER_BETAS:
        names.add(f"viewer_{prior}.html")  # the interactive viewer of each prior
        names |= {
            f"{kind}_{prior}.png" for kind in ("cardinality", "relevant_information", "information_plane", "budget")
        }
        for beta in DEMO_RENDER_BETAS[prior]:
            names |= {f"render_{prior}_{algorithm}_beta{beta:g}.png" for algorithm in ("qtree", "greedy")}
    return names


def test_demo_writes_every_figure_the_csv_and_the_report(demo):
    out, _stdout, _stderr = demo
    assert {path.name for path in out.iterdir()} == expected_demo_files()


def read_rgb(path):
    with Image.open(path) as image:
        assert image.format == "PNG"
        return np.asarray(image.convert("RGB"))


def test_demo_figures_are_nontrivial_images(demo):
    out, _stdout, _stderr = demo
    figures = [path for path in out.glob("*.png") if not path.name.startswith("render_")]
    assert len(figures) == 1 + 2 + 3 * 4  # the map, two priors, four figures per prior
    for path in figures:
        pixels = read_rgb(path)
        assert pixels.shape[0] >= 300 and pixels.shape[1] >= 300, path.name
        assert path.stat().st_size > 10_000, path.name
        assert np.unique(pixels.reshape(-1, 3), axis=0).shape[0] > 16, path.name


@pytest.mark.parametrize("prior_name", sorted(DEMO_RENDER_BETAS))
def test_demo_renderings_are_the_trees_of_the_paper_betas(demo, prior_name):
    out, _stdout, _stderr = demo
    occupancy = ibtree.default_map()
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy, prior=demo_prior(prior_name)))
    # The Gaussian renderings mark the mean with a cross: pixels may differ from the tree's
    # rendering only on the row and column through the mean's cell centre (scale 4).
    row, column = (int(4 * (m + 0.5)) for m in PAPER_GAUSSIAN_MEAN)
    for beta in DEMO_RENDER_BETAS[prior_name]:
        for algorithm, search in (("qtree", ibtree.q_tree_search), ("greedy", ibtree.greedy_search)):
            pixels = read_rgb(out / f"render_{prior_name}_{algorithm}_beta{beta:g}.png")
            tree = search(levels, beta)
            expected = ibtree.render_image(tree, scale=4)
            differs = (pixels != expected).any(axis=-1)
            if prior_name == "uniform":
                assert not differs.any()
            else:
                rows, columns = np.nonzero(differs)
                assert ((rows == row) | (columns == column)).all()
                assert (abs(rows - row) <= 8).all() and (abs(columns - column) <= 8).all()
                assert (pixels[row, column - 8 : column + 9] == (0, 180, 255)).all()
                assert (pixels[row - 8 : row + 9, column] == (0, 180, 255)).all()
            if algorithm == "qtree":  # Q-tree search refines at every paper beta (Greedy may not)
                assert tree.n_leaves > 100 and np.unique(pixels.reshape(-1, 3), axis=0).shape[0] > 2


def test_the_truncated_prior_refines_only_where_it_has_mass(demo):
    # Zero beyond 3 standard deviations: no interior node of the truncated prior's trees lies
    # wholly outside the disc (a node without mass has a = b = 0 and is never split), while
    # the exact prior's tree at beta = 15000 does split such nodes.
    occupancy = ibtree.default_map()
    for name, expect_outside in (("gaussian_truncated", False), ("gaussian", True)):
        prior = demo_prior(name)
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 15000)
        disc = (np.indices(occupancy.shape) - np.array(PAPER_GAUSSIAN_MEAN)[:, None, None]) ** 2
        inside = disc.sum(axis=0) <= 9 * PAPER_GAUSSIAN_COV
        outside_nodes = 0
        for level, i, j in tree.interior:
            size = 1 << (tree.depth - level)
            outside_nodes += not inside[i * size : (i + 1) * size, j * size : (j + 1) * size].any()
        assert (outside_nodes > 0) == expect_outside, name


def test_the_report_references_every_figure_and_the_csv(demo):
    out, _stdout, _stderr = demo
    parser = References()
    parser.feed((out / "report.html").read_text(encoding="utf-8"))
    figures = {path.name for path in out.glob("*.png")}
    assert figures <= parser.images
    assert "sweep.csv" in parser.targets
    for target in parser.targets:  # offline: every reference is a file beside the page
        assert "://" not in target and (out / target).is_file(), target


def test_the_demo_csv_has_every_sweep_point_and_matches_direct_searches(demo):
    out, _stdout, _stderr = demo
    header, records = read_csv(out / "sweep.csv")
    assert tuple(header) == CSV_COLUMNS
    assert len(records) == 2 * 3 * DEMO_BETAS
    occupancy = ibtree.default_map()
    levels = {
        name: ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy, prior=demo_prior(name)))
        for name in DEMO_RENDER_BETAS
    }
    searches = {"greedy": ibtree.greedy_search, "qtree": ibtree.q_tree_search}
    betas = set()
    for record in records:
        beta = float(record["beta"])
        betas.add(beta)
        tree = searches[record["algorithm"]](levels[record["prior"]], beta)
        assert int(record["n_leaves"]) == tree.n_leaves
        assert float(record["I_TY"]) == tree.I_TY and float(record["lagrangian"]) == tree.lagrangian
    finite = sorted(b for b in betas if math.isfinite(b))
    assert finite[0] == 1.0 and finite[-1] == 1e5 and math.inf in betas
    assert {*PAPER_BETAS["uniform"], *PAPER_BETAS["gaussian"]} <= betas


def test_the_demo_prints_a_summary_table_and_a_progress_bar(demo):
    out, stdout, stderr = demo
    assert "Q-tree search" in stdout and "Greedy" in stdout and "I(T;Y)/I(X;Y)" in stdout
    for beta in ("25", "55", "200", "400", "15000"):
        assert f" {beta} " in stdout
    assert "report.html" in stdout
    assert "sweep uniform" in stderr and "sweep gaussian" in stderr and "sweep gaussian_truncated" in stderr


def test_the_demo_report_carries_the_demo_texts(demo):
    out, _stdout, _stderr = demo
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f"<h1>{html.escape(DEMO_TITLE)}</h1>" in page
    assert f"<p>{html.escape(demo_intro(DEMO_BETAS))}</p>" in page and "run at 68 betas for each prior" in page
    for spec in demo_specs(ibtree.default_map())[1:]:
        assert html.escape(spec["note"]) in page


def test_the_demo_report_shows_the_exploration_as_a_strip_of_frames(demo):
    out, _stdout, _stderr = demo
    assert '<iframe src="exploration.html"' in (out / "report.html").read_text(encoding="utf-8")
    strip = References()
    strip.feed((out / "exploration.html").read_text(encoding="utf-8"))
    assert len(strip.images) == EXPLORATION_FRAMES
    for source in strip.images:  # inline PNGs of the frames' abstractions, 2 pixels a cell
        assert source.startswith("data:image/png;base64,")
        with Image.open(io.BytesIO(base64.b64decode(source.split(",", 1)[1]))) as image:
            assert image.size == (256, 256)
