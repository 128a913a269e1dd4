"""``ibtree solve``: one tree of a map, for a beta or within a budget of leaves or bits; its
summary, hints and outputs (JSON, image, GeoJSON, ROS map). Chunked maps branch off to
:mod:`ibtree.cli.solve_chunked`."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click
import numpy as np

from ..core.budget import best_tree
from ..core.levels import compute_levels
from ..core.path import beta_path
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..export.abstraction_format import write_abstraction
from ..export.geojson import geojson_document
from ..export.image import render_indexed
from ..export.rosmap import write_ros_map
from ..export.staging import IMAGE_FORMATS, StagedOutputs
from ..io.read import read_map
from ..report.pictures import image_scale
from .common import summary_lines
from .options import (
    PRIOR_HELP,
    build_problem,
    map_read_options,
    max_cells_option,
    parse_positive_integer,
    parse_solve_target,
)
from .solve_chunked import chunked_options, chunked_requested, solve_chunked_command
from .variables import several_variable_problem, variable_lines, variable_options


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
    ibtree.errors.InputError: --png out.jpg: cannot write '.jpg' images (JPEG is lossy: ...); use one of .bmp, .gif, ...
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
    makes the image's long side at least 1024 pixels (:func:`~ibtree.report.figures.image_scale`).

    >>> parse_scale(None, (257, 256)), parse_scale("2", (257, 256))
    (4, 2)
    """
    if text is None:
        return image_scale(shape)
    value = parse_positive_integer(text, "--scale", "an integer >= 1 (pixels per cell)")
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
    :class:`~ibtree.core.budget.BudgetResult`) or the beta-path's largest beta within a budget."""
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
    return [f"budget  I(T;X) <= {result.limit:g} bits: upper bound {result.upper_bound:.6f} bits ({how}), {verdict}"]


@click.command()
@click.argument("map_path", metavar="MAP")
@click.option("--beta", "beta_text", metavar="B", default=None, help="Trade-off beta > 0, or 'inf'.")
@click.option(
    "--max-leaves",
    "max_leaves_text",
    metavar="K",
    default=None,
    help="Instead of --beta: the tree with the most I(T;Y) among those with at most K leaves (exact).",
)
@click.option(
    "--max-bits",
    "max_bits_text",
    metavar="R",
    default=None,
    help="Instead of --beta: a tree with I(T;X) <= R bits, with an upper bound on the best I(T;Y) and the gap.",
)
@click.option("--exact", is_flag=True, help="With --max-bits: solve exactly with HiGHS (small maps).")
@click.option(
    "--beta-for-leaves",
    "beta_for_leaves_text",
    metavar="K",
    default=None,
    help="Instead of --beta: the beta-path tree of the largest beta with at most K leaves.",
)
@click.option(
    "--beta-for-bits",
    "beta_for_bits_text",
    metavar="R",
    default=None,
    help="Instead of --beta: the beta-path tree of the largest beta with I(T;X) <= R bits.",
)
@click.option(
    "--algorithm",
    type=click.Choice(sorted(ALGORITHMS)),
    default=None,
    help="Search for --beta and the beta-path options  [default: qtree].",
)
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the abstraction as JSON.")
@click.option(
    "--png",
    "png_path",
    metavar="OUT.png",
    default=None,
    help="Render the abstraction as an image; the format follows the extension (.png, .gif, .bmp, .tif, .webp).",
)
@click.option(
    "--scale",
    "scale_text",
    metavar="N",
    default=None,
    help="Pixels per cell edge for --png (default: the long side at least 1024 pixels).",
)
@click.option(
    "--geojson",
    "geojson_path",
    metavar="OUT.geojson",
    default=None,
    help="Write the leaves as GeoJSON polygons in map-frame coordinates (2-D maps).",
)
@click.option(
    "--ros-map",
    "ros_map_path",
    metavar="OUT.yaml",
    default=None,
    help="Write the abstraction at full resolution as a map_server map (YAML + PGM beside it, mode raw).",
)
@map_read_options
@variable_options
@click.option("--verbose", is_flag=True, help="Print the time spent reading, solving and writing.")
@chunked_options
def solve(
    map_path,
    beta_text,
    max_leaves_text,
    max_bits_text,
    exact,
    beta_for_leaves_text,
    beta_for_bits_text,
    algorithm,
    prior_text,
    json_path,
    png_path,
    scale_text,
    geojson_path,
    ros_map_path,
    unknown,
    depth,
    relevant,
    private,
    png_variable,
    verbose,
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
    a MovingAI .map or an OctoMap .bt. With --relevant NAME=W (and --private NAME=W) a .npz
    holds one (*grid, K) array per variable and a MovingAI .map gives traversable and
    terrain: the tree keeps the relevant variables and hides the private ones. A .zarr store
    (or a GeoTIFF with --chunk or --scheduler) is solved chunk by chunk, out of core (see
    --chunk, --scheduler, --leaves).
    """
    # -- maps past memory: .zarr, or GeoTIFF with --chunk / --scheduler ----------
    if (relevant or private) and chunked_requested(map_path, **chunked):
        raise InputError(f"--relevant/--private: not available for maps solved out of core ({map_path})")
    if png_variable is not None and not relevant:
        raise InputError("--png-variable: only with several variables (--relevant)")
    if chunked_requested(map_path, **chunked):
        for option, given in (("--exact", exact), ("--scale", scale_text)):
            if given:
                raise InputError(f"{option}: not available for maps solved out of core ({map_path})")
        solve_chunked_command(
            map_path,
            beta_text=beta_text,
            max_leaves_text=max_leaves_text,
            max_bits_text=max_bits_text,
            beta_for_leaves_text=beta_for_leaves_text,
            beta_for_bits_text=beta_for_bits_text,
            algorithm=algorithm or "qtree",
            prior_text=prior_text,
            json_path=json_path,
            png_path=png_path,
            other_outputs={"--geojson": geojson_path, "--ros-map": ros_map_path},
            unknown=unknown,
            depth=depth,
            verbose=verbose,
            **chunked,
        )
        return
    # -- end of the out-of-core block ------------------------------------------------------------
    target = parse_solve_target(beta_text, max_leaves_text, max_bits_text, beta_for_leaves_text, beta_for_bits_text)
    image_format = check_image_target(png_path) if png_path else None
    if exact and target[0] != "max_bits":
        raise InputError("--exact: only with --max-bits")
    if algorithm is not None and target[0] in ("max_leaves", "max_bits"):
        raise InputError(
            f"--algorithm: not with --{target[0].replace('_', '-')} (the best tree is searched over all pruned trees)"
        )
    algorithm = algorithm or "qtree"
    start = time.perf_counter()
    if relevant or private:  # several variables
        problem, frame = several_variable_problem(map_path, relevant, private, prior_text)
        if png_variable is not None:
            problem.variables.by_name(png_variable)  # an unknown name fails before the solve
    else:
        data = read_map(map_path, unknown=unknown, depth=depth, max_cells=max_cells_option())
        problem, frame = build_problem(data, prior_text), data.frame
    read_done = time.perf_counter()
    scale = parse_scale(scale_text, problem.shape) if png_path else 1
    levels = compute_levels(problem)
    tree, path = solve_with_path(levels, algorithm, target, exact=exact)
    budget = None
    if target[0] in ("max_leaves", "max_bits"):
        budget, tree = tree, tree.abstraction
    if frame is not None:
        tree = tree.with_frame(frame)
    shown = tree if tree.variables is None else tree.for_variable(png_variable or tree.variables[0].name)
    solve_done = time.perf_counter()
    with StagedOutputs() as staged:
        if json_path:
            extra = None
            if budget is not None and budget.budget == "max_bits":
                extra = {"upper_bound": budget.upper_bound, "gap": budget.gap}
            write_abstraction(staged, json_path, tree, extra_metrics=extra)
        if png_path:
            staged.write_indexed_image(png_path, *render_indexed(shown, scale=scale), image_format=image_format)
        if geojson_path:
            staged.write_json(geojson_path, geojson_document(tree))
        if ros_map_path:
            write_ros_map(staged, ros_map_path, shown)
    write_done = time.perf_counter()
    for line in summary_lines(tree) + variable_lines(tree) + (budget_lines(budget) if budget is not None else []):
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
