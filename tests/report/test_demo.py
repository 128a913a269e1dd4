"""`ibtree demo` and `ibtree sweep` end to end: every output, checked against the library."""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

import ibtree
import ibtree.cli
from cliutil import run_cli
from ibtree.live import grid_problem_arrays, solve_grid
from ibtree.report.demo import (
    DEMO_TITLE,
    EXPLORATION_BETA,
    EXPLORATION_FRAMES,
    EXPLORATION_MESSAGES,
    PAPER_BETAS,
    demo_intro,
    demo_specs,
    demo_viewers,
    exploration_frames,
)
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


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    return rows[0], [dict(zip(rows[0], row)) for row in rows[1:]]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "ibtree-demo"
    code, stdout, stderr = run_cli(["demo", "--out", out])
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


# -- ibtree.demo: the demo's runs and texts ----------------------------------------------
def paper_gaussian(*, truncated=False):
    """The paper's prior written out: p(x) proportional to exp(-d2 / 2), d2 = |x - (80, 63)|^2 / 10
    over the 128 x 128 cells (indices as coordinates), zero where d2 > 9 when truncated; and d2."""
    rows, columns = np.indices((128, 128))
    squared = ((rows - 80.0) ** 2 + (columns - 63.0) ** 2) / 10.0
    density = np.exp(-squared / 2)  # the farthest corner is exp(-524.8) ~ 1e-228: no underflow
    if truncated:
        density[squared > 9] = 0.0
    return density / density.sum(), squared


def test_demo_specs_are_the_paper_priors_on_the_map():
    specs = demo_specs(ibtree.default_map())
    assert [spec["slug"] for spec in specs] == ["uniform", "gaussian", "gaussian_truncated"]
    assert [spec["label"] for spec in specs] == ["uniform", "gaussian", "gaussian_truncated"]
    assert [spec["render_betas"] for spec in specs] == [
        (50, 100, 400, 15000),
        (25, 55, 200, 15000),
        (25, 55, 200, 15000),
    ]
    np.testing.assert_array_equal(specs[0]["problem"].weight, np.full((128, 128), 1 / 128**2))
    exact, squared = paper_gaussian()
    # The truncated prior is zero beyond 3 standard deviations, and only there: the 8 cells
    # at exactly 3 ((+-9, +-3) and (+-3, +-9) from the mean, d2 = 90 / 10 exactly here) keep
    # their mass.
    support = specs[2]["prior"] > 0
    assert (squared == 9.0).sum() == 8
    np.testing.assert_array_equal(support, squared <= 9)
    truncated = np.where(support, exact, 0.0) / exact[support].sum()
    for spec, expected in zip(specs[1:], (exact, truncated)):
        assert spec["prior_mean"] == (80, 63)
        np.testing.assert_allclose(spec["prior"], expected, rtol=1e-9, atol=0)
        np.testing.assert_allclose(spec["problem"].weight, spec["prior"], rtol=1e-12, atol=0)
        np.testing.assert_array_equal(spec["problem"].known, np.ones((128, 128), bool))
    assert specs[1]["title"].endswith("mean [80, 63], covariance 10 I")
    assert specs[2]["title"].endswith("zero beyond 3 standard deviations (9.5 cells)")  # 3 sqrt(10) = 9.49


def test_the_prior_notes_quote_the_priors_own_numbers():
    specs = demo_specs(ibtree.default_map())
    exact, squared = paper_gaussian()
    # The exact prior's smallest share of its peak, at the farthest corner (0, 127).
    assert squared.max() == (80**2 + 64**2) / 10
    assert f"{math.exp(-squared.max() / 2):.0e} at the farthest corner" in specs[1]["note"]
    assert "1e-228 at the farthest corner" in specs[1]["note"]
    # The truncated prior's note: the exact prior's mass beyond the cut-off, and a command
    # line that builds the same prior.
    zero = specs[2]["prior"] == 0
    assert f"which hold {exact[zero].sum():.1%} of the exact prior's mass" in specs[2]["note"]
    assert "(gaussian:80,63:10:3 on the command line)" in specs[2]["note"]
    np.testing.assert_array_equal(ibtree.cli.parse_prior("gaussian:80,63:10:3", (128, 128)), specs[2]["prior"])


def test_the_demo_report_carries_the_demo_texts(demo):
    out, _stdout, _stderr = demo
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f"<h1>{html.escape(DEMO_TITLE)}</h1>" in page
    assert f"<p>{html.escape(demo_intro(DEMO_BETAS))}</p>" in page and "run at 68 betas for each prior" in page
    for spec in demo_specs(ibtree.default_map())[1:]:
        assert html.escape(spec["note"]) in page


def test_demo_viewers_give_a_titled_page_per_run():
    problem = ibtree.Problem.from_occupancy([[0.0, 1.0], [0.0, 0.0]])
    specs = [
        dict(problem=problem, label="uniform", slug="tiny", title="A tiny map"),
        dict(problem=problem, label="other", slug="twin", title="Its twin"),
    ]
    pages = demo_viewers(specs)
    assert [(name, caption) for name, caption, _page in pages] == [
        ("viewer_tiny.html", "A tiny map"),
        ("viewer_twin.html", "Its twin"),
        ("exploration.html", "An exploration of the demo map, frame by frame"),
    ]
    assert "<title>ibtree demo: A tiny map</title>" in pages[0][2]
    assert "<title>ibtree demo: Its twin</title>" in pages[1][2]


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


def test_the_exploration_frames_are_fresh_solves_of_the_map_known_so_far():
    frames = exploration_frames(ibtree.default_map())
    spaced = np.rint(np.linspace(0, EXPLORATION_MESSAGES - 1, EXPLORATION_FRAMES)).astype(int).tolist()
    assert [frame.message for frame in frames] == spaced
    known = [int((frame.cells >= 0).sum()) for frame in frames]
    assert known == sorted(known) and known[0] < known[-1]  # the map fills in
    for frame in frames:
        assert (frame.values == solve_grid(frame.cells, EXPLORATION_BETA)).all()
        occupancy, mask, prior = grid_problem_arrays(frame.cells)
        fresh = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior, known=mask), EXPLORATION_BETA)
        assert (frame.tree.leaves == fresh.leaves).all()


@pytest.mark.parametrize("betas", ["1:10", "0:10:5", "a:b:c", "10:1:5", "1:10:0", "1:inf:5"])
def test_a_bad_beta_grid_is_one_line_and_exit_2(tmp_path, betas):
    np.save(tmp_path / "map.npy", np.eye(4))
    code, stdout, stderr = run_cli(["sweep", tmp_path / "map.npy", "--betas", betas, "--out", tmp_path / "out"])
    assert code == 2
    assert stderr.startswith("ibtree: error: --betas") and stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_bad_render_list_or_out_file_is_exit_2(tmp_path):
    np.save(tmp_path / "map.npy", np.eye(4))
    code, _out, stderr = run_cli(["sweep", tmp_path / "map.npy", "--render", "10,x", "--out", tmp_path / "o"])
    assert code == 2 and stderr.startswith("ibtree: error: --render") and stderr.count("\n") == 1
    (tmp_path / "file").write_text("x")
    code, _out, stderr = run_cli(["sweep", tmp_path / "map.npy", "--out", tmp_path / "file"])
    assert code == 2 and stderr.count("\n") == 1


def test_sweep_on_any_map_with_a_gaussian_prior(tmp_path):
    occupancy = np.clip(np.random.default_rng(5).random((20, 30)) ** 4 * 1.5, 0, 1)
    np.save(tmp_path / "map.npy", occupancy)
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(
        [
            "sweep",
            tmp_path / "map.npy",
            "--prior",
            "gaussian:10,12:9",
            "--betas",
            "1:1000:7",
            "--render",
            "20,200",
            "--out",
            out,
        ]
    )
    assert code == 0, stderr
    names = {path.name for path in out.iterdir()}
    assert names == {
        "map.png",
        "map_prior_gaussian.png",
        "cardinality_gaussian.png",
        "relevant_information_gaussian.png",
        "information_plane_gaussian.png",
        "budget_gaussian.png",
        "sweep.csv",
        "report.html",
        "render_gaussian_qtree_beta20.png",
        "render_gaussian_greedy_beta20.png",
        "render_gaussian_qtree_beta200.png",
        "render_gaussian_greedy_beta200.png",
    }
    header, records = read_csv(out / "sweep.csv")
    assert tuple(header) == CSV_COLUMNS
    assert len(records) == 2 * (7 + 2 + 1)
    assert {record["prior"] for record in records} == {"gaussian:10,12:9"}
    prior = ibtree.gaussian_prior(occupancy.shape, [10, 12], 9)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    for record in records:
        search = ibtree.q_tree_search if record["algorithm"] == "qtree" else ibtree.greedy_search
        assert int(record["n_leaves"]) == search(problem, float(record["beta"])).n_leaves
    assert "Q-tree search" in stdout


def test_sweep_with_the_default_grid_and_uniform_prior(tmp_path):
    np.save(tmp_path / "map.npy", np.kron(np.eye(4), np.ones((4, 4))) * 0.9)
    code, _stdout, stderr = run_cli(["sweep", tmp_path / "map.npy", "--out", tmp_path / "o"])
    assert code == 0, stderr
    _header, records = read_csv(tmp_path / "o" / "sweep.csv")
    assert len(records) == 2 * (61 + 3 + 1)  # 1:1e5:61, the render betas 50, 400, 15000 (100 is on it), inf
    assert {record["prior"] for record in records} == {"uniform"}
    assert not (tmp_path / "o" / "map_prior_uniform.png").exists()
