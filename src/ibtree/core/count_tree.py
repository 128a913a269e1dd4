"""The tree of a counted discrete map: its nodes, leaves and measures from the counts.

What :func:`~ibtree.core.abstraction.abstraction_from_masks` does for any map, for a 2-D
discrete map without mask solved by counting (:mod:`ibtree.core.counting`), with loop
kernels of :mod:`ibtree.core.count_kernels` in place of the whole-array steps: the frontier
of every level split into interior nodes and leaves in one pass, the children of the
interior nodes listed in order (no sort), and the leaves' rows, ``p(t)`` and ``p(y|t)``
written straight into the result's arrays from the counts of their level (no ``p(t, y)``
array of the leaves, no joining of per-level pieces). The values are the same products and
quotients, so the result is the same to the bit.
"""

from __future__ import annotations

import numpy as np

from .abstraction import Abstraction, abstraction_from_masks
from .count_kernels import KERNELS
from .levels import Levels

__all__ = ["counted_tree"]


def counted_tree(levels: Levels, interior_masks: list, *, beta: float, algorithm: str) -> Abstraction:
    """The :class:`~ibtree.core.abstraction.Abstraction` of per-level interior masks of a
    counted map (:attr:`Levels.counts <ibtree.core.levels.Levels.counts>` set).

    Parameters
    ----------
    levels : Levels
        Levels of a discrete map solved by counting.
    interior_masks : list
        As for :func:`~ibtree.core.abstraction.abstraction_from_masks`: ``interior_masks[k]``
        of the shape of level ``k``, ``> 0`` where a node is interior if its parent is;
        arrays, or :class:`~ibtree.core.lazy_levels.LazyMask` objects.
    beta : float
    algorithm : str

    Returns
    -------
    Abstraction
        What :func:`~ibtree.core.abstraction.abstraction_from_masks` returns (it is used
        for maps other than 2-D ones without mask).

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.core.levels import compute_levels
    >>> occupancy = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]], dtype=bool)
    >>> levels = compute_levels(ibtree.Problem.from_occupancy(occupancy), counting=True)
    >>> tree = counted_tree(levels, levels.counts.q_values(10.0), beta=10.0, algorithm="qtree")
    >>> tree.leaves.tolist(), round(tree.I_TY, 6)
    ([[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]], 0.811278)
    """
    counts = levels.counts
    problem = levels.problem
    if counts is None or counts.ndim != 2 or counts.support is not None or problem.variables is not None:
        return abstraction_from_masks(levels, interior_masks, beta=beta, algorithm=algorithm)
    depth = counts.depth
    kernels = KERNELS.for_size(int(np.prod(counts.shape)))
    flat = np.zeros(1, dtype=np.int64)
    leaf_parts: list[np.ndarray] = []
    interior_parts: list[np.ndarray] = []
    i_ty = 0.0
    i_tx = 0.0
    # A binary or label map: the sums of a and b of the interior nodes from their counts (and
    # tables of the level above the cells of a binary map), without arrays of them.
    binary = counts.bottom_tables_2d() is not None
    if binary:
        tables = counts.bottom_tables_2d()
    sums = np.zeros(2)
    for level in range(depth + 1):
        shape = counts.level_shape(level)
        if level < depth:
            flags = np.ascontiguousarray(interior_masks[level].reshape(-1)[flat] > 0)
            interior = np.empty(flat.size, dtype=np.int64)
            leaves = np.empty(flat.size, dtype=np.int64)
            n_interior = kernels.split_frontier(flat, flags, interior, leaves)
            interior, leaves = interior[:n_interior], leaves[: flat.size - n_interior]
        else:
            interior, leaves = flat[:0], flat
        leaf_parts.append(leaves)
        interior_parts.append(interior)
        if not interior.size:
            break
        if binary:
            child = counts.counts[level + 1][0] if level + 1 < depth else counts.counts[level][0]
            kernels.binary_ab_sums_2d(
                interior,
                child,
                counts.counts[level][0],
                1 << (depth - level),
                counts.shape,
                counts.unit,
                counts.neg_log_unit,
                counts.tolerance,
                *tables,
                sums,
            )
            i_ty += float(sums[0])
            i_tx += float(sums[1])
        elif counts.is_labels:
            from_cells = level == depth - 1
            node = counts.counts[level]
            kernels.label_ab_sums_2d(
                interior,
                node if from_cells else counts.counts[level + 1],
                node,
                from_cells,
                counts.unit,
                counts.neg_log_unit,
                counts.tolerance,
                sums,
            )
            i_ty += float(sums[0])
            i_tx += float(sums[1])
        else:
            gains, costs = levels.node_values(level, interior)
            i_ty += float(gains.sum())
            i_tx += float(costs.sum())
        below = counts.level_shape(level + 1)
        children = np.empty(4 * interior.size, dtype=np.int64)
        flat = children[: kernels.children_2d(interior, shape[1], below[0], below[1], children)]
    del flat
    n_leaves = sum(part.size for part in leaf_parts)
    leaf_rows = np.empty((n_leaves, 3), dtype=np.int64)
    p_t = np.empty(n_leaves)
    p_y_given_t = np.empty((n_leaves, problem.n_classes))
    weight = float(problem.weight.flat[0])
    offset = 0
    for level, part in enumerate(leaf_parts):
        from_cells = level == depth
        if from_cells:
            values = counts.values
            source = values.reshape((1,) + values.shape)
        else:
            source = counts.counts[level]
        kernels.leaf_values_2d(
            part,
            counts.level_shape(level)[1],
            level,
            source,
            from_cells,
            counts.is_labels,
            counts.levels,
            1 << (depth - level),
            counts.shape,
            counts.unit,
            weight,
            leaf_rows,
            p_t,
            p_y_given_t,
            offset,
        )
        offset += part.size
        leaf_parts[level] = None
    interior_rows = np.empty((sum(part.size for part in interior_parts), 3), dtype=np.int64)
    offset = 0
    for level, part in enumerate(interior_parts):
        kernels.node_rows_2d(part, counts.level_shape(level)[1], level, interior_rows, offset)
        offset += part.size
    for array in (leaf_rows, interior_rows, p_t, p_y_given_t):
        array.flags.writeable = False
    lagrangian = i_ty if np.isinf(beta) else i_ty - i_tx / beta
    return Abstraction(
        leaves=leaf_rows,
        interior=interior_rows,
        depth=depth,
        shape=problem.shape,
        beta=float(beta),
        algorithm=algorithm,
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        I_TX=i_tx,
        I_TY=i_ty,
        I_XY=levels.mutual_information,
        H_X=levels.entropy,
        lagrangian=float(lagrangian),
        known=problem.known,
    )
