"""``ibtree plan``: a path on an abstraction of a map, refined on the full grid, with its
``ibtree.plan/1`` JSON and its picture; or many queries from a file answered by one
:class:`~ibtree.planning.engine.Planner`."""

from __future__ import annotations

import click

from ..core.budget import best_tree
from ..core.problem import Problem
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..export.plan_format import plan_document
from ..export.staging import StagedOutputs
from ..io.read import read_map
from ..report.figures import format_beta
from ..report.pictures import plan_image
from .options import RISK_HELP, THRESHOLD_HELP, parse_beta, parse_fraction, parse_max_leaves, parse_risk_weight


def parse_cell(text: str, option: str) -> tuple[int, int]:
    """Parse a cell ``R,C`` (row, column) for ``--start`` / ``--goal``.

    >>> parse_cell("3,14", "--start")
    (3, 14)
    """
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise InputError(f"{option}: expected a cell ROW,COLUMN of integers, got {text!r}") from None


QUERY_COLUMNS = ("start_row", "start_col", "goal_row", "goal_col")
#: Columns of ``ibtree plan --queries ... --csv OUT.csv``.
RESULT_COLUMNS = QUERY_COLUMNS + ("found", "length", "optimal", "ratio", "time_s")


def read_queries(path: str):
    """Queries from a MovingAI ``.scen`` file or a CSV ``start_row,start_col,goal_row,goal_col``.

    Returns
    -------
    starts, goals : ndarray of int64, shape (n, 2)
    optimal : ndarray of float64, shape (n,), or None
        The ``.scen`` file's optimal lengths (None for a CSV).
    lines : ndarray of int64, shape (n,)
        Line numbers, for messages.

    Raises
    ------
    InputError
        A missing file, a line without four integers, no query at all.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "queries.csv"
    >>> _ = path.write_text("start_row,start_col,goal_row,goal_col\\n0,0,3,4\\n")
    >>> starts, goals, optimal, lines = read_queries(str(path))
    >>> starts.tolist(), goals.tolist(), optimal, lines.tolist()
    ([[0, 0]], [[3, 4]], None, [2])
    """
    from pathlib import Path

    import numpy as np

    from ..io.scenarios import read_scenarios

    if path.endswith(".scen"):
        scenarios = read_scenarios(path)
        return scenarios.start, scenarios.goal, scenarios.optimal, scenarios.line
    file = Path(path)
    if not file.is_file():
        raise InputError(f"--queries: {path}: no such file")
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or "not UTF-8 text"
        raise InputError(f"--queries: {path}: cannot read ({reason})") from None
    values, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = [field.strip() for field in line.split(",")]
        if not line.strip() or (number == 1 and tuple(fields) == QUERY_COLUMNS):
            continue
        try:
            if len(fields) != 4:
                raise ValueError
            values.append([int(field) for field in fields])
        except ValueError:
            raise InputError(
                f"--queries: {path}: line {number}: expected start_row,start_col,goal_row,goal_col "
                f"(integers), got {line[:60]!r}"
            ) from None
        lines.append(number)
    if not values:
        raise InputError(f"--queries: {path}: no query in the file")
    table = np.array(values, dtype=np.int64)
    return table[:, :2], table[:, 2:], None, np.array(lines, dtype=np.int64)


def _plan_abstraction(problem, algorithm: str, beta: float | None, max_leaves: int | None):
    if max_leaves is not None:
        # A hard budget: the exact best tree within K leaves (the beta-path jumps over most
        # sizes of a binary map, so its tree within K is often the root alone).
        return best_tree(problem, max_leaves=max_leaves).abstraction
    return ALGORITHMS[algorithm](problem, beta)


UNKNOWN_TRAVERSABLE_HELP = "Let the agent cross unknown cells (ROS unknown pixels); by default it may not."


@click.command("plan")
@click.argument("map_path", metavar="MAP")
@click.option("--start", "start_text", metavar="R,C", default=None, help="Start cell (row, column).")
@click.option("--goal", "goal_text", metavar="R,C", default=None, help="Goal cell (row, column).")
@click.option(
    "--queries",
    "queries_path",
    metavar="FILE",
    default=None,
    help="Instead of --start/--goal: many queries, a MovingAI .scen file or a CSV "
    "start_row,start_col,goal_row,goal_col, answered by one ibtree.Planner.",
)
@click.option("--exact", is_flag=True, help="With --queries: shortest paths (default: the fast mode).")
@click.option(
    "--csv",
    "csv_path",
    metavar="OUT.csv",
    default=None,
    help="With --queries: one row per query (found, length, optimal and ratio for a .scen, time).",
)
@click.option("--beta", "beta_text", metavar="B", default=None, help="Trade-off beta > 0, or 'inf' (full resolution).")
@click.option(
    "--max-leaves",
    "max_leaves_text",
    metavar="K",
    default=None,
    help="Instead of --beta: the exact best tree (most I(T;Y)) with at most K leaves.",
)
@click.option(
    "--algorithm",
    type=click.Choice(sorted(ALGORITHMS)),
    default="qtree",
    show_default=True,
    help="The search for --beta (--max-leaves trees are exact).",
)
@click.option("--threshold", "threshold_text", metavar="P", default="0.5", show_default=True, help=THRESHOLD_HELP)
@click.option("--risk-weight", "risk_text", metavar="W", default="0", show_default=True, help=RISK_HELP)
@click.option("--unknown-traversable", is_flag=True, help=UNKNOWN_TRAVERSABLE_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the plan as ibtree.plan/1 JSON.")
@click.option(
    "--png",
    "png_path",
    metavar="OUT.png",
    default=None,
    help="Draw the abstraction with the abstract path and the refined path.",
)
def plan_command(
    map_path,
    start_text,
    goal_text,
    queries_path,
    exact,
    csv_path,
    beta_text,
    max_leaves_text,
    algorithm,
    threshold_text,
    risk_text,
    unknown_traversable,
    json_path,
    png_path,
) -> None:
    """Plan a path on an abstraction of MAP from --start to --goal, refined on the full grid.

    Searches the leaf graph of the abstraction for --beta (or of the exact best tree with at
    most --max-leaves K leaves), then the full-resolution grid inside the corridor of the
    abstract path's leaves and their neighbours (widened, and finally the whole grid, when it
    holds no path). Moves are 8-connected, 1 straight, sqrt(2) diagonal, no corner cutting
    (MovingAI). At --beta inf the path is a shortest one of the full grid. An unreachable goal gives found: false and
    exit status 0.

    With --queries FILE, one ibtree.Planner built on the abstraction answers every query of
    FILE (compiled jump point search on the full grid; --exact for shortest paths, else the
    fast mode, within about 2 % of them), with a progress bar; --csv writes a row per query.
    """
    from ..planning.grid import GridGraph, traversable_cells
    from ..planning.planner import CorridorPlanner

    if queries_path is not None:
        if start_text is not None or goal_text is not None or json_path or png_path:
            raise InputError("plan: --queries replaces --start and --goal, and writes --csv, not --json or --png")
    elif start_text is None or goal_text is None:
        raise InputError("plan: give --start and --goal, or --queries FILE")
    elif exact or csv_path:
        raise InputError("plan: --exact and --csv go with --queries")
    if (beta_text is None) == (max_leaves_text is None):
        raise InputError("plan: give exactly one of --beta, --max-leaves")
    if queries_path is not None:
        beta = parse_beta(beta_text) if beta_text is not None else None
        max_leaves = parse_max_leaves(max_leaves_text) if max_leaves_text is not None else None
        _plan_queries(map_path, queries_path, exact, csv_path, algorithm, beta, max_leaves, unknown_traversable)
        return
    start, goal = parse_cell(start_text, "--start"), parse_cell(goal_text, "--goal")
    beta = parse_beta(beta_text) if beta_text is not None else None
    max_leaves = parse_max_leaves(max_leaves_text) if max_leaves_text is not None else None
    threshold = parse_fraction(threshold_text, "--threshold")
    risk_weight = parse_risk_weight(risk_text)
    data = read_map(map_path)
    grid = GridGraph(traversable_cells(data, unknown_traversable=unknown_traversable))
    grid.check_cell(start, "--start")
    grid.check_cell(goal, "--goal")
    tree = _plan_abstraction(Problem.from_map(data), algorithm, beta, max_leaves)
    result = CorridorPlanner(tree, grid, threshold=threshold, risk_weight=risk_weight).plan(start, goal)
    with StagedOutputs() as staged:
        if json_path:
            staged.write_json(json_path, plan_document(result, tree))
        if png_path:
            staged.write_png(png_path, plan_image(tree, result))
    chosen_by = f"max-leaves {max_leaves}" if max_leaves is not None else f"beta {format_beta(tree.beta)}"
    click.echo(f"grid {'x'.join(map(str, tree.shape))}, {chosen_by}, leaves {tree.n_leaves}")
    if result.found:
        click.echo(
            f"path    {result.cells.shape[0]} cells, length {result.length:.6g}; abstract path "
            f"{result.abstract_leaves.size} leaves, length {result.abstract_length:.6g}"
        )
    else:
        click.echo("path    none: the goal cannot be reached from the start")
    timing = result.timing
    click.echo(f"time    abstract {timing['abstract']:.4f} s, refine {timing['refine']:.4f} s")


def _plan_queries(map_path, queries_path, exact, csv_path, algorithm, beta, max_leaves, unknown_traversable) -> None:
    """``--queries``: every query of the file on one Planner, a progress bar, a summary."""
    import time

    import numpy as np
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..planning.engine import Planner
    from ..planning.grid import GridGraph, traversable_cells

    starts, goals, optimal, lines = read_queries(queries_path)
    data = read_map(map_path)
    grid = GridGraph(traversable_cells(data, unknown_traversable=unknown_traversable))
    for index in range(starts.shape[0]):
        for what, cell in (("start", starts[index]), ("goal", goals[index])):
            try:
                grid.check_cell(cell, what)
            except InputError as error:
                raise InputError(f"--queries: {queries_path}: line {lines[index]}: {error}") from None
    tree = _plan_abstraction(Problem.from_map(data), algorithm, beta, max_leaves)
    began = time.perf_counter()
    planner = Planner(tree, grid)
    built = time.perf_counter() - began
    rows = []
    columns = (TextColumn("{task.description:<12}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as progress:
        task = progress.add_task("plan queries", total=starts.shape[0])
        for index in range(starts.shape[0]):
            began = time.perf_counter()
            result = planner.plan(starts[index], goals[index], exact=exact)
            elapsed = time.perf_counter() - began
            best = None if optimal is None else float(optimal[index])
            rows.append(
                (
                    *starts[index].tolist(),
                    *goals[index].tolist(),
                    result.found,
                    result.length,
                    best,
                    None if best is None or not best > 0 else result.length / best,
                    elapsed,
                )
            )
            progress.advance(task)
    if csv_path:
        with StagedOutputs() as staged:
            staged.path_for(csv_path).write_text(_queries_csv(rows), encoding="utf-8")
    found = sum(row[4] for row in rows)
    times = np.array([row[-1] for row in rows])
    chosen_by = f"max-leaves {max_leaves}" if max_leaves is not None else f"beta {format_beta(tree.beta)}"
    click.echo(
        f"grid {'x'.join(map(str, tree.shape))}, {chosen_by}, leaves {tree.n_leaves}; Planner built in {built:.3f} s"
    )
    click.echo(
        f"queries {len(rows)} ({'exact' if exact else 'fast'}), found {found}; time per query: median "
        f"{np.median(times) * 1e3:.3f} ms, total {times.sum():.3f} s"
    )
    ratios = np.array([row[7] for row in rows if row[7] is not None and row[4]])
    if ratios.size:
        click.echo(
            f"cost ratio against the file's optimal lengths: median {np.median(ratios):.4f}, "
            f"95th percentile {np.percentile(ratios, 95):.4f}, largest {ratios.max():.4f}"
        )


def _queries_csv(rows) -> str:
    from ..report.plan_bench import csv_value

    return "\n".join([",".join(RESULT_COLUMNS), *(",".join(csv_value(v) for v in row) for row in rows)]) + "\n"
