"""Greedy search (Algorithm 1) and Q-tree search (Algorithm 2) of the paper, section 4.

Both maximise ``L(T_q; beta) = I(T;Y) - I(T;X) / beta`` over pruned trees of T_W, using only
the node quantities ``a(t)``, ``b(t)`` of :mod:`ibtree.core.levels`:

* Greedy expands, from the root, every node whose own merge cost ``dL(t) = a(t) - b(t)/beta``
  is positive. Because ``dL(t)`` does not depend on the rest of the tree, the argmax order of
  Algorithm 1 does not change the result: the interior nodes are exactly those reachable from
  the root through nodes with ``dL > 0``.
* Q-tree search computes ``Q(t) = max(dL(t) + sum_c Q(c), 0)`` bottom-up (``Q = 0`` at the
  cells, Definition node_wise_Q) and expands, top-down, every node with ``Q(t) > 0`` whose
  parent is expanded. It is the global optimum (Theorem Qsearch3) and the minimal one: a node
  with ``Q = 0`` (a tie) is not expanded.

Each is a few whole-level array operations per level.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

from ..errors import InputError
from .abstraction import Abstraction, abstraction_from_masks
from .count_tree import counted_tree
from .kernels import KERNELS
from .levels import Levels, as_3d, as_levels, sum_children
from .problem import Problem

__all__ = ["ALGORITHMS", "q_tree_search", "greedy_search", "validate_beta"]


def validate_beta(beta) -> float:
    """Return ``beta`` as a float, or raise :class:`InputError` unless it is in (0, inf].

    >>> validate_beta(100), validate_beta(float("inf"))
    (100.0, inf)
    """
    if isinstance(beta, bool) or not isinstance(beta, (Real, np.floating, np.integer)):
        raise InputError(f"beta: expected a number > 0, got {beta!r}")
    value = float(beta)
    if math.isnan(value) or value <= 0:
        raise InputError(f"beta: expected a number > 0 (inf allowed), got {value!r}")
    return value


#: Levels below this many nodes take the numpy expression of Q (same values).
_COMPILED_FROM = 1 << 16


def _merge_gain(levels: Levels, level: int, beta: float) -> np.ndarray:
    """``dL(t; beta) = a(t) - b(t) / beta`` for every node of a level (new array)."""
    if math.isinf(beta):
        return levels.a[level].copy()
    # a - b / beta with one temporary, not two (the bottom level is a quarter of the cells).
    gain = np.divide(levels.b[level], beta)
    return np.subtract(levels.a[level], gain, out=gain)


def q_tree_search(problem: Problem | Levels, beta) -> Abstraction:
    """Q-tree search (Algorithm 2): the optimal pruned tree for ``beta``.

    Parameters
    ----------
    problem : Problem or Levels
        The map; pass precomputed :func:`~ibtree.core.levels.compute_levels` output to solve many
        betas without repeating the pass over the cells.
    beta : float
        Trade-off ``> 0``; ``inf`` keeps every informative split.

    Returns
    -------
    Abstraction
        The minimal tree maximising ``I(T;Y) - I(T;X)/beta`` (Theorem Qsearch3).

    Notes
    -----
    ``Q(t) = max(dL(t) + sum_{c in C(t)} Q(c), 0)`` with ``Q = 0`` at the cells; node ``t``
    is interior iff ``Q(t) > 0`` and its parent is interior.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]]
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 10)
    >>> tree.leaves.tolist()
    [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    >>> round(tree.I_TY, 6), round(tree.I_TX, 6), round(tree.lagrangian, 6)
    (0.811278, 2.0, 0.611278)
    """
    beta = validate_beta(beta)
    levels = as_levels(problem)
    if levels.counts is not None:  # a discrete map: Q from the integer counts, level by level
        return counted_tree(levels, levels.counts.q_values(beta), beta=beta, algorithm="qtree")
    depth, ndim = levels.depth, levels.ndim
    q_values: list[np.ndarray | None] = [None] * depth
    below = None
    for level in range(depth - 1, -1, -1):
        if below is not None and KERNELS.is_compiled and below.size >= _COMPILED_FROM:
            # The kernels are compiled (the fused level pass was): one pass, one array, same bits.
            q = np.empty(levels.a[level].shape)
            KERNELS.compiled().q_level(as_3d(levels.a[level]), as_3d(levels.b[level]), beta, as_3d(below), as_3d(q))
        else:
            q = _merge_gain(levels, level, beta)
            if below is not None:
                q += sum_children(below, ndim)
            np.maximum(q, 0.0, out=q)
        q_values[level] = q
        below = q
    # Interior: Q > 0 and the parent interior (read top-down, for the tree's nodes only).
    return abstraction_from_masks(levels, q_values, beta=beta, algorithm="qtree")


def greedy_search(problem: Problem | Levels, beta) -> Abstraction:
    """Greedy search (Algorithm 1): expand while a single split improves ``L``.

    Parameters
    ----------
    problem : Problem or Levels
    beta : float
        Trade-off ``> 0``; ``inf`` allowed.

    Returns
    -------
    Abstraction
        A subtree of :func:`q_tree_search`'s tree (Theorem Q_search_and_greedy_soln).

    Notes
    -----
    Node ``t`` is interior iff ``dL(t; beta) = a(t) - b(t)/beta > 0`` and its parent is
    interior. A node whose mass lies in a single child (for instance a node at the edge of a
    non-square map with a single child that meets the grid, or next to a region with
    ``p(x) = 0``) has ``a = b = 0``, so ``dL = 0``
    and Greedy stops there, however informative the cells below it; Q-tree search looks
    through such nodes.

    Examples
    --------
    At ``beta = 10`` splitting the root of this map costs more than it gains by itself, so
    Greedy stops at the root; Q-tree search sees the gain of the splits below it:

    >>> import ibtree
    >>> problem = ibtree.Problem.from_occupancy([[1, 0, 0, 0], [0, 0, 0, 0],
    ...                                          [0, 0, 0, 0], [0, 0, 0, 1]])
    >>> ibtree.greedy_search(problem, 10).n_leaves, ibtree.q_tree_search(problem, 10).n_leaves
    (1, 10)
    """
    beta = validate_beta(beta)
    levels = as_levels(problem)
    # Interior: dL > 0 and the parent interior.
    gains = [_merge_gain(levels, level, beta) for level in range(levels.depth)]
    return abstraction_from_masks(levels, gains, beta=beta, algorithm="greedy")


#: The searches by name: Q-tree search (the optimum) and Greedy. Reports list them sorted by
#: name (Greedy first).
ALGORITHMS = {"qtree": q_tree_search, "greedy": greedy_search}
