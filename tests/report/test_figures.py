"""Figures of a beta sweep: both algorithms drawn, sampled markers, exact step curves, the map
(``ibtree/report/figures.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from handmade import assert_nontrivial_png
from ibtree.report.figures import (
    cardinality_figure,
    information_plane_figure,
    map_figure,
    relevant_information_figure,
    save_figure,
)
from ibtree.report.sweep import StepCurve, exact_curves, sweep_betas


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
