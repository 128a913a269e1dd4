"""``ibtree view``: the interactive HTML viewer of every optimal tree of a map."""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..export.staging import StagedOutputs
from .options import PRIOR_HELP, load_problem, map_read_options
from .variables import relevant_private_options, several_variable_problem

VIEW_ALGORITHMS = {"qtree": ("qtree",), "greedy": ("greedy",), "both": ("qtree", "greedy")}


@click.command("view")
@click.argument("map_path", metavar="MAP")
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option(
    "--algorithm",
    type=click.Choice(sorted(VIEW_ALGORITHMS)),
    default="both",
    show_default=True,
    help="The beta-path(s) to show; 'both' toggles between Q-tree search and Greedy.",
)
@click.option("--out", "out_path", metavar="VIEW.html", required=True, help="The page to write.")
@relevant_private_options
@map_read_options
def view_command(map_path, prior_text, algorithm, out_path, unknown, depth, relevant, private) -> None:
    """Write an interactive viewer of every optimal tree of MAP (2-D occupancy maps).

    One self-contained HTML file that works offline: a slider over beta that stops at every
    breakpoint of the exact beta-path, the readouts, the information plane and the
    cardinality curve, and the leaf under the pointer (in map-frame metres when the map has a
    frame).
    """
    from ..report.viewer import write_viewer

    started = time.perf_counter()
    if relevant or private:
        problem, frame = several_variable_problem(map_path, relevant, private, prior_text)
    else:
        data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
        frame = data.frame
    with StagedOutputs() as staged:
        write_viewer(
            staged,
            out_path,
            problem,
            algorithms=VIEW_ALGORITHMS[algorithm],
            frame=frame,
            known=problem.known,
            title=f"ibtree viewer: {Path(map_path).name}",
            source=f"p(x) = {prior_text or 'uniform'}",
        )
    size = Path(out_path).stat().st_size
    click.echo(
        f"wrote {out_path} ({size / 2**20:.1f} MiB; grid {'x'.join(map(str, problem.shape))}, "
        f"{algorithm}) in {time.perf_counter() - started:.1f} s"
    )
