"""Several variables on the command line: ``--relevant NAME=W``, ``--private NAME=W``.

A several-variable ``.npz`` holds one ``(*grid, K)`` array of ``p(v | x)`` per variable,
named as the variable, with optional ``p_x`` and ``known``; a MovingAI ``.map`` gives the
variables ``traversable`` and ``terrain`` (:func:`ibtree.io.movingai_variables`). Without
these options every map reads as one variable, as before.
"""

from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from ..core.problem import Problem
from ..errors import InputError
from ..io.arrays import read_npz_variables
from ..io.frame import Frame
from ..io.movingai import MOVINGAI_VARIABLES, movingai_variables
from ..io.read import read_map
from ..report.pictures import map_image
from .options import parse_prior

__all__ = [
    "parse_weights",
    "relevant_private_options",
    "several_variable_problem",
    "variable_lines",
    "variable_map_image",
    "variable_options",
]


def variable_options(command):
    """Add ``--relevant``, ``--private`` (each repeatable) and ``--png-variable`` to a command;
    it receives ``relevant`` and ``private`` (tuples of str) and ``png_variable``."""
    command = click.option(
        "--png-variable",
        "png_variable",
        metavar="NAME",
        default=None,
        help="With several variables: the variable --png (and --ros-map) shows [default: the first relevant].",
    )(command)
    return relevant_private_options(command)


def relevant_private_options(command):
    """Add ``--relevant`` and ``--private`` (each repeatable) to a command; it receives
    ``relevant`` and ``private`` (tuples of str)."""
    command = click.option(
        "--private",
        "private",
        metavar="NAME=W",
        multiple=True,
        help="A private variable to hide, with weight W >= 0 (NAME alone: 1); repeatable.",
    )(command)
    return click.option(
        "--relevant",
        "relevant",
        metavar="NAME=W",
        multiple=True,
        help="A relevant variable of a several-variable .npz (or MovingAI: traversable, terrain), "
        "weight W > 0 (NAME alone: 1); repeatable.",
    )(command)


def parse_weights(texts, option: str) -> dict[str, float]:
    """``NAME=W`` (or ``NAME``, weight 1) options as a dict, in order; the checks of names and
    signs are :meth:`~ibtree.Problem.from_variables`'s.

    >>> parse_weights(("occupancy=1", "terrain=0.5", "trees"), "--relevant")
    {'occupancy': 1.0, 'terrain': 0.5, 'trees': 1.0}
    >>> parse_weights(("people=x",), "--private")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: --private people=x: expected NAME=WEIGHT with a number, got 'x'
    """
    weights: dict[str, float] = {}
    for text in texts:
        name, _, value = text.partition("=")
        if not _:
            value = "1"
        try:
            weight = float(value)
        except ValueError:
            raise InputError(f"{option} {text}: expected NAME=WEIGHT with a number, got {value!r}") from None
        if math.isinf(weight) and "inf" not in value.lower():
            raise InputError(f"{option} {text}: {value} is too large for a float64")
        if name in weights:
            raise InputError(f"{option} {name}: the variable is given twice")
        weights[name] = weight
    return weights


def several_variable_problem(map_path, relevant_texts, private_texts, prior_text) -> tuple[Problem, Frame | None]:
    """The several-variable problem the options name, from a ``.npz`` or a MovingAI ``.map``,
    with ``--prior`` (multiplying the map's own ``p_x``) applied; and the map's frame."""
    relevant = parse_weights(relevant_texts, "--relevant")
    private = parse_weights(private_texts, "--private")
    names = list(relevant) + list(private)
    suffix = Path(map_path).suffix.lower()
    frame = None
    if suffix == ".npz":
        if not Path(map_path).is_file():
            raise InputError(f"{map_path}: no such file")
        arrays, p_x, known = read_npz_variables(map_path, names)
    elif suffix == ".map":
        data = read_map(map_path)
        available = movingai_variables(data)
        for name in names:
            if name not in available:
                raise InputError(
                    f"{map_path}: a MovingAI map has the variables {', '.join(MOVINGAI_VARIABLES)}, not {name!r}"
                )
        arrays, p_x, known, frame = {n: available[n] for n in names}, data.p_x, data.known, data.frame
    else:
        raise InputError(
            f"--relevant/--private: several variables are read from a .npz or a MovingAI .map, "
            f"not {suffix or '(no extension)'!r}"
        )
    grid = next(iter(arrays.values())).shape[:-1] if arrays else None
    prior = parse_prior(prior_text, grid) if grid is not None else None
    weights = p_x if prior is None else (prior if p_x is None else np.asarray(p_x) * prior)
    problem = Problem.from_variables(
        {n: arrays[n] for n in relevant},
        {n: arrays[n] for n in private},
        {**relevant, **private},
        prior=weights,
        known=known,
    )
    return problem, frame


def variable_lines(tree) -> list[str]:
    """Summary lines of a several-variable tree: each variable's I(T;V) of I(X;V)."""
    lines = []
    for variable in getattr(tree, "variables", None) or ():  # a chunked solution has one variable
        kept, total = tree.information[variable.name], tree.information_xv[variable.name]
        share = f" ({kept / total:.2%})" if total > 0 else ""
        lines.append(
            f"{variable.role:<8} {variable.name} (weight {variable.weight:g}): I(T;V) {kept:.6f} bits of "
            f"I(X;V) = {total:.6f}{share}"
        )
    return lines


def variable_map_image(problem: Problem, name: str | None = None) -> np.ndarray:
    """The map picture of variable ``name`` (default: the first relevant) of a several-variable
    problem: each cell coloured from its own ``p(v | x)``, as :func:`~ibtree.report.pictures.map_image`
    colours a one-variable map."""
    variable = problem.variables.by_name(name) if name is not None else problem.variables[0]
    part = problem.variable_problems[problem.variables.index(variable.name)]
    return map_image(np.moveaxis(np.asarray(part.conditional), 0, -1), problem.known)
