"""``ibtree bench-plan``: MovingAI scenarios planned at every budget, cost and time
against full resolution, with its CSV, figures, report and summary table."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..core.budget import best_tree
from ..core.levels import compute_levels
from ..core.problem import Problem
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..io.read import read_map
from ..report.figures import format_beta
from .options import RISK_HELP, THRESHOLD_HELP, parse_beta_list, parse_fraction, parse_risk_weight


def parse_int_list(text: str, option: str) -> tuple[int, ...]:
    """Parse a comma-separated list of integers >= 1, e.g. ``--max-leaves 500,2000``.

    >>> parse_int_list("500,2000", "--max-leaves")
    (500, 2000)
    """
    try:
        values = tuple(dict.fromkeys(int(item) for item in text.split(",")))
    except ValueError:
        raise InputError(f"{option}: expected comma-separated integers >= 1, got {text!r}") from None
    if not values or min(values) < 1:
        raise InputError(f"{option}: expected comma-separated integers >= 1, got {text!r}")
    return values


@click.command("bench-plan")
@click.argument("scen_path", metavar="SCEN")
@click.option(
    "--map",
    "map_path",
    metavar="MAP",
    default=None,
    help="The map (default: the basename the .scen lines give, beside the .scen).",
)
@click.option("--betas", "betas_text", metavar="B,B,...", default=None, help="Budgets as betas (inf allowed).")
@click.option(
    "--max-leaves",
    "max_leaves_text",
    metavar="K,K,...",
    default=None,
    help="Budgets as leaf counts (the exact best tree within each).",
)
@click.option("--limit", "limit", type=click.IntRange(min=1), default=None, help="Only the first N scenarios.")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--threshold", "threshold_text", metavar="P", default="0.5", show_default=True, help=THRESHOLD_HELP)
@click.option("--risk-weight", "risk_text", metavar="W", default="0", show_default=True, help=RISK_HELP)
@click.option(
    "--repeats",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Every timing is the median of this many interleaved runs.",
)
@click.option("--out", "out_dir", metavar="DIR", required=True, help="Output folder (created if missing).")
def bench_plan_command(
    scen_path, map_path, betas_text, max_leaves_text, limit, algorithm, threshold_text, risk_text, repeats, out_dir
) -> None:
    """Run the MovingAI scenarios of SCEN at every budget: cost and time against full resolution.

    Writes DIR/plan.csv (one row per scenario and budget), cost_ratio.png, time_ratio.png and
    report.html. --max-leaves trees are the exact best trees within K leaves (planned on their
    corridor); --betas trees come from --algorithm. Without --betas or --max-leaves the
    budgets are --max-leaves 1000,4000,16000 and --betas inf. Times are ratios against
    Dijkstra on the whole grid measured in the same run (see the report).
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..io.scenarios import read_scenarios
    from ..planning.grid import GridGraph, traversable_cells
    from ..report.plan_bench import Budget, bench_plan, bench_summary, write_bench_outputs

    threshold = parse_fraction(threshold_text, "--threshold")
    risk_weight = parse_risk_weight(risk_text)
    if betas_text is None and max_leaves_text is None:
        betas, leaf_budgets = (math.inf,), (1000, 4000, 16000)
    else:
        betas = parse_beta_list(betas_text, "--betas") if betas_text is not None else ()
        leaf_budgets = parse_int_list(max_leaves_text, "--max-leaves") if max_leaves_text is not None else ()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    scenarios = read_scenarios(scen_path).head(limit)
    map_file = Path(map_path) if map_path is not None else scenarios.map_path()
    data = read_map(map_file)
    scenarios.check_map(data.shape, str(map_file))
    grid = GridGraph(traversable_cells(data))
    for index in range(len(scenarios)):
        for what, cell in (("start", scenarios.start[index]), ("goal", scenarios.goal[index])):
            try:
                grid.check_cell(cell, what)
            except InputError as error:
                raise InputError(f"{scenarios.path}: line {scenarios.line[index]}: {error}") from None
    problem = Problem.from_map(data)
    budgets = []
    levels = compute_levels(problem) if leaf_budgets else None  # once, for every leaf budget
    for count in leaf_budgets:
        budgets.append(Budget(f"max_leaves={count}", best_tree(levels, max_leaves=count).abstraction))
    for beta in betas:
        budgets.append(Budget(f"beta={format_beta(beta)}", ALGORITHMS[algorithm](problem, beta)))
    columns = (TextColumn("{task.description:<20}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as progress:
        task = progress.add_task("plan scenarios", total=len(scenarios) * len(budgets))
        rows = bench_plan(
            scenarios,
            grid,
            budgets,
            threshold=threshold,
            risk_weight=risk_weight,
            repeats=repeats,
            on_step=lambda: progress.advance(task),
        )
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    intro = (
        f"{len(scenarios)} scenarios of {scenarios.path.name} on {map_file.name} "
        f"({data.shape[0]} x {data.shape[1]} cells), {algorithm} abstractions, leaf threshold {threshold:g}, "
        f"risk weight {risk_weight:g}, {repeats} repeat(s) per timing."
    )
    try:
        written = write_bench_outputs(out, rows, title=f"ibtree bench-plan: {map_file.name}", intro=intro)
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    _print_plan_summary(bench_summary(rows))
    click.echo(f"wrote {len(written)} files to {out}; open {out / 'report.html'}")


def _print_plan_summary(summary) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="Planning on the abstraction against full resolution (same run)")
    for header in ("budget", "leaves", "found", "cost median", "cost p95", "time median", "time vs whole region"):
        table.add_column(header, justify="left" if header == "budget" else "right")
    for s in summary:
        table.add_row(
            s["budget"],
            str(s["n_leaves"]),
            f"{s['found']}/{s['scenarios']}",
            f"{s['cost_median']:.4f}",
            f"{s['cost_p95']:.4f}",
            f"{s['time_median']:.3f}",
            f"{s['time_all_median']:.3f}",
        )
    Console(width=max(100, Console().width)).print(table)
