"""The ``ibtree.plan/1`` document: a planned path, its length, budget and timings."""

from __future__ import annotations

from ..core.abstraction import Abstraction
from ..planning.planner import PlanResult
from .encoding import json_number

__all__ = ["PLAN_FORMAT", "plan_document"]


PLAN_FORMAT = "ibtree.plan/1"


def plan_document(result: PlanResult, abstraction: Abstraction | None = None) -> dict:
    """The ``ibtree.plan/1`` JSON document of a :class:`~ibtree.planning.planner.PlanResult`.

    Parameters
    ----------
    result : PlanResult
        A plan (:meth:`~ibtree.planning.planner.Planner.plan` or :func:`~ibtree.planning.planner.plan`).
    abstraction : Abstraction, optional
        The abstraction it was planned on; when given, the document says which search chose
        it and what it keeps.

    Returns
    -------
    dict
        Keys in this order:

        * ``format``: ``"ibtree.plan/1"``;
        * ``start``, ``goal``: cells ``[row, column]``;
        * ``found``: whether the goal is reachable;
        * ``length``: length of the path (moves 1 straight, sqrt(2) diagonal), None when
          not found;
        * ``cells``: the path on the full grid, ``[[row, column], ...]`` from start to goal
          (empty when not found);
        * ``abstract``: ``{"leaves": [...], "length": ...}``, the abstract path's leaf
          numbers and its length in the leaf graph (None when the leaf graph holds no path);
        * ``n_leaves``, ``beta``: the abstraction's leaf count and beta (None for inf, and
          for a hard-budget tree, which no beta chose);
        * ``corridor_cells``, ``fallback``: cells of the last corridor searched, and whether
          the whole grid was;
        * ``timing``: seconds, ``{"abstract_s", "refine_s", "total_s"}``;
        * ``abstraction`` (only with ``abstraction``): ``{"algorithm", "I_TY", "I_TX"}``,
          measures in bits.

        No NaN or inf (see :func:`json_number`).

    Examples
    --------
    >>> import ibtree, numpy as np
    >>> occupancy = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    >>> result = ibtree.plan(tree, (0, 0), (1, 1), traversable=occupancy == 0)
    >>> document = plan_document(result, tree)
    >>> document["cells"], document["length"], document["beta"], document["abstraction"]["algorithm"]
    ([[0, 0], [1, 0], [1, 1]], 2.0, None, 'qtree')
    """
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
    if abstraction is not None:
        document["abstraction"] = {
            "algorithm": abstraction.algorithm,
            "I_TY": float(abstraction.I_TY),
            "I_TX": float(abstraction.I_TX),
        }
    return document
