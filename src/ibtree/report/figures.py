"""Figures of a beta sweep (the paper's section 5): cardinality, relevant information, the
information plane, a hard budget, the map.

Every figure is a matplotlib :class:`~matplotlib.figure.Figure` drawn on an Agg canvas, with
no pyplot global state; matplotlib is imported inside the functions so that ``import
ibtree`` stays light. The curve figures take optional exact step curves
(:class:`~ibtree.report.sweep.StepCurve`: the measures of the tree just above every critical
beta) and then draw them as steps, with the sampled sweep points as markers on top.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .sweep import StepCurve, Sweep

__all__ = [
    "BUDGET_FIGURE_MAX_LEAVES",
    "OCCUPIED_RGB",
    "STYLES",
    "budget_figure",
    "cardinality_figure",
    "format_beta",
    "information_plane_figure",
    "map_figure",
    "ratio",
    "relevant_information_figure",
    "save_figure",
    "variable_plane_figure",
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


def ratio(values: np.ndarray, total: float) -> np.ndarray:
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
    axes.plot(x, y, marker=style["marker"], markersize=markersize, markerfacecolor="none", color=style["color"], **line)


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
        y = ratio(getattr(sweep.curves[name], measure), total)[finite]
        curve = None if exact is None else exact.get(name)
        stepped = curve is not None and x.size > 0
        if stepped:
            # Post steps: value k holds on [x_k, x_{k+1}); breakpoints outside the plotted range
            # are clipped onto its ends, which keeps the value shown at every plotted beta.
            inner = np.clip(curve.breakpoints / 100.0, x[0], x[-1])
            steps_x = np.concatenate([[x[0]], inner, [x[-1]]])
            steps_y = ratio(curve.values(measure), total)
            steps_y = np.concatenate([steps_y, steps_y[-1:]])
            axes.step(
                steps_x, steps_y, where="post", color=style["color"], linewidth=1.4, label=f"{style['label']} (exact)"
            )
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
            y = ratio(getattr(sweep.curves[name], measure), total)[at_infinity]
            infinity_axes.plot(
                np.zeros(y.size),
                y,
                marker=style["marker"],
                markersize=4.5,
                markerfacecolor="none",
                linestyle="none",
                color=style["color"],
            )
        infinity_axes.set_xlim(-1.0, 1.0)
        infinity_axes.set_xticks([0.0], [r"$\infty$"])
        infinity_axes.tick_params(axis="y", left=False)
        infinity_axes.grid(True, axis="y", alpha=0.3)
        infinity_axes.set_title(r"$\beta=\infty$", fontsize=9)
    return figure


# -- hard budgets: the best tree within K leaves against the beta-path's ----------------
#: Largest leaf budget drawn in the budget figure (one dynamic program up to it).
BUDGET_FIGURE_MAX_LEAVES = 4096


def budget_figure(budget_curve: np.ndarray, exact: Mapping[str, StepCurve], I_XY: float, *, title: str = ""):
    """``I(T;Y) / I(X;Y)`` against the leaf budget ``K`` (log axis): the exact budget trees
    (:func:`~ibtree.core.budget.leaf_budget_curve`) and, for each algorithm, the tree of the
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
    axes.step(
        budgets,
        ratio(budget_curve, I_XY),
        where="post",
        color="#2ca02c",
        linewidth=1.6,
        label="best tree within K leaves (exact)",
    )
    for name in ("qtree", "greedy"):
        if name not in exact:
            continue
        curve = exact[name]
        within = curve.n_leaves <= top
        x = np.concatenate([[1], curve.n_leaves[within], [top]]).astype(float)
        y = ratio(np.concatenate([[0.0], curve.I_TY[within]]), I_XY)
        y = np.concatenate([y, y[-1:]])
        style = STYLES[name]
        axes.step(
            x, y, where="post", color=style["color"], linewidth=1.2, label=f"{style['label']}: largest beta within K"
        )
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
        sweep,
        "n_leaves",
        float(sweep.n_cells),
        r"$|\Omega_T| \,/\, |\Omega_X|$",
        title or f"Leaves against beta, |Omega_X| = {sweep.n_cells}",
        exact,
    )


def relevant_information_figure(sweep: Sweep, *, exact: Mapping[str, StepCurve] | None = None, title: str = ""):
    """``I(T;Y) / I(X;Y)`` against ``beta / 100`` for both algorithms (see
    :func:`cardinality_figure` for the parameters)."""
    return _curve_figure(
        sweep,
        "I_TY",
        sweep.I_XY,
        r"$I(T;Y) \,/\, I(X;Y)$",
        title or f"Relevant information against beta, I(X;Y) = {sweep.I_XY:.4g} bits",
        exact,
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
        x = ratio(curve.I_TX, sweep.H_X)
        y = ratio(curve.I_TY, sweep.I_XY)
        path = None if exact is None else exact.get(name)
        if path is not None:
            axes.plot(
                ratio(path.values("I_TX"), sweep.H_X),
                ratio(path.values("I_TY"), sweep.I_XY),
                color=style["color"],
                linewidth=1.4,
                label=f"{style['label']} (all critical betas)",
            )
        _plot_sampled(axes, x, y, style, markersize=4, over_exact=path is not None)
    axes.set_xlabel(r"$I(T;X) \,/\, H(X)$")
    axes.set_ylabel(r"$I(T;Y) \,/\, I(X;Y)$")
    axes.set_title(title or "Information plane", fontsize=11)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right", fontsize=9)
    return figure


def variable_plane_figure(sweep: Sweep, *, algorithm: str = "qtree", exact=None, title: str = ""):
    """The information plane of a several-variable sweep, one curve per variable:
    ``I(T;V) / I(X;V)`` against ``I(T;X) / H(X)``.

    ``exact``, when given, is the problem's :class:`~ibtree.core.path.BetaPath` (for
    ``algorithm``): its :meth:`~ibtree.core.path.BetaPath.information_plane` joins every
    breakpoint; the sampled betas are markers.

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure = _new_figure()
    axes = figure.add_subplot()
    curve = sweep.curves[algorithm]
    problem = sweep.levels.problem
    names = problem.variables.names if problem.variables is not None else ("Y",)
    totals = dict(zip(names, sweep.levels.information_by_variable))
    plane = None if exact is None else exact.information_plane()
    for index, name in enumerate(names):
        colour = f"C{index}"
        role = "" if problem.variables is None else f" ({problem.variables.by_name(name).role})"
        if plane is not None:
            x = np.concatenate([[0.0], exact.breakpoints.I_TX])
            axes.step(
                ratio(x, sweep.H_X),
                ratio(np.concatenate([[0.0], plane[name]]), totals[name]),
                where="post",
                color=colour,
                linewidth=1.2,
            )
        axes.plot(
            ratio(curve.I_TX, sweep.H_X),
            ratio(curve.information[name], totals[name]),
            "o",
            color=colour,
            markersize=3.5,
            label=f"{name}{role}",
        )
    axes.set_xlabel(r"$I(T;X) \,/\, H(X)$")
    axes.set_ylabel(r"$I(T;V) \,/\, I(X;V)$")
    axes.set_title(title or "Information plane, one curve per variable", fontsize=11)
    axes.grid(True, alpha=0.3)
    axes.legend(loc="lower right", fontsize=9)
    return figure


def map_figure(
    rgb: np.ndarray,
    *,
    prior: np.ndarray | None = None,
    mean: Sequence[float] | None = None,
    title: str = "",
    colorbar: bool = True,
):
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
        axes.plot(
            [mean[1]],
            [mean[0]],
            marker="+",
            color="#00b4ff",
            markersize=12,
            markeredgewidth=1.5,
            linestyle="none",
            label=f"mean (row {mean[0]:g}, column {mean[1]:g})",
        )
        axes.legend(loc="upper right", fontsize=8)
    axes.set_xlabel("column (cell index, axis 1)")
    axes.set_ylabel("row (cell index, axis 0)")
    axes.set_title(title, fontsize=11)
    if colorbar:
        colours = LinearSegmentedColormap.from_list("occupancy", [(1.0, 1.0, 1.0), OCCUPIED_RGB])
        bar = figure.colorbar(ScalarMappable(Normalize(0.0, 1.0), colours), ax=axes, shrink=0.8)
        bar.set_label("p(occupied | x)")
    return figure


def format_beta(beta: float) -> str:
    """``inf`` or the shortest ``%g`` form: ``format_beta(15000.0) == '15000'``."""
    return "inf" if math.isinf(beta) else f"{beta:g}"
