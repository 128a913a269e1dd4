"""``ibtree path``: the critical beta of every node (every optimal tree at once), as
``ibtree.path/1`` JSON; chunk by chunk for maps past memory."""

from __future__ import annotations

import click

from ..core.path import beta_path
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..export.path_format import path_document
from ..export.staging import StagedOutputs
from .options import PRIOR_HELP, load_problem, map_read_options
from .solve_chunked import CHUNK_HELP, SCHEDULER_HELP, breakpoint_line, chunked_path_command, chunked_requested
from .variables import relevant_private_options, several_variable_problem

NODES_HELP = (
    "Chunked maps: write every node's critical beta as a new zarr store (one array per level); "
    "the JSON then holds the breakpoints only."
)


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
@click.option("--chunk", "chunk_text", metavar="C", default=None, help=CHUNK_HELP)
@click.option("--scheduler", "scheduler_text", metavar="S", default=None, help=SCHEDULER_HELP)
@click.option("--nodes", "nodes_path", metavar="OUT.zarr", default=None, help=NODES_HELP)
@relevant_private_options
@map_read_options
def path_command(
    map_path,
    algorithm,
    prior_text,
    json_path,
    chunk_text,
    scheduler_text,
    nodes_path,
    unknown,
    depth,
    relevant,
    private,
) -> None:
    """Compute the critical beta of every node of MAP: every optimal tree at once.

    Node t is interior in the tree for beta iff beta > beta*(t). Writes the ibtree.path/1
    JSON (every node's beta*, and every breakpoint with the leaves, I(T;X) and I(T;Y) of
    the tree just above it) and prints a summary. A .zarr map (or any map with --chunk or
    --scheduler) is done chunk by chunk: the JSON holds the breakpoints, and --nodes writes
    every node's beta* to a zarr store. With --relevant NAME=W (and --private NAME=W) a .npz
    of several variables or a MovingAI .map is read as for ``ibtree solve``: the objective
    keeps the relevant variables and hides the private ones, and the JSON names them.
    """
    chunked = chunked_requested(map_path, chunk_text=chunk_text, scheduler_text=scheduler_text, leaves_path=nodes_path)
    if (relevant or private) and chunked:
        raise InputError(f"--relevant/--private: not available for maps solved out of core ({map_path})")
    if chunked:
        chunked_path_command(
            map_path,
            algorithm=algorithm,
            prior_text=prior_text,
            json_path=json_path,
            unknown=unknown,
            depth=depth,
            chunk_text=chunk_text,
            scheduler_text=scheduler_text,
            nodes_path=nodes_path,
        )
        return
    if relevant or private:  # several variables
        problem, _frame = several_variable_problem(map_path, relevant, private, prior_text)
    else:
        _data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
    path = beta_path(problem, algorithm=algorithm)
    with StagedOutputs() as staged:
        staged.write_json(json_path, path_document(path))
    click.echo(f"grid {'x'.join(map(str, problem.shape))} (depth {problem.depth}), algorithm {algorithm}")
    click.echo(breakpoint_line(path.breakpoints))
    if problem.variables is not None:  # each variable's I(T;V) at the last breakpoint
        plane = path.information_plane()
        for variable in problem.variables:
            bits = plane[variable.name]
            top = f"I(T;V) up to {bits[-1]:.6f} bits" if len(bits) else "I(T;V) 0 (the root alone)"
            click.echo(f"{variable.role:<8} {variable.name} (weight {variable.weight:g}): {top}")
