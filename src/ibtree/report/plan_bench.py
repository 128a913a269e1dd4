"""The planning benchmark: what an abstraction costs an agent in path length, and buys in time.

:func:`bench_plan` runs the scenarios of a MovingAI ``.scen`` file with :class:`~ibtree.planning.planner.Planner`
on abstractions at several budgets and times, in the same run and interleaved, the
full-resolution search of every query: Dijkstra (``scipy.sparse.csgraph.dijkstra``, the
engine the planner uses) on the whole grid's movement graph, built once per map and not
timed, like the planner's leaf graph. scipy's Dijkstra has no goal test, so the baseline is
timed twice:

* ``time_full_s``: with ``limit`` at the scenario's optimal length, it settles exactly the
  cells a Dijkstra search that stops at the goal settles (the strict baseline);
* ``time_full_all_s``: without a limit, it settles the start's whole connected region, which
  is what a planner built on scipy pays when it does not know the distance beforehand.

:func:`write_bench_outputs` writes ``plan.csv``, the figures and ``report.html``.
"""

from __future__ import annotations

import html
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.abstraction import Abstraction
from ..export.staging import StagedOutputs
from ..io.scenarios import ScenarioSet
from ..planning.grid import GridGraph
from ..planning.planner import Planner
from .figures import format_beta, save_figure

__all__ = ["BENCH_COLUMNS", "Budget", "bench_plan", "bench_summary", "write_bench_outputs"]

#: Columns of ``plan.csv``, one row per scenario and budget.
BENCH_COLUMNS = (
    "scenario",
    "bucket",
    "start_row",
    "start_col",
    "goal_row",
    "goal_col",
    "optimal",
    "budget",
    "beta",
    "n_leaves",
    "found",
    "length",
    "ratio",
    "abstract_length",
    "corridor_cells",
    "rings",
    "fallback",
    "time_abstract_s",
    "time_refine_s",
    "time_full_s",
    "time_full_all_s",
)


@dataclass(frozen=True)
class Budget:
    """An abstraction to plan on and the budget that chose it (``"beta=100"``, ``"max_leaves=500"``).

    ``exact`` is passed to :meth:`~ibtree.planning.planner.Planner.plan` (None: exact at ``beta = inf``
    only; False plans the ``beta = inf`` tree with the corridor alone).
    """

    label: str
    abstraction: Abstraction
    exact: bool | None = None


def bench_plan(
    scenarios: ScenarioSet,
    grid: GridGraph,
    budgets: Sequence[Budget],
    *,
    threshold: float = 0.5,
    risk_weight: float = 0.0,
    repeats: int = 1,
    on_step: Callable[[], None] | None = None,
) -> list[dict]:
    """Plan every scenario at every budget and time the full-resolution search of each.

    Parameters
    ----------
    scenarios : ScenarioSet
    grid : GridGraph
        The map's traversable cells (its graph is built before any timing).
    budgets : sequence of Budget
    threshold, risk_weight
        See :class:`~ibtree.planning.planner.Planner`.
    repeats : int, optional
        Every timing is the median of this many runs.
    on_step : callable, optional
        Called after each scenario and budget (progress).

    Returns
    -------
    rows : list of dict
        One per scenario and budget, keys :data:`BENCH_COLUMNS`.
    """
    _ = grid.graph, grid.components  # built once, outside every timing
    planners = [Planner(budget.abstraction, grid, threshold=threshold, risk_weight=risk_weight) for budget in budgets]
    rows = []
    for index in range(len(scenarios)):
        start = tuple(int(v) for v in scenarios.start[index])
        goal = tuple(int(v) for v in scenarios.goal[index])
        optimal = float(scenarios.optimal[index])
        bound = optimal + float(scenarios.tolerance[index]) + 1e-9
        full_times, full_all_times = [], []
        results = [[] for _ in budgets]
        for _ in range(max(1, repeats)):
            # Interleaved: the baselines and every budget once per repeat.
            began = time.perf_counter()
            grid.search(start, goal, limit=bound)
            full_times.append(time.perf_counter() - began)
            began = time.perf_counter()
            grid.search(start, goal)
            full_all_times.append(time.perf_counter() - began)
            for slot, planner in enumerate(planners):
                results[slot].append(planner.plan(start, goal, exact=budgets[slot].exact))
        for budget, runs in zip(budgets, results):
            result = runs[0]
            rows.append(
                {
                    "scenario": index,
                    "bucket": int(scenarios.bucket[index]),
                    "start_row": start[0],
                    "start_col": start[1],
                    "goal_row": goal[0],
                    "goal_col": goal[1],
                    "optimal": optimal,
                    "budget": budget.label,
                    # A hard-budget tree (best_tree) has no beta: empty in the CSV.
                    "beta": None if budget.abstraction.hard_budget else budget.abstraction.beta,
                    "n_leaves": budget.abstraction.n_leaves,
                    "found": result.found,
                    "length": result.length,
                    "ratio": result.length / optimal if optimal > 0 else (1.0 if result.length == 0 else math.inf),
                    "abstract_length": result.abstract_length,
                    "corridor_cells": result.corridor_cells,
                    "rings": result.rings,
                    "fallback": result.fallback,
                    "time_abstract_s": float(np.median([r.timing["abstract"] for r in runs])),
                    "time_refine_s": float(np.median([r.timing["refine"] for r in runs])),
                    "time_full_s": float(np.median(full_times)),
                    "time_full_all_s": float(np.median(full_all_times)),
                }
            )
            if on_step is not None:
                on_step()
    return rows


def bench_summary(rows: Sequence[dict]) -> list[dict]:
    """Per budget: leaves, median and 95th-percentile cost ratio, median time ratios.

    The time ratio of a query is ``(time_abstract_s + time_refine_s) / time_full_s`` (and
    ``/ time_full_all_s`` for ``time_ratio_all``).
    """
    summary = []
    for label in dict.fromkeys(row["budget"] for row in rows):
        chosen = [row for row in rows if row["budget"] == label]
        ratio = np.array([row["ratio"] for row in chosen])
        planned = np.array([row["time_abstract_s"] + row["time_refine_s"] for row in chosen])
        full = np.array([row["time_full_s"] for row in chosen])
        full_all = np.array([row["time_full_all_s"] for row in chosen])
        summary.append(
            {
                "budget": label,
                "beta": chosen[0]["beta"],
                "n_leaves": chosen[0]["n_leaves"],
                "scenarios": len(chosen),
                "found": int(sum(row["found"] for row in chosen)),
                "cost_median": float(np.median(ratio)),
                "cost_p95": float(np.percentile(ratio, 95)),
                "time_median": float(np.median(planned / full)),
                "time_all_median": float(np.median(planned / full_all)),
                "fallbacks": int(sum(row["fallback"] for row in chosen)),
            }
        )
    return summary


def _csv_text(rows: Sequence[dict]) -> str:
    def value(v) -> str:
        if v is None:
            return ""
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "inf" if math.isinf(v) else repr(v)
        return str(v)

    lines = [",".join(BENCH_COLUMNS)]
    lines.extend(",".join(value(row[c]) for c in BENCH_COLUMNS) for row in rows)
    return "\n".join(lines) + "\n"


def _figure(summary: Sequence[dict], key: str, band: str | None, ylabel: str, title: str, log_y: bool = False):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    leaves = np.array([s["n_leaves"] for s in summary], dtype=float)
    order = np.argsort(leaves, kind="stable")
    values = np.array([s[key] for s in summary])[order]
    axes.plot(leaves[order], values, "o-", color="#1f77b4", label="median")
    if band is not None:
        axes.plot(
            leaves[order], np.array([s[band] for s in summary])[order], "s--", color="#ff7f0e", label="95th percentile"
        )
    for s in summary:
        axes.annotate(s["budget"], (s["n_leaves"], s[key]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    axes.axhline(1.0, color="#888", linewidth=0.8)
    axes.set_xscale("log")
    if log_y:
        axes.set_yscale("log")
    axes.set_xlabel("number of leaves |T|")
    axes.set_ylabel(ylabel)
    axes.set_title(title)
    axes.legend()
    return figure


def write_bench_outputs(out_dir, rows: Sequence[dict], *, title: str, intro: str) -> list[Path]:
    """Write ``plan.csv``, ``cost_ratio.png``, ``time_ratio.png`` and ``report.html``, all or
    nothing, into the existing folder ``out_dir``. Returns the paths written."""
    out_dir = Path(out_dir)
    summary = bench_summary(rows)
    names = ["plan.csv", "cost_ratio.png", "time_ratio.png", "report.html"]
    with StagedOutputs() as staged:
        staged.path_for(out_dir / "plan.csv").write_text(_csv_text(rows), encoding="utf-8")
        save_figure(
            _figure(
                summary, "cost_median", "cost_p95", "path length / optimal", "Cost ratio against the number of leaves"
            ),
            staged.path_for(out_dir / "cost_ratio.png"),
        )
        save_figure(
            _figure(
                summary,
                "time_median",
                None,
                "(abstract + refine) / full-resolution search",
                "Time ratio against the number of leaves (median)",
                log_y=True,
            ),
            staged.path_for(out_dir / "time_ratio.png"),
        )
        staged.path_for(out_dir / "report.html").write_text(_report_html(summary, title, intro), encoding="utf-8")
    return [out_dir / name for name in names]


def _report_html(summary: Sequence[dict], title: str, intro: str) -> str:
    header = (
        "<tr><th>budget</th><th>beta</th><th>leaves</th><th>scenarios</th><th>found</th>"
        "<th>cost ratio median</th><th>cost ratio p95</th><th>time ratio median</th>"
        "<th>time ratio median (vs whole-region Dijkstra)</th><th>full-grid fallbacks</th></tr>"
    )
    body = "".join(
        f"<tr><td>{html.escape(s['budget'])}</td>"
        f"<td>{'' if s['beta'] is None else format_beta(s['beta'])}</td><td>{s['n_leaves']}</td>"
        f"<td>{s['scenarios']}</td><td>{s['found']}</td><td>{s['cost_median']:.4f}</td><td>{s['cost_p95']:.4f}</td>"
        f"<td>{s['time_median']:.3f}</td><td>{s['time_all_median']:.3f}</td><td>{s['fallbacks']}</td></tr>"
        for s in summary
    )
    css = (
        "body{font-family:system-ui,sans-serif;max-width:72rem;margin:1.5rem auto;padding:0 1rem;color:#222}"
        "table{border-collapse:collapse;font-size:.88rem}th,td{border:1px solid #ccc;padding:.2rem .5rem;"
        "text-align:right}th{background:#f3f3f3}img{max-width:34rem;border:1px solid #ddd;margin:.5rem}"
    )
    note = (
        "Cost ratio: planned path length over the scenario's optimal length. Time ratio: abstract search "
        "plus refinement over Dijkstra on the whole grid stopped at the goal's distance (same engine, "
        "graph built once per map, same run, interleaved). Every row of the data is in plan.csv."
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{css}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p><table>{header}{body}</table>"
        f"<p>{html.escape(note)}</p>"
        '<img src="cost_ratio.png" alt="cost ratio"><img src="time_ratio.png" alt="time ratio">'
        '<p><a href="plan.csv">plan.csv</a></p></body></html>\n'
    )
