"""The ``ibtree`` command line: parses, calls the public API, prints.

Bad input of any kind (files, values, options) ends with one line on standard error,
``ibtree: error: ...``, and exit status 2; nothing is written.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click
import numpy as np

from .errors import InputError
from .export import StagedOutputs, abstraction_document
from .io import MapData, read_map
from .problem import gaussian_prior
from .search import greedy_search, q_tree_search, validate_beta

ALGORITHMS = {"qtree": q_tree_search, "greedy": greedy_search}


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


def parse_prior(text: str | None, shape: tuple[int, ...]) -> np.ndarray | None:
    """Parse ``--prior``: ``uniform``, ``gaussian:M0,M1[,M2]:VAR`` or a ``.npy`` file.

    Gaussian coordinates are cell indices in array axis order (row, column[, slice]); VAR is
    the variance in cells squared (covariance ``VAR * I``).

    >>> parse_prior("uniform", (4, 4)) is None
    True
    >>> round(float(parse_prior("gaussian:1,1:0.5", (3, 3))[1, 1]), 4)
    0.7497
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
    if not path.is_file():
        raise InputError(f"--prior: {path}: no such file")
    try:
        prior = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as error:
        raise InputError(f"--prior: {path}: cannot read .npy file ({str(error).splitlines()[0]})") from None
    if prior.dtype == object or not np.issubdtype(prior.dtype, np.number):
        raise InputError(f"--prior: {path}: not a numeric array (dtype {prior.dtype})")
    if prior.shape != tuple(shape):
        raise InputError(f"--prior: {path}: shape {prior.shape} does not match the map's {tuple(shape)}")
    return prior


def load_problem(map_path: str, prior_text: str | None):
    """Read a map and build its Problem; returns ``(map_data, problem)``."""
    data: MapData = read_map(map_path)
    prior = parse_prior(prior_text, data.shape)
    return data, data.to_problem(prior)


def summary_lines(tree) -> list[str]:
    """Human-readable summary of an abstraction (one fact per line)."""
    beta = "inf" if math.isinf(tree.beta) else f"{tree.beta:g}"
    return [
        f"grid {'x'.join(map(str, tree.shape))} (depth {tree.depth}), algorithm {tree.algorithm}, beta {beta}",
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
@click.option("--beta", "beta_text", metavar="B", required=True, help="Trade-off beta > 0, or 'inf'.")
@click.option("--algorithm", type=click.Choice(sorted(ALGORITHMS)), default="qtree", show_default=True)
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option("--json", "json_path", metavar="OUT.json", default=None, help="Write the abstraction as JSON.")
@click.option("--png", "png_path", metavar="OUT.png", default=None, help="Render the abstraction as PNG.")
def solve(map_path, beta_text, algorithm, prior_text, json_path, png_path) -> None:
    """Find the abstraction of MAP for one beta and print a summary.

    MAP is a .npy array of occupancy probabilities, a .npz with p_y_given_x (*grid, K) and
    optional p_x, or a greyscale image (p = 1 - v/255).
    """
    beta = parse_beta(beta_text)
    _data, problem = load_problem(map_path, prior_text)
    tree = ALGORITHMS[algorithm](problem, beta)
    with StagedOutputs() as staged:
        if json_path:
            staged.write_json(json_path, abstraction_document(tree))
        if png_path:
            staged.write_png(png_path, tree.render_image(scale=_png_scale(tree.shape)))
    for line in summary_lines(tree):
        click.echo(line)


def _png_scale(shape: tuple[int, ...]) -> int:
    """Pixels per cell so that small maps render at least ~512 px wide."""
    longest = max(shape[:2]) if len(shape) > 1 else shape[0]
    return max(1, 512 // longest)


@cli.command()
@click.option("--out", "out_dir", default="ibtree-demo", show_default=True, help="Output folder.")
def demo(out_dir) -> None:
    """Reproduce the paper's numerical example (section 5) on the shipped map."""
    click.echo("ibtree demo: not yet (the numerical example lands with its issue)")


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
