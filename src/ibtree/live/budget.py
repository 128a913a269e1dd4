"""The beta a live tree of at most K leaves is kept at."""

from __future__ import annotations

import math

from ..core.levels import Levels
from ..core.path import beta_path

__all__ = ["beta_for_leaves"]


def beta_for_leaves(levels: Levels, max_leaves) -> float:
    """A beta inside the interval of betas whose tree is the largest with at most
    ``max_leaves`` leaves (:meth:`ibtree.path.BetaPath.with_max_leaves`): the geometric
    mean of its ends, half its upper end if it starts at 0, ``inf`` if it has no upper end
    (strictly inside, so that a search at that beta cannot fall on a breakpoint by rounding).

    >>> import ibtree
    >>> levels = ibtree.compute_levels(ibtree.Problem.from_occupancy([[0.9, 0.1], [0.0, 0.0]]))
    >>> ibtree.q_tree_search(levels, beta_for_leaves(levels, 3)).n_leaves
    1
    """
    path = beta_path(levels)
    tree = path.with_max_leaves(max_leaves)
    upper = tree.beta
    betas = path.breakpoints.beta
    lower = betas[betas < upper]
    lower = float(lower[-1]) if lower.size else 0.0
    if math.isinf(upper):
        return upper
    if lower <= 0:
        return upper / 2
    return math.sqrt(lower * upper)
