"""``ibtree solve`` on maps past memory: its options ``--chunk``, ``--scheduler``
and ``--leaves``, the test of whether a solve runs chunked, and the chunked solve itself
(chunk by chunk, serially or on Dask)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import click

from ..errors import InputError
from ..export.staging import StagedOutputs
from .common import summary_lines
from .options import max_cells_option, parse_gaussian, parse_solve_target

CHUNK_HELP = (
    "Chunked (out-of-core) solve: chunk side, a power of two (default 2048 in 2-D, 128 in 3-D). "
    ".zarr maps are always chunked; a GeoTIFF (.tif) is read through rasterio when this or "
    "--scheduler is given (otherwise as a greyscale image)."
)
SCHEDULER_HELP = (
    "Run the chunks on Dask: 'threads', 'processes', or the address of a running "
    "dask.distributed scheduler (tcp://HOST:PORT). Default: in this process, two chunks at a time."
)
LEAVES_HELP = "Chunked solve: write the leaf table (leaves, p_t, p_y_given_t, metrics) as a new zarr store."


def chunked_options(command):
    """Add ``--chunk``, ``--scheduler`` and ``--leaves`` (the chunked solve's options) to ``solve``."""
    command = click.option("--leaves", "leaves_path", metavar="OUT.zarr", default=None, help=LEAVES_HELP)(command)
    command = click.option("--scheduler", "scheduler_text", metavar="S", default=None, help=SCHEDULER_HELP)(command)
    command = click.option("--chunk", "chunk_text", metavar="C", default=None, help=CHUNK_HELP)(command)
    return command


def chunked_requested(map_path, *, chunk_text=None, scheduler_text=None, leaves_path=None) -> bool:
    """True if ``solve`` must run the chunked engine: a ``.zarr`` map, or any chunked option."""
    if Path(map_path).suffix.lower() == ".zarr":
        return True
    return chunk_text is not None or scheduler_text is not None or leaves_path is not None


def parse_chunk(text: str | None) -> int | None:
    """Parse ``--chunk``: a power of two >= 1.

    >>> parse_chunk("1024"), parse_chunk(None)
    (1024, None)
    """
    if text is None:
        return None
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"--chunk: expected a power of two such as 1024, got {text!r}") from None
    if value < 1 or value & (value - 1):
        raise InputError(f"--chunk: expected a power of two such as 1024, got {text!r}")
    return value


def solve_chunked_command(
    map_path,
    *,
    beta_text,
    max_leaves_text,
    max_bits_text,
    algorithm,
    prior_text,
    beta_for_leaves_text=None,
    beta_for_bits_text=None,
    json_path,
    png_path,
    other_outputs,
    unknown,
    depth,
    verbose,
    chunk_text,
    scheduler_text,
    leaves_path,
) -> None:
    """``ibtree solve`` on a chunked map: parse, connect, solve, write, print."""
    from ..io.rasters import open_raster
    from ..scale.path import path_chunked
    from ..scale.schedule import connect_scheduler
    from ..scale.sinks import LeafCollector, PreviewImage, ZarrLeafWriter
    from ..scale.solve import solve_chunked, write_chunked_document
    from ..scale.writers import GeoJsonWriter, RosMapWriter

    name, beta = parse_solve_target(beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text, beta_for_bits_text)
    if name in ("max_leaves", "max_bits"):
        raise InputError(
            "solve: chunked maps take --beta, --beta-for-leaves or --beta-for-bits "
            "(--max-leaves and --max-bits need the in-memory path)"
        )
    side = _check_chunked_options(map_path, prior_text, depth, chunk_text, scheduler_text)
    start = time.perf_counter()
    source = with_prior(open_raster(map_path, unknown=unknown, max_cells=max_cells_option()), prior_text)
    if png_path and len(source.shape) == 1:
        raise InputError("--png: a preview needs a 2-D or 3-D map")
    sinks = []
    if leaves_path:
        sinks.append(ZarrLeafWriter(leaves_path))
    if other_outputs.get("--geojson"):
        sinks.append(GeoJsonWriter(other_outputs["--geojson"], source.frame))
    if other_outputs.get("--ros-map"):
        sinks.append(RosMapWriter(other_outputs["--ros-map"], source))
    for target in (json_path, png_path):
        if target:
            StagedOutputs().path_for(target).unlink()  # checks the folder now, not after the solve
    collector = LeafCollector() if json_path else None
    preview = PreviewImage(PREVIEW_MAX_SIDE) if png_path else None
    sinks += [sink for sink in (collector, preview) if sink is not None]
    client = connect_scheduler(scheduler_text) if scheduler_text and "://" in scheduler_text else None
    try:
        budget = None
        if name != "beta":
            # The budget's beta from the exact chunked path; the solve runs strictly inside the
            # interval of beta that gives that tree (at its end, a breakpoint, a direct search may
            # break the tie either way) and reports the interval's end, as the in-memory path does.
            path = path_chunked(source, algorithm=algorithm, chunk_side=side, scheduler=client or scheduler_text)
            budget = path.beta_for_leaves(beta) if name == "beta_for_leaves" else path.beta_for_bits(beta)
            beta = path.beta_inside(budget)
        solution = solve_chunked(
            source,
            beta,
            algorithm=algorithm,
            chunk_side=side,
            scheduler=client or scheduler_text,
            sink=sinks or [LeafCollector()],
        )
        if budget is not None:
            solution = dataclasses.replace(solution, beta=budget)
    finally:
        if client is not None:
            client.close()
    solve_done = time.perf_counter()
    with StagedOutputs() as staged:
        if json_path:
            write_chunked_document(staged, json_path, solution, source)
        if png_path:
            staged.write_indexed_png(png_path, *preview.image())
    for line in summary_lines(solution):
        click.echo(line)
    click.echo(f"chunks  {solution.n_chunks} of side {solution.chunk_side}, {solution.n_expanded_chunks} expanded")
    if verbose:
        click.echo(
            f"time    solve {solve_done - start:.3f} s, write {time.perf_counter() - solve_done:.3f} s", err=True
        )


#: Longest side in pixels of ``--png`` for chunked maps (a sampled preview, not every cell).
PREVIEW_MAX_SIDE = 2048


def breakpoint_line(table) -> str:
    """The summary line of a path's breakpoints (:class:`~ibtree.core.path.Breakpoints`)."""
    if not len(table):
        return "breakpoints 0: the root alone for every beta"
    return (
        f"breakpoints {len(table)}, beta {table.beta[0]:.6g} to {table.beta[-1]:.6g}; "
        f"leaves 1 to {int(table.n_leaves[-1])}, I(T;Y) up to {table.I_TY[-1]:.6f} bits"
    )


def _check_chunked_options(map_path, prior_text, depth, chunk_text, scheduler_text) -> int:
    """The option checks every chunked command makes before reading anything; the chunk side."""
    from ..scale.schedule import SCHEDULERS, connect_scheduler

    check_chunked_prior(prior_text)
    if depth is not None:
        raise InputError(f"{map_path}: --depth applies to OctoMap .bt files only")
    side = parse_chunk(chunk_text)
    if scheduler_text is not None and scheduler_text not in SCHEDULERS and "://" not in scheduler_text:
        connect_scheduler(scheduler_text)  # raises the one-line error for a bad value
    return side


def _chunked_source(map_path, prior_text, depth, chunk_text, scheduler_text, unknown):
    """Checks shared by the chunked commands; returns ``(source, side, scheduler, client)``."""
    from ..io.rasters import open_raster
    from ..scale.schedule import connect_scheduler

    side = _check_chunked_options(map_path, prior_text, depth, chunk_text, scheduler_text)
    source = with_prior(open_raster(map_path, unknown=unknown, max_cells=max_cells_option()), prior_text)
    client = connect_scheduler(scheduler_text) if scheduler_text and "://" in scheduler_text else None
    return source, side, client or scheduler_text, client


def chunked_path_command(
    map_path, *, algorithm, prior_text, json_path, unknown, depth, chunk_text, scheduler_text, nodes_path
) -> None:
    """``ibtree path`` on a chunked map: the breakpoints as ``ibtree.path/1``, nodes to zarr."""
    from ..scale.path import NodeTableWriter, path_chunked, write_path_curve

    if nodes_path is not None:
        NodeTableWriter(nodes_path)  # checks the target now, not after the passes
    StagedOutputs().path_for(json_path).unlink()
    source, side, scheduler, client = _chunked_source(map_path, prior_text, depth, chunk_text, scheduler_text, unknown)
    try:
        path = path_chunked(source, algorithm=algorithm, chunk_side=side, scheduler=scheduler, node_table=nodes_path)
    finally:
        if client is not None:
            client.close()
    with StagedOutputs() as staged:
        with staged.path_for(json_path).open("wb") as file:
            write_path_curve(path, file)
    click.echo(f"grid {'x'.join(map(str, path.shape))} (depth {path.depth}), algorithm {algorithm}")
    click.echo(breakpoint_line(path.breakpoints))
    click.echo(f"chunks  {path.n_chunks} of side {path.chunk_side}")


def check_chunked_prior(prior_text) -> None:
    """Refuse a ``--prior`` a chunked map cannot take (a ``.npy`` prior is a whole array)."""
    if prior_text not in (None, "uniform") and not prior_text.startswith("gaussian:"):
        raise InputError(
            "--prior: chunked maps take uniform, gaussian:M0,M1[,M2]:VAR[:SIGMAS], or their prior "
            "from the zarr group's 'prior' array"
        )


def with_prior(source, prior_text):
    """``source``, or a :class:`~ibtree.scale.priors.GaussianPriorSource` for ``gaussian:...``.

    >>> import numpy as np
    >>> from ibtree.io.rasters import ArraySource
    >>> with_prior(ArraySource(np.zeros((4, 4))), "gaussian:1,2:3:2").parameters[0]
    (1.0, 2.0)
    """
    if prior_text in (None, "uniform"):
        return source
    from ..scale.priors import GaussianPriorSource

    mean, variance, truncate = parse_gaussian(prior_text, len(source.shape))
    try:
        return GaussianPriorSource(source, mean, variance, truncate=truncate)
    except InputError as error:
        raise InputError(f"--prior {prior_text}: {error}") from None
