"""``ibtree path``: the critical beta of every node (every optimal tree at once), as
``ibtree.path/1`` JSON."""

from __future__ import annotations

import click

from ..core.path import beta_path
from ..core.search import ALGORITHMS
from ..export.path_format import path_document
from ..export.staging import StagedOutputs
from .options import PRIOR_HELP, load_problem, map_read_options


@click.command("path")
@click.argument("map_path", metavar="MAP")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option(
    "--json",
    "json_path",
    metavar="OUT.json",
    required=True,
    help="Write the critical beta of every node and every breakpoint as JSON.",
)
@map_read_options
def path_command(map_path, algorithm, prior_text, json_path, unknown, depth) -> None:
    """Compute the critical beta of every node of MAP: every optimal tree at once.

    Node t is interior in the tree for beta iff beta > beta*(t). Writes the ibtree.path/1
    JSON (every node's beta*, and every breakpoint with the leaves, I(T;X) and I(T;Y) of
    the tree just above it) and prints a summary.
    """
    _data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
    path = beta_path(problem, algorithm=algorithm)
    with StagedOutputs() as staged:
        staged.write_json(json_path, path_document(path))
    table = path.breakpoints
    click.echo(f"grid {'x'.join(map(str, problem.shape))} (depth {problem.depth}), algorithm {algorithm}")
    if len(table):
        click.echo(
            f"breakpoints {len(table)}, beta {table.beta[0]:.6g} to {table.beta[-1]:.6g}; "
            f"leaves 1 to {int(table.n_leaves[-1])}, I(T;Y) up to {table.I_TY[-1]:.6f} bits"
        )
    else:
        click.echo("breakpoints 0: the root alone for every beta")
