"""``ibtree sweep``: a beta sweep of any map with Greedy and Q-tree search, as the demo does for
its map: figures, ``sweep.csv`` and the report."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import InputError
from ..report.pictures import map_image
from ..report.sweep import log_beta_grid
from .common import sweep_report
from .options import PRIOR_HELP, load_problem, map_read_options, parse_beta_list, parse_number
from .variables import relevant_private_options, several_variable_problem, variable_map_image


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


@click.command("sweep")
@click.argument("map_path", metavar="MAP")
@click.option("--prior", "prior_text", metavar="PRIOR", default=None, help=PRIOR_HELP)
@click.option(
    "--betas",
    "betas_text",
    metavar="LO:HI:N",
    default="1:1e5:61",
    show_default=True,
    help="N log-spaced betas from LO to HI (the --render betas and inf are added).",
)
@click.option(
    "--render",
    "render_text",
    metavar="B,B,...",
    default="50,100,400,15000",
    show_default=True,
    help="Betas whose trees are rendered and tabulated.",
)
@click.option("--out", "out_dir", metavar="DIR", required=True, help="Output folder (created if missing).")
@relevant_private_options
@map_read_options
def sweep(map_path, prior_text, betas_text, render_text, out_dir, unknown, depth, relevant, private) -> None:
    """Sweep beta on MAP with Greedy and Q-tree search, as the demo does for its map.

    Writes the figures (map, |T|/|X| and I(T;Y)/I(X;Y) against beta/100, information plane,
    renderings), sweep.csv and report.html into DIR and prints a summary table. With
    --relevant/--private (a several-variable .npz or a MovingAI .map), the information plane
    has one curve per variable and sweep.csv its I(T;V) columns.
    """
    low, high, count = parse_beta_grid(betas_text)
    render_betas = parse_beta_list(render_text, "--render")
    if relevant or private:
        problem, _frame = several_variable_problem(map_path, relevant, private, prior_text)
        source, map_rgb = Path(map_path).name, variable_map_image(problem)
    else:
        data, problem = load_problem(map_path, prior_text, unknown=unknown, depth=depth)
        source, map_rgb = data.source, map_image(data.conditional, data.known)
    betas = log_beta_grid(low, high, count, include=[*render_betas, math.inf])
    label = prior_text or "uniform"
    prior = mean = None
    slug = "uniform"
    if label != "uniform":
        prior = problem.weight
        slug = "gaussian" if label.startswith("gaussian:") else "prior"
        if slug == "gaussian":
            mean = tuple(float(v) for v in label.split(":")[1].split(","))
    specs = [
        dict(
            problem=problem,
            label=label,
            slug=slug,
            title=f"p(x): {label}",
            render_betas=render_betas,
            prior=prior,
            prior_mean=mean,
        )
    ]
    intro = (
        f"Greedy and Q-tree search on {source} ({'x'.join(map(str, problem.shape))} cells) at "
        f"{betas.size} betas, p(x) = {label}. Coordinates are cell indices in array axis order."
    )
    if problem.variables is not None:
        described = ", ".join(f"{v.name} ({v.role}, weight {v.weight:g})" for v in problem.variables)
        intro += f" Variables: {described}; the map picture shows {problem.variables[0].name}."
    sweep_report(
        out_dir,
        specs,
        betas,
        map_rgb=map_rgb,
        title=f"ibtree sweep: {Path(map_path).name}",
        intro=intro,
    )
