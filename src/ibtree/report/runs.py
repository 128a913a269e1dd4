"""The runs of a report: one beta sweep per prior, with its exact curves and hard budgets,
and the summary rows the report and the CLI print."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..core.budget import leaf_budget_curve
from ..core.levels import Levels
from ..core.problem import Problem
from .figures import BUDGET_FIGURE_MAX_LEAVES, ratio
from .sweep import StepCurve, Sweep, exact_curves, sweep_betas

__all__ = ["ReportRun", "report_run", "summary_records"]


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
    #: Best I(T;Y) within K = 1 .. K_max leaves (:func:`~ibtree.core.budget.leaf_budget_curve`).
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
        The sampled betas (see :func:`~ibtree.report.sweep.sweep_betas`).
    label, slug, title, render_betas, prior, prior_mean, note
        As in :class:`ReportRun` (``label`` is the sweep's :attr:`~ibtree.report.sweep.Sweep.label`).
    on_step : callable, optional
        Called with each beta once it is swept (progress).

    Returns
    -------
    ReportRun
        With ``exact`` the step curves of :func:`~ibtree.report.sweep.exact_curves` (every critical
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
                    "relevant_ratio": float(ratio(i_ty, sweep.I_XY)),
                    "compression_ratio": float(ratio(i_tx, sweep.H_X)),
                    "lagrangian": float(lagrangian),
                }
            )
    return records
