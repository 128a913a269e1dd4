"""The paper's demo as data (``ibtree/report/demo.py``): its priors are the paper's on the shipped
map, its notes quote the priors' own numbers, a titled viewer page per run."""

from __future__ import annotations

import math

import numpy as np

import ibtree
import ibtree.cli
from ibtree.live import grid_problem_arrays, solve_grid
from ibtree.report.demo import (
    EXPLORATION_BETA,
    EXPLORATION_FRAMES,
    EXPLORATION_MESSAGES,
    demo_specs,
    demo_viewers,
    exploration_frames,
)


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
