"""``ibtree bench-plan``: MovingAI scenarios planned by ``ibtree.Planner`` at every budget,
cost and time against nano-astar in the same run, with its CSV, figures, report and summary
table."""

from __future__ import annotations

from pathlib import Path

import click

from ..core.budget import best_tree
from ..core.levels import compute_levels
from ..core.problem import Problem
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..io.read import read_map
from ..report.figures import format_beta
from .options import parse_beta_list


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
@click.option("--longer-half", is_flag=True, help="Only the longer half of the scenarios (by optimal length).")
@click.option(
    "--every",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Every N-th scenario (after --longer-half).",
)
@click.option("--limit", "limit", type=click.IntRange(min=1), default=None, help="Only the first N scenarios.")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option(
    "--repeats",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Every timing is the median of this many interleaved runs.",
)
@click.option("--out", "out_dir", metavar="DIR", required=True, help="Output folder (created if missing).")
def bench_plan_command(
    scen_path, map_path, betas_text, max_leaves_text, longer_half, every, limit, algorithm, repeats, out_dir
) -> None:
    """Run the MovingAI scenarios of SCEN with ibtree.Planner at every budget, against nano-astar.

    Per budget one Planner is built (its time and memory measured), then for every scenario
    nano-astar (the C++ A* of the bench extra, same MovingAI rules) and the planner in its
    fast and exact modes run interleaved in the same run. Writes DIR/plan.csv (one row per
    scenario, budget and mode), speedup.png (speed-up over nano-astar against the cost
    ratio), cost_ratio.png and report.html. --max-leaves trees are the exact best trees
    within K leaves; --betas trees come from --algorithm. Without --betas or --max-leaves the
    budgets are --max-leaves 1000,4000,16000.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..io.scenarios import read_scenarios
    from ..planning.grid import GridGraph, traversable_cells
    from ..report.plan_bench import (
        MODES,
        Budget,
        bench_plan,
        bench_summary,
        load_astar,
        select_scenarios,
        write_bench_outputs,
    )

    load_astar()  # the competitor installed, before any work
    if betas_text is None and max_leaves_text is None:
        betas, leaf_budgets = (), (1000, 4000, 16000)
    else:
        betas = parse_beta_list(betas_text, "--betas") if betas_text is not None else ()
        leaf_budgets = parse_int_list(max_leaves_text, "--max-leaves") if max_leaves_text is not None else ()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    scenarios = read_scenarios(scen_path)
    scenarios = select_scenarios(scenarios, longer_half=longer_half, every=every).head(limit)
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
        task = progress.add_task("plan scenarios", total=len(scenarios))
        rows = bench_plan(scenarios, grid, budgets, repeats=repeats, on_step=lambda: progress.advance(task))
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    intro = (
        f"{len(scenarios)} scenarios of {scenarios.path.name}{' (the longer half)' if longer_half else ''} on "
        f"{map_file.name} ({data.shape[0]} x {data.shape[1]} cells), {algorithm} abstractions for --betas, "
        f"modes {', '.join(MODES)}, {repeats} repeat(s) per timing."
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

    table = Table(title="ibtree.Planner against nano-astar (same run, interleaved)")
    headers = ("budget", "mode", "leaves", "found", "cost median", "cost p95", "time ratio", "speed-up", "build s")
    for header in headers:
        table.add_column(header, justify="left" if header in ("budget", "mode") else "right")
    for s in summary:
        table.add_row(
            s["budget"],
            s["mode"],
            str(s["n_leaves"]),
            f"{s['found']}/{s['scenarios']}",
            f"{s['cost_median']:.4f}",
            f"{s['cost_p95']:.4f}",
            f"{s['time_ratio']:.3f}",
            f"{s['speedup']:.1f}",
            f"{s['preprocessing_s']:.3f}",
        )
    Console(width=max(100, Console().width)).print(table)
