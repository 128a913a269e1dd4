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

from .budget import best_tree
from .errors import InputError
from .export import IMAGE_FORMATS, StagedOutputs, geojson_document, path_document, write_abstraction, write_ros_map
from .io import UNKNOWN_POLICIES, MapData, read_array, read_map
from .levels import compute_levels
from .path import beta_path
from .problem import Problem, gaussian_prior
from .render import STYLES, format_beta, image_scale, map_image, png_scale, report_file_count, report_run
from .render import summary_records, write_report
from .search import validate_beta
from .sweep import (
    ALGORITHMS,
    DEMO_TRUNCATION,
    PAPER_BETAS,
    PAPER_GAUSSIAN_COV,
    PAPER_GAUSSIAN_MEAN,
    default_map,
    log_beta_grid,
    paper_beta_grid,
)


# -- option parsing ------------------------------------------------------------------------
#: Spellings of infinity that float() accepts; any other text that gives inf overflowed.
_INFINITY_WORDS = ("inf", "infinity")


def parse_number(text: str, option: str, expected: str) -> float:
    """``float(text)``, refusing a finite number too large for float64 (``1e400``).

    Python's ``float("1e400")`` is ``inf``: a user who typed a (very large) finite number
    would silently get the tree of ``beta = inf``. Only ``inf`` / ``infinity`` give inf.

    >>> parse_number("1e308", "--beta", "a number"), parse_number("+Infinity", "--beta", "a number")
    (1e+308, inf)
    >>> parse_number("1e400", "--beta", "a number")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: --beta: 1e400 is too large for a float64 (at most 1.8e308); write 'inf' for no limit
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{option}: expected {expected}, got {text!r}") from None
    if math.isinf(value) and text.strip().lower().lstrip("+-") not in _INFINITY_WORDS:
        raise InputError(
            f"{option}: {text.strip()} is too large for a float64 (at most 1.8e308); write 'inf' for no limit"
        )
    return value


def parse_beta(text: str) -> float:
    """Parse ``--beta``: a number > 0 or ``inf``.

    >>> parse_beta("100"), parse_beta("inf")
    (100.0, inf)
    """
    value = parse_number(text, "--beta", "a number > 0 or 'inf'")
    if math.isnan(value) or value <= 0:
        raise InputError(f"--beta: expected a number > 0 or 'inf', got {text!r}")
    return validate_beta(value)


def parse_max_leaves(text: str, option: str = "--max-leaves") -> int:
    """Parse ``--max-leaves``: an integer >= 1.

    >>> parse_max_leaves("40")
    40
    """
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"{option}: expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise InputError(f"{option}: expected an integer >= 1, got {text!r}")
    return value


def parse_max_bits(text: str, option: str = "--max-bits") -> float:
    """Parse ``--max-bits``: a number of bits >= 0 (``inf`` allowed).

    >>> parse_max_bits("2.5")
    2.5
    """
    value = parse_number(text, option, "a number of bits >= 0")
    if math.isnan(value) or value < 0:
        raise InputError(f"{option}: expected a number of bits >= 0, got {text!r}")
    return value


#: The options of ``solve`` that pick its tree, with their parsers' names.
SOLVE_TARGETS = ("beta", "max_leaves", "max_bits", "beta_for_leaves", "beta_for_bits")


def parse_solve_target(beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text=None,
                       beta_for_bits_text=None) -> tuple[str, float]:
    """Exactly one of ``--beta``, ``--max-leaves``, ``--max-bits``, ``--beta-for-leaves``,
    ``--beta-for-bits``: ``(option, value)``.

    >>> parse_solve_target(None, "8", None)
    ('max_leaves', 8)
    >>> parse_solve_target(None, None, None, None, "2.5")
    ('beta_for_bits', 2.5)
    """
    texts = (beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text, beta_for_bits_text)
    given = [(name, text) for name, text in zip(SOLVE_TARGETS, texts) if text is not None]
    if len(given) != 1:
        raise InputError(
            "solve: give exactly one of --beta, --max-leaves, --max-bits, --beta-for-leaves, --beta-for-bits"
        )
    name, text = given[0]
    option = "--" + name.replace("_", "-")
    if name == "beta":
        return name, parse_beta(text)
    parse = parse_max_leaves if name in ("max_leaves", "beta_for_leaves") else parse_max_bits
    return name, parse(text, option)


def solve_with_path(problem, algorithm: str, target: tuple[str, float], *, exact: bool = False):
    """:func:`solve_target` and the beta-path when one was computed: ``(tree, path or None)``."""
    name, value = target
    if name in ("beta", "max_leaves", "max_bits"):
        return solve_target(problem, algorithm, target, exact=exact), None
    path = beta_path(problem, algorithm=algorithm)
    tree = path.with_max_leaves(value) if name == "beta_for_leaves" else path.with_max_bits(value)
    return tree, path


def first_split_hint(tree, path, target: tuple[str, float]) -> str | None:
    """A line saying where the tree would change, when the result is suspiciously small.

    For the root alone (on a map of more than one cell): the first breakpoint of the
    beta-path, the beta above which the root splits, and the leaves there. For a budget the
    tree uses less than half of: the next breakpoint (the split that would break the budget).
    None when neither applies.

    >>> import ibtree
    >>> problem = ibtree.Problem.from_occupancy([0.0, 0.0, 0.2, 1.0])
    >>> path = ibtree.beta_path(problem)
    >>> first_split_hint(path.at(1.0), path, ("beta", 1.0))
    'hint    the root alone: the first split is at beta = 2.14038 (3 leaves above it); try a larger --beta'
    """
    table = path.breakpoints
    if tree.n_leaves == 1 and tree.n_cells > 1:
        if not len(table):
            return "hint    the root alone for every beta: no split of this map carries relevant information"
        name, value = target
        advice = "try a larger --beta" if name == "beta" else "over the budget"
        return (
            f"hint    the root alone: the first split is at beta = {table.beta[0]:.6g} "
            f"({int(table.n_leaves[0])} leaves above it); {advice}"
        )
    name, value = target
    if name not in ("beta_for_leaves", "beta_for_bits"):
        return None
    used = tree.n_leaves if name == "beta_for_leaves" else tree.I_TX
    if not used * 2 <= value:
        return None
    following = int(np.searchsorted(table.beta, tree.beta, side="left"))
    if following >= len(table) or math.isinf(tree.beta):
        return None
    return (
        f"hint    the budget is far from used: the next split, at beta = {table.beta[following]:.6g}, "
        f"gives {int(table.n_leaves[following])} leaves and I(T;X) = {table.I_TX[following]:.6f} bits"
    )


def check_image_target(path: str) -> str:
    """The Pillow format for ``--png PATH`` from its extension, or :class:`InputError`.

    >>> check_image_target("out.png"), check_image_target("OUT.TIF")
    ('PNG', 'TIFF')
    >>> check_image_target("out.jpg")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: --png out.jpg: cannot write '.jpg' images (JPEG is lossy: it blurs leaf borders and shifts colours); use one of .bmp, .gif, .png, .tif, .tiff, .webp
    """
    suffix = Path(path).suffix.lower()
    if suffix in IMAGE_FORMATS:
        return IMAGE_FORMATS[suffix]
    why = " (JPEG is lossy: it blurs leaf borders and shifts colours)" if suffix in (".jpg", ".jpeg", ".jpe") else ""
    raise InputError(
        f"--png {path}: cannot write {suffix or '(no extension)'!r} images{why}; use one of "
        f"{', '.join(sorted(IMAGE_FORMATS))}"
    )


def parse_scale(text: str | None, shape: tuple[int, ...]) -> int:
    """``--scale N`` (pixels per cell, an integer >= 1) or, when omitted, the default that
    makes the image's long side at least 1024 pixels (:func:`~ibtree.render.image_scale`).

    >>> parse_scale(None, (257, 256)), parse_scale("2", (257, 256))
    (4, 2)
    """
    if text is None:
        return image_scale(shape)
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"--scale: expected an integer >= 1 (pixels per cell), got {text!r}") from None
    if value < 1:
        raise InputError(f"--scale: expected an integer >= 1 (pixels per cell), got {text!r}")
    rows, columns = (1, shape[0]) if len(shape) == 1 else shape[:2]
    if rows * columns * value * value > MAX_IMAGE_PIXELS:
        raise InputError(
            f"--scale {value}: a {rows * value} x {columns * value} image is over "
            f"{MAX_IMAGE_PIXELS:,} pixels; use a smaller --scale"
        )
    return value


#: Largest image ``--png`` writes (pixels); larger ones would take gigabytes to encode.
MAX_IMAGE_PIXELS = 1 << 28
def solve_target(problem, algorithm: str, target: tuple[str, float], *, exact: bool = False):
    """The tree for ``--beta`` (direct search), a hard budget (:func:`~ibtree.best_tree`, a
    :class:`~ibtree.budget.BudgetResult`) or the beta-path's largest beta within a budget."""
    name, value = target
    if name == "beta":
        return ALGORITHMS[algorithm](problem, value)
    if name == "max_leaves":
        return best_tree(problem, max_leaves=value)
    if name == "max_bits":
        return best_tree(problem, max_bits=value, exact=exact)
    path = beta_path(problem, algorithm=algorithm)
    return path.with_max_leaves(value) if name == "beta_for_leaves" else path.with_max_bits(value)


def budget_lines(result) -> list[str]:
    """What a hard-budget solve adds to the summary: the budget, the bound and the gap."""
    if result.budget == "max_leaves":
        return [f"budget  at most {int(result.limit)} leaves: optimal (exact dynamic program)"]
    how = "HiGHS MILP" if result.method == "milp" else "Lagrangian bound of the beta-path hull"
    verdict = "optimal" if result.optimal else f"gap {result.gap:.6f} bits"
    return [
        f"budget  I(T;X) <= {result.limit:g} bits: upper bound {result.upper_bound:.6f} bits "
        f"({how}), {verdict}"
    ]


def parse_prior(text: str | None, shape: tuple[int, ...]) -> np.ndarray | None:
    """Parse ``--prior``: ``uniform``, ``gaussian:M0,M1[,M2]:VAR[:SIGMAS]`` or a ``.npy`` file.

    Gaussian coordinates are cell indices in array axis order (row, column[, slice]); VAR is
    the variance in cells squared (covariance ``VAR * I``). With ``:SIGMAS`` the prior is
    truncated: zero beyond SIGMAS standard deviations (``gaussian:80,63:10:3``).

    >>> parse_prior("uniform", (4, 4)) is None
    True

    With variance 1/2 the centre weighs ``1 / (1 + 4/e + 4/e**2)``:

    >>> round(float(parse_prior("gaussian:1,1:0.5", (3, 3))[1, 1]), 4)
    0.3319

    Truncated at 1.5 standard deviations (1.06 cells): the centre and its four neighbours.

    >>> int((parse_prior("gaussian:1,1:0.5:1.5", (3, 3)) > 0).sum())
    5
    """
    if text is None or text == "uniform":
        return None
    if text.startswith("gaussian:"):
        parts = text.split(":")
        if len(parts) not in (3, 4):
            raise InputError(f"--prior: expected gaussian:M0,M1[,M2]:VAR[:SIGMAS], got {text!r}")
        try:
            mean = [parse_number(v, "--prior", "numbers") for v in parts[1].split(",")]
            variance = parse_number(parts[2], "--prior", "numbers")
            truncate = parse_number(parts[3], "--prior", "numbers") if len(parts) == 4 else None
        except InputError as error:
            if "too large" in str(error):
                raise
            raise InputError(f"--prior: numbers expected in {text!r}") from None
        if len(mean) != len(shape):
            raise InputError(
                f"--prior: the mean has {len(mean)} coordinates but the map has {len(shape)} dimensions"
            )
        if not (math.isfinite(variance) and variance > 0):
            raise InputError(f"--prior: the variance must be a finite number > 0, got {parts[2]!r}")
        if truncate is not None and not (math.isfinite(truncate) and truncate > 0):
            raise InputError(f"--prior: the truncation must be a finite number > 0 of standard deviations, got {parts[3]!r}")
        try:
            return gaussian_prior(shape, mean, variance, truncate=truncate)
        except InputError as error:
            raise InputError(f"--prior {text}: {error}") from None
    path = Path(text)
    if path.suffix.lower() != ".npy":
        raise InputError(f"--prior: expected 'uniform', 'gaussian:M0,M1[,M2]:VAR[:SIGMAS]' or a .npy file, got {text!r}")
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
    chooser = (
        "best tree within a budget (no beta)" if tree.algorithm == "budget"
        else f"algorithm {tree.algorithm}, beta {format_beta(tree.beta)}"
    )
    return [
        f"grid {'x'.join(map(str, tree.shape))} (depth {tree.depth}), {chooser}",
        f"leaves  {tree.n_leaves} of {tree.n_cells} cells ({tree.n_leaves / tree.n_cells:.4%})",
        f"I(T;Y)  {tree.I_TY:.6f} bits of I(X;Y) = {tree.I_XY:.6f}"
        + (f" ({tree.I_TY / tree.I_XY:.2%})" if tree.I_XY > 0 else ""),
        f"I(T;X)  {tree.I_TX:.6f} bits of H(X) = {tree.H_X:.6f}",
        f"L       {tree.lagrangian:.6f} bits",
    ]


# -- out-of-core maps: the options of the chunked solve (issue 11b) -------------------------
CHUNK_HELP = (
    "Chunked (out-of-core) solve: chunk side, a power of two (default 2048 in 2-D, 128 in 3-D). "
    ".zarr maps are always chunked; a GeoTIFF (.tif) is read through rasterio when this or "
    "--scheduler is given (otherwise as a greyscale image)."
)
SCHEDULER_HELP = (
    "Run the chunks on Dask: 'threads', 'processes', or the address of a running "
    "dask.distributed scheduler (tcp://HOST:PORT). Default: one after the other in this process."
)
LEAVES_HELP = "Chunked solve: write the leaf table (leaves, p_t, p_y_given_t, metrics) as a new zarr store."


def chunked_options(command):
    """Add ``--chunk``, ``--scheduler`` and ``--leaves`` (the chunked solve's options) to ``solve``."""
    command = click.option("--leaves", "leaves_path", metavar="OUT.zarr", default=None, help=LEAVES_HELP)(command)
    command = click.option("--scheduler", "scheduler_text", metavar="S", default=None, help=SCHEDULER_HELP)(command)
    command = click.option("--chunk", "chunk_text", metavar="C", default=None, help=CHUNK_HELP)(command)
    return command


# -- commands ------------------------------------------------------------------------------
@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ibtree")
def cli() -> None:
    """ibtree: the best multi-resolution abstraction of a map an agent can afford."""


PRIOR_HELP = (
    "uniform (default), gaussian:M0,M1[,M2]:VAR in cell coordinates (add :SIGMAS to make it "
    "zero beyond SIGMAS standard deviations), or PRIOR.npy"
)


@cli.command()
@click.argument("map_path", metavar="MAP")
@click.option("--beta", "beta_text", metavar="B", default=None, help="Trade-off beta > 0, or 'inf'.")
@click.option(
    "--max-leaves", "max_leaves_text", metavar="K", default=None,
    help="Instead of --beta: the tree with the most I(T;Y) among those with at most K leaves (exact).",
)
@click.option(
    "--max-bits", "max_bits_text", metavar="R", default=None,
    help="Instead of --beta: a tree with I(T;X) <= R bits, with an upper bound on the best I(T;Y) and the gap.",
)
@click.option("--exact", is_flag=True, help="With --max-bits: solve exactly with HiGHS (small maps).")
@click.option(
    "--beta-for-leaves", "beta_for_leaves_text", metavar="K", default=None,
    help="Instead of --beta: the beta-path tree of the largest beta with at most K leaves.",
)
@click.option(
    "--beta-for-bits", "beta_for_bits_text", metavar="R", default=None,
    help="Instead of --beta: the beta-path tree of the largest beta with I(T;X) <= R bits.",
)
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default=None,
              help="Search for --beta and the beta-path options  [default: qtree].")
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the abstraction as JSON.")
@click.option(
    "--png", "png_path", metavar="OUT.png", default=None,
    help="Render the abstraction as an image; the format follows the extension (.png, .gif, .bmp, .tif, .webp).",
)
@click.option(
    "--scale", "scale_text", metavar="N", default=None,
    help="Pixels per cell edge for --png (default: the long side at least 1024 pixels).",
)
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
@chunked_options
def solve(
    map_path, beta_text, max_leaves_text, max_bits_text, exact, beta_for_leaves_text, beta_for_bits_text,
    algorithm, prior_text, json_path, png_path, scale_text, geojson_path, ros_map_path, unknown, depth, verbose,
    **chunked,
) -> None:
    """Find the abstraction of MAP for one beta and print a summary.

    Instead of --beta, --max-leaves K gives the tree with the most relevant information among
    those with at most K leaves (exact), and --max-bits R a tree with I(T;X) <= R bits, an
    upper bound on the best I(T;Y) and the gap (exactly with --exact, through HiGHS). Their
    JSON has "beta" null. --beta-for-leaves K and --beta-for-bits R give the tree of the
    largest beta within that budget (from the exact beta-path); its "beta" is the critical
    value reached.

    MAP is chosen by extension: .npy (occupancy probabilities), .npz (p_y_given_x of shape
    (*grid, K), optional p_x), a greyscale image (p = 1 - v/255), a ROS map_server .yaml,
    a MovingAI .map or an OctoMap .bt. A .zarr store (or a GeoTIFF with --chunk or
    --scheduler) is solved chunk by chunk, out of core (see --chunk, --scheduler, --leaves).
    """
    # -- out-of-core maps (issue 11b): .zarr, or GeoTIFF with --chunk / --scheduler ----------
    if chunked_requested(map_path, **chunked):
        for option, given in (("--exact", exact), ("--beta-for-leaves", beta_for_leaves_text),
                              ("--beta-for-bits", beta_for_bits_text), ("--scale", scale_text)):
            if given:
                raise InputError(f"{option}: not available for maps solved out of core ({map_path})")
        solve_chunked_command(
            map_path, beta_text=beta_text, max_leaves_text=max_leaves_text, max_bits_text=max_bits_text,
            algorithm=algorithm or "qtree", prior_text=prior_text, json_path=json_path, png_path=png_path,
            other_outputs={"--geojson": geojson_path, "--ros-map": ros_map_path},
            unknown=unknown, depth=depth, verbose=verbose, **chunked,
        )
        return
    # -- end of the out-of-core block ------------------------------------------------------------
    target = parse_solve_target(beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text, beta_for_bits_text)
    image_format = check_image_target(png_path) if png_path else None
    if exact and target[0] != "max_bits":
        raise InputError("--exact: only with --max-bits")
    if algorithm is not None and target[0] in ("max_leaves", "max_bits"):
        raise InputError(f"--algorithm: not with --{target[0].replace('_', '-')} (the best tree is searched over all pruned trees)")
    algorithm = algorithm or "qtree"
    start = time.perf_counter()
    data = read_map(map_path, unknown=unknown, depth=depth)
    read_done = time.perf_counter()
    problem = build_problem(data, prior_text)
    scale = parse_scale(scale_text, problem.shape) if png_path else 1
    levels = compute_levels(problem)
    tree, path = solve_with_path(levels, algorithm, target, exact=exact)
    budget = None
    if target[0] in ("max_leaves", "max_bits"):
        budget, tree = tree, tree.abstraction
    if data.frame is not None:
        tree = tree.with_frame(data.frame)
    solve_done = time.perf_counter()
    with StagedOutputs() as staged:
        if json_path:
            extra = None
            if budget is not None and budget.budget == "max_bits":
                extra = {"upper_bound": budget.upper_bound, "gap": budget.gap}
            write_abstraction(staged, json_path, tree, extra_metrics=extra)
        if png_path:
            staged.write_indexed_image(png_path, *tree.render_indexed(scale=scale), image_format=image_format)
        if geojson_path:
            staged.write_json(geojson_path, geojson_document(tree))
        if ros_map_path:
            write_ros_map(staged, ros_map_path, tree)
    write_done = time.perf_counter()
    for line in summary_lines(tree) + (budget_lines(budget) if budget is not None else []):
        click.echo(line)
    if tree.n_leaves == 1 and tree.n_cells > 1 and path is None:
        path = beta_path(levels, algorithm=algorithm)  # only now: where does the root split?
    hint = None if path is None else first_split_hint(tree, path, target)
    if hint:
        click.echo(hint)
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


# -- the interactive viewer ------------------------------------------------------------------
VIEW_ALGORITHMS = {"qtree": ("qtree",), "greedy": ("greedy",), "both": ("qtree", "greedy")}


@cli.command("view")
@click.argument("map_path", metavar="MAP")
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option(
    "--algorithm", type=click.Choice(sorted(VIEW_ALGORITHMS)), default="both", show_default=True,
    help="The beta-path(s) to show; 'both' toggles between Q-tree search and Greedy.",
)
@click.option("--out", "out_path", metavar="VIEW.html", required=True, help="The page to write.")
@map_read_options
def view_command(map_path, prior_text, algorithm, out_path, unknown, depth) -> None:
    """Write an interactive viewer of every optimal tree of MAP (2-D occupancy maps).

    One self-contained HTML file that works offline: a slider over beta that stops at every
    breakpoint of the exact beta-path, the readouts, the information plane and the
    cardinality curve, and the leaf under the pointer (in map-frame metres when the map has a
    frame).
    """
    from .viewer import write_viewer

    started = time.perf_counter()
    data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
    with StagedOutputs() as staged:
        write_viewer(
            staged, out_path, problem, algorithms=VIEW_ALGORITHMS[algorithm], frame=data.frame,
            known=problem.known, title=f"ibtree viewer: {Path(map_path).name}",
            source=f"p(x) = {prior_text or 'uniform'}",
        )
    size = Path(out_path).stat().st_size
    click.echo(
        f"wrote {out_path} ({size / 2**20:.1f} MiB; grid {'x'.join(map(str, problem.shape))}, "
        f"{algorithm}) in {time.perf_counter() - started:.1f} s"
    )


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
        low = parse_number(parts[0], "--betas", "LO:HI:N (e.g. 1:1e5:61)")
        high = parse_number(parts[1], "--betas", "LO:HI:N (e.g. 1:1e5:61)")
        count = int(parts[2])
    except InputError:
        raise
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
        except InputError as error:
            if "too large" in str(error):
                raise InputError(f"{option}: {str(error).removeprefix('--beta: ')}") from None
            raise InputError(f"{option}: expected comma-separated betas > 0, got {text!r}") from None
    return tuple(dict.fromkeys(values))


@cli.command()
@click.option("--out", "out_dir", default="ibtree-demo", show_default=True, help="Output folder.")
def demo(out_dir) -> None:
    """Reproduce the paper's numerical example (section 5) on the shipped map.

    Sweeps beta log-spaced from 1 to 1e5 (61 values, plus the paper's 25, 50, 55, 100, 200,
    400, 15000 and inf) with Greedy and Q-tree search, for a uniform p(x), for the paper's
    Gaussian p(x) (mean row 80, column 63; covariance 10 I; cell coordinates) and for the same
    Gaussian truncated to zero beyond 3 standard deviations. Writes the figures, sweep.csv and
    report.html into OUT and prints a summary table.
    """
    occupancy = default_map()
    prior = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV)
    truncated = gaussian_prior(occupancy.shape, PAPER_GAUSSIAN_MEAN, PAPER_GAUSSIAN_COV, truncate=DEMO_TRUNCATION)
    betas = paper_beta_grid()
    mean_text = ", ".join(f"{v:g}" for v in PAPER_GAUSSIAN_MEAN)
    uniform_problem = Problem.from_occupancy(occupancy)
    radius = DEMO_TRUNCATION * math.sqrt(PAPER_GAUSSIAN_COV)
    specs = [
        dict(problem=uniform_problem, label="uniform", slug="uniform",
             title="Region-agnostic abstraction: uniform p(x)", render_betas=PAPER_BETAS["uniform"]),
        dict(problem=Problem.from_occupancy(occupancy, prior=prior), label="gaussian", slug="gaussian",
             title=f"Region-specific abstraction: Gaussian p(x), mean [{mean_text}], covariance "
             f"{PAPER_GAUSSIAN_COV:g} I",
             render_betas=PAPER_BETAS["gaussian"], prior=prior, prior_mean=PAPER_GAUSSIAN_MEAN,
             note="This is the exact Gaussian, computed in log space: p(x) is positive at every cell (about "
             f"1e-35 of its peak forty cells from the mean, {prior.min() / prior.max():.0e} at the farthest "
             "corner). The sign of dL(t) = "
             "p(t) [JS - H(Pi) / beta] does not depend on the scale of p(t), only on how t's mass is shared "
             "among its children and on what they hold. So where p(x) is tiny but not zero splits can still "
             "pay for themselves: they appear in the renderings far from the mean while carrying a "
             "negligible share of I(T;Y). Almost all of the relevant information is resolved near the mean. "
             "The truncated prior below is the one that looks like the paper's figures."),
        dict(problem=Problem.from_occupancy(occupancy, prior=truncated), label="gaussian_truncated",
             slug="gaussian_truncated",
             title=f"Region-specific abstraction: the same Gaussian, zero beyond {DEMO_TRUNCATION:g} standard "
             f"deviations ({radius:.1f} cells)",
             render_betas=PAPER_BETAS["gaussian"], prior=truncated, prior_mean=PAPER_GAUSSIAN_MEAN,
             note=f"Here p(x) = 0 exactly beyond {DEMO_TRUNCATION:g} standard deviations of the mean "
             f"(gaussian:{','.join(f'{v:g}' for v in PAPER_GAUSSIAN_MEAN)}:{PAPER_GAUSSIAN_COV:g}:"
             f"{DEMO_TRUNCATION:g} on the command line). A node without mass has a(t) = b(t) = 0, so it is "
             "never split: the tree refines only where p(x) > 0 and stays coarse everywhere else, which is "
             "the paper's look ('the algorithm refines only regions for which p(x) > 0'). The two priors "
             f"differ only in the cells beyond the cut-off, which hold {prior[truncated == 0].sum():.1%} of "
             "the exact prior's mass, each below exp(-4.5) = 1.1% of its peak; compare the leaf counts in the "
             "two tables: the exact prior's trees keep growing with beta through splits far from the mean, "
             "the truncated prior's stop once the disc around the mean is resolved. Cells outside the "
             "cut-off are still known (the map observed them): they are drawn with their leaf's mean "
             "occupancy, not as unknown."),
    ]
    intro = (
        "Section 5 of Larsson, Maity and Tsiotras, 'Q-Search Trees', reproduced on the 128 x 128 "
        "occupancy grid shipped with ibtree (the AWS RoboMaker Small House map, 3 x 3 block "
        "averages of its known pixels, unknown blocks p = 0.5; see ibtree/data/README.md). "
        f"Greedy and Q-tree search are run at {betas.size} betas for each prior. Coordinates are "
        "cell indices in array axis order: (row, column), row 0 at the top."
    )
    _sweep_report(out_dir, specs, betas, map_rgb=map_image(np.stack([1.0 - occupancy, occupancy], axis=-1)),
                  title="ibtree demo: the numerical example of Q-Search Trees", intro=intro,
                  viewers=_demo_viewers(specs))


def _demo_viewers(specs) -> list[tuple[str, str, str]]:
    """The viewer page of each demo prior, both algorithms: ``(file name, caption, HTML)``."""
    from .viewer import viewer_html

    pages = []
    for spec in specs:
        problem = spec["problem"]
        # The shipped grid has no unknown cells (its unknown blocks hold p = 0.5), and a cell
        # the Gaussian prior weighs nearly nothing is still known.
        page = viewer_html(problem, known=problem.known, title=f"ibtree demo: {spec['title']}",
                           source=f"demo map, p(x) {spec['label']}")
        pages.append((f"viewer_{spec['slug']}.html", spec["title"], page))
    return pages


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
        prior = problem.weight
        slug = "gaussian" if label.startswith("gaussian:") else "prior"
        if slug == "gaussian":
            mean = tuple(float(v) for v in label.split(":")[1].split(","))
    specs = [dict(problem=problem, label=label, slug=slug, title=f"p(x): {label}", render_betas=render_betas,
                  prior=prior, prior_mean=mean)]
    intro = (
        f"Greedy and Q-tree search on {data.source} ({'x'.join(map(str, problem.shape))} cells) at "
        f"{betas.size} betas, p(x) = {label}. Coordinates are cell indices in array axis order."
    )
    _sweep_report(out_dir, specs, betas, map_rgb=map_image(data.conditional, data.known),
                  title=f"ibtree sweep: {Path(map_path).name}", intro=intro)


def _sweep_report(out_dir, specs, betas, *, map_rgb, title, intro, viewers=()) -> None:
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
        task = progress.add_task("figures and report", total=report_file_count(runs) + len(viewers))
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        try:
            written = write_report(out, runs, map_rgb=map_rgb, title=title, intro=intro,
                                   on_file=lambda _name: progress.advance(task), viewers=viewers)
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


# -- planning on an abstraction: plan and bench-plan (issue 8) ------------------------------
PLAN_FORMAT = "ibtree.plan/1"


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


def parse_fraction(text: str, option: str) -> float:
    """Parse a number in [0, 1] (``--threshold``).

    >>> parse_fraction("0.25", "--threshold")
    0.25
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{option}: expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise InputError(f"{option}: expected a number in [0, 1], got {text!r}")
    return value


def parse_risk_weight(text: str) -> float:
    """Parse ``--risk-weight``: a finite number >= 0.

    >>> parse_risk_weight("2")
    2.0
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--risk-weight: expected a finite number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"--risk-weight: expected a finite number >= 0, got {text!r}")
    return value


def plan_document(result, tree=None) -> dict:
    """The ``ibtree.plan/1`` JSON document of a :class:`~ibtree.plan.PlanResult` (with the
    abstraction's algorithm, ``I_TY`` and ``I_TX`` in bits when ``tree`` is given)."""
    from .export import json_number

    document = {
        "format": PLAN_FORMAT,
        "start": list(result.start),
        "goal": list(result.goal),
        "found": result.found,
        "length": json_number(result.length),
        "cells": result.cells.tolist(),
        "abstract": {"leaves": result.abstract_leaves.tolist(), "length": json_number(result.abstract_length)},
        "n_leaves": result.n_leaves,
        "beta": json_number(result.beta),
        "corridor_cells": result.corridor_cells,
        "fallback": result.fallback,
        "timing": {f"{name}_s": value for name, value in result.timing.items()},
    }
    if tree is not None:
        document["abstraction"] = {"algorithm": tree.algorithm, "I_TY": float(tree.I_TY), "I_TX": float(tree.I_TX)}
    return document


def plan_image(tree, result) -> np.ndarray:
    """The abstraction drawn with the abstract path (orange, through leaf centres) and the
    refined cell path (blue) over it; start green, goal magenta. RGB uint8."""
    from PIL import Image, ImageDraw

    from .graph import leaf_centres

    scale = max(2, png_scale(tree.shape))  # at least 2 pixels per cell, so the paths show
    image = Image.fromarray(tree.render_image(scale=scale))
    draw = ImageDraw.Draw(image)
    width = max(1, scale // 2)
    if result.abstract_leaves.size:
        centres = leaf_centres(tree.leaves[result.abstract_leaves], tree.depth, tree.shape) * scale
        points = [(float(c), float(r)) for r, c in centres]
        if len(points) > 1:
            draw.line(points, fill=(255, 140, 0), width=width)
    if result.cells.shape[0] > 1:
        points = [((c + 0.5) * scale, (r + 0.5) * scale) for r, c in result.cells.tolist()]
        draw.line(points, fill=(31, 90, 220), width=width + 1)
    for cell, colour in ((result.start, (0, 170, 0)), (result.goal, (200, 0, 200))):
        r, c = (cell[0] + 0.5) * scale, (cell[1] + 0.5) * scale
        radius = max(2, scale)
        draw.ellipse([c - radius, r - radius, c + radius, r + radius], fill=colour)
    return np.asarray(image)


def _plan_abstraction(problem, algorithm: str, beta: float | None, max_leaves: int | None):
    if max_leaves is not None:
        # A hard budget: the exact best tree within K leaves (the beta-path jumps over most
        # sizes of a binary map, so its tree within K is often the root alone).
        return best_tree(problem, max_leaves=max_leaves).abstraction
    return ALGORITHMS[algorithm](problem, beta)


THRESHOLD_HELP = "Leaves with p(occupied | t) <= this are traversable in the leaf graph."
RISK_HELP = "Leaf-graph edge cost: distance * (1 + W * mean p(occupied | t) of the two leaves)."
UNKNOWN_TRAVERSABLE_HELP = "Let the agent cross unknown cells (ROS unknown pixels); by default it may not."


@cli.command("plan")
@click.argument("map_path", metavar="MAP")
@click.option("--start", "start_text", metavar="R,C", required=True, help="Start cell (row, column).")
@click.option("--goal", "goal_text", metavar="R,C", required=True, help="Goal cell (row, column).")
@click.option("--beta", "beta_text", metavar="B", default=None, help="Trade-off beta > 0, or 'inf' (full resolution).")
@click.option("--max-leaves", "max_leaves_text", metavar="K", default=None,
              help="Instead of --beta: the exact best tree (most I(T;Y)) with at most K leaves.")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True,
              help="The search for --beta (--max-leaves trees are exact).")
@click.option("--threshold", "threshold_text", metavar="P", default="0.5", show_default=True, help=THRESHOLD_HELP)
@click.option("--risk-weight", "risk_text", metavar="W", default="0", show_default=True, help=RISK_HELP)
@click.option("--unknown-traversable", is_flag=True, help=UNKNOWN_TRAVERSABLE_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the plan as ibtree.plan/1 JSON.")
@click.option("--png", "png_path", metavar="OUT.png", default=None,
              help="Draw the abstraction with the abstract path and the refined path.")
def plan_command(map_path, start_text, goal_text, beta_text, max_leaves_text, algorithm, threshold_text, risk_text,
                 unknown_traversable, json_path, png_path) -> None:
    """Plan a path on an abstraction of MAP from --start to --goal, refined on the full grid.

    Searches the leaf graph of the abstraction for --beta (or of the exact best tree with at
    most --max-leaves K leaves), then the full-resolution grid inside the corridor of the
    abstract path's leaves and their neighbours (widened, and finally the whole grid, when it
    holds no path). Moves are 8-connected, 1 straight, sqrt(2) diagonal, no corner cutting
    (MovingAI). At --beta inf the path is a shortest one of the full grid. An unreachable goal gives found: false and
    exit status 0.
    """
    from .plan import GridGraph, Planner, traversable_cells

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
    tree = _plan_abstraction(data.to_problem(), algorithm, beta, max_leaves)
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


@cli.command("bench-plan")
@click.argument("scen_path", metavar="SCEN")
@click.option("--map", "map_path", metavar="MAP", default=None,
              help="The map (default: the basename the .scen lines give, beside the .scen).")
@click.option("--betas", "betas_text", metavar="B,B,...", default=None, help="Budgets as betas (inf allowed).")
@click.option("--max-leaves", "max_leaves_text", metavar="K,K,...", default=None,
              help="Budgets as leaf counts (the exact best tree within each).")
@click.option("--limit", "limit", type=click.IntRange(min=1), default=None, help="Only the first N scenarios.")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--threshold", "threshold_text", metavar="P", default="0.5", show_default=True, help=THRESHOLD_HELP)
@click.option("--risk-weight", "risk_text", metavar="W", default="0", show_default=True, help=RISK_HELP)
@click.option("--repeats", type=click.IntRange(min=1), default=1, show_default=True,
              help="Every timing is the median of this many interleaved runs.")
@click.option("--out", "out_dir", metavar="DIR", required=True, help="Output folder (created if missing).")
def bench_plan_command(scen_path, map_path, betas_text, max_leaves_text, limit, algorithm, threshold_text, risk_text,
                       repeats, out_dir) -> None:
    """Run the MovingAI scenarios of SCEN at every budget: cost and time against full resolution.

    Writes DIR/plan.csv (one row per scenario and budget), cost_ratio.png, time_ratio.png and
    report.html. --max-leaves trees are the exact best trees within K leaves (planned on their
    corridor); --betas trees come from --algorithm. Without --betas or --max-leaves the
    budgets are --max-leaves 1000,4000,16000 and --betas inf. Times are ratios against Dijkstra on the whole grid measured in the same
    run (see the report).
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .plan import GridGraph, traversable_cells
    from .plan_bench import Budget, bench_plan, bench_summary, write_bench_outputs
    from .scenarios import read_scenarios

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
    problem = data.to_problem()
    budgets = []
    levels = compute_levels(problem) if leaf_budgets else None  # once, for every leaf budget
    for count in leaf_budgets:
        budgets.append(Budget(f"max_leaves={count}", best_tree(levels, max_leaves=count).abstraction))
    for beta in betas:
        budgets.append(Budget(f"beta={format_beta(beta)}", ALGORITHMS[algorithm](problem, beta)))
    columns = (TextColumn("{task.description:<20}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as progress:
        task = progress.add_task("plan scenarios", total=len(scenarios) * len(budgets))
        rows = bench_plan(scenarios, grid, budgets, threshold=threshold, risk_weight=risk_weight, repeats=repeats,
                          on_step=lambda: progress.advance(task))
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    intro = (f"{len(scenarios)} scenarios of {scenarios.path.name} on {map_file.name} "
             f"({data.shape[0]} x {data.shape[1]} cells), {algorithm} abstractions, leaf threshold {threshold:g}, "
             f"risk weight {risk_weight:g}, {repeats} repeat(s) per timing.")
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
        table.add_row(s["budget"], str(s["n_leaves"]), f"{s['found']}/{s['scenarios']}", f"{s['cost_median']:.4f}",
                      f"{s['cost_p95']:.4f}", f"{s['time_median']:.3f}", f"{s['time_all_median']:.3f}")
    Console(width=max(100, Console().width)).print(table)
# -- out-of-core maps: chunked solve, Dask schedulers, synthetic maps (issue 11b) ---------------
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


def parse_shape(text: str) -> tuple[int, ...]:
    """Parse ``--shape``: 1 to 3 comma-separated sides >= 1.

    >>> parse_shape("32768,32768")
    (32768, 32768)
    """
    try:
        shape = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers, e.g. 4096,4096, got {text!r}") from None
    if not 1 <= len(shape) <= 3 or min(shape) < 1:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers >= 1, got {text!r}")
    return shape


def solve_chunked_command(
    map_path, *, beta_text, max_leaves_text, max_bits_text, algorithm, prior_text, json_path, png_path,
    other_outputs, unknown, depth, verbose, chunk_text, scheduler_text, leaves_path,
) -> None:
    """``ibtree solve`` on a chunked map: parse, connect, solve, write, print."""
    from .chunked import (
        SCHEDULERS, LeafCollector, PreviewImage, ZarrLeafWriter, chunked_document, connect_scheduler, solve_chunked,
    )
    from .rasters import open_raster

    name, beta = parse_solve_target(beta_text, max_leaves_text, max_bits_text)
    if name != "beta":
        raise InputError("solve: chunked maps take --beta (--max-leaves and --max-bits need the in-memory path)")
    given = [option for option, value in other_outputs.items() if value]
    if given:
        raise InputError(f"solve: {given[0]} is not available for chunked maps; use --leaves OUT.zarr, --json or --png")
    if prior_text not in (None, "uniform"):
        raise InputError("--prior: chunked maps take their prior from the zarr group's 'prior' array")
    if depth is not None:
        raise InputError(f"{map_path}: --depth applies to OctoMap .bt files only")
    side = parse_chunk(chunk_text)
    if scheduler_text is not None and scheduler_text not in SCHEDULERS and "://" not in scheduler_text:
        connect_scheduler(scheduler_text)  # raises the one-line error for a bad value
    start = time.perf_counter()
    source = open_raster(map_path, unknown=unknown)
    if png_path and len(source.shape) == 1:
        raise InputError("--png: a preview needs a 2-D or 3-D map")
    sinks = []
    if leaves_path:
        sinks.append(ZarrLeafWriter(leaves_path))
    for target in (json_path, png_path):
        if target:
            StagedOutputs().path_for(target).unlink()  # checks the folder now, not after the solve
    collector = LeafCollector() if json_path else None
    preview = PreviewImage(PREVIEW_MAX_SIDE) if png_path else None
    sinks += [sink for sink in (collector, preview) if sink is not None]
    client = connect_scheduler(scheduler_text) if scheduler_text and "://" in scheduler_text else None
    try:
        solution = solve_chunked(source, beta, algorithm=algorithm, chunk_side=side,
                                 scheduler=client or scheduler_text, sink=sinks or [LeafCollector()])
    finally:
        if client is not None:
            client.close()
    solve_done = time.perf_counter()
    with StagedOutputs() as staged:
        if json_path:
            staged.write_json(json_path, chunked_document(solution, source))
        if png_path:
            staged.write_indexed_png(png_path, *preview.image())
    for line in summary_lines(solution):
        click.echo(line)
    click.echo(f"chunks  {solution.n_chunks} of side {solution.chunk_side}, {solution.n_expanded_chunks} expanded")
    if verbose:
        click.echo(f"time    solve {solve_done - start:.3f} s, write {time.perf_counter() - solve_done:.3f} s", err=True)


#: Longest side in pixels of ``--png`` for chunked maps (a sampled preview, not every cell).
PREVIEW_MAX_SIDE = 2048


@cli.command("synth")
@click.option("--shape", "shape_text", metavar="S0,S1[,S2]", required=True, help="Map shape, 1 to 3 sides.")
@click.option("--out", "out_path", metavar="OUT.zarr", required=True, help="New zarr store to write.")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same map).")
def synth(shape_text, out_path, seed) -> None:
    """Write a smooth random occupancy map as a zarr store, chunk by chunk (bounded memory).

    The map (uint8 'occupancy', p = v / 255) is coarse Gaussian noise every 64 cells,
    interpolated and passed through a sigmoid; it is the same for the same shape and seed.
    """
    from .rasters import write_synthetic_zarr

    shape = parse_shape(shape_text)
    start = time.perf_counter()
    write_synthetic_zarr(out_path, shape, seed=seed)
    click.echo(f"wrote {out_path}: {'x'.join(map(str, shape))} cells, seed {seed}, "
               f"in {time.perf_counter() - start:.1f} s")
# -- end of the out-of-core block ------------------------------------------------------------------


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
