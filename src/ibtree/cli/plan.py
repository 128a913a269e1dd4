"""``ibtree plan``: a path on an abstraction of a map, refined on the full grid; its
``ibtree.plan/1`` JSON and its picture."""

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


def _plan_abstraction(problem, algorithm: str, beta: float | None, max_leaves: int | None):
    if max_leaves is not None:
        # A hard budget: the exact best tree within K leaves (the beta-path jumps over most
        # sizes of a binary map, so its tree within K is often the root alone).
        return best_tree(problem, max_leaves=max_leaves).abstraction
    return ALGORITHMS[algorithm](problem, beta)


UNKNOWN_TRAVERSABLE_HELP = "Let the agent cross unknown cells (ROS unknown pixels); by default it may not."


@click.command("plan")
@click.argument("map_path", metavar="MAP")
@click.option("--start", "start_text", metavar="R,C", required=True, help="Start cell (row, column).")
@click.option("--goal", "goal_text", metavar="R,C", required=True, help="Goal cell (row, column).")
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
    """
    from ..planning.grid import GridGraph, traversable_cells
    from ..planning.planner import Planner

    start, goal = parse_cell(start_text, "--start"), parse_cell(goal_text, "--goal")
    if (beta_text is None) == (max_leaves_text is None):
        raise InputError("plan: give exactly one of --beta, --max-leaves")
    beta = parse_beta(beta_text) if beta_text is not None else None
    max_leaves = parse_max_leaves(max_leaves_text) if max_leaves_text is not None else None
    threshold = parse_fraction(threshold_text, "--threshold")
    risk_weight = parse_risk_weight(risk_text)
    data = read_map(map_path)
    grid = GridGraph(traversable_cells(data, unknown_traversable=unknown_traversable))
    grid.check_cell(start, "--start")
    grid.check_cell(goal, "--goal")
    tree = _plan_abstraction(Problem.from_map(data), algorithm, beta, max_leaves)
    result = Planner(tree, grid, threshold=threshold, risk_weight=risk_weight).plan(start, goal)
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
