"""The ``ibtree.path/1`` format: a beta-path (every node's critical beta) written and read back.

The document holds every node's ``beta*``, the breakpoints and the problem (K, p(y|x), p(x),
the known mask), from which :func:`load_path` recomputes the levels: trees come out identical
and measures equal to rounding (1e-12 relative). Documents written before the ``problem``
member was added cannot give trees and are refused with a message saying so.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.levels import compute_levels
from ..core.path import BetaPath, Breakpoints
from ..core.problem import Problem
from ..errors import InputError
from .encoding import mask_from_runs, mask_runs, read_json_document

__all__ = ["PATH_FORMAT", "load_path", "path_document"]


PATH_FORMAT = "ibtree.path/1"


def path_document(path: BetaPath) -> dict:
    """The ``ibtree.path/1`` JSON document of a :class:`~ibtree.core.path.BetaPath`.

    Parameters
    ----------
    path : BetaPath

    Returns
    -------
    dict
        ``{"format", "algorithm", "shape", "depth", "nodes": [[level, i0, ..., beta_star],
        ...] (every interior node of T_W, level by level; beta_star None: never expanded),
        "breakpoints": [[beta, n_leaves, I_TX, I_TY], ...], "problem": {...}}``, measures in
        bits. ``problem`` holds what the trees are measured on, so that :func:`ibtree.load`
        can rebuild a path whose ``at(beta)`` gives every tree: ``n_classes`` K,
        ``conditional`` (``p(y|x)`` of every cell, class-major ``(K, *shape)`` flattened in C
        order), ``weight`` (``p(x)``, flattened in C order) and ``known`` (:func:`mask_runs`).

    Examples
    --------
    >>> import ibtree
    >>> document = path_document(ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 1.0])))
    >>> document["nodes"], document["breakpoints"]
    ([[0, 0, 1.0]], [[1.0, 2, 1.0, 1.0]])
    """
    nodes, beta_star = path.node_table()
    values = [None if math.isinf(value) else value for value in beta_star.tolist()]
    return {
        "format": PATH_FORMAT,
        "algorithm": path.algorithm,
        "shape": list(path.shape),
        "depth": path.depth,
        "nodes": [row + [value] for row, value in zip(nodes.tolist(), values)],
        "breakpoints": path.breakpoints.rows(),
        "problem": _problem_content(path.levels.problem),
    }


def _problem_content(problem) -> dict:
    """The ``problem`` member of :func:`path_document` (plain lists)."""
    return {
        "n_classes": int(problem.n_classes),
        "conditional": problem.conditional.reshape(-1).tolist(),
        "weight": problem.weight.reshape(-1).tolist(),
        "known": mask_runs(problem.known),
        # Several variables: which rows of "conditional" are whose, their roles and weights.
        **({} if problem.variables is None else {"variables": problem.variables.describe()}),
    }


def load_path(path) -> BetaPath:
    """Read a beta-path written by ``ibtree path --json`` (``ibtree.path/1``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    BetaPath
        Its levels recomputed from the saved problem; ``at(beta)``, ``with_max_leaves`` and
        ``with_max_bits`` work as on the original.

    Raises
    ------
    InputError
        Missing, unreadable or malformed file, or another format.
    """
    path = Path(path)
    document = read_json_document(path, (PATH_FORMAT,))
    try:
        return _path_from_json(document)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise InputError(f"{path}: malformed {PATH_FORMAT} document ({type(error).__name__}: {error})") from None


def _path_from_json(document: dict) -> BetaPath:
    shape = tuple(int(s) for s in document["shape"])
    problem_document = document.get("problem")
    if problem_document is None:
        raise InputError(
            "this ibtree.path/1 document has no 'problem' member (written by an older ibtree), "
            "so no tree can be rebuilt from it; rerun 'ibtree path'"
        )
    n_classes = int(problem_document["n_classes"])
    conditional = np.asarray(problem_document["conditional"], dtype=np.float64).reshape((n_classes,) + shape)
    weight = np.asarray(problem_document["weight"], dtype=np.float64).reshape(shape)
    known = mask_from_runs(problem_document.get("known"), shape)
    if problem_document.get("variables") is None:
        problem = Problem.from_conditional(np.moveaxis(conditional, 0, -1), prior=weight, known=known)
    else:  # several variables: each one's rows back as its (*grid, K) array
        groups = {"relevant": {}, "private": {}}
        for entry in problem_document["variables"]:
            start, stop = (int(v) for v in entry["columns"])
            groups[entry["role"]][entry["name"]] = np.moveaxis(conditional[start:stop], 0, -1)
        weights = {entry["name"]: float(entry["weight"]) for entry in problem_document["variables"]}
        problem = Problem.from_variables(groups["relevant"], groups["private"], weights, prior=weight, known=known)
    if problem.depth != int(document["depth"]):
        raise InputError(f"depth {document['depth']} does not fit the shape {shape}")
    levels = compute_levels(problem)
    ndim = len(shape)
    beta_star = [np.full(level.shape, math.inf) for level in levels.a]
    for row in document["nodes"]:
        level, index, value = int(row[0]), tuple(int(i) for i in row[1 : 1 + ndim]), row[1 + ndim]
        beta_star[level][index] = math.inf if value is None else float(value)
    for array in beta_star:
        array.flags.writeable = False
    rows = document["breakpoints"]
    columns = [
        np.array([float(r[0]) for r in rows]),
        np.array([int(r[1]) for r in rows], dtype=np.int64),
        np.array([float(r[2]) for r in rows]),
        np.array([float(r[3]) for r in rows]),
    ]
    for array in columns:
        array.flags.writeable = False
    return BetaPath(
        levels=levels,
        algorithm=str(document["algorithm"]),
        beta_star=tuple(beta_star),
        breakpoints=Breakpoints(*columns),
    )
