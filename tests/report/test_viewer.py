"""The interactive viewer: its data checked against the direct searches, and the page itself
driven in a real browser (Debian's chromium through Playwright)."""

from __future__ import annotations

import base64
import math
import re
import shutil
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import ibtree
from cliutil import run_cli
from handmade import parse_page
from ibtree.core.problem import Problem
from ibtree.export.staging import StagedOutputs
from ibtree.io import Frame, read_map
from ibtree.report.viewer import script_json, viewer_data, viewer_html, write_viewer

#: A ROS map with unknown pixels and a frame, shipped in tests/data (MIT-0).
ROS_MAP = Path(__file__).resolve().parents[1] / "data" / "ros" / "aws_small_house.yaml"


CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


INSTALL_HINT = (
    "chromium not found: install Debian's browser with `apt-get install -y chromium` "
    "(.ci/run does this as root); Playwright's own browser download is not used"
)


def smooth_map(shape, seed):
    rng = np.random.default_rng(seed)
    occupancy = rng.random(shape)
    for axis in (0, 1):  # a little spatial structure, so that trees have many shapes
        occupancy = (occupancy + np.roll(occupancy, 1, axis=axis)) / 2
    occupancy[rng.random(shape) < 0.1] = 1.0
    return occupancy


def level_arrays(meta, array, levels):
    """Split a concatenated per-level array into the level grids of ``meta``."""
    shapes = [tuple(s) for s in meta["level_shapes"]][:levels]
    out, start = [], 0
    for shape in shapes:
        size = int(np.prod(shape))
        out.append(array[start : start + size].reshape(shape))
        start += size
    assert start == array.size
    return out


# -- the data, without a browser -------------------------------------------------------------
@pytest.mark.parametrize("shape", [(8, 8), (5, 11), (13, 6)])
@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_ranks_give_the_interior_nodes_of_the_direct_search(shape, algorithm):
    problem = ibtree.Problem.from_occupancy(smooth_map(shape, seed=sum(shape)))
    meta, arrays = viewer_data(problem, algorithms=[algorithm])
    depth = meta["depth"]
    ranks = level_arrays(meta, arrays[f"rank_{algorithm}"].astype(np.int64), depth)
    breakpoints = arrays[f"bp_beta_{algorithm}"]
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    betas = [0.5, 3.0, 10.0, 40.0, 1e3, math.inf]
    # Midpoints between breakpoints too: every tree of the path.
    betas += [float(b) for b in (breakpoints[:-1] + breakpoints[1:]) / 2]
    for beta in betas:
        position = int(np.searchsorted(breakpoints, beta, side="left"))
        expected = {tuple(row) for row in search(problem, beta).interior.tolist()}
        got = set()
        for level, rank in enumerate(ranks):
            for index in zip(*np.nonzero(rank < position)):
                got.add((level, *map(int, index)))
        assert got == expected, beta


def test_node_values_are_the_sums_over_their_cells():
    occupancy = smooth_map((6, 7), seed=3)
    prior = np.random.default_rng(1).random((6, 7))
    prior[0, :3] = 0.0  # no mass: p(occupied | t) undefined
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
    meta, arrays = viewer_data(problem, algorithms=["qtree"])
    depth = meta["depth"]
    p_x = prior / prior.sum()
    steps = level_arrays(meta, arrays["step"], depth + 1)
    p_occupied = level_arrays(meta, arrays["p_occupied"], depth + 1)
    log2_p_t = level_arrays(meta, arrays["log2_p_t"], depth + 1)
    for level in range(depth + 1):
        size = 1 << (depth - level)
        for i, j in np.ndindex(*steps[level].shape):
            block = (slice(i * size, (i + 1) * size), slice(j * size, (j + 1) * size))
            mass = p_x[block].sum()
            if mass == 0:
                # Known cells without mass: coloured by the plain mean of their p(occupied|x).
                assert steps[level][i, j] == np.rint(occupancy[block].mean() * 252)
                assert np.isnan(p_occupied[level][i, j])
                assert log2_p_t[level][i, j] == -np.inf
                continue
            occupied = (p_x[block] * occupancy[block]).sum() / mass
            assert p_occupied[level][i, j] == pytest.approx(occupied, rel=1e-6)
            assert 2.0 ** float(log2_p_t[level][i, j]) == pytest.approx(mass, rel=1e-6)
            assert steps[level][i, j] == round(occupied * 252)


def test_frame_matrix_reproduces_frame_boxes():
    frame = Frame(0.05, (-3.0, 7.5), yaw=0.3, image_rows=True, shape=(37, 50))
    meta, _ = viewer_data(ibtree.Problem.from_occupancy(smooth_map((37, 50), 0)), frame=frame)
    matrix, offset = np.array(meta["frame"]["matrix"]), np.array(meta["frame"]["offset"])
    rng = np.random.default_rng(0)
    lower = rng.integers(0, 30, size=(20, 2))
    upper = lower + rng.integers(1, 8, size=(20, 2))
    low, high = frame.boxes(lower, upper)
    got = np.hstack([lower, upper]) @ matrix.T + offset
    np.testing.assert_allclose(got, np.hstack([low, high]), rtol=0, atol=1e-12)


class ExternalReferences(HTMLParser):
    def __init__(self):
        super().__init__()
        self.found = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("src", "href", "action", "data", "poster", "srcset") and value:
                self.found.append((tag, name, value))


def test_page_is_self_contained():
    page = viewer_html(ibtree.Problem.from_occupancy(smooth_map((20, 20), 1)), title="t")
    parser = ExternalReferences()
    parser.feed(page)
    assert parser.found == []
    # Nothing fetched from a script either (the data are inline, inflated in memory).
    assert not re.search(r"\b(fetch|XMLHttpRequest|importScripts|WebSocket|EventSource)\s*\(", page)
    assert "default-src 'none'" in page


def test_view_command_writes_one_page(tmp_path):
    out = tmp_path / "view.html"
    source = tmp_path / "map.npy"
    np.save(source, smooth_map((30, 40), 2))
    code, stdout, stderr = run_cli(["view", source, "--algorithm", "qtree", "--out", out])
    assert code == 0, stderr
    assert out.is_file() and "wrote" in stdout
    text = out.read_text(encoding="utf-8")
    assert '"qtree"' in text and "rank_greedy" not in text


@pytest.mark.parametrize(
    "make_input, message",
    [
        (lambda d: (np.save(d / "cube.npy", np.zeros((4, 4, 4))), d / "cube.npy")[1], "2-D occupancy map"),
        (lambda d: d / "missing.npy", "no such file"),
    ],
)
def test_view_command_bad_input_is_one_line_and_no_file(tmp_path, make_input, message):
    out = tmp_path / "view.html"
    code, _stdout, stderr = run_cli(["view", make_input(tmp_path), "--out", out])
    assert code == 2
    assert stderr.count("\n") == 1 and stderr.startswith("ibtree: error:") and message in stderr
    assert not out.exists() and not list(tmp_path.glob(".view.html*"))


# -- the page in a browser ---------------------------------------------------------------------
def chromium_path():
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extra")
    executable = chromium_path()
    if executable is None:
        pytest.skip(INSTALL_HINT)
    with tempfile.TemporaryDirectory() as profile, sync_api.sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=executable,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 820},
        )
        yield context
        context.close()


class Page:
    """A viewer page opened in the browser, with every request and console message recorded."""

    def __init__(self, context, path: Path):
        self.url = path.resolve().as_uri()
        self.page = context.new_page()
        self.requests, self.blocked, self.errors = [], [], []
        self.page.on("request", lambda request: self.requests.append(request.url))
        self.page.on("console", lambda message: message.type == "error" and self.errors.append(message.text))
        self.page.on("pageerror", lambda error: self.errors.append(str(error)))

        def route(route):
            if route.request.url == self.url:
                route.continue_()
            else:
                self.blocked.append(route.request.url)
                route.abort()

        self.page.route("**/*", route)
        self.page.goto(self.url)
        self.page.wait_for_function("() => window.ibtree && window.ibtree.ready", timeout=120_000)

    def __call__(self, script, argument=None):
        return self.page.evaluate(script, argument)

    def state(self):
        return self("window.ibtree.state()")

    def cell_rgb(self):
        shape = tuple(self("window.ibtree.meta.shape"))
        data = base64.b64decode(self("window.ibtree.cellPixels()"))
        return np.frombuffer(data, dtype=np.uint8).reshape(shape + (4,))[..., :3]

    def check_clean(self):
        assert self.errors == []
        assert self.blocked == []
        assert set(self.requests) == {self.url}

    def close(self):
        self.page.close()


def expected_tree(problem, algorithm, beta):
    search = ibtree.q_tree_search if algorithm == "qtree" else ibtree.greedy_search
    return search(problem, beta)


def check_state_matches_search(page, problem, algorithm, beta):
    state = page.state()
    tree = expected_tree(problem, algorithm, beta)
    assert state["algorithm"] == algorithm
    assert state["beta"] == beta
    assert state["n_leaves"] == tree.n_leaves
    assert state["I_TY"] == pytest.approx(tree.I_TY, abs=1e-9)
    assert state["I_TX"] == pytest.approx(tree.I_TX, abs=1e-9)
    assert state["lagrangian"] == pytest.approx(tree.lagrangian, abs=1e-9)
    return tree


@pytest.fixture(scope="module")
def demo_page(browser, tmp_path_factory):
    problem = ibtree.Problem.from_occupancy(ibtree.default_map())
    target = tmp_path_factory.mktemp("viewer") / "demo.html"
    with StagedOutputs() as staged:
        write_viewer(staged, target, problem, title="demo")
    page = Page(browser, target)
    yield page, problem
    page.close()


DEMO_BETAS = [1.0, 30.0, 50.0, 100.0, 400.0, 15000.0, math.inf]


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_browser_state_and_pixels_match_the_direct_search(demo_page, algorithm):
    page, problem = demo_page
    page("name => window.ibtree.setAlgorithm(name)", algorithm)
    for beta in DEMO_BETAS:
        page("beta => window.ibtree.setBeta(beta)", beta)
        tree = check_state_matches_search(page, problem, algorithm, beta)
        # The drawing at cell resolution is the PNG rendering, pixel for pixel.
        np.testing.assert_array_equal(page.cell_rgb(), ibtree.render_image(tree, borders=False))
    page.check_clean()


def test_browser_right_arrow_steps_through_the_breakpoints(demo_page):
    page, problem = demo_page
    page("window.ibtree.setAlgorithm('qtree')")
    table = ibtree.beta_path(problem).breakpoints
    page("window.ibtree.setBeta(1e-3)")  # below every breakpoint: the root
    assert page.state()["n_leaves"] == 1
    page.page.focus("#beta-slider")
    for position in range(1, len(table) + 2):
        page.page.keyboard.press("ArrowRight")
        state = page.state()
        position = min(position, len(table))  # the last press stays at beta = inf
        assert state["position"] == position
        assert state["n_leaves"] == table.n_leaves[position - 1]
        assert state["beta"] == (table.beta[position] if position < len(table) else math.inf)
        assert state["I_TY"] == table.I_TY[position - 1]
    page.page.keyboard.press("ArrowLeft")
    assert page.state()["n_leaves"] == table.n_leaves[len(table) - 2]
    # Dragging the slider snaps to a breakpoint (or to inf at the right end).
    stops = set(table.beta.tolist()) | {math.inf}
    for value in ("0.05", "0.3", "0.5", "0.77", "1"):
        page.page.locator("#beta-slider").fill(value)
        state = page.state()
        assert state["beta"] in stops
        assert state["n_leaves"] == ibtree.beta_path(problem).at(state["beta"]).n_leaves
    assert state["beta"] == math.inf
    page.page.fill("#beta-field", "100")
    page.page.press("#beta-field", "Enter")
    check_state_matches_search(page, problem, "qtree", 100.0)
    page.check_clean()


def test_browser_canvas_is_drawn_and_hover_reads_the_leaf(demo_page):
    page, problem = demo_page
    page("window.ibtree.setAlgorithm('qtree'); window.ibtree.setBeta(100)")
    # Not blank: the standard deviation of the screen canvas's RGB values.
    spread = page("""(() => {
        const c = document.getElementById('map');
        const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let sum = 0, squares = 0, n = 0;
        for (let i = 0; i < data.length; i += 4) {
            for (let a = 0; a < 3; a++) { sum += data[i + a]; squares += data[i + a] * data[i + a]; n++; }
        }
        return Math.sqrt(squares / n - (sum / n) * (sum / n));
    })()""")
    assert spread > 20
    tree = ibtree.q_tree_search(problem, 100.0)
    leaves, (lower, upper) = tree.leaves, tree.leaf_boxes()
    for row, col in [(0, 0), (64, 63), (80, 40), (127, 127), (31, 100)]:
        leaf = page("([r, c]) => window.ibtree.leafAt(r, c)", [row, col])
        number = tree.encoder[row, col]
        assert [leaf["level"], *leaf["index"]] == leaves[number].tolist()
        assert leaf["rows"] == [lower[number, 0], upper[number, 0]]
        assert leaf["cols"] == [lower[number, 1], upper[number, 1]]
        assert leaf["p_t"] == pytest.approx(tree.p_t[number], rel=1e-6)
        assert leaf["p_occupied"] == pytest.approx(tree.p_y_given_t[number, 1], rel=1e-6, abs=1e-7)
        assert leaf["box_m"] is None
    box = page.page.locator("#map").bounding_box()
    page.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    assert page.page.locator("#tooltip").is_visible()
    assert "leaf level" in page.page.locator("#tooltip").inner_text()
    # Clicking the right end of the cardinality curve jumps to the tree at beta = inf.
    card = page.page.locator("#cardinality").bounding_box()
    page.page.mouse.click(card["x"] + card["width"] - 12, card["y"] + card["height"] / 2)
    assert page.state()["beta"] == math.inf
    check_state_matches_search(page, problem, "qtree", math.inf)
    # ... and the origin of the information plane to the root.
    plane = page.page.locator("#plane").bounding_box()
    page.page.mouse.click(plane["x"] + 44, plane["y"] + plane["height"] - 30)
    assert page.state()["n_leaves"] == 1
    page.check_clean()


def test_browser_ros_map_with_unknown_cells_and_frame(browser, tmp_path):
    data = read_map(ROS_MAP)
    problem = ibtree.Problem.from_map(data)
    known = data.known
    assert not known.all()
    out = tmp_path / "ros.html"
    code, _stdout, stderr = run_cli(["view", ROS_MAP, "--out", out])
    assert code == 0, stderr
    page = Page(browser, out)
    try:
        unknown_rgb = page("window.ibtree.meta.palette[window.ibtree.meta.colour_slots.unknown]")
        for algorithm in ("qtree", "greedy"):
            page("name => window.ibtree.setAlgorithm(name)", algorithm)
            for beta in (20.0, 300.0, 5e3, math.inf):
                page("beta => window.ibtree.setBeta(beta)", beta)
                tree = check_state_matches_search(page, problem, algorithm, beta)
                rgb = page.cell_rgb()
                np.testing.assert_array_equal(rgb[known], ibtree.render_image(tree, borders=False)[known])
                assert (rgb[~known] == unknown_rgb).all()
        tree = ibtree.greedy_search(problem, math.inf)
        lower, upper = tree.leaf_boxes()
        for row, col in [(0, 0), (250, 250), (499, 10)]:
            leaf = page("([r, c]) => window.ibtree.leafAt(r, c)", [row, col])
            number = tree.encoder[row, col]
            low, high = data.frame.boxes(lower[number : number + 1], upper[number : number + 1])
            np.testing.assert_allclose(leaf["box_m"], np.concatenate([low[0], high[0]]), atol=1e-9)
            assert leaf["known"] == bool(known[row, col])
        page.check_clean()
    finally:
        page.close()


def test_browser_demo_report_embeds_a_viewer_per_prior(browser, demo_run):
    out, code, _stdout, stderr = demo_run  # one run for the session (tests/conftest.py)
    assert code == 0, stderr
    occupancy = ibtree.default_map()
    prior = ibtree.gaussian_prior(
        occupancy.shape, ibtree.report.demo.PAPER_GAUSSIAN_MEAN, ibtree.report.demo.PAPER_GAUSSIAN_COV
    )
    problems = {
        "uniform": ibtree.Problem.from_occupancy(occupancy),
        "gaussian": ibtree.Problem.from_occupancy(occupancy, prior=prior),
    }
    page = browser.new_page()
    errors, outside = [], []
    page.on("console", lambda message: message.type == "error" and errors.append(message.text))
    page.on("pageerror", lambda error: errors.append(str(error)))
    folder = out.resolve().as_uri() + "/"

    def route(route):
        if route.request.url.startswith(folder):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    page.route("**/*", route)
    try:
        page.goto(folder + "report.html")
        for slug, problem in problems.items():
            frame = page.frame(url=folder + f"viewer_{slug}.html")
            assert frame is not None, slug
            frame.wait_for_function("() => window.ibtree && window.ibtree.ready", timeout=60_000)
            for algorithm in ("qtree", "greedy"):
                frame.evaluate("name => window.ibtree.setAlgorithm(name)", algorithm)
                for beta in (25.0, 200.0, 15000.0):
                    frame.evaluate("beta => window.ibtree.setBeta(beta)", beta)
                    state = frame.evaluate("window.ibtree.state()")
                    tree = expected_tree(problem, algorithm, beta)
                    assert state["n_leaves"] == tree.n_leaves
                    assert state["I_TY"] == pytest.approx(tree.I_TY, abs=1e-9)
                    assert state["I_TX"] == pytest.approx(tree.I_TX, abs=1e-9)
        assert errors == [] and outside == []
    finally:
        page.close()


@pytest.mark.parametrize(
    "occupancy",
    [np.full((9, 9), 0.3), smooth_map((3, 50), seed=7), smooth_map((33, 17), seed=8)],
    ids=["constant", "thin", "odd"],
)
def test_browser_every_tree_of_small_maps(browser, tmp_path, occupancy):
    problem = ibtree.Problem.from_occupancy(occupancy)
    target = tmp_path / "view.html"
    with StagedOutputs() as staged:
        write_viewer(staged, target, problem)
    page = Page(browser, target)
    try:
        for algorithm in ("qtree", "greedy"):
            page("name => window.ibtree.setAlgorithm(name)", algorithm)
            table = ibtree.beta_path(problem, algorithm=algorithm).breakpoints.beta
            # One beta inside every step of the path, and beyond both ends.
            betas = [float(b) for b in np.sqrt(table[:-1] * table[1:])] if len(table) > 1 else []
            for beta in [1e-3, *betas, float(table[-1]) * 2 if len(table) else 5.0, math.inf]:
                page("beta => window.ibtree.setBeta(beta)", beta)
                tree = check_state_matches_search(page, problem, algorithm, beta)
                np.testing.assert_array_equal(page.cell_rgb(), ibtree.render_image(tree, borders=False))
        if len(table) == 0:
            page.page.focus("#beta-slider")
            page.page.keyboard.press("ArrowRight")
            assert page.state()["n_leaves"] == 1
        page.check_clean()
    finally:
        page.close()


def test_browser_draws_known_cells_without_weight_and_unknown_cells_as_the_renderings(browser, tmp_path):
    """A prior's zeros leave known cells known: they are drawn with their leaf's display value
    (the plain mean of their p(occupied | x)), and unknown cells in the unknown colour, pixel for
    pixel as Abstraction.render_image draws them."""
    occupancy = smooth_map((40, 56), seed=11)
    prior = np.ones(occupancy.shape)
    prior[4:20, 30:50] = 0.0
    known = np.ones(occupancy.shape, dtype=bool)
    known[24:36, 2:14] = False
    problem = ibtree.Problem.from_occupancy(occupancy, prior=np.where(known, prior, 0.0), known=known)
    target = tmp_path / "view.html"
    with StagedOutputs() as staged:
        write_viewer(staged, target, problem)
    page = Page(browser, target)
    try:
        table = ibtree.beta_path(problem).breakpoints.beta
        for beta in [1e-3, *[float(b) for b in np.sqrt(table[:-1] * table[1:])][::7], math.inf]:
            page("beta => window.ibtree.setBeta(beta)", beta)
            tree = check_state_matches_search(page, problem, "qtree", beta)
            assert np.isnan(tree.p_y_given_t[:, 1]).any() or beta < table[0]
            np.testing.assert_array_equal(page.cell_rgb(), ibtree.render_image(tree, borders=False))
        page.check_clean()
    finally:
        page.close()


HOSTILE = [
    '<script>alert("x")</script>',
    "</textarea><img src=x onerror=alert(1)>",
    "\" onmouseover='alert(1)' x=\"",
    "{{SCRIPT}}{{META}}",
    "<!--<script>",
    "a&amp;b & </title>",
]


@pytest.fixture(scope="module")
def plain_viewer():
    return parse_page(viewer_html(Problem.from_occupancy([[0.0, 1.0], [0.5, 0.0]]), title="plain", source="plain"))


@pytest.mark.parametrize("name", HOSTILE)
def test_viewer_title_and_source_stay_text(name, plain_viewer):
    page = viewer_html(Problem.from_occupancy([[0.0, 1.0], [0.5, 0.0]]), title=name, source=name)
    elements = parse_page(page)
    assert elements.tags == plain_viewer.tags  # no element added or lost
    assert elements.texts["title"] == name and elements.texts["h1"] == name
    assert elements.policy == plain_viewer.policy and elements.policy.startswith("default-src 'none'")
    for fragment in ("<script>alert", "</textarea><img"):
        assert fragment not in page


@pytest.mark.parametrize("text", HOSTILE)
def test_script_json_reads_back_and_holds_no_markup(text):
    encoded = script_json({"title": text})
    assert "<" not in encoded and ">" not in encoded and "&" not in encoded
    import json

    assert json.loads(encoded) == {"title": text}


def test_view_page_escapes_the_map_file_name(tmp_path):
    name = "<script>alert(1)<\\script>&\"'"
    source = tmp_path / f"{name}.npy"
    np.save(source, np.array([[0.0, 1.0], [0.5, 0.0]]))
    out = tmp_path / "view.html"
    finished = subprocess.run(
        [sys.executable, "-m", "ibtree", "view", str(source), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert finished.returncode == 0, finished.stderr[-2000:]
    page = out.read_text(encoding="utf-8")
    elements = parse_page(page)
    assert elements.tags.count("script") == page.count("</script>")  # every script is ours
    assert name in elements.texts["title"]
    assert name not in page and "<script>alert" not in page
    assert elements.policy.startswith("default-src 'none'")


# -- several variables: the layer selector and each variable's readouts ----------------------
def several_variable_problem():
    rng = np.random.default_rng(8)
    as_classes = lambda p: np.stack([1.0 - p, p], axis=-1)  # noqa: E731
    occupancy = as_classes(smooth_map((32, 32), 5))
    terrain = np.kron(rng.dirichlet(np.ones(3), size=(8, 8)), np.ones((4, 4, 1)))
    zone = np.zeros((32, 32))
    zone[4:20, 10:30] = 1.0
    return ibtree.Problem.from_variables(
        {"occupancy": occupancy, "terrain": terrain}, {"people": as_classes(zone)}, {"terrain": 0.5, "people": 0.4}
    )


def test_several_variable_page_has_every_layer_and_variable():
    problem = several_variable_problem()
    meta, arrays = viewer_data(problem)
    labels = [layer["label"] for layer in meta["layers"]]
    assert labels == [
        "p(occupancy = 1 | t)",
        "p(terrain = 0 | t)",
        "p(terrain = 1 | t)",
        "p(terrain = 2 | t)",
        "p(people = 1 | t)",
    ]
    assert [v["name"] for v in meta["variables"]] == ["occupancy", "terrain", "people"]
    # Each layer's node values are its class mass over p(t), summed over the cells here.
    joint = problem.conditional * problem.weight
    top = 3  # level 3 of depth 5: blocks of 4 x 4 cells
    size = 1 << (problem.depth - top)
    blocks = joint.reshape(joint.shape[0], 8, size, 8, size).sum(axis=(2, 4))
    p_t = blocks[:2].sum(axis=0)
    for n, column in enumerate([1, 2, 3, 4, 6]):
        values = level_arrays(meta, arrays[f"p_{n}"], problem.depth + 1)[top]
        np.testing.assert_allclose(values, blocks[column] / p_t, rtol=1e-6)


def test_browser_layer_selector_and_per_variable_readouts(browser, tmp_path):
    problem = several_variable_problem()
    target = tmp_path / "several.html"
    with StagedOutputs() as staged:
        write_viewer(staged, target, problem, title="three variables")
    page = Page(browser, target)
    options = page.page.locator("#layer-select option").all_inner_texts()
    assert options[0] == "p(occupancy = 1 | t)" and options[-1] == "p(people = 1 | t)" and len(options) == 5
    for beta in (3.0, 40.0, math.inf):
        page("beta => window.ibtree.setBeta(beta)", beta)
        tree = ibtree.q_tree_search(problem, beta)
        state = page.state()
        assert state["n_leaves"] == tree.n_leaves
        for name, bits in tree.information.items():
            assert state["information"][name] == pytest.approx(bits, abs=1e-9)
        # The selector changes the colours: each K = 2 layer is that variable's rendering.
        for label, name in (("p(people = 1 | t)", "people"), ("p(occupancy = 1 | t)", "occupancy")):
            page.page.select_option("#layer-select", label=label)
            assert page.state()["layer"] == label
            expected = ibtree.render_image(tree.for_variable(name), borders=False)
            np.testing.assert_array_equal(page.cell_rgb(), expected)
        # The leaf under a cell reads every variable's p(v | t).
        for row, col in [(0, 0), (10, 20), (31, 31)]:
            leaf = page("([r, c]) => window.ibtree.leafAt(r, c)", [row, col])
            number = tree.encoder[row, col]
            terrain = tree.p_v_given_t("terrain")[number]
            assert leaf["layers"]["p(occupancy = 1 | t)"] == pytest.approx(tree.p_v_given_t("occupancy")[number, 1])
            assert leaf["layers"]["p(people = 1 | t)"] == pytest.approx(tree.p_v_given_t("people")[number, 1])
            for y in range(3):
                assert leaf["layers"][f"p(terrain = {y} | t)"] == pytest.approx(terrain[y])
    readouts = page.page.locator("#readouts").inner_text()
    for name in ("I(T;occupancy)", "I(T;terrain)", "I(T;people)"):
        assert name in readouts
    box = page.page.locator("#map").bounding_box()
    page.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    tooltip = page.page.locator("#tooltip").inner_text()
    assert "p(terrain = 2 | t)" in tooltip and "p(people = 1 | t)" in tooltip
    page.check_clean()
    page.close()
