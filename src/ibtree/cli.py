"""The ``ibtree`` command line: parses, calls the public API, prints.

Bad input of any kind (files, values, options) ends with one line on standard error,
``ibtree: error: ...``, and exit status 2; nothing is written.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import click
import numpy as np

from .errors import InputError
from .export import StagedOutputs, geojson_document, path_document, write_abstraction, write_ros_map
from .io import UNKNOWN_POLICIES, MapData, read_array, read_map
from .path import beta_path
from .problem import Problem, gaussian_prior
from .render import STYLES, format_beta, map_image, png_scale, report_file_count, report_run
from .render import summary_records, write_report
from .search import validate_beta
from .sweep import (
    ALGORITHMS,
    PAPER_BETAS,
    PAPER_GAUSSIAN_COV,
    PAPER_GAUSSIAN_MEAN,
    default_map,
    log_beta_grid,
    paper_beta_grid,
)


# -- option parsing ------------------------------------------------------------------------
def parse_beta(text: str) -> float:
    """Parse ``--beta``: a number > 0 or ``inf``.

    >>> parse_beta("100"), parse_beta("inf")
    (100.0, inf)
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--beta: expected a number > 0 or 'inf', got {text!r}") from None
    if math.isnan(value) or value <= 0:
        raise InputError(f"--beta: expected a number > 0 or 'inf', got {text!r}")
    return validate_beta(value)


def parse_max_leaves(text: str) -> int:
    """Parse ``--max-leaves``: an integer >= 1.

    >>> parse_max_leaves("40")
    40
    """
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"--max-leaves: expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise InputError(f"--max-leaves: expected an integer >= 1, got {text!r}")
    return value


def parse_max_bits(text: str) -> float:
    """Parse ``--max-bits``: a number of bits >= 0 (``inf`` allowed).

    >>> parse_max_bits("2.5")
    2.5
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--max-bits: expected a number of bits >= 0, got {text!r}") from None
    if math.isnan(value) or value < 0:
        raise InputError(f"--max-bits: expected a number of bits >= 0, got {text!r}")
    return value


def parse_solve_target(beta_text, max_leaves_text, max_bits_text) -> tuple[str, float]:
    """Exactly one of ``--beta``, ``--max-leaves``, ``--max-bits``: ``(option, value)``.

    >>> parse_solve_target(None, "8", None)
    ('max_leaves', 8)
    """
    given = [
        (name, text)
        for name, text in (("beta", beta_text), ("max_leaves", max_leaves_text), ("max_bits", max_bits_text))
        if text is not None
    ]
    if len(given) != 1:
        raise InputError("solve: give exactly one of --beta, --max-leaves, --max-bits")
    name, text = given[0]
    parse = {"beta": parse_beta, "max_leaves": parse_max_leaves, "max_bits": parse_max_bits}[name]
    return name, parse(text)


def solve_target(problem, algorithm: str, target: tuple[str, float]):
    """The abstraction for ``--beta`` (direct search) or for a budget (from the beta-path)."""
    name, value = target
    if name == "beta":
        return ALGORITHMS[algorithm](problem, value)
    path = beta_path(problem, algorithm=algorithm)
    return path.with_max_leaves(value) if name == "max_leaves" else path.with_max_bits(value)


def parse_prior(text: str | None, shape: tuple[int, ...]) -> np.ndarray | None:
    """Parse ``--prior``: ``uniform``, ``gaussian:M0,M1[,M2]:VAR`` or a ``.npy`` file.

    Gaussian coordinates are cell indices in array axis order (row, column[, slice]); VAR is
    the variance in cells squared (covariance ``VAR * I``).

    >>> parse_prior("uniform", (4, 4)) is None
    True

    With variance 1/2 the centre weighs ``1 / (1 + 4/e + 4/e**2)``:

    >>> round(float(parse_prior("gaussian:1,1:0.5", (3, 3))[1, 1]), 4)
    0.3319
    """
    if text is None or text == "uniform":
        return None
    if text.startswith("gaussian:"):
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(f"--prior: expected gaussian:M0,M1[,M2]:VAR, got {text!r}")
        try:
            mean = [float(v) for v in parts[1].split(",")]
            variance = float(parts[2])
        except ValueError:
            raise InputError(f"--prior: numbers expected in {text!r}") from None
        if len(mean) != len(shape):
            raise InputError(
                f"--prior: the mean has {len(mean)} coordinates but the map has {len(shape)} dimensions"
            )
        if not (math.isfinite(variance) and variance > 0):
            raise InputError(f"--prior: the variance must be a finite number > 0, got {parts[2]!r}")
        return gaussian_prior(shape, mean, variance)
    path = Path(text)
    if path.suffix.lower() != ".npy":
        raise InputError(f"--prior: expected 'uniform', 'gaussian:M0,M1[,M2]:VAR' or a .npy file, got {text!r}")
    try:
        prior = read_array(path)
    except InputError as error:
        raise InputError(f"--prior: {error}") from None
    if prior.shape != tuple(shape):
        raise InputError(f"--prior: {path}: shape {prior.shape} does not match the map's {tuple(shape)}")
    return prior


def load_problem(map_path: str, prior_text: str | None, *, unknown: str = "ignore", depth: int | None = None):
    """Read a map and build its Problem; returns ``(map_data, problem)``.

    ``unknown`` and ``depth`` are the reader options of :func:`map_read_options`.
    """
    data: MapData = read_map(map_path, unknown=unknown, depth=depth)
    return data, build_problem(data, prior_text)


def build_problem(data: MapData, prior_text: str | None):
    """The Problem of a map read already, with the ``--prior`` option applied."""
    prior = parse_prior(prior_text, data.shape)
    return data.to_problem(prior)


UNKNOWN_HELP = (
    "Unknown cells (ROS, OctoMap): 'ignore' gives them p(x) = 0, 'uncertain' p(y=1|x) = 0.5."
)
DEPTH_HELP = "OctoMap only: tree depth to densify at (16 = finest; cells 2**(16-D) * resolution)."


def map_read_options(command):
    """Add the reader options ``--unknown`` and ``--depth`` to a command that reads a MAP.

    The command receives them as ``unknown`` (str) and ``depth`` (int or None); pass both to
    :func:`load_problem`.
    """
    command = click.option("--depth", "depth", type=int, metavar="D", default=None, help=DEPTH_HELP)(command)
    command = click.option(
        "--unknown", "unknown", type=click.Choice(UNKNOWN_POLICIES), default="ignore",
        show_default=True, help=UNKNOWN_HELP,
    )(command)
    return command


def summary_lines(tree) -> list[str]:
    """Human-readable summary of an abstraction (one fact per line)."""
    return [
        f"grid {'x'.join(map(str, tree.shape))} (depth {tree.depth}), algorithm {tree.algorithm}, "
        f"beta {format_beta(tree.beta)}",
        f"leaves  {tree.n_leaves} of {tree.n_cells} cells ({tree.n_leaves / tree.n_cells:.4%})",
        f"I(T;Y)  {tree.I_TY:.6f} bits of I(X;Y) = {tree.I_XY:.6f}"
        + (f" ({tree.I_TY / tree.I_XY:.2%})" if tree.I_XY > 0 else ""),
        f"I(T;X)  {tree.I_TX:.6f} bits of H(X) = {tree.H_X:.6f}",
        f"L       {tree.lagrangian:.6f} bits",
    ]


# -- commands ------------------------------------------------------------------------------
@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ibtree")
def cli() -> None:
    """ibtree: the best multi-resolution abstraction of a map an agent can afford."""


PRIOR_HELP = "uniform (default), gaussian:M0,M1[,M2]:VAR in cell coordinates, or PRIOR.npy"


@cli.command()
@click.argument("map_path", metavar="MAP")
@click.option("--beta", "beta_text", metavar="B", default=None, help="Trade-off beta > 0, or 'inf'.")
@click.option(
    "--max-leaves", "max_leaves_text", metavar="K", default=None,
    help="Instead of --beta: the tree of the largest beta with at most K leaves.",
)
@click.option(
    "--max-bits", "max_bits_text", metavar="R", default=None,
    help="Instead of --beta: the tree of the largest beta with I(T;X) <= R bits.",
)
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the abstraction as JSON.")
@click.option("--png", "png_path", metavar="OUT.png", default=None, help="Render the abstraction as PNG.")
@click.option(
    "--geojson", "geojson_path", metavar="OUT.geojson", default=None,
    help="Write the leaves as GeoJSON polygons in map-frame coordinates (2-D maps).",
)
@click.option(
    "--ros-map", "ros_map_path", metavar="OUT.yaml", default=None,
    help="Write the abstraction at full resolution as a map_server map (YAML + PGM beside it, mode raw).",
)
@map_read_options
@click.option("--verbose", is_flag=True, help="Print the time spent reading, solving and writing.")
def solve(
    map_path, beta_text, max_leaves_text, max_bits_text, algorithm, prior_text, json_path, png_path, geojson_path, ros_map_path,
    unknown, depth, verbose,
) -> None:
    """Find the abstraction of MAP for one beta and print a summary.

    Instead of --beta, --max-leaves K or --max-bits R give the tree of the largest beta within
    that budget (from the exact beta-path); its "beta" is the critical value reached.

    MAP is chosen by extension: .npy (occupancy probabilities), .npz (p_y_given_x of shape
    (*grid, K), optional p_x), a greyscale image (p = 1 - v/255), a ROS map_server .yaml,
    a MovingAI .map or an OctoMap .bt.
    """
    target = parse_solve_target(beta_text, max_leaves_text, max_bits_text)
    start = time.perf_counter()
    data = read_map(map_path, unknown=unknown, depth=depth)
    read_done = time.perf_counter()
    problem = build_problem(data, prior_text)
    tree = solve_target(problem, algorithm, target)
    solve_done = time.perf_counter()
    with StagedOutputs() as staged:
        if json_path:
            write_abstraction(staged, json_path, tree, data.frame)
        if png_path:
            staged.write_indexed_png(png_path, *tree.render_indexed(scale=png_scale(tree.shape)))
        if geojson_path:
            staged.write_json(geojson_path, geojson_document(tree, data.frame))
        if ros_map_path:
            write_ros_map(staged, ros_map_path, tree, data.frame)
    write_done = time.perf_counter()
    for line in summary_lines(tree):
        click.echo(line)
    if verbose:
        reading, solving, writing = read_done - start, solve_done - read_done, write_done - solve_done
        total = write_done - start
        share = (reading + writing) / total if total > 0 else 0.0
        click.echo(
            f"time    read {reading:.3f} s, solve {solving:.3f} s, write {writing:.3f} s "
            f"(reading and writing {share:.0%} of {total:.3f} s)",
            err=True,
        )


@cli.command("path")
@click.argument("map_path", metavar="MAP")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option(
    "--json", "json_path", metavar="OUT.json", required=True,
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
    click.echo(
        f"grid {'x'.join(map(str, problem.shape))} (depth {problem.depth}), algorithm {algorithm}"
    )
    if len(table):
        click.echo(
            f"breakpoints {len(table)}, beta {table.beta[0]:.6g} to {table.beta[-1]:.6g}; "
            f"leaves 1 to {int(table.n_leaves[-1])}, I(T;Y) up to {table.I_TY[-1]:.6f} bits"
        )
    else:
        click.echo("breakpoints 0: the root alone for every beta")


# -- the paper's numerical example: demo and sweep ------------------------------------------
def parse_beta_grid(text: str) -> tuple[float, float, int]:
    """Parse ``--betas LO:HI:N``: N log-spaced betas from LO to HI (finite, 0 < LO < HI).

    >>> parse_beta_grid("1:1e5:61")
    (1.0, 100000.0, 61)
    """
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise InputError(f"--betas: expected LO:HI:N (e.g. 1:1e5:61), got {text!r}") from None
    try:
        log_beta_grid(low, high, count)
    except InputError as error:
        raise InputError(f"--betas {text!r}: {error}") from None
    return low, high, count


def parse_beta_list(text: str, option: str) -> tuple[float, ...]:
    """Parse a comma-separated list of betas (``inf`` allowed), e.g. ``--render 50,100``.

    >>> parse_beta_list("50,100,inf", "--render")
    (50.0, 100.0, inf)
    """
    values = []
    for item in text.split(","):
        try:
            values.append(parse_beta(item.strip()))
        except InputError:
            raise InputError(f"{option}: expected comma-separated betas > 0, got {text!r}") from None
    return tuple(dict.fromkeys(values))


@cli.command()
@click.option("--out", "out_dir", default="ibtree-demo", show_default=True, help="Output folder.")
def demo(out_dir) -> None:
    """Reproduce the paper's numerical example (section 5) on the shipped map.

    Sweeps beta log-spaced from 1 to 1e5 (61 values, plus the paper's 25, 50, 55, 100, 200,
    400, 15000 and inf) with Greedy and Q-tree search, for a uniform p(x) and for the paper's
    Gaussian p(x) (mean row 80, column 63; covariance 10 I; cell coordinates). Writes the
    figures, sweep.csv and report.html into OUT and prints a summary table.
    """
    occupancy = default_map()
    prior = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    betas = paper_beta_grid()
    mean_text = ", ".join(f"{v:g}" for v in PAPER_GAUSSIAN_MEAN)
    uniform_problem = Problem.from_occupancy(occupancy)
    specs = [
        dict(problem=uniform_problem, label="uniform", slug="uniform",
             title="Region-agnostic abstraction: uniform p(x)", render_betas=PAPER_BETAS["uniform"]),
        dict(problem=Problem.from_occupancy(occupancy, prior=prior), label="gaussian", slug="gaussian",
             title=f"Region-specific abstraction: Gaussian p(x), mean [{mean_text}], covariance "
             f"{PAPER_GAUSSIAN_COV:g} I",
             render_betas=PAPER_BETAS["gaussian"], prior=prior, prior_mean=PAPER_GAUSSIAN_MEAN,
             note="The sign of dL(t) = p(t) [JS - H(Pi) / beta] does not depend on the scale of p(t), "
             "only on how t's mass is shared among its children and on what they hold. So where p(x) "
             "is tiny but not zero (about 1e-35 of its peak forty cells from the mean) splits can still "
             "pay for themselves: they appear in the renderings while carrying a negligible share of "
             "I(T;Y). Almost all of the relevant information is resolved near the mean."),
    ]
    intro = (
        "Section 5 of Larsson, Maity and Tsiotras, 'Q-Search Trees', reproduced on the 128 x 128 "
        "occupancy grid shipped with ibtree (the AWS RoboMaker Small House map, 3 x 3 block "
        "averages of its known pixels, unknown blocks p = 0.5; see ibtree/data/README.md). "
        f"Greedy and Q-tree search are run at {betas.size} betas for each prior. Coordinates are "
        "cell indices in array axis order: (row, column), row 0 at the top."
    )
    _sweep_report(out_dir, specs, betas, map_rgb=map_image(np.stack([1.0 - occupancy, occupancy], axis=-1)),
                  title="ibtree demo: the numerical example of Q-Search Trees", intro=intro)


@cli.command("sweep")
@click.argument("map_path", metavar="MAP")
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option("--betas", "betas_text", metavar="LO:HI:N", default="1:1e5:61", show_default=True,
              help="N log-spaced betas from LO to HI (the --render betas and inf are added).")
@click.option("--render", "render_text", metavar="B,B,...", default="50,100,400,15000", show_default=True,
              help="Betas whose trees are rendered and tabulated.")
@click.option("--out", "out_dir", metavar="DIR", required=True, help="Output folder (created if missing).")
@map_read_options
def sweep(map_path, prior_text, betas_text, render_text, out_dir, unknown, depth) -> None:
    """Sweep beta on MAP with Greedy and Q-tree search, as the demo does for its map.

    Writes the figures (map, |T|/|X| and I(T;Y)/I(X;Y) against beta/100, information plane,
    renderings), sweep.csv and report.html into DIR and prints a summary table.
    """
    low, high, count = parse_beta_grid(betas_text)
    render_betas = parse_beta_list(render_text, "--render")
    data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
    betas = log_beta_grid(low, high, count, include=[*render_betas, math.inf])
    label = prior_text or "uniform"
    prior = mean = None
    slug = "uniform"
    if label != "uniform":
        view = tuple(slice(0, s) for s in problem.shape)
        prior = problem.p_x[view]
        slug = "gaussian" if label.startswith("gaussian:") else "prior"
        if slug == "gaussian":
            mean = tuple(float(v) for v in label.split(":")[1].split(","))
    specs = [dict(problem=problem, label=label, slug=slug, title=f"p(x): {label}", render_betas=render_betas,
                  prior=prior, prior_mean=mean)]
    intro = (
        f"Greedy and Q-tree search on {data.source} ({'x'.join(map(str, problem.shape))} cells) at "
        f"{betas.size} betas, p(x) = {label}. Coordinates are cell indices in array axis order."
    )
    _sweep_report(out_dir, specs, betas, map_rgb=map_image(data.conditional, data.p_x),
                  title=f"ibtree sweep: {Path(map_path).name}", intro=intro)


def _sweep_report(out_dir, specs, betas, *, map_rgb, title, intro) -> None:
    """Run :func:`~ibtree.render.report_run` on every spec (its keyword arguments) with a
    progress bar on stderr, write the report, print the summary."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    started = time.perf_counter()
    runs = []
    columns = (TextColumn("{task.description:<24}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as progress:
        for spec in specs:
            task = progress.add_task(f"sweep {spec['slug']}", total=betas.size)
            runs.append(report_run(betas=betas, on_step=lambda _beta, t=task: progress.advance(t), **spec))
        task = progress.add_task("figures and report", total=report_file_count(runs))
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        try:
            written = write_report(out, runs, map_rgb=map_rgb, title=title, intro=intro,
                                   on_file=lambda _name: progress.advance(task))
        except BaseException:
            if created and not any(out.iterdir()):
                out.rmdir()
            raise
    _print_summary([record for run in runs for record in summary_records(run)])
    elapsed = time.perf_counter() - started
    click.echo(f"wrote {len(written)} files to {out} in {elapsed:.1f} s; open {out / 'report.html'}")


def _print_summary(records) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="Greedy and Q-tree search at the rendered betas (bits)")
    for header in ("prior", "algorithm", "beta", "leaves", "|T|/|X|", "I(T;Y)/I(X;Y)", "I(T;X)/H(X)", "L"):
        table.add_column(header, justify="left" if header in ("prior", "algorithm") else "right",
                         overflow="fold")
    previous = None
    for record in sorted(records, key=lambda r: (r["prior"] != "uniform", r["prior"], r["beta"], r["algorithm"])):
        if previous is not None and record["prior"] != previous:
            table.add_section()
        previous = record["prior"]
        table.add_row(
            record["prior"], STYLES[record["algorithm"]]["label"], format_beta(record["beta"]),
            str(record["n_leaves"]), f"{record['leaf_ratio']:.4f}", f"{record['relevant_ratio']:.4f}",
            f"{record['compression_ratio']:.4f}", f"{record['lagrangian']:.5f}",
        )
    Console(width=max(100, Console().width)).print(table)


# -- entry point ---------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> None:
    """Run the CLI; errors become one line on stderr and exit status 2."""
    try:
        cli.main(args=argv, prog_name="ibtree", standalone_mode=False)
    except InputError as error:
        _fail(str(error), 2)
    except click.exceptions.Abort:
        _fail("aborted", 1)
    except click.ClickException as error:
        _fail(error.format_message(), error.exit_code)
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        _fail(f"{where}{error.strerror or error}", 2)
    sys.exit(0)


def _fail(message: str, status: int) -> None:
    text = " ".join(str(message).split())
    click.echo(f"ibtree: error: {text}", err=True)
    sys.exit(status)
