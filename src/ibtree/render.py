"""Figures and the HTML report of a beta sweep (the paper's section 5).

Every figure is a matplotlib :class:`~matplotlib.figure.Figure` drawn on an Agg canvas, with
no pyplot global state; matplotlib is imported inside the functions so that ``import
ibtree`` stays light. :func:`write_report` writes a whole report folder (map images, curves,
information planes, renderings, ``sweep.csv`` and ``report.html``) through
:class:`~ibtree.export.StagedOutputs`, all or nothing.

The curve figures take optional exact step curves (:class:`~ibtree.sweep.StepCurve`: the
measures of the tree just above every critical beta) and then draw them as steps, with the sampled sweep
points as markers on top.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .abstraction import Abstraction, leaf_colours
from .budget import leaf_budget_curve
from .export import StagedOutputs
from .graph import leaf_centres
from .levels import Levels
from .plan import PlanResult
from .problem import Problem
from .sweep import StepCurve, Sweep, exact_curves, sweep_betas, write_sweep_csv

__all__ = [
    "ReportRun",
    "budget_figure",
    "cardinality_figure",
    "format_beta",
    "image_scale",
    "information_plane_figure",
    "map_figure",
    "map_image",
    "mark_point",
    "plan_image",
    "png_scale",
    "relevant_information_figure",
    "report_file_count",
    "report_run",
    "save_figure",
    "summary_records",
    "write_report",
]

#: Line colour and marker of each algorithm in every figure.
STYLES = {
    "qtree": {"color": "#1f77b4", "marker": "o", "label": "Q-tree search"},
    "greedy": {"color": "#ff7f0e", "marker": "s", "label": "Greedy"},
}
#: Occupancy colour scale of the map figures: white (free) to the renderings' red.
OCCUPIED_RGB = (200 / 255, 0.0, 0.0)


def save_figure(figure, target) -> None:
    """Save a matplotlib figure as PNG (Agg canvas, 100 dpi)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    figure.savefig(target, format="png", dpi=100)


def _new_figure(size=(6.4, 4.4)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _ratio(values: np.ndarray, total: float) -> np.ndarray:
    """``values / total``; NaN when the total is 0 (nothing to normalise by)."""
    values = np.asarray(values, dtype=np.float64)
    return values / total if total > 0 else np.full(values.shape, np.nan)


def _plot_sampled(axes, x, y, style: Mapping[str, str], *, markersize: float, over_exact: bool) -> None:
    """The sampled betas' points of one algorithm: bare markers over an exact curve drawn
    already (``over_exact``), otherwise markers joined by a line."""
    if over_exact:
        line = {"linestyle": "none", "label": f"{style['label']} (sampled)"}
    else:
        line = {"linewidth": 1.0, "label": style["label"]}
    axes.plot(x, y, marker=style["marker"], markersize=markersize, markerfacecolor="none",
              color=style["color"], **line)


def _curve_figure(
    sweep: Sweep,
    measure: str,
    total: float,
    ylabel: str,
    title: str,
    exact: Mapping[str, StepCurve] | None,
):
    figure = _new_figure()
    finite = np.isfinite(sweep.betas)
    at_infinity = ~finite
    if at_infinity.any():
        # beta = inf has no place on a log axis: its values get a narrow panel of their own,
        # beside the curves and sharing their y axis.
        axes, infinity_axes = figure.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [14, 1], "wspace": 0.02})
    else:
        axes = figure.add_subplot()
        infinity_axes = None
    x = sweep.betas[finite] / 100.0
    for name in ("greedy", "qtree"):
        style = STYLES[name]
        y = _ratio(getattr(sweep.curves[name], measure), total)[finite]
        curve = None if exact is None else exact.get(name)
        stepped = curve is not None and x.size > 0
        if stepped:
            # Post steps: value k holds on [x_k, x_{k+1}); breakpoints outside the plotted range
            # are clipped onto its ends, which keeps the value shown at every plotted beta.
            inner = np.clip(curve.breakpoints / 100.0, x[0], x[-1])
            steps_x = np.concatenate([[x[0]], inner, [x[-1]]])
            steps_y = _ratio(curve.values(measure), total)
            steps_y = np.concatenate([steps_y, steps_y[-1:]])
            axes.step(steps_x, steps_y, where="post", color=style["color"], linewidth=1.4,
                      label=f"{style['label']} (exact)")
        _plot_sampled(axes, x, y, style, markersize=3.5, over_exact=stepped)
    axes.set_xscale("log")
    if x.size:
        low, high = (x[0], x[-1]) if x[-1] > x[0] else (x[0] / 2.0, x[0] * 2.0)
        axes.set_xlim(low, high)
    axes.set_xlabel(r"$\beta / 100$")
    axes.set_ylabel(ylabel)
    if infinity_axes is None:
        axes.set_title(title, fontsize=11)
    else:
        figure.suptitle(title, fontsize=11)
    axes.grid(True, which="major", alpha=0.3)
    axes.legend(loc="best", fontsize=9)
    if infinity_axes is not None:
        for name in ("greedy", "qtree"):
            style = STYLES[name]
            y = _ratio(getattr(sweep.curves[name], measure), total)[at_infinity]
            infinity_axes.plot(np.zeros(y.size), y, marker=style["marker"], markersize=4.5,
                               markerfacecolor="none", linestyle="none", color=style["color"])
        infinity_axes.set_xlim(-1.0, 1.0)
        infinity_axes.set_xticks([0.0], [r"$\infty$"])
        infinity_axes.tick_params(axis="y", left=False)
        infinity_axes.grid(True, axis="y", alpha=0.3)
        infinity_axes.set_title(r"$\beta=\infty$", fontsize=9)
    return figure


# -- hard budgets (issue 9): the best tree within K leaves against the beta-path's ----------------
#: Largest leaf budget drawn in the budget figure (one dynamic program up to it).
BUDGET_FIGURE_MAX_LEAVES = 4096


def budget_figure(budget_curve: np.ndarray, exact: Mapping[str, StepCurve], I_XY: float, *, title: str = ""):
    """``I(T;Y) / I(X;Y)`` against the leaf budget ``K`` (log axis): the exact budget trees
    (:func:`~ibtree.budget.leaf_budget_curve`) and, for each algorithm, the tree of the
    largest beta with at most ``K`` leaves (its exact step curve).

    Parameters
    ----------
    budget_curve : ndarray, shape (K_max,)
        Best ``I(T;Y)`` within ``K = 1 .. K_max`` leaves, bits.
    exact : mapping of algorithm to StepCurve
    I_XY : float
        Bits; the curves are divided by it.
    """
    figure = _new_figure()
    axes = figure.add_subplot()
    top = budget_curve.size
    budgets = np.arange(1, top + 1)
    axes.step(budgets, _ratio(budget_curve, I_XY), where="post", color="#2ca02c", linewidth=1.6,
              label="best tree within K leaves (exact)")
    for name in ("qtree", "greedy"):
        if name not in exact:
            continue
        curve = exact[name]
        within = curve.n_leaves <= top
        x = np.concatenate([[1], curve.n_leaves[within], [top]]).astype(float)
        y = _ratio(np.concatenate([[0.0], curve.I_TY[within]]), I_XY)
        y = np.concatenate([y, y[-1:]])
        style = STYLES[name]
        axes.step(x, y, where="post", color=style["color"], linewidth=1.2,
                  label=f"{style['label']}: largest beta within K")
    axes.set_xscale("log")
    axes.set_xlim(1, max(top, 2))
    axes.set_xlabel("leaf budget K")
    axes.set_ylabel(r"$I(T;Y)\,/\,I(X;Y)$")
    axes.set_title(title or "Relevant information within a leaf budget", fontsize=11)
    axes.grid(True, which="major", alpha=0.3)
    axes.legend(loc="best", fontsize=9)
    return figure


def cardinality_figure(sweep: Sweep, *, exact: Mapping[str, StepCurve] | None = None, title: str = ""):
    """``|Omega_T| / |Omega_X|`` against ``beta / 100`` for both algorithms.

    Parameters
    ----------
    sweep : Sweep
        Its finite betas are plotted (log axis).
    exact : mapping of algorithm to StepCurve, optional
        Exact curves, drawn as steps under the sampled points.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _curve_figure(
        sweep, "n_leaves", float(sweep.n_cells), r"$|\Omega_T| \,/\, |\Omega_X|$",
        title or f"Leaves against beta, |Omega_X| = {sweep.n_cells}", exact,
    )


def relevant_information_figure(sweep: Sweep, *, exact: Mapping[str, StepCurve] | None = None, title: str = ""):
    """``I(T;Y) / I(X;Y)`` against ``beta / 100`` for both algorithms (see
    :func:`cardinality_figure` for the parameters)."""
    return _curve_figure(
        sweep, "I_TY", sweep.I_XY, r"$I(T;Y) \,/\, I(X;Y)$",
        title or f"Relevant information against beta, I(X;Y) = {sweep.I_XY:.4g} bits", exact,
    )


def information_plane_figure(sweep: Sweep, *, exact: Mapping[str, StepCurve] | None = None, title: str = ""):
    """The information plane: ``I(T;Y) / I(X;Y)`` against ``I(T;X) / H(X)``, both algorithms.

    Every sampled beta (``inf`` included) is a marker; exact curves, when given, join the
    trees of all critical betas in order of beta.

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = _new_figure()
    axes = figure.add_subplot()
    for name in ("greedy", "qtree"):
        style = STYLES[name]
        curve = sweep.curves[name]
        x = _ratio(curve.I_TX, sweep.H_X)
        y = _ratio(curve.I_TY, sweep.I_XY)
        path = None if exact is None else exact.get(name)
        if path is not None:
            axes.plot(_ratio(path.values("I_TX"), sweep.H_X), _ratio(path.values("I_TY"), sweep.I_XY),
                      color=style["color"], linewidth=1.4,
                      label=f"{style['label']} (all critical betas)")
        _plot_sampled(axes, x, y, style, markersize=4, over_exact=path is not None)
    axes.set_xlabel(r"$I(T;X) \,/\, H(X)$")
    axes.set_ylabel(r"$I(T;Y) \,/\, I(X;Y)$")
    axes.set_title(title or "Information plane", fontsize=11)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right", fontsize=9)
    return figure


def map_figure(rgb: np.ndarray, *, prior: np.ndarray | None = None, mean: Sequence[float] | None = None,
               title: str = "", colorbar: bool = True):
    """The map as an image in cell coordinates, optionally with a prior ``p(x)`` overlaid.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (rows, columns, 3)
        The map's cells coloured like the renderings (white free, red occupied), e.g.
        :func:`map_image` of its ``p(y|x)``.
    prior : ndarray, shape (rows, columns), optional
        ``p(x)``: each cell is shaded black in proportion to ``p(x) / max p(x)``.
    mean : (row, column), optional
        Marked with a cross (the Gaussian prior's mean).
    title : str, optional
    colorbar : bool, optional
        Add the occupancy colour bar (meaningful for binary maps).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    image = np.asarray(rgb, dtype=np.float64) / 255.0
    if prior is not None:
        weight = np.asarray(prior, dtype=np.float64)
        peak = weight.max()
        weight = weight / peak if peak > 0 else np.zeros_like(weight)
        image = image * (1.0 - 0.9 * weight[..., None])
    figure = _new_figure((6.0, 5.2))
    axes = figure.add_subplot()
    rows, columns = image.shape[:2]
    axes.imshow(image, interpolation="nearest", extent=(-0.5, columns - 0.5, rows - 0.5, -0.5))
    if mean is not None:
        axes.plot([mean[1]], [mean[0]], marker="+", color="#00b4ff", markersize=12, markeredgewidth=1.5,
                  linestyle="none", label=f"mean (row {mean[0]:g}, column {mean[1]:g})")
        axes.legend(loc="upper right", fontsize=8)
    axes.set_xlabel("column (cell index, axis 1)")
    axes.set_ylabel("row (cell index, axis 0)")
    axes.set_title(title, fontsize=11)
    if colorbar:
        colours = LinearSegmentedColormap.from_list("occupancy", [(1.0, 1.0, 1.0), OCCUPIED_RGB])
        bar = figure.colorbar(ScalarMappable(Normalize(0.0, 1.0), colours), ax=axes, shrink=0.8)
        bar.set_label("p(occupied | x)")
    return figure


@dataclass(frozen=True, eq=False)
class ReportRun:
    """One prior's part of a report.

    Attributes
    ----------
    sweep : Sweep
    slug : str
        File-name part, e.g. ``"uniform"`` or ``"gaussian"``.
    title : str
        Section heading, e.g. ``"Uniform p(x)"``.
    render_betas : tuple of float
        Betas whose Q-tree and Greedy trees are rendered and tabulated.
    prior : ndarray, optional
        ``p(x)`` on the map's grid, for the overlay figure (None: uniform, no overlay).
    prior_mean : tuple of float, optional
        Marked on the overlay.
    exact : mapping of algorithm to StepCurve, optional
        Exact curves for the figures.
    note : str, optional
        Extra plain text for the section.
    """

    sweep: Sweep
    slug: str
    title: str
    render_betas: tuple[float, ...]
    prior: np.ndarray | None = None
    prior_mean: tuple[float, ...] | None = None
    exact: Mapping[str, StepCurve] | None = None
    note: str = ""
    #: Best I(T;Y) within K = 1 .. K_max leaves (:func:`~ibtree.budget.leaf_budget_curve`).
    budget_curve: np.ndarray | None = None


def report_run(
    problem: Problem | Levels,
    betas,
    *,
    label: str,
    slug: str,
    title: str,
    render_betas: Sequence[float],
    prior: np.ndarray | None = None,
    prior_mean: Sequence[float] | None = None,
    note: str = "",
    on_step: Callable[[float], None] | None = None,
) -> ReportRun:
    """Sweep one prior's problem and compute its exact step curves: a report section.

    Parameters
    ----------
    problem : Problem or Levels
        The map with this prior.
    betas : sequence of float
        The sampled betas (see :func:`~ibtree.sweep.sweep_betas`).
    label, slug, title, render_betas, prior, prior_mean, note
        As in :class:`ReportRun` (``label`` is the sweep's :attr:`~ibtree.sweep.Sweep.label`).
    on_step : callable, optional
        Called with each beta once it is swept (progress).

    Returns
    -------
    ReportRun
        With ``exact`` the step curves of :func:`~ibtree.sweep.exact_curves` (every critical
        beta), and ``budget_curve`` the best ``I(T;Y)`` within every leaf budget up to the
        full tree's leaves or :data:`BUDGET_FIGURE_MAX_LEAVES`.
    """
    sweep = sweep_betas(problem, betas, label=label, on_step=on_step)
    exact = exact_curves(sweep.levels)
    most = int(exact["qtree"].n_leaves[-1]) if len(exact["qtree"].n_leaves) else 1
    budget_curve = leaf_budget_curve(sweep.levels, max(2, min(most, BUDGET_FIGURE_MAX_LEAVES)))
    return ReportRun(
        sweep=sweep,
        slug=slug,
        title=title,
        render_betas=tuple(render_betas),
        prior=prior,
        prior_mean=None if prior_mean is None else tuple(prior_mean),
        exact=exact,
        note=note,
        budget_curve=budget_curve,
    )


def summary_records(run: ReportRun) -> list[dict[str, object]]:
    """Rows of the summary table at the run's render betas (and ``inf`` if swept).

    Each row: ``prior, algorithm, beta, n_leaves, leaf_ratio (|T|/|X|), relevant_ratio
    (I(T;Y)/I(X;Y)), compression_ratio (I(T;X)/H(X)), lagrangian`` (bits).
    """
    sweep = run.sweep
    betas = list(run.render_betas)
    if np.isinf(sweep.betas[-1]) and math.inf not in betas:
        betas.append(math.inf)
    records = []
    for name in ("greedy", "qtree"):
        curve = sweep.curves[name]
        for beta in betas:
            try:
                at = sweep.index_of(beta)
            except KeyError:  # not swept: solve it
                tree = sweep.solve(name, beta)
                n_leaves, i_tx, i_ty, lagrangian = tree.n_leaves, tree.I_TX, tree.I_TY, tree.lagrangian
            else:
                n_leaves, i_tx, i_ty = int(curve.n_leaves[at]), curve.I_TX[at], curve.I_TY[at]
                lagrangian = curve.lagrangian[at]
            records.append(
                {
                    "prior": sweep.label,
                    "algorithm": name,
                    "beta": float(beta),
                    "n_leaves": n_leaves,
                    "leaf_ratio": n_leaves / sweep.n_cells,
                    "relevant_ratio": float(_ratio(i_ty, sweep.I_XY)),
                    "compression_ratio": float(_ratio(i_tx, sweep.H_X)),
                    "lagrangian": float(lagrangian),
                }
            )
    return records


def format_beta(beta: float) -> str:
    """``inf`` or the shortest ``%g`` form: ``format_beta(15000.0) == '15000'``."""
    return "inf" if math.isinf(beta) else f"{beta:g}"


def _at_infinity(sweep: Sweep) -> str:
    """`` At beta = inf: ...`` with both algorithms' I(T;Y)/I(X;Y), when the sweep has inf."""
    if not (np.isinf(sweep.betas[-1]) and sweep.I_XY > 0):
        return ""
    qtree, greedy = (sweep.curves[name].I_TY[-1] / sweep.I_XY for name in ("qtree", "greedy"))
    return f" At beta = inf: Q-tree search {qtree:.6f}, Greedy {greedy:.6f}."


def _image_plane(array: np.ndarray) -> np.ndarray:
    """The 2-D plane of a grid array that :meth:`Abstraction.render_image` draws: a 1-D grid
    as one row, a 3-D grid's middle slice along the last axis."""
    array = np.asarray(array)
    if array.ndim == 1:
        return array[None, :]
    if array.ndim == 3:
        return array[:, :, array.shape[2] // 2]
    return array


def _plane_point(point: Sequence[float]) -> tuple[float, float]:
    """(row, column) of a grid point in :func:`_image_plane`'s picture."""
    return (0.0, float(point[0])) if len(point) == 1 else (float(point[0]), float(point[1]))


def png_scale(shape: tuple[int, ...]) -> int:
    """Pixels per cell so that small maps render at least ~512 px wide.

    >>> png_scale((100, 40)), png_scale((2000,))
    (5, 1)
    """
    longest = max(shape[:2]) if len(shape) > 1 else shape[0]
    return max(1, 512 // longest)


def image_scale(shape: tuple[int, ...], minimum: int = 1024) -> int:
    """Pixels per cell so that a rendering's long side is at least ``minimum`` pixels.

    The default of ``ibtree solve --png``: leaf borders are a pixel wide, so at one pixel per
    cell they would hide leaves of one or two cells. A 1-D grid is drawn as one row.

    >>> image_scale((257, 256)), image_scale((2000, 10)), image_scale((12, 10))
    (4, 1, 86)
    """
    longest = max(shape[:2]) if len(shape) > 1 else shape[0]
    return max(1, math.ceil(minimum / longest))


def map_image(p_y_given_x: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
    """The map's cell colours for :func:`map_figure`, as the renderings colour leaves.

    Each cell is coloured directly from its own ``p(y|x)`` (no search: the full-resolution
    tree of a map has the same colours), so drawing the map costs one pass over the cells.

    Parameters
    ----------
    p_y_given_x : ndarray, shape (*grid, K)
        The map's class distributions (``MapData.conditional``).
    known : ndarray of bool, shape grid, optional
        The map's known mask (``MapData.known``): unknown cells get
        :data:`~ibtree.abstraction.UNKNOWN_RGB`, as in the renderings. Default: all known.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows, columns, 3)
        The plane :meth:`~ibtree.abstraction.Abstraction.render_image` draws (a 1-D grid as
        one row, a 3-D grid's middle slice), at scale 1 without borders.

    Examples
    --------
    >>> map_image(np.array([[1.0, 0.0], [0.0, 1.0]]), known=np.array([True, False])).tolist()
    [[[255, 255, 255], [120, 144, 176]]]
    """
    conditional = np.asarray(p_y_given_x, dtype=np.float64)
    grid = conditional.shape[:-1]
    cells = conditional.reshape(-1, conditional.shape[-1])
    if known is not None:
        cells = np.where(np.asarray(known, dtype=bool).reshape(-1)[:, None], cells, np.nan)
    plane = _image_plane(np.arange(cells.shape[0]).reshape(grid))
    return leaf_colours(cells[plane.reshape(-1)]).reshape(plane.shape + (3,))


#: Colour of the prior's mean marked on renderings (the cross of :func:`map_figure`).
MARK_RGB = (0, 180, 255)


def mark_point(indices: np.ndarray, palette: np.ndarray, point, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Draw a cross at a grid point on a rendering of :meth:`Abstraction.render_indexed`.

    Parameters
    ----------
    indices, palette
        The rendering (not modified).
    point : (row, column)
        Cell coordinates in the drawn plane; the cross is centred on that cell's centre.
    scale : int
        Pixels per cell of the rendering.

    Returns
    -------
    indices, palette
        New arrays: :data:`MARK_RGB` appended to the palette, the cross (arms of
        ``max(3, 2 * scale)`` pixels, 1 pixel wide, clipped to the image) in it. Indices
        become int32 if the palette outgrows 256 colours.

    Examples
    --------
    >>> indices, palette = mark_point(np.zeros((5, 5), np.uint8), np.zeros((1, 3), np.uint8), (2, 2), 1)
    >>> indices.tolist()[2], int((indices == 1).sum())
    ([1, 1, 1, 1, 1], 9)
    """
    palette = np.vstack([palette, np.array([MARK_RGB], dtype=np.uint8)])
    dtype = indices.dtype if palette.shape[0] <= 256 else np.int32
    indices = np.array(indices, dtype=dtype)
    colour = palette.shape[0] - 1
    rows, columns = indices.shape
    centre_row = int(math.floor((float(point[0]) + 0.5) * scale))
    centre_column = int(math.floor((float(point[1]) + 0.5) * scale))
    arm = max(3, 2 * scale)
    if 0 <= centre_row < rows:
        indices[centre_row, max(0, centre_column - arm) : max(0, centre_column + arm + 1)] = colour
    if 0 <= centre_column < columns:
        indices[max(0, centre_row - arm) : max(0, centre_row + arm + 1), centre_column] = colour
    return indices, palette


#: Colours of :func:`plan_image`: abstract path, refined path, start, goal.
PLAN_RGB = {"abstract": (255, 140, 0), "cells": (31, 90, 220), "start": (0, 170, 0), "goal": (200, 0, 200)}


def plan_image(abstraction: Abstraction, result: PlanResult) -> np.ndarray:
    """A plan drawn on the rendering of the abstraction it was planned on (``ibtree plan --png``).

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction, shape ``(rows, columns)``.
    result : PlanResult
        A plan on it.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows * scale, columns * scale, 3)
        :meth:`~ibtree.abstraction.Abstraction.render_image` at ``scale = max(2,``
        :func:`png_scale` ``)`` pixels per cell, with the abstract path through the leaf
        centres (orange, ``max(1, scale // 2)`` pixels wide), the refined path through the
        cell centres (blue, one pixel wider) and discs of radius ``max(2, scale)`` on the
        start (green) and the goal (magenta); colours in :data:`PLAN_RGB`.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((4, 4))), 1.0)
    >>> rgb = plan_image(tree, ibtree.plan(tree, (0, 0), (3, 3), traversable=np.ones((4, 4), bool)))
    >>> rgb.shape, rgb[0, 0].tolist(), rgb[-1, -1].tolist()
    ((512, 512, 3), [0, 170, 0], [200, 0, 200])
    """
    from PIL import Image, ImageDraw

    scale = max(2, png_scale(abstraction.shape))  # at least 2 pixels per cell, so the paths show
    image = Image.fromarray(abstraction.render_image(scale=scale))
    draw = ImageDraw.Draw(image)
    width = max(1, scale // 2)
    if result.abstract_leaves.size:
        centres = leaf_centres(abstraction.leaves[result.abstract_leaves], abstraction.depth, abstraction.shape) * scale
        points = [(float(c), float(r)) for r, c in centres]
        if len(points) > 1:
            draw.line(points, fill=PLAN_RGB["abstract"], width=width)
    if result.cells.shape[0] > 1:
        points = [((c + 0.5) * scale, (r + 0.5) * scale) for r, c in result.cells.tolist()]
        draw.line(points, fill=PLAN_RGB["cells"], width=width + 1)
    for cell, colour in ((result.start, PLAN_RGB["start"]), (result.goal, PLAN_RGB["goal"])):
        r, c = (cell[0] + 0.5) * scale, (cell[1] + 0.5) * scale
        radius = max(2, scale)
        draw.ellipse([c - radius, r - radius, c + radius, r + radius], fill=colour)
    return np.asarray(image)


def report_file_count(runs: Sequence[ReportRun]) -> int:
    """The number of files :func:`write_report` writes for ``runs`` (for a progress bar)."""
    per_run = (3 + 2 * len(run.render_betas) + (run.prior is not None) + (run.budget_curve is not None)
               for run in runs)
    return 3 + sum(per_run)


def write_report(
    out_dir,
    runs: Sequence[ReportRun],
    *,
    map_rgb: np.ndarray,
    title: str,
    intro: str,
    on_file: Callable[[str], None] | None = None,
    viewers: Sequence[tuple[str, str, str]] = (),
) -> list[Path]:
    """Write every figure, ``sweep.csv`` and ``report.html`` into ``out_dir``, all or nothing.

    Parameters
    ----------
    out_dir : path
        An existing folder.
    runs : sequence of ReportRun
        One per prior.
    map_rgb : ndarray of uint8, shape (rows, columns, 3)
        The map's cell colours (see :func:`map_figure`).
    title, intro : str
        The report's heading and first paragraph (plain text).
    on_file : callable, optional
        Called with each file name once it is staged (progress).
    viewers : sequence of (file name, caption, HTML document), optional
        Interactive viewer pages (:func:`ibtree.viewer.viewer_html`), written beside the
        report and embedded in it (an ``<iframe>`` each; the pages are self-contained).

    Returns
    -------
    list of Path
        The files written, ``report.html`` last.
    """
    out_dir = Path(out_dir)
    written: list[Path] = []
    sections: list[str] = []

    def stage(name: str) -> Path:
        written.append(out_dir / name)
        return staged.path_for(out_dir / name)

    def done(name: str) -> None:
        if on_file is not None:
            on_file(name)

    with StagedOutputs() as staged:
        figures_html = []
        save_figure(map_figure(map_rgb, title="The map: p(occupied | x) per cell"), stage("map.png"))
        done("map.png")
        figures_html.append(_figure_html(
            "map.png", "The environment: each cell shaded by its probability of being occupied "
            "(white free, red occupied). Blue-grey marks cells nobody observed (unknown), if any."))
        for run in runs:
            if run.prior is not None:
                name = f"map_prior_{run.slug}.png"
                mean = None if run.prior_mean is None else _plane_point(run.prior_mean)
                save_figure(map_figure(map_rgb, prior=_image_plane(run.prior), mean=mean,
                                       title="The map with p(x) overlaid"), stage(name))
                done(name)
                figures_html.append(_figure_html(
                    name, f"The same map with the prior {run.sweep.label} overlaid: the darker a cell, the "
                    "more mass p(x) puts on it (black is the maximum)."
                    + (" The cross marks the mean." if mean is not None else "")))
        sections.append(_section("The environment", "", figures_html))

        for run in runs:
            sweep = run.sweep
            parts = []
            for kind, builder, text in (
                ("cardinality", cardinality_figure,
                 "Relative number of leaves |Omega_T| / |Omega_X| of each algorithm's tree against beta/100. "
                 "Both grow with beta (more resources, finer trees); Q-tree search refines earlier than "
                 "Greedy, which stops where a single split does not pay for itself."),
                ("relevant_information", relevant_information_figure,
                 "Relevant information kept, I(T;Y) / I(X;Y), against beta/100. It never exceeds 1 (data "
                 "processing, Y -> X -> T). Greedy's tree is a subtree of Q-tree search's, so Q-tree "
                 "search's curve lies on or above Greedy's; it reaches 1 at beta = inf, while Greedy can "
                 "stop short (a split that gains nothing by itself hides the informative splits below it "
                 "from Greedy)." + _at_infinity(sweep)),
                ("information_plane", information_plane_figure,
                 "Information plane: relevant information I(T;Y)/I(X;Y) against compression I(T;X)/H(X). "
                 "Q-tree search is optimal (Theorem Qsearch3), so no tree lies above its curve; Greedy's "
                 "points lie on or below it. Increasing beta moves right."),
            ):
                name = f"{kind}_{run.slug}.png"
                save_figure(builder(sweep, exact=run.exact, title=f"{run.title}"), stage(name))
                done(name)
                exact_note = (" Lines are the exact step curves (every critical beta); markers the "
                              "sampled betas.") if run.exact else " Markers are the sampled betas."
                parts.append(_figure_html(name, text + exact_note))
            if run.budget_curve is not None and run.exact:
                # Hard budgets (issue 9): what the exact K-leaf tree buys between the path's jumps.
                name = f"budget_{run.slug}.png"
                save_figure(budget_figure(run.budget_curve, run.exact, sweep.I_XY, title=run.title), stage(name))
                done(name)
                parts.append(_figure_html(
                    name, "Relevant information I(T;Y)/I(X;Y) within a hard budget of K leaves (log axis). "
                    "Green: the best tree with at most K leaves (exact dynamic program, ibtree.best_tree). "
                    "Blue and orange: the tree of the largest beta with at most K leaves on the Q-tree "
                    "and Greedy beta-paths, which jump between their breakpoints; every K between two "
                    "jumps gets the smaller tree. The green curve is never below the others."))
            renders = []
            scale = png_scale(sweep.levels.problem.shape)
            for beta in run.render_betas:
                for name_alg in ("qtree", "greedy"):
                    tree = sweep.solve(name_alg, beta)
                    name = f"render_{run.slug}_{name_alg}_beta{format_beta(beta)}.png"
                    rendering = tree.render_indexed(scale=scale)
                    if run.prior_mean is not None:
                        rendering = mark_point(*rendering, _plane_point(run.prior_mean), scale)
                    staged.write_indexed_png(out_dir / name, *rendering)
                    written.append(out_dir / name)
                    done(name)
                    renders.append((name, f"{STYLES[name_alg]['label']}, beta = {format_beta(beta)}: "
                                          f"{tree.n_leaves} leaves, I(T;Y)/I(X;Y) = "
                                          f"{float(_ratio(tree.I_TY, sweep.I_XY)):.4f}, "
                                          f"I(T;X) = {tree.I_TX:.3f} bits"))
            parts.append(_renders_html(renders))
            text = (f"{sweep.betas.size} betas from {format_beta(sweep.betas[0])} to "
                    f"{format_beta(sweep.betas[-1])}; I(X;Y) = {sweep.I_XY:.6f} bits, H(X) = {sweep.H_X:.6f} bits, "
                    f"|Omega_X| = {sweep.n_cells} cells. Greedy's tree is a subtree of Q-tree search's at "
                    f"{int(sweep.greedy_is_subtree.sum())} of {sweep.betas.size} betas. Renderings: each leaf "
                    "filled with its p(occupied | t), leaf borders dark grey, unknown cells blue-grey"
                    + ("; the cyan cross marks the prior's mean." if run.prior_mean is not None else ".")
                    + (f" {run.note}" if run.note else ""))
            sections.append(_section(run.title, text, parts, table=_summary_table_html(summary_records(run))))

        # -- the interactive viewer (issue 12): its pages beside the report, embedded --
        if viewers:
            frames = []
            for name, caption, document in viewers:
                stage(name).write_text(document, encoding="utf-8")
                done(name)
                frames.append(_viewer_frame_html(name, caption))
            sections.append(_section(
                "Every tree: the interactive viewer",
                "The exact beta-path of each prior in one page: the slider (or the arrow keys) steps "
                "through every breakpoint, hovering a leaf reads it, clicking the information plane or "
                "the cardinality curve jumps to that tree; the buttons above the map toggle Q-tree "
                "search and Greedy. Each viewer is also a standalone page (link below it).", frames))

        write_sweep_csv(stage("sweep.csv"), [run.sweep for run in runs])
        done("sweep.csv")
        document = _page(title, intro, sections)
        stage("report.html").write_text(document, encoding="utf-8")
        done("report.html")
    return written


# -- HTML ------------------------------------------------------------------------------------
_CSS = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 1.5rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
figure { display: inline-block; vertical-align: top; margin: 0.5rem; max-width: 34rem; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figure.render { max-width: 17rem; }
figcaption { font-size: 0.88rem; color: #444; }
table { border-collapse: collapse; font-size: 0.88rem; margin: 0.5rem 0; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; text-align: right; }
th { background: #f3f3f3; }
td.name { text-align: left; }
figure.viewer { display: block; max-width: none; }
figure.viewer iframe { width: 100%; height: 900px; border: 1px solid #ddd; }
"""


def _figure_html(name: str, caption: str, css_class: str = "") -> str:
    attribute = f' class="{css_class}"' if css_class else ""
    return (f'<figure{attribute}><a href="{html.escape(name)}"><img src="{html.escape(name)}" '
            f'alt="{html.escape(name)}"></a><figcaption>{html.escape(caption)}</figcaption></figure>')


def _viewer_frame_html(name: str, caption: str) -> str:
    source = html.escape(name)
    return (f'<figure class="viewer"><iframe src="{source}" title="{html.escape(caption)}">'
            f'</iframe><figcaption>{html.escape(caption)} (<a href="{source}">open alone</a>)'
            "</figcaption></figure>")


def _renders_html(renders: list[tuple[str, str]]) -> str:
    items = "".join(_figure_html(name, caption, "render") for name, caption in renders)
    return f"<h3>Renderings (Q-tree search and Greedy)</h3><div>{items}</div>"


def _section(heading: str, text: str, parts: list[str], table: str = "") -> str:
    paragraph = f"<p>{html.escape(text)}</p>" if text else ""
    return f"<section><h2>{html.escape(heading)}</h2>{paragraph}{table}{''.join(parts)}</section>"


def _summary_table_html(records: list[dict[str, object]]) -> str:
    header = ("<tr><th>algorithm</th><th>beta</th><th>leaves</th><th>|T|/|X|</th>"
              "<th>I(T;Y)/I(X;Y)</th><th>I(T;X)/H(X)</th><th>L (bits)</th></tr>")
    rows = "".join(
        f"<tr><td class=\"name\">{STYLES[r['algorithm']]['label']}</td><td>{format_beta(r['beta'])}</td>"
        f"<td>{r['n_leaves']}</td><td>{r['leaf_ratio']:.4f}</td><td>{r['relevant_ratio']:.4f}</td>"
        f"<td>{r['compression_ratio']:.4f}</td><td>{r['lagrangian']:.6f}</td></tr>"
        for r in records
    )
    return f"<table>{header}{rows}</table>"


def _page(title: str, intro: str, sections: list[str]) -> str:
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p>"
        + "".join(sections)
        + '<p>All measures in bits. The numbers behind every curve: <a href="sweep.csv">sweep.csv</a> '
        "(one row per prior, algorithm and beta).</p></body></html>\n"
    )
