"""The tree of a counted discrete map: its nodes, leaves and measures from the counts.

What :func:`~ibtree.core.abstraction.abstraction_from_masks` does for any map, for a 2-D
discrete map without mask solved by counting (:mod:`ibtree.core.counting`), with loop
kernels of :mod:`ibtree.core.count_kernels` in place of the whole-array steps: the frontier
of every level split into interior nodes and leaves in one pass, the children of the
interior nodes listed in order (no sort), and the leaves' rows, ``p(t)`` and ``p(y|t)``
written straight into the result's arrays from the counts of their level (no ``p(t, y)``
array of the leaves, no joining of per-level pieces). The values are the same products and
quotients, so the result is the same to the bit.

Those arrays (``8 (4 + K)`` bytes a leaf, and the interior rows) are built the first time
one is read (:class:`~ibtree.core.deferred.Deferred` fields of the
:class:`~ibtree.core.abstraction.Abstraction`): the search itself keeps the per-level
indices of the leaves and interior nodes, and the cells under the last interior level are
counted, not listed. Of a label map the Q pass has summed the tree already (the sums of
``a`` and ``b`` of the interior nodes, and their number and the leaves': see
:class:`~ibtree.core.count_queries.QLevels`), so even the walk over the frontier waits for
that first read. A caller reading only the measures or ``n_leaves`` builds nothing.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from .abstraction import Abstraction, abstraction_from_masks
from .count_kernels import KERNELS
from .deferred import Deferred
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
    measured = getattr(interior_masks, "tree", None)
    walk = _Walk(levels, interior_masks, with_sums=measured is None)
    if measured is None:
        i_ty, i_tx, n_interior, n_leaves = walk.measures()
    else:
        # The Q pass summed the tree on the way (the sums of a and b of every node's
        # interior nodes, were it reached, and their sizes): the walk over the frontier
        # waits until the leaves or interior rows are read.
        i_ty, i_tx, n_interior, n_leaves = measured
    # The per-leaf arrays (rows, p(t), p(y|t): 8 (4 + K) bytes a leaf) and the interior rows
    # are built on first read, from the frontier's indices and the counts (see Abstraction).
    values = _LeafValues(walk, counts, float(problem.weight.flat[0]), problem.n_classes)
    interior_rows = Deferred(_InteriorRows(walk, counts), (n_interior, 3))
    lagrangian = i_ty if np.isinf(beta) else i_ty - i_tx / beta
    return Abstraction(
        leaves=Deferred(values.rows, (n_leaves, 3)),
        interior=interior_rows,
        depth=counts.depth,
        shape=problem.shape,
        beta=float(beta),
        algorithm=algorithm,
        p_t=Deferred(values.p_t, (n_leaves,)),
        p_y_given_t=Deferred(values.p_y_given_t, (n_leaves, problem.n_classes)),
        I_TX=i_tx,
        I_TY=i_ty,
        I_XY=levels.mutual_information,
        H_X=levels.entropy,
        lagrangian=float(lagrangian),
        known=problem.known,
    )


class _Walk:
    """The frontier walk of a counted tree, done once: every level's frontier split into
    interior nodes and leaves (sorted C-order indices), and with ``with_sums`` the sums of
    ``a`` and ``b`` of the interior nodes from their counts.

    Parameters
    ----------
    levels : Levels
    interior_masks : list
        As for :func:`counted_tree` (dropped once walked).
    with_sums : bool
    """

    def __init__(self, levels: Levels, interior_masks: list, *, with_sums: bool) -> None:
        self._levels = levels
        self._masks = interior_masks
        self._with_sums = with_sums
        self._parts: tuple | None = None
        self._lock = threading.Lock()

    def parts(self) -> tuple:
        """``(leaf_parts, interior_parts, i_ty, i_tx)``: per level, the sorted C-order
        indices of its leaves and interior nodes (the cells' leaves as :class:`_CellLeaves`),
        and the sums (0.0 without ``with_sums``)."""
        with self._lock:
            if self._parts is None:
                self._parts = self._walk()
                self._levels = self._masks = None  # what it was walked from is not kept
            return self._parts

    def measures(self) -> tuple[float, float, int, int]:
        """``(I(T;Y), I(T;X), n_interior, n_leaves)`` of the walked tree."""
        leaf_parts, interior_parts, i_ty, i_tx = self.parts()
        return i_ty, i_tx, sum(part.size for part in interior_parts), sum(part.size for part in leaf_parts)

    def _walk(self) -> tuple:
        levels, interior_masks, with_sums = self._levels, self._masks, self._with_sums
        counts = levels.counts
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
            if with_sums and binary:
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
            elif with_sums and counts.is_labels:
                from_cells = level == depth - 1
                # Of the level above the cells only the partition indices are read (its class
                # counts may not be built): they stand in for its counts, whose shape is read.
                keys = counts.block_keys[None]
                node = keys if from_cells else counts.counts[level]
                # In pieces among the threads for a long frontier (their sums added exactly).
                chunks = counts.chunks_of(interior.size)
                label_sums = np.zeros((chunks, 2))
                args = (
                    interior,
                    keys if level >= depth - 2 else counts.counts[level + 1],
                    node,
                    counts.block_keys,
                    from_cells,
                    level == depth - 2,
                    counts.unit,
                    counts.neg_log_unit,
                    counts.tolerance,
                    label_sums,
                )
                if chunks > 1:
                    kernels.label_ab_sums_2d_parallel(*args)
                else:
                    kernels.label_ab_sums_2d(*args, 0, 0, interior.size)
                i_ty += math.fsum(label_sums[:, 0])
                i_tx += math.fsum(label_sums[:, 1])
            elif with_sums:
                gains, costs = levels.node_values(level, interior)
                i_ty += float(gains.sum())
                i_tx += float(costs.sum())
            below = counts.level_shape(level + 1)
            if level + 1 == depth:
                # The cells under the interior nodes above them are all leaves: listed on first read.
                leaf_parts.append(_CellLeaves(interior, shape[1], below))
                break
            children = np.empty(4 * interior.size, dtype=np.int64)
            flat = children[: kernels.children_2d(interior, shape[1], below[0], below[1], children)]
        del flat
        return leaf_parts, interior_parts, i_ty, i_tx


class _LeafValues:
    """The rows, ``p(t)`` and ``p(y|t)`` of a counted tree's leaves, built together (one pass
    over the leaves, as the search would) the first time any of them is read.

    Parameters
    ----------
    walk : _Walk
        The tree's walk (its leaves of every level: sorted C-order indices).
    counts : LevelCounts
        The map's counts (dropped once the arrays are built).
    weight : float
        ``p(x)`` of a cell.
    n_classes : int
    """

    def __init__(self, walk: _Walk, counts, weight: float, n_classes: int) -> None:
        self._walk = walk
        self._counts = counts
        self._weight = weight
        self._n_classes = n_classes
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._lock = threading.Lock()

    def rows(self, tree=None) -> np.ndarray:
        """Leaf rows ``(level, i, j)``, shape (n_leaves, 3) int64 (read-only)."""
        return self._built()[0]

    def p_t(self, tree=None) -> np.ndarray:
        """``p(t)``, shape (n_leaves,) float64 (read-only)."""
        return self._built()[1]

    def p_y_given_t(self, tree=None) -> np.ndarray:
        """``p(y|t)``, shape (n_leaves, K) float64 (read-only)."""
        return self._built()[2]

    def _built(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with self._lock:
            if self._arrays is None:
                self._arrays = self._build()
                self._walk = self._counts = None  # what they were built from is not kept
            return self._arrays

    def _build(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        counts, parts = self._counts, self._walk.parts()[0]
        depth = counts.depth
        kernels = KERNELS.for_size(int(np.prod(counts.shape)))
        n_leaves = sum(part.size for part in parts)
        leaf_rows = np.empty((n_leaves, 3), dtype=np.int64)
        p_t = np.empty(n_leaves)
        p_y_given_t = np.empty((n_leaves, self._n_classes))
        offset = 0
        for level, part in enumerate(parts):
            if isinstance(part, _CellLeaves):
                part = part.flat(kernels)
            from_cells = level == depth
            # A label map's level above the cells from its cells: its class counts (a byte
            # a class and node) may not be built.
            from_blocks = counts.is_labels and level == depth - 1
            if from_cells or from_blocks:
                values = counts.values
                source = values.reshape((1,) + values.shape)
            else:
                source = counts.counts[level]
            args = (
                part,
                counts.level_shape(level)[1],
                level,
                source,
                from_cells,
                from_blocks,
                counts.is_labels,
                counts.levels,
                1 << (depth - level),
                counts.shape,
                counts.unit,
                self._weight,
                leaf_rows,
                p_t,
                p_y_given_t,
                offset,
            )
            # Among the threads for many leaves (their first touch of fresh pages included).
            chunks = counts.chunks_of(part.size)
            if chunks > 1:
                kernels.leaf_values_2d_parallel(*args, chunks)
            else:
                kernels.leaf_values_2d(*args)
            offset += part.size
        for array in (leaf_rows, p_t, p_y_given_t):
            array.flags.writeable = False
        return leaf_rows, p_t, p_y_given_t


class _InteriorRows:
    """The interior rows ``(level, i, j)`` of a counted tree, shape (n_interior, 3) int64
    (read-only), built on first read from the sorted C-order indices of every level's
    interior nodes (of ``walk``)."""

    def __init__(self, walk: _Walk, counts) -> None:
        self._walk = walk
        self._widths = [counts.level_shape(level)[1] for level in range(counts.depth + 1)]
        self._size = int(np.prod(counts.shape))

    def __call__(self, tree=None) -> np.ndarray:
        parts = self._walk.parts()[1]
        kernels = KERNELS.for_size(self._size)
        rows = np.empty((sum(part.size for part in parts), 3), dtype=np.int64)
        offset = 0
        for level, part in enumerate(parts):
            kernels.node_rows_2d(part, self._widths[level], level, rows, offset)
            offset += part.size
        rows.flags.writeable = False
        return rows


class _CellLeaves:
    """The cells under the interior nodes of the level above them (sorted C-order indices
    ``parents`` of a level of width ``parent_cols``), all leaves: their C-order indices in
    the grid (``below``: its shape) listed only when asked for (:meth:`flat`); ``size``
    counts them without listing them."""

    def __init__(self, parents: np.ndarray, parent_cols: int, below: tuple[int, int]) -> None:
        self._parents = parents
        self._parent_cols = parent_cols
        self._below = below
        rows, cols = below
        if rows % 2 == 0 and cols % 2 == 0:
            self.size = 4 * parents.size
        else:  # a parent on a cropped last row or column has fewer cells
            i, j = np.divmod(parents, parent_cols)
            self.size = int((np.minimum(2, rows - 2 * i) * np.minimum(2, cols - 2 * j)).sum())

    def flat(self, kernels) -> np.ndarray:
        """The cells' C-order indices, sorted: shape (size,) int64."""
        out = np.empty(4 * self._parents.size, dtype=np.int64)
        count = kernels.children_2d(self._parents, self._parent_cols, self._below[0], self._below[1], out)
        return out[:count]
