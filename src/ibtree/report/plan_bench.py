"""The planning benchmark: :class:`~ibtree.planning.engine.Planner` against nano-astar.

:func:`bench_plan` runs the scenarios of a MovingAI ``.scen`` file with one
:class:`~ibtree.planning.engine.Planner` per budget (abstraction), built with its landmarks
before any query and timed (``preprocessing_s``; ``preprocessing_mib``: the peak of the
allocations a construction makes, numpy's included, by :mod:`tracemalloc`), and times, in the same run and interleaved
with the planner, the competitor a robotics user would install instead: ``nano-astar``
(a C++ A* with the octile heuristic under the same MovingAI rules, the ``bench`` extra), on
the same grid, called as its users call it. Every budget is planned in both modes, fast
(``exact=False``) and exact. Each repeat runs nano-astar and every (budget, mode) once on
the query, in a shuffled order, so that no call always follows the one that warmed the
cache for it.

:func:`write_bench_outputs` writes ``plan.csv``, the figures and ``report.html``.
"""

from __future__ import annotations

import dataclasses
import html
import math
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.abstraction import Abstraction
from ..errors import InputError
from ..export.staging import StagedOutputs
from ..io.scenarios import ScenarioSet
from ..planning.engine import Planner
from ..planning.grid import GridGraph
from .figures import format_beta, save_figure

__all__ = [
    "csv_value",
    "BENCH_COLUMNS",
    "MODES",
    "Budget",
    "bench_plan",
    "bench_summary",
    "load_astar",
    "select_scenarios",
    "speedup_figure",
    "write_bench_outputs",
]

#: Columns of ``plan.csv``, one row per scenario, budget and mode.
BENCH_COLUMNS = (
    "scenario",
    "bucket",
    "start_row",
    "start_col",
    "goal_row",
    "goal_col",
    "optimal",
    "budget",
    "mode",
    "beta",
    "n_leaves",
    "found",
    "length",
    "ratio",
    "time_plan_s",
    "time_astar_s",
    "time_ratio",
    "preprocessing_s",
    "preprocessing_mib",
)
#: The planner's modes, each run at every budget: ``plan(..., exact=...)``.
MODES = {"fast": False, "exact": True}


@dataclass(frozen=True)
class Budget:
    """An abstraction to plan on and the budget that chose it (``"max_leaves=4000"``)."""

    label: str
    abstraction: Abstraction


def select_scenarios(scenarios: ScenarioSet, *, longer_half: bool = False, every: int = 1) -> ScenarioSet:
    """The longer half of the scenarios by optimal length (``longer_half``), and of those every
    ``every``-th by length (so short and long ones alike), in the file's order.

    >>> from ibtree.io.scenarios import ScenarioSet
    >>> n = np.arange(6)
    >>> s = ScenarioSet(Path("x.scen"), "x.map", (9, 9), n, np.c_[n, n], np.c_[n, n], 5.0 - n, n * 0.0, n + 2)
    >>> select_scenarios(s, longer_half=True).optimal.tolist()
    [5.0, 4.0, 3.0]
    >>> select_scenarios(s, every=2).optimal.tolist()  # lengths 0, 2, 4
    [4.0, 2.0, 0.0]
    """
    order = np.argsort(scenarios.optimal, kind="stable")
    keep = np.sort((order[len(order) // 2 :] if longer_half else order)[::every])
    return dataclasses.replace(
        scenarios,
        bucket=scenarios.bucket[keep],
        start=scenarios.start[keep],
        goal=scenarios.goal[keep],
        optimal=scenarios.optimal[keep],
        tolerance=scenarios.tolerance[keep],
        line=scenarios.line[keep],
    )


def load_astar():
    """nano-astar's ``astar`` function, or :class:`InputError` if the ``bench`` extra is missing."""
    try:
        from nano_astar import astar
    except ImportError:
        message = "bench-plan: needs nano-astar, the competitor it times (pip install 'ibtree[bench]')"
        raise InputError(message) from None
    return astar


def _built(budget: Budget, grid: GridGraph) -> tuple[Planner, float, float]:
    """The budget's planner, its construction's seconds, and the peak MiB of the allocations a
    second construction makes (traced apart, so that tracing does not slow the timed one)."""
    began = time.perf_counter()
    planner = Planner(budget.abstraction, grid)
    planner.refresh()  # its landmarks now, not on its second query: all that is built once
    seconds = time.perf_counter() - began
    tracemalloc.start()
    try:
        Planner(budget.abstraction, grid).refresh()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return planner, seconds, peak / 2**20


def bench_plan(
    scenarios: ScenarioSet,
    grid: GridGraph,
    budgets: Sequence[Budget],
    *,
    repeats: int = 1,
    on_step: Callable[[], None] | None = None,
) -> list[dict]:
    """Plan every scenario at every budget in both modes, and run nano-astar on each.

    Parameters
    ----------
    scenarios : ScenarioSet
    grid : GridGraph
        The map's traversable cells.
    budgets : sequence of Budget
    repeats : int, optional
        Every timing is the median of this many interleaved runs.
    on_step : callable, optional
        Called after each scenario and budget (progress).

    Returns
    -------
    rows : list of dict
        One per scenario, budget and mode, keys :data:`BENCH_COLUMNS`. ``time_ratio`` is
        ``time_plan_s / time_astar_s``.

    Raises
    ------
    InputError
        nano-astar is not installed.
    """
    astar = load_astar()
    # nano-astar's own fast path: a C-contiguous uint8 grid, nonzero = obstacle.
    blocked = np.ascontiguousarray(~grid.traversable, dtype=np.uint8)
    built = [_built(budget, grid) for budget in budgets]
    first = (tuple(int(v) for v in scenarios.start[0]), tuple(int(v) for v in scenarios.goal[0]))
    for planner, _, _ in built:  # compiled code loaded before any timing
        planner.plan(*first, exact=True)
    astar(blocked, *first)
    rows = []
    for index in range(len(scenarios)):
        start = tuple(int(v) for v in scenarios.start[index])
        goal = tuple(int(v) for v in scenarios.goal[index])
        optimal = float(scenarios.optimal[index])
        astar_times = []
        results = {(slot, mode): [] for slot in range(len(budgets)) for mode in MODES}
        calls = [None] + [(slot, mode) for slot in range(len(budgets)) for mode in MODES]
        for repeat in range(max(1, repeats)):
            # Interleaved, in a shuffled order (seeded: the same for every run): whatever
            # runs right after another call on the same query finds its data in the cache.
            for call in np.random.default_rng((index, repeat)).permutation(len(calls)):
                if calls[call] is None:
                    began = time.perf_counter()
                    astar(blocked, start, goal)
                    astar_times.append(time.perf_counter() - began)
                    continue
                slot, mode = calls[call]
                began = time.perf_counter()
                result = built[slot][0].plan(start, goal, exact=MODES[mode])
                results[slot, mode].append((time.perf_counter() - began, result))
        time_astar = float(np.median(astar_times))
        for slot, (budget, (_, seconds, mib)) in enumerate(zip(budgets, built, strict=True)):
            for mode in MODES:
                runs = results[slot, mode]
                result = runs[0][1]
                time_plan = float(np.median([elapsed for elapsed, _ in runs]))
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
                        "mode": mode,
                        # A hard-budget tree (best_tree) has no beta: empty in the CSV.
                        "beta": None if budget.abstraction.hard_budget else budget.abstraction.beta,
                        "n_leaves": budget.abstraction.n_leaves,
                        "found": result.found,
                        "length": result.length,
                        "ratio": result.length / optimal if optimal > 0 else (1.0 if result.length == 0 else math.inf),
                        "time_plan_s": time_plan,
                        "time_astar_s": time_astar,
                        "time_ratio": time_plan / time_astar,
                        "preprocessing_s": seconds,
                        "preprocessing_mib": mib,
                    }
                )
            if on_step is not None:
                on_step()
    return rows


def bench_summary(rows: Sequence[dict]) -> list[dict]:
    """Per budget and mode: leaves, cost ratio (median, 95th percentile), time ratio.

    ``time_ratio`` is the planner's median query time over nano-astar's median query time;
    ``speedup`` its inverse.
    """
    summary = []
    for label, mode in dict.fromkeys((row["budget"], row["mode"]) for row in rows):
        chosen = [row for row in rows if row["budget"] == label and row["mode"] == mode]
        ratio = np.array([row["ratio"] for row in chosen])
        time_ratio = float(
            np.median([row["time_plan_s"] for row in chosen]) / np.median([row["time_astar_s"] for row in chosen])
        )
        summary.append(
            {
                "budget": label,
                "mode": mode,
                "beta": chosen[0]["beta"],
                "n_leaves": chosen[0]["n_leaves"],
                "scenarios": len(chosen),
                "found": int(sum(row["found"] for row in chosen)),
                "cost_median": float(np.median(ratio)),
                "cost_p95": float(np.percentile(ratio, 95)),
                "time_plan_median_s": float(np.median([row["time_plan_s"] for row in chosen])),
                "time_astar_median_s": float(np.median([row["time_astar_s"] for row in chosen])),
                "time_ratio": time_ratio,
                "speedup": 1.0 / time_ratio,
                "preprocessing_s": chosen[0]["preprocessing_s"],
                "preprocessing_mib": chosen[0]["preprocessing_mib"],
            }
        )
    return summary


def csv_value(v) -> str:
    """One CSV field of a benchmark or query row: empty for None, ``true``/``false``, floats
    as their repr (``inf`` for infinity, which no path length exceeds).

    >>> [csv_value(v) for v in (None, True, 0.1, float("inf"), 3)]
    ['', 'true', '0.1', 'inf', '3']
    """
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # repr(inf) is "inf"
    return str(v)


def _csv_text(rows: Sequence[dict]) -> str:
    lines = [",".join(BENCH_COLUMNS)]
    lines.extend(",".join(csv_value(row[c]) for c in BENCH_COLUMNS) for row in rows)
    return "\n".join(lines) + "\n"


def speedup_figure(summary: Sequence[dict], title: str):
    """Speed-up over nano-astar against the median cost ratio, one point per budget and mode
    (95th percentile as an error bar), both modes in their own colour."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    for mode, colour, marker in (("fast", "#1f77b4", "o"), ("exact", "#d62728", "s")):
        points = [s for s in summary if s["mode"] == mode]
        if not points:
            continue
        cost = np.array([s["cost_median"] for s in points])
        p95 = np.array([s["cost_p95"] for s in points])
        speedup = np.array([s["speedup"] for s in points])
        axes.errorbar(
            cost,
            speedup,
            xerr=[np.zeros_like(cost), p95 - cost],
            fmt=marker,
            color=colour,
            capsize=3,
            label=f"{mode} (bar to the 95th percentile)",
        )
        for s in points:
            axes.annotate(
                s["budget"], (s["cost_median"], s["speedup"]), fontsize=7, xytext=(3, 3), textcoords="offset points"
            )
    axes.axhline(1.0, color="#888", linewidth=0.8)
    axes.axhline(10.0, color="#888", linewidth=0.8, linestyle=":")
    axes.set_yscale("log")
    axes.set_xlabel("path length / optimal (median)")
    axes.set_ylabel("speed-up over nano-astar (median times)")
    axes.set_title(title)
    axes.legend(fontsize=8)
    return figure


def _cost_figure(summary: Sequence[dict]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    fast = sorted((s for s in summary if s["mode"] == "fast"), key=lambda s: s["n_leaves"])
    leaves = [s["n_leaves"] for s in fast]
    axes.plot(leaves, [s["cost_median"] for s in fast], "o-", color="#1f77b4", label="median")
    axes.plot(leaves, [s["cost_p95"] for s in fast], "s--", color="#ff7f0e", label="95th percentile")
    axes.axhline(1.0, color="#888", linewidth=0.8)
    axes.set_xscale("log")
    axes.set_xlabel("number of leaves |T|")
    axes.set_ylabel("path length / optimal")
    axes.set_title("Fast mode: cost ratio against the number of leaves")
    axes.legend()
    return figure


def write_bench_outputs(out_dir, rows: Sequence[dict], *, title: str, intro: str) -> list[Path]:
    """Write ``plan.csv``, ``speedup.png``, ``cost_ratio.png`` and ``report.html``, all or
    nothing, into the existing folder ``out_dir``. Returns the paths written."""
    out_dir = Path(out_dir)
    summary = bench_summary(rows)
    names = ["plan.csv", "speedup.png", "cost_ratio.png", "report.html"]
    with StagedOutputs() as staged:
        staged.path_for(out_dir / "plan.csv").write_text(_csv_text(rows), encoding="utf-8")
        figure = speedup_figure(summary, f"Speed-up against cost: {title}")
        save_figure(figure, staged.path_for(out_dir / "speedup.png"))
        save_figure(_cost_figure(summary), staged.path_for(out_dir / "cost_ratio.png"))
        staged.path_for(out_dir / "report.html").write_text(_report_html(summary, title, intro), encoding="utf-8")
    return [out_dir / name for name in names]


def _report_html(summary: Sequence[dict], title: str, intro: str) -> str:
    header = (
        "<tr><th>budget</th><th>mode</th><th>beta</th><th>leaves</th><th>scenarios</th><th>found</th>"
        "<th>cost ratio median</th><th>cost ratio p95</th><th>planner median ms</th>"
        "<th>nano-astar median ms</th><th>time ratio</th><th>preprocessing s</th>"
        "<th>preprocessing MiB</th></tr>"
    )
    body = "".join(
        f"<tr><td>{html.escape(s['budget'])}</td><td>{s['mode']}</td>"
        f"<td>{'' if s['beta'] is None else format_beta(s['beta'])}</td><td>{s['n_leaves']}</td>"
        f"<td>{s['scenarios']}</td><td>{s['found']}</td><td>{s['cost_median']:.4f}</td><td>{s['cost_p95']:.4f}</td>"
        f"<td>{s['time_plan_median_s'] * 1e3:.3f}</td><td>{s['time_astar_median_s'] * 1e3:.3f}</td>"
        f"<td>{s['time_ratio']:.3f}</td><td>{s['preprocessing_s']:.3f}</td><td>{s['preprocessing_mib']:.1f}</td></tr>"
        for s in summary
    )
    css = (
        "body{font-family:system-ui,sans-serif;max-width:72rem;margin:1.5rem auto;padding:0 1rem;color:#222}"
        "table{border-collapse:collapse;font-size:.88rem}th,td{border:1px solid #ccc;padding:.2rem .5rem;"
        "text-align:right}th{background:#f3f3f3}img{max-width:34rem;border:1px solid #ddd;margin:.5rem}"
    )
    note = (
        "Cost ratio: path length over the scenario's optimal length. Time ratio: the planner's median "
        "query time over nano-astar's (C++ A*, octile heuristic, same rules), measured in the same run and "
        "interleaved query by query. Preprocessing: the Planner's construction, once per budget (MiB: the "
        "peak of its traced allocations). Every row of the data is in plan.csv."
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{css}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p><table>{header}{body}</table>"
        f"<p>{html.escape(note)}</p>"
        '<img src="speedup.png" alt="speed-up against cost ratio"><img src="cost_ratio.png" alt="cost ratio">'
        '<p><a href="plan.csv">plan.csv</a></p></body></html>\n'
    )
