"""Q(t; beta) of a discrete map from its counts: the part of :class:`~ibtree.core.counting.LevelCounts`
that answers the searches, level by level or for the nodes a tree reaches.

Of a bool map the levels just above the cells are never stored: their Q is computed a slab
of rows at a time from the pattern tables of :mod:`ibtree.core.count_kernels`, and the two
lowest are :class:`~ibtree.core.lazy_levels.LazyMask` objects that read only the entries a
tree's frontier asks for. :class:`CountQueries` is a mixin: its methods read the counts,
tables and kernels :class:`~ibtree.core.counting.LevelCounts` builds."""

from __future__ import annotations

import numpy as np

from . import count_kernels
from .lazy_levels import LazyMask

__all__ = ["SLAB_NODES", "CountQueries", "QLevels"]

#: Nodes of a slab of level ``depth - 2`` in the Q pass of a binary map (2 MiB of float64).
SLAB_NODES = 1 << 18
_NO_FLAT = np.zeros(0, dtype=np.int64)
_NO_LEVEL = np.zeros((0, 0, 0))
_NO_TABLE = np.zeros((0, 0))


_NO_TREE = np.zeros((2, 0, 0))
_NO_SIZES = np.zeros((0, 0), dtype=np.int64)


class QLevels(list):
    """``Q(t; beta)`` of every level (a list, as :meth:`CountQueries.q_values` returns it),
    with the measures of the tree the Q search makes when the pass computed them on the way.

    Attributes
    ----------
    tree : tuple or None
        ``(I(T;Y), I(T;X), n_interior, n_leaves)`` of the tree (bits), or None.
    """

    tree: tuple | None = None


def _as_3d(array: np.ndarray) -> np.ndarray:
    """A C-contiguous 3-axis view (trailing axes of size 1) of a grid-shaped array."""
    return array.reshape(array.shape + (1,) * (3 - array.ndim))


class CountQueries:
    """Q of every level, of one level, or at a list of nodes (a mixin of ``LevelCounts``)."""

    def q_values(self, beta: float) -> list:
        """``Q(t; beta)`` of every level, ``k = 0 .. depth - 1``.

        Of a binary map the two levels above the cells are :class:`LazyMask` objects (all a
        tree reads of them is the entries of its frontier): the level above the cells is a
        table lookup of its counts, and the next is computed a slab of rows at a time into a
        small buffer, straight into the level above it, so that neither is stored. Of a 2-D
        binary map without mask the third is lazy too: a node of the second is a lookup of
        its children's pattern (625 of them), so that the third is computed a slab at a time
        straight from the counts into the fourth.
        """
        depth = self.depth
        q = QLevels([None] * depth)
        below = _NO_LEVEL
        tree = None  # the trees of the last level computed, when the kernels give them
        child_q = _NO_TABLE
        start = depth - 1
        per_level: dict[int, list] = {}
        if self._bottom_by_table() and depth >= 1:
            _, _, table = self._bottom_tables(beta)
            q[depth - 1] = LazyMask(
                self.level_shape(depth - 1),
                lambda flat: self.lookup_at(table > 0.0, flat),
                lambda: self._lookup(table > 0.0, np.bool_),
            )
            child_q = table
            start = depth - 2
            if depth >= 3:
                q[depth - 2] = LazyMask(
                    self.level_shape(depth - 2),
                    lambda flat: self._q_at(depth - 2, beta, table, flat) > 0.0,
                    lambda: self._q_level(depth - 2, beta, table) > 0.0,
                )
                if self._patterns is not None:
                    q_patterns = self._pattern_tables(beta)[2]
                    q[depth - 2] = LazyMask(
                        self.level_shape(depth - 2),
                        lambda flat: self._q2_at(table, q_patterns, beta, flat),
                        lambda: self._q_level(depth - 2, beta, table) > 0.0,
                    )
                    start = self._q_bottom(beta, table, q, per_level)
                else:
                    q[depth - 3] = self._q_by_slabs(beta, table, per_level)
                    below = _as_3d(q[depth - 3])
                    start = depth - 4
                child_q = _NO_TABLE
        elif self._fused_bottom_2d() and depth >= 2:
            q[depth - 1], q[depth - 2], q3, tree = self._q_fused_bottom(beta, per_level)
            below = _as_3d(q[depth - 2])
            start = depth - 3
            if q3 is not None:
                q[depth - 3] = q3
                start = depth - 4
        for level in range(start, -1, -1):
            out = np.empty(self.level_shape(level))
            fused_2d = self._fused_bottom_2d() and level < depth - 2
            if fused_2d and self.is_labels:  # labels, 2-D, no mask: the kernel with 2-D indexing
                sums, tree = self._q_labels_2d(level, beta, q[level + 1], out, tree)
                per_level[level] = [sums]
                q[level] = out
                continue
            if self._patterns is not None or fused_2d:
                # binary or grey levels, 2-D, no mask: the kernel with 2-D indexing
                per_level[level] = [self._q_level_2d(level, beta, q[level + 1], out)]
                q[level] = out
                continue
            per_level[level] = [
                self._run(level, count_kernels.Q_VALUES, beta=beta, below=below, child_q=child_q, out_a=out.reshape(-1))
            ]
            q[level] = out
            below = _as_3d(out)
            child_q = _NO_TABLE
        if self._sums is None:
            self._set_sums({level: np.concatenate(parts) for level, parts in per_level.items()})
        if tree is not None:  # the root's
            sizes = int(tree[1].reshape(-1)[0])
            q.tree = (float(tree[0][0].flat[0]), float(tree[0][1].flat[0]), sizes >> 32, sizes & 0xFFFFFFFF)
        return q

    def _fused_bottom_2d(self) -> bool:
        """Whether the two levels above the cells take one fused kernel: a 2-D grey-level or
        label map without mask."""
        return (self.is_labels or self.levels > 1) and self.ndim == 2 and self.support is None

    def _q_fused_bottom(self, beta: float, per_level: dict) -> tuple:
        """``Q > 0`` of level ``depth - 1`` and ``Q`` of level ``depth - 2`` of a 2-D
        grey-level or label map without mask, in one pass
        (:func:`~ibtree.core.count_kernels.grey_q_bottom_2d`,
        :func:`~ibtree.core.count_kernels.label_q_bottom_2d`): the level above the cells is
        never held as floats, and of a label map not at all (a :class:`LazyMask` of its
        partition indices).

        Returns ``(mask, q2, q3, tree)``: of a label map of fewer than ``2**32`` cells,
        ``tree`` holds the trees of the highest level computed (the sums of ``a``, ``b`` and
        the sizes of the tree under each node were it reached: shapes ``(2, *level)`` and
        ``level``; else None), and ``q3`` the ``Q`` of level ``depth - 3`` when it is
        computed in the same pass (:func:`~ibtree.core.count_kernels.label_q_bottom3_2d`:
        the trees of level ``depth - 2`` are then held two rows at a time; else None)."""
        depth = self.depth
        shape = self.level_shape(depth - 1)
        # Of a label map that level is a table of its partition index: a LazyMask of it.
        mask = np.empty((0, 0) if self.is_labels else shape, dtype=bool)
        out = np.empty(self.level_shape(depth - 2))
        chunks = self._chunks(int(np.prod(shape)), out.shape[0])
        sums = np.zeros((chunks, 4))
        scalars = (self.unit, self.neg_log_unit, self.tolerance, float(beta))
        if not self.is_labels:
            grids = (self.values, self.counts[depth - 1][0], self.counts[depth - 2][0], self._cell_f, self.levels)
            args = grids + scalars + (out, mask, sums)
            if chunks > 1:
                self._kernels.grey_q_bottom_2d_parallel(*args)
            else:
                self._kernels.grey_q_bottom_2d(*args, 0, 0, out.shape[0])
            per_level[depth - 1] = [sums[:, :2]]
            per_level[depth - 2] = [sums[:, 2:]]
            return mask, out, None, None
        tables = np.empty((85, 6))
        self._kernels.label_block_tables(self.unit, self.neg_log_unit, self.tolerance, float(beta), tables)
        interior = tables[:, 4] > 0.0
        keys = self.block_keys
        lazy = LazyMask(shape, lambda flat: interior[keys.reshape(-1)[flat]], lambda: interior[keys])
        with_tree = int(np.prod(self.shape, dtype=np.int64)) < 1 << 32
        if with_tree and depth >= 3:
            shape3 = self.level_shape(depth - 3)
            out3 = np.empty(shape3)
            tree = (np.empty((2,) + shape3), np.empty(shape3, dtype=np.int64))
            chunks = self._chunks(int(np.prod(shape)), shape3[0])
            sums = np.zeros((chunks, 6))
            args = (keys, self.counts[depth - 2], self.counts[depth - 3]) + scalars + (out, out3) + tree + (sums,)
            if chunks > 1:
                self._kernels.label_q_bottom3_2d_parallel(*args)
            else:
                self._kernels.label_q_bottom3_2d(*args, 0, 0, shape3[0])
            for k in range(3):
                per_level[depth - 1 - k] = [sums[:, 2 * k : 2 * k + 2]]
            return lazy, out, out3, tree
        tree = (np.empty((2,) + out.shape), np.empty(out.shape, dtype=np.int64)) if with_tree else None
        patterns = (tables, np.empty((625, 7)), np.empty(625, dtype=np.int64))
        self._kernels.label_bottom_tables(*scalars, *patterns)
        grids = (keys, self.counts[depth - 2]) + patterns
        args = grids + scalars + (out, mask) + (tree or (_NO_TREE, _NO_SIZES)) + (_NO_TREE, 0, sums)
        if chunks > 1:
            self._kernels.label_q_bottom_2d_parallel(*args)
        else:
            self._kernels.label_q_bottom_2d(*args, 0, 0, out.shape[0])
        per_level[depth - 1] = [sums[:, :2]]
        per_level[depth - 2] = [sums[:, 2:]]
        return lazy, out, None, tree

    def _q_labels_2d(self, level: int, beta: float, below: np.ndarray, out: np.ndarray, below_tree) -> tuple:
        """``Q`` of a level of a 2-D label map without mask into ``out`` from the ``Q`` of the
        level below (:func:`~ibtree.core.count_kernels.label_q_2d`), and its nodes' trees
        from the level below's (``below_tree``, as :meth:`_q_fused_bottom` gives them; None
        for none); returns the per-chunk sums of ``a`` and ``b``, and the trees."""
        chunks = self._chunks(out.size, out.shape[0])
        sums = np.zeros((chunks, 2))
        tree = None if below_tree is None else (np.empty((2,) + out.shape), np.empty(out.shape, dtype=np.int64))
        args = (
            self.counts[level + 1],
            self.counts[level],
            below,
            *(below_tree or (_NO_TREE, _NO_SIZES)),
            0,
            self.unit,
            self.neg_log_unit,
            self.tolerance,
            float(beta),
            out,
            *(tree or (_NO_TREE, _NO_SIZES)),
            sums,
        )
        if chunks > 1:
            self._kernels.label_q_2d_parallel(*args)
        else:
            self._kernels.label_q_2d(*args, 0, 0, out.shape[0])
        return sums, tree

    def _q_level(self, level: int, beta: float, child_q: np.ndarray) -> np.ndarray:
        """``Q`` of a whole level whose children's ``Q`` is the table ``child_q``."""
        out = np.empty(self.level_shape(level))
        self._run(level, count_kernels.Q_VALUES, beta=beta, child_q=child_q, out_a=out.reshape(-1))
        return out

    def _q_at(self, level: int, beta: float, child_q: np.ndarray, flat) -> np.ndarray:
        """``Q`` of the nodes at C-order indices ``flat`` of a level whose children's ``Q`` is
        the table ``child_q``."""
        flat = np.ascontiguousarray(flat, dtype=np.int64)
        out = np.empty(flat.size)
        if flat.size:
            self._run(level, count_kernels.GATHER_Q, flat=flat, beta=beta, child_q=child_q, out_a=out)
        return out

    def _q2_at(self, q_cells: np.ndarray, q_patterns: np.ndarray, beta: float, flat) -> np.ndarray:
        """``Q > 0`` of the nodes at C-order indices ``flat`` of level ``depth - 2`` of a
        binary 2-D map without mask (:func:`~ibtree.core.count_kernels.binary_q2_at_2d`)."""
        flat = np.ascontiguousarray(flat, dtype=np.int64)
        out = np.empty(flat.size, dtype=bool)
        depth = self.depth
        self._kernels.binary_q2_at_2d(
            flat,
            self.counts[depth - 1][0],
            self.counts[depth - 2][0],
            self.shape,
            q_cells,
            q_patterns,
            float(beta),
            self.unit,
            self.neg_log_unit,
            self.tolerance,
            out,
        )
        return out

    def _q_bottom(self, beta: float, table: np.ndarray, q: list, per_level: dict) -> int:
        """``Q`` of levels ``depth - 3`` and ``depth - 4`` of a binary 2-D map without mask,
        from the sums of the three levels above the cells: level ``depth - 3`` a slab of rows
        at a time (:func:`~ibtree.core.count_kernels.binary_q3_2d`), straight into level
        ``depth - 4``, and kept as a :class:`LazyMask`. Returns the next level to compute."""
        low, high = self.depth - 4, self.depth - 3
        q_patterns = self._pattern_tables(beta)[2]
        shape_high = self.level_shape(high)
        if low < 0:  # level depth - 3 is the root: one node, kept as it is
            q[high] = self._q3(beta, table, q_patterns, per_level=per_level)
            return low
        # Level depth - 3 is kept as its mask Q > 0 (a byte a node), written slab by slab.
        mask = np.empty(shape_high, dtype=bool)
        q[high] = mask
        shape_low = self.level_shape(low)
        out = np.empty(shape_low)
        rows = max(1, SLAB_NODES // max(1, 2 * shape_high[1]))
        per_level[low], per_level[high] = [], []
        for first in range(0, shape_low[0], rows):
            last = min(shape_low[0], first + rows)
            top, bottom = 2 * first, min(2 * last, shape_high[0])
            slab = self._q3(beta, table, q_patterns, rows=(top, bottom), per_level=per_level)
            np.greater(slab, 0.0, out=mask[top:bottom])
            per_level[low].append(self._q_level_2d(low, beta, slab, out, below_row=top, rows=(first, last)))
        q[low] = out
        return low - 1

    def _q3(
        self,
        beta: float,
        table: np.ndarray,
        q_patterns: np.ndarray,
        *,
        flat: np.ndarray | None = None,
        rows: tuple[int, int] | None = None,
        per_level: dict | None = None,
    ) -> np.ndarray:
        """``Q`` of level ``depth - 3`` of a binary 2-D map without mask: of the nodes at
        C-order indices ``flat`` (shape ``(n,)``), or of rows ``rows`` (default all; shape
        ``(rows, width)``, their sums of ``a`` and ``b`` appended to ``per_level``)."""
        level = self.depth - 3
        shape = self.level_shape(level)
        if flat is not None:
            flat = np.ascontiguousarray(flat, dtype=np.int64)
            first, count, offset = 0, flat.size, 0
            out = np.empty(flat.size)
            if not flat.size:
                return out
        else:
            top, bottom = rows if rows is not None else (0, shape[0])
            first, count, offset = top * shape[1], (bottom - top) * shape[1], top * shape[1]
            out = np.empty((bottom - top, shape[1]))
            flat = _NO_FLAT
        chunks = self.pieces(count)
        sums = np.zeros((chunks, 2))
        args = (
            self.counts[level + 2][0],
            self.counts[level + 1][0],
            self.counts[level][0],
            table,
            q_patterns,
            self.shape,
            float(beta),
            self.unit,
            self.neg_log_unit,
            self.tolerance,
            flat,
            out.reshape(-1),
            offset,
            sums,
        )
        if chunks > 1:
            self._kernels.binary_q3_2d_parallel(*args, first, count)
        elif flat.size:
            self._kernels.binary_q3_2d(*args, 0, first, first + count)
        else:
            self._kernels.binary_q3_rows_2d(*args[:10], *args[11:], 0, first, first + count)
        if per_level is not None:
            per_level.setdefault(level, []).append(sums)
        return out

    def _q_level_2d(
        self,
        level: int,
        beta: float,
        below: np.ndarray,
        out: np.ndarray,
        *,
        below_row: int = 0,
        rows: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """``Q`` of rows ``rows`` (default all) of a level of a binary 2-D map without mask
        into ``out`` from the ``Q`` of the level below (or a slab of it whose row 0 is row
        ``below_row``; :func:`~ibtree.core.count_kernels.binary_q_2d`); returns the
        per-chunk sums of ``a`` and ``b``."""
        first, last = rows if rows is not None else (0, out.shape[0])
        chunks = self._chunks((last - first) * out.shape[1], last - first)
        sums = np.zeros((chunks, 2))
        args = (
            self.counts[level + 1][0],
            self.counts[level][0],
            below,
            below_row,
            1 << (self.depth - level),
            self.levels,
            self.shape,
            float(beta),
            self.unit,
            self.neg_log_unit,
            self.tolerance,
            out,
            sums,
        )
        if chunks > 1:
            self._kernels.binary_q_2d_parallel(*args, first, last - first)
        else:
            self._kernels.binary_q_2d(*args, 0, first, last)
        return sums

    def _q_by_slabs(self, beta: float, table: np.ndarray, per_level: dict) -> np.ndarray:
        """``Q`` of level ``depth - 3`` of a binary map, from level ``depth - 2`` computed a
        slab of rows at a time (its children's ``Q`` from ``table``) and never kept whole."""
        low, high = self.depth - 3, self.depth - 2
        shape_low, shape_high = self.level_shape(low), self.level_shape(high)
        row_low = int(np.prod(shape_low[1:], dtype=np.int64))
        row_high = int(np.prod(shape_high[1:], dtype=np.int64))
        out = np.empty(shape_low)
        rows = max(1, SLAB_NODES // max(1, 2 * row_high))
        per_level[low], per_level[high] = [], []
        for first in range(0, shape_low[0], rows):
            last = min(shape_low[0], first + rows)
            top, bottom = 2 * first, min(2 * last, shape_high[0])
            slab = np.empty((bottom - top,) + tuple(shape_high[1:]))
            per_level[high].append(
                self._run(
                    high,
                    count_kernels.Q_VALUES,
                    beta=beta,
                    child_q=table,
                    out_a=slab.reshape(-1),
                    out_offset=top * row_high,
                    first=top * row_high,
                    count=(bottom - top) * row_high,
                )
            )
            per_level[low].append(
                self._run(
                    low,
                    count_kernels.Q_VALUES,
                    beta=beta,
                    below=_as_3d(slab),
                    below_row=top,
                    out_a=out.reshape(-1),
                    first=first * row_low,
                    count=(last - first) * row_low,
                )
            )
        return out
