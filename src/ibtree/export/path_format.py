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
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..io.limits import resolve_max_cells
from .encoding import mask_from_runs, mask_runs, read_json_document
from .validation import brief, check_depth, check_shape, json_array, json_float, json_int, json_list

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


def load_path(path, *, max_cells: int | None = None) -> BetaPath:
    """Read a beta-path written by ``ibtree path --json`` (``ibtree.path/1``).

    Parameters
    ----------
    path : str or Path
    max_cells : int, optional
        Cell budget for the document's grid (default
        :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`), checked before its arrays are built.

    Returns
    -------
    BetaPath
        Its levels recomputed from the saved problem; ``at(beta)``, ``with_max_leaves`` and
        ``with_max_bits`` work as on the original.

    Raises
    ------
    InputError
        Missing, unreadable or malformed file, or another format; arrays whose lengths do not
        fit the grid, nodes outside the tree, numbers out of range (the message names the field).
    """
    path = Path(path)
    budget = resolve_max_cells(max_cells)
    document = read_json_document(path, (PATH_FORMAT,))
    try:
        return _path_from_json(document, path, budget)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    except (KeyError, TypeError, ValueError, IndexError, OverflowError) as error:  # a check missed
        raise InputError(f"{path}: malformed {PATH_FORMAT} document ({type(error).__name__}: {error})") from None


def _path_from_json(document: dict, path: Path, budget: int) -> BetaPath:
    problem_document = document.get("problem")
    if problem_document is None and "chunk_side" in document:
        raise InputError(
            "this ibtree.path/1 document is of a chunked map (chunk side "
            f"{brief(document['chunk_side'])}): it holds the breakpoints only, not the 'nodes' and "
            "'problem' members a tree is rebuilt from (the map itself); read its 'breakpoints' as "
            "JSON, or solve the map with 'ibtree solve MAP --beta-for-leaves K'"
        )
    if problem_document is None:
        raise InputError(
            "this ibtree.path/1 document has no 'problem' member (written by an older ibtree), "
            "so no tree can be rebuilt from it; rerun 'ibtree path'"
        )
    for name in ("shape", "depth", "algorithm", "nodes", "breakpoints"):
        if name not in document:
            raise InputError(f"{name}: missing")
    shape = check_shape(document["shape"], "shape", budget, path)
    if not isinstance(problem_document, dict):
        raise InputError(f"problem: expected a mapping, got {brief(problem_document)}")
    check_depth(document["depth"], "depth", shape)
    algorithm = document["algorithm"]
    if algorithm not in ALGORITHMS:
        raise InputError(f"algorithm: expected one of {', '.join(ALGORITHMS)}, got {brief(algorithm)}")
    cells = math.prod(shape)
    for name in ("n_classes", "conditional", "weight"):
        if name not in problem_document:
            raise InputError(f"problem.{name}: missing")
    n_classes = json_int(problem_document["n_classes"], "problem.n_classes", low=2, high=max(2, budget // cells + 1))
    conditional = json_array(
        problem_document["conditional"], "problem.conditional", (n_classes * cells,), low=0.0, high=1.0
    )
    weight = json_array(problem_document["weight"], "problem.weight", (cells,), low=0.0)
    known = mask_from_runs(problem_document.get("known"), shape)
    conditional = conditional.reshape((n_classes,) + shape)
    weight = weight.reshape(shape)
    if problem_document.get("variables") is None:
        problem = Problem.from_conditional(np.moveaxis(conditional, 0, -1), prior=weight, known=known)
    else:  # several variables: each one's rows back as its (*grid, K) array
        groups = {"relevant": {}, "private": {}}
        for entry in problem_document["variables"]:
            start, stop = (int(v) for v in entry["columns"])
            groups[entry["role"]][entry["name"]] = np.moveaxis(conditional[start:stop], 0, -1)
        weights = {entry["name"]: float(entry["weight"]) for entry in problem_document["variables"]}
        problem = Problem.from_variables(groups["relevant"], groups["private"], weights, prior=weight, known=known)
    levels = compute_levels(problem)
    ndim = len(shape)
    beta_star = [np.full(level.shape, math.inf) for level in levels.a]
    rows = json_list(document["nodes"], "nodes", most=sum(level.size for level in beta_star))
    for j, row in enumerate(rows):
        json_list(row, f"nodes[{j}]", length=2 + ndim)
        level = json_int(row[0], f"nodes[{j}]", low=0, high=len(beta_star) - 1)
        index = tuple(
            json_int(i, f"nodes[{j}]", low=0, high=side - 1)
            for i, side in zip(row[1 : 1 + ndim], beta_star[level].shape)
        )
        beta_star[level][index] = json_float(row[1 + ndim], f"nodes[{j}]", low=0.0, none=math.inf)
    for array in beta_star:
        array.flags.writeable = False
    table = json_list(document["breakpoints"], "breakpoints", most=cells + 1)
    for j, row in enumerate(table):
        json_list(row, f"breakpoints[{j}]", length=4)
    columns = [
        np.array([json_float(r[0], f"breakpoints[{j}]", low=0.0, none=math.inf) for j, r in enumerate(table)]),
        np.array([json_int(r[1], f"breakpoints[{j}]", low=1, high=cells) for j, r in enumerate(table)], dtype=np.int64),
        np.array([json_float(r[2], f"breakpoints[{j}]", low=0.0) for j, r in enumerate(table)]),
        np.array([json_float(r[3], f"breakpoints[{j}]", low=0.0) for j, r in enumerate(table)]),
    ]
    for array in columns:
        array.flags.writeable = False
    return BetaPath(
        levels=levels,
        algorithm=algorithm,
        beta_star=tuple(beta_star),
        breakpoints=Breakpoints(*columns),
    )
