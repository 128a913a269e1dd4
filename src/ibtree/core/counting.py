"""The counting level pass: ``a(t)``, ``b(t)`` of a discrete map from integer counts.

A map whose cells hold one of finitely many values (free or blocked; ``L + 1`` grey levels
``v / L``; one of ``K`` class labels) under a prior uniform over its weighted cells has node
quantities that depend only on integer counts under each node (see
:mod:`ibtree.core.count_kernels`). So the pass reads one byte a cell once and sums integers;
every logarithm of the levels near the cells is a table entry. What it keeps is the counts
of every level, one narrow integer per node (``uint8`` for the 2 x 2 blocks of a binary map);
``a``, ``b``, ``Q`` and ``p(t, y)`` are computed from them when asked for, level by level or
for a list of nodes, and never stored per cell.

It gives what the float pass of :mod:`ibtree.core.levels` gives within rounding (the same
zeros: the float pass's tolerance is applied to the float pass's magnitudes), and is used by
it automatically for such maps.
"""

from __future__ import annotations

import math

import numpy as np

from . import count_kernels, tree_arrays
from .count_kernels import KERNELS
from .count_masses import PENDING, CountMasses, LazyCounts
from .count_queries import CountQueries

__all__ = ["LevelCounts"]

#: Levels with fewer nodes run serially: waking the threads of a parallel region costs more
#: than summing them (as in the float pass).
_PARALLEL_FROM = 1 << 18
#: The slabs of a binary map's Q pass (level ``depth - 3``) run serially below this many
#: nodes: a parallel region of a few ms costs more than it saves on two shared cores (8192^2
#: binary map, load 4: 168-185 ms with such regions, 146-156 ms with only the cells' pass).
_LONG_PARALLEL_FROM = 8 * _PARALLEL_FROM
_NO_FLAT = np.zeros(0, dtype=np.int64)
_NO_LEVEL = np.zeros((0, 0, 0))
_NO_TABLE = np.zeros((0, 0))
_EMPTY = np.zeros(0)
_NO_PAIRS = np.zeros((0, 0), dtype=np.uint16)
_NO_N_OUT = np.zeros((1, 1, 1), dtype=np.uint8)
# Stand-ins for inputs a kernel does not read are read-only like the arrays they stand for:
# Numba types read-only arrays apart, and a writable one would compile each kernel twice.
_DUMMY = np.zeros((1, 1, 1), dtype=np.uint8)
_NO_WORDS = np.zeros((0, 0), dtype=np.uint32)
_NO_KEYS = np.zeros((0, 0), dtype=np.uint8)
_NO_CHILDREN = np.zeros((1, 0, 0, 0), dtype=np.uint8)
for _stand_in in (_DUMMY, _NO_WORDS, _NO_CHILDREN):
    _stand_in.flags.writeable = False


#: The children's sums of each pattern index of a whole node of level ``depth - 2`` of a
#: binary map (:func:`~ibtree.core.count_kernels.pattern_index`): shape ``(625, 4)``.
_PATTERN_DIGITS = np.array([[p // 125, p // 25 % 5, p // 5 % 5, p % 5] for p in range(625)], dtype=np.int64)


def _as_3d(array: np.ndarray) -> np.ndarray:
    """A C-contiguous 3-axis view (trailing axes of size 1) of a grid-shaped array."""
    return array.reshape(array.shape + (1,) * (3 - array.ndim))


def _as_2d(array: np.ndarray) -> np.ndarray:
    """A 2-D view of a 1-D or 2-D grid-shaped array (a 1-D grid is one row)."""
    return array.reshape((1,) + array.shape) if array.ndim == 1 else array


def _narrow(maximum: int):
    """The narrowest unsigned dtype that holds ``0 .. maximum``."""
    for dtype in (np.uint8, np.uint16, np.uint32):
        if maximum <= np.iinfo(dtype).max:
            return np.dtype(dtype)
    return np.dtype(np.int64)


class LevelCounts(CountMasses, CountQueries):
    """Integer counts of every interior level of ``T_W`` over a discrete map.

    Parameters
    ----------
    values : ndarray, shape ``shape`` (1 to 3 dimensions)
        bool (binary), unsigned integers ``0 .. levels`` (the value of a cell is
        ``values / levels``), or class labels ``0 .. n_classes - 1``.
    levels : int, optional
        ``L`` of a binary or grey-level map (1 for bool). Exactly one of ``levels`` and
        ``n_classes`` is given.
    n_classes : int, optional
        ``K`` of a label map.
    support : ndarray of bool, shape ``shape``, optional
        The cells with weight (the prior is uniform over them); default every cell.
    tolerance : float
        The float pass's zero tolerance (:data:`ibtree.core.levels.ZERO_TOLERANCE`), applied
        to the float pass's magnitudes so that both passes call the same values zero.
    threads : int, optional
        Threads of the parallel kernels (default: Numba's, when compiled).
    parallel_from : int, optional
        Levels (and passes over the cells, counted in 2 x 2 blocks) of fewer nodes run
        serially.

    Attributes
    ----------
    counts : tuple of ndarray
        ``counts[k]``, ``k = 0 .. depth - 1``: shape ``(C, *level_shape(k))``, the sums ``S`` of
        the weighted cells' values (``C = 1``) or the class counts (``C = K``) of every node,
        in the narrowest unsigned dtype that holds them. Of a 2-D label map of at most 8
        classes without mask, level ``depth - 1`` is built on first read (the pass keeps
        only its :attr:`block_keys`).
    weighted : tuple of ndarray or None
        With a ``support`` of a binary or grey-level map, the weighted cells of every node.
    n_weighted : int
        Weighted cells of the map.
    block_keys : ndarray of uint8 or None
        Of a 1-D or 2-D label map without support: every node of the level above the cells
        by its partition of cells into classes, ``17 m + sum_y c_y^2`` (``m`` its cells; see
        :func:`~ibtree.core.count_kernels.label_block_tables`), shape ``level_shape(depth -
        1)`` as 2-D; that level's ``a``, ``b`` and ``Q`` are table entries of it. None for
        other maps.
    """

    def __init__(
        self,
        values: np.ndarray,
        *,
        levels: int | None = None,
        n_classes: int | None = None,
        support: np.ndarray | None = None,
        tolerance: float = 1e-12,
        threads: int | None = None,
        parallel_from: int = _PARALLEL_FROM,
    ):
        if (levels is None) == (n_classes is None):
            raise ValueError("give exactly one of levels and n_classes")
        self.shape = tuple(int(s) for s in values.shape)
        self.ndim = len(self.shape)
        self.depth = int(max(s - 1 for s in self.shape)).bit_length()
        self.is_labels = n_classes is not None
        self.levels = 1 if self.is_labels else int(levels)
        self.n_classes = int(n_classes) if self.is_labels else 2
        self.values = values.view(np.uint8) if values.dtype == bool else values
        self.support = support
        self.tolerance = float(tolerance)
        self._kernels = KERNELS.for_size(values.size)
        if threads is None:
            threads = _threads() if getattr(self._kernels, "with_numba", False) else 1
        self._threads = threads
        self._parallel_from = int(parallel_from)
        self._grid3 = tuple(self.shape) + (1,) * (3 - self.ndim)
        self._values3 = _as_3d(self.values)
        self._mask3 = _DUMMY if support is None else _as_3d(support.view(np.uint8))
        v = np.arange(self.levels + 1, dtype=np.int64)
        # f of a cell of value v: phi(v) + phi(L - v) (0 for L = 1 and for labels).
        self._cell_f = np.ascontiguousarray(count_kernels.PHI_TABLE[v] + count_kernels.PHI_TABLE[self.levels - v])
        self._hist: np.ndarray | None = None
        counts, weighted = self._count()
        self.weighted = None if weighted is None else tuple(weighted)
        for array in [array for array in counts if array is not PENDING] + list(self.weighted or ()):
            array.flags.writeable = False
        self.counts = LazyCounts(counts, self._cell_label_counts)
        if self.depth == 0:
            total = int(self.values.size if support is None else np.count_nonzero(support))
        elif self.is_labels:
            total = int(self.counts[0].sum())
        elif self.weighted is not None:
            total = int(self.weighted[0].sum())
        else:
            total = int(np.prod(self.shape, dtype=np.int64))
        self.n_weighted = total
        self.unit = 1.0 / (self.levels * total)
        self.neg_log_unit = math.log(self.levels * total)
        self._sums: tuple[float, float] | None = None
        self._values: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    # -- the pass over the cells -------------------------------------------------------------
    def _chunks(self, count: int, rows: int) -> int:
        if self._threads > 1 and count >= self._parallel_from:
            return max(1, min(rows, 4 * self._threads))
        return 1

    def chunks_of(self, count: int) -> int:
        """Pieces to split ``count`` independent node computations into among the threads
        (1: serial)."""
        return self._chunks(count, count)

    def _block_cells(self, level: int) -> int:
        return 1 << (self.ndim * (self.depth - level))

    def _sizes(self, level: int) -> tuple[int, int, int]:
        size = 1 << (self.depth - level)
        return tuple(size if axis < self.ndim else 1 for axis in range(3))

    def _count(self):
        kernels = self._kernels
        depth = self.depth
        counts: list[np.ndarray | None] = [None] * depth
        weighted: list[np.ndarray | None] | None = (
            [None] * depth if self.support is not None and not self.is_labels else None
        )
        binary = not self.is_labels and self.levels == 1
        self._patterns = None
        self.block_keys = None
        top = depth - 1
        if binary and self.ndim == 2 and self.support is None and depth >= 3:
            # The three levels above the cells in one pass over the cells.
            self._patterns, self._part_sums = self._count_bottom(counts)
            top = depth - 4
        elif self._keyed_labels() and depth >= 2:
            # The partition indices of level depth - 1 and the class counts of level depth - 2
            # in one pass over the cells; the class counts of level depth - 1 on first read.
            self._count_label_keys(counts)
            top = depth - 3
        for level in range(top, -1, -1):
            shape = tree_arrays.level_shape(self.shape, depth, level)
            cells = self._block_cells(level)
            width = self.n_classes if self.is_labels else 1
            out = np.empty((width,) + shape, dtype=_narrow(cells * self.levels))
            out4 = out.reshape((width,) + _as_3d(out[0]).shape)
            n_out = None if weighted is None else np.empty(shape, dtype=_narrow(cells))
            rows = shape[0]
            chunks = self._chunks(int(np.prod(shape)) << self.ndim if level == depth - 1 else int(np.prod(shape)), rows)
            if level == depth - 1:
                children = 8 if self.ndim == 3 else 4
                hist_shape = (children + 1, children + 1) if binary else (0, 0)
                if self.is_labels and self.ndim < 3 and self.support is None:
                    values2 = _as_2d(self.values)
                    out3 = out.reshape((width,) + _as_2d(out[0]).shape)
                    self.block_keys = np.empty(out3.shape[1:], dtype=np.uint8)
                    if chunks > 1:
                        kernels.cell_labels_2d_parallel(values2, out3, self.block_keys, chunks)
                    else:
                        kernels.cell_labels_2d(values2, out3, self.block_keys, 0, out3.shape[1])
                    self.block_keys.flags.writeable = False
                elif self.is_labels:
                    kernels.cell_labels(self._values3, self._mask3, self.support is not None, out4, 0, rows)
                elif self.ndim < 3 and self.support is None:
                    values2, out2 = _as_2d(self.values), _as_2d(out[0])
                    if chunks > 1:
                        hists = np.zeros((chunks,) + hist_shape, dtype=np.int64)
                        kernels.cell_sums_2d_parallel(values2, out2, hists)
                        self._hist = hists.sum(axis=0)
                    else:
                        self._hist = np.zeros(hist_shape, dtype=np.int64)
                        kernels.cell_sums_2d(values2, out2, self._hist, 0, out2.shape[0])
                else:
                    self._hist = np.zeros(hist_shape, dtype=np.int64)
                    kernels.cell_sums(
                        self._values3,
                        self._mask3,
                        self.support is not None,
                        out4[0],
                        _NO_N_OUT if n_out is None else _as_3d(n_out),
                        self._hist,
                        0,
                        rows,
                    )
            else:
                child = counts[level + 1]
                if self.ndim == 2 and self.is_labels and chunks > 1:
                    kernels.label_level_sums_2d_parallel(child, out, chunks)
                elif self.ndim < 3:
                    for y in range(width):  # class by class: 2-D indexing streams faster
                        child2, out2 = _as_2d(child[y]), _as_2d(out[y])
                        if chunks > 1:
                            kernels.level_sums_2d_parallel(child2, out2, chunks)
                        else:
                            kernels.level_sums_2d(child2, out2, 0, out2.shape[0])
                else:
                    kernels.level_sums(child.reshape((width,) + _as_3d(child[0]).shape), out4, 0, rows)
                if n_out is not None:
                    below = weighted[level + 1]
                    kernels.level_sums(_as_3d(below)[None], _as_3d(n_out)[None], 0, rows)
            counts[level] = out
            if weighted is not None:
                weighted[level] = n_out
        return counts, weighted

    def _keyed_labels(self) -> bool:
        """Whether the two levels above the cells of this map are counted in one pass
        (:func:`~ibtree.core.count_kernels.label_keys_2d`): a 1-D or 2-D label map of at
        most :data:`~ibtree.core.count_kernels.LANE_CLASSES` classes without mask."""
        return (
            self.is_labels
            and self.ndim < 3
            and self.support is None
            and self.n_classes <= count_kernels.LANE_CLASSES
            and self.values.dtype == np.uint8
        )

    def _count_label_keys(self, counts: list) -> None:
        """Levels ``depth - 1`` (its partition indices, :attr:`block_keys`) and ``depth - 2``
        (class counts) of a label map by :func:`~ibtree.core.count_kernels.label_keys_2d`;
        ``counts[depth - 1]`` is left to :class:`~ibtree.core.count_masses.LazyCounts` to build on first read."""
        depth = self.depth
        values2 = _as_2d(self.values)
        shape1 = self.level_shape(depth - 1)
        keys = np.empty(shape1 if self.ndim == 2 else (1,) + shape1, dtype=np.uint8)
        shape2 = self.level_shape(depth - 2)
        out = np.empty((self.n_classes,) + shape2, dtype=np.uint8)
        out3 = out.reshape((self.n_classes,) + _as_2d(out[0]).shape)
        chunks = self._chunks(self.values.size >> 2, out3.shape[1])
        if chunks > 1:
            self._kernels.label_keys_2d_parallel(values2, keys, out3, chunks)
        else:
            self._kernels.label_keys_2d(values2, keys, out3, 0, out3.shape[1])
        keys.flags.writeable = False
        self.block_keys = keys
        counts[depth - 1] = PENDING
        counts[depth - 2] = out

    def _cell_label_counts(self, level: int | None = None) -> np.ndarray:
        """The class counts of level ``depth - 1`` of a label map whose two lowest levels
        were counted in one pass (:meth:`_count_label_keys`): shape ``(K, *level_shape)``."""
        shape = self.level_shape(self.depth - 1)
        out = np.empty((self.n_classes,) + shape, dtype=np.uint8)
        out3 = out.reshape((self.n_classes,) + _as_2d(out[0]).shape)
        values2 = _as_2d(self.values)
        chunks = self._chunks(self.values.size, out3.shape[1])
        if chunks > 1:
            self._kernels.cell_labels_2d_parallel(values2, out3, _NO_KEYS, chunks)
        else:
            self._kernels.cell_labels_2d(values2, out3, _NO_KEYS, 0, out3.shape[1])
        out.flags.writeable = False
        return out

    def _count_bottom(self, counts: list):
        """Levels ``depth - 1 .. depth - 3`` of a binary 2-D map without mask by
        :func:`~ibtree.core.count_kernels.binary_bottom_2d`: sets ``counts`` there and the
        histogram of ``(n, S)`` of level ``depth - 1``; returns the histogram of the
        children's patterns of the whole nodes of level ``depth - 2`` (shape ``(625,)``) and
        the sums of ``a``, ``b`` of its other nodes."""
        depth = self.depth
        shapes = [self.level_shape(depth - k) for k in (1, 2, 3)]
        s1 = np.empty(shapes[0], dtype=np.uint8)
        s2 = np.empty(shapes[1], dtype=np.uint8)
        s3 = np.empty(shapes[2], dtype=np.uint8)
        rows = shapes[2][0]
        chunks = self._chunks(self.values.size >> 2, rows)
        hists = np.zeros((chunks, 5, 5), dtype=np.int64)
        patterns = np.zeros((chunks, 2, 625), dtype=np.int64)
        part_sums = np.zeros((chunks, 2))
        total = int(np.prod(self.shape, dtype=np.int64))
        unit, neg_log_unit = 1.0 / total, math.log(total)
        if self.shape[1] % 4 == 0 and self.values.flags.c_contiguous:
            words, pairs = self.values.view(np.uint32), s1.view(np.uint16)
        else:
            words, pairs = _NO_WORDS, _NO_PAIRS
        grids = (self.values, words, s1, pairs, s2, s3)
        scalars = (unit, neg_log_unit, self.tolerance)
        if chunks > 1:
            self._kernels.binary_bottom_2d_parallel(*grids, hists, patterns, part_sums, *scalars)
        else:
            self._kernels.binary_bottom_2d(*grids, hists[0], patterns[0], part_sums, *scalars, 0, 0, rows)
        patterns = patterns.sum(axis=(0, 1))
        hist = hists.sum(axis=0)
        digits = _PATTERN_DIGITS
        for k in range(4):
            np.add.at(hist[4], digits[:, k], patterns)
        self._hist = hist
        counts[depth - 1] = s1[None]
        counts[depth - 2] = s2[None]
        counts[depth - 3] = s3[None]
        return patterns, (math.fsum(part_sums[:, 0]), math.fsum(part_sums[:, 1]))

    def _pattern_tables(self, beta: float = 1.0):
        """``a``, ``b``, ``Q`` (shape ``(625,)`` each) of a whole node of level ``depth - 2``
        of a binary map by its children's pattern."""
        _, _, q_cells = self._bottom_tables(beta)
        out = np.empty((3, 625))
        kernels = self._kernels
        kernels.pattern_tables(q_cells, self.unit, self.neg_log_unit, self.tolerance, float(beta), *out)
        return out

    # -- node quantities -------------------------------------------------------------------------
    def level_shape(self, level: int) -> tuple[int, ...]:
        """Shape of level ``level`` (the nodes that meet the grid)."""
        return tree_arrays.level_shape(self.shape, self.depth, level)

    def _bottom_tables(self, beta: float | None = None):
        """``a[n, s]``, ``b[n, s]`` (and ``Q`` for ``beta``) of the level above the cells of a
        binary map, by the kernels' own :func:`~ibtree.core.count_kernels.finish`."""
        size = 9 if self.ndim == 3 else 5
        a = np.zeros((size, size))
        b = np.zeros((size, size))
        q = np.zeros((size, size))
        phi = count_kernels.PHI_TABLE
        inverse = 1.0 / beta if beta is not None else 0.0
        for n in range(size):
            for s in range(n + 1):
                a[n, s], b[n, s] = count_kernels.finish(
                    0.0, 0.0, phi[s] + phi[n - s], phi[n], n, 1, self.unit, self.neg_log_unit, self.tolerance
                )
                value = a[n, s] - b[n, s] * inverse
                q[n, s] = value if value > 0.0 else 0.0
        return a, b, q

    def bottom_tables_2d(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``a[n, s]``, ``b[n, s]`` (bits) of a node of the level above the cells with ``n``
        cells of sum ``s``, for a binary 2-D map without mask (None for any other map)."""
        if not self._bottom_by_table() or self.ndim != 2 or self.support is not None:
            return None
        a, b, _ = self._bottom_tables()
        return a, b

    def _lookup(self, table: np.ndarray, dtype) -> np.ndarray:
        """``table[n, S]`` over the level above the cells (binary maps)."""
        level = self.depth - 1
        shape = self.level_shape(level)
        out = np.empty(shape, dtype=dtype)
        node_n = _DUMMY if self.weighted is None else _as_3d(self.weighted[level])
        args = (
            _as_3d(self.counts[level][0]),
            node_n,
            self.weighted is not None,
            table,
            self._sizes(level),
            self._grid3,
        )
        chunks = self._chunks(out.size, shape[0])
        if chunks > 1:
            self._kernels.lookup_level_parallel(*args, _as_3d(out), chunks)
        else:
            self._kernels.lookup_level(*args, _as_3d(out), 0, shape[0])
        return out

    def _node_args(self, level: int):
        from_cells = level == self.depth - 1
        if self.is_labels:
            node = self.counts[level]
            node4 = node.reshape(node.shape[:1] + _as_3d(node[0]).shape)
            if from_cells:
                child4 = _NO_CHILDREN
            else:
                child = self.counts[level + 1]
                child4 = child.reshape(child.shape[:1] + _as_3d(child[0]).shape)
            return (child4, node4, from_cells, self.unit, self.neg_log_unit, self.tolerance)
        masked = self.weighted is not None
        node_n = _as_3d(self.weighted[level]) if masked else _DUMMY
        if from_cells:
            child_s = child_n = _DUMMY
            child_size = (1, 1, 1)
        else:
            child_s = _as_3d(self.counts[level + 1][0])
            child_n = _as_3d(self.weighted[level + 1]) if masked else _DUMMY
            child_size = self._sizes(level + 1)
        return (
            self._values3,
            self._mask3,
            self._cell_f,
            child_s,
            child_n,
            _as_3d(self.counts[level][0]),
            node_n,
            masked,
            from_cells,
            self.levels,
            child_size,
            self._sizes(level),
            self._grid3,
            self.unit,
            self.neg_log_unit,
            self.tolerance,
        )

    def _run(
        self,
        level: int,
        mode: int,
        flat=_NO_FLAT,
        beta: float = 1.0,
        below=_NO_LEVEL,
        child_q=_NO_TABLE,
        out_a=_EMPTY,
        out_b=_EMPTY,
        *,
        below_row: int = 0,
        out_offset: int = 0,
        first: int = 0,
        count: int | None = None,
    ) -> np.ndarray:
        """One node kernel over positions ``first .. first + count - 1`` of a level (all of it
        by default; the entries of ``flat`` in the gather modes). Returns the per-chunk sums."""
        gathering = mode in (count_kernels.GATHER_AB, count_kernels.GATHER_Q)
        if count is None:
            count = flat.size if gathering else int(np.prod(self.level_shape(level))) - first
        chunks = self._chunks(count, count)
        sums = np.zeros((chunks, 2))
        kernels = self._kernels
        if self.is_labels:
            args = self._node_args(level) + (mode, flat, float(beta), below, out_a, out_b, sums)
            if chunks > 1:
                kernels.label_nodes_parallel(*args, count)
            else:
                kernels.label_nodes(*args, 0, 0, count)
        else:
            args = self._node_args(level) + (
                mode,
                flat,
                float(beta),
                below,
                below_row,
                child_q,
                out_a,
                out_b,
                out_offset,
                sums,
            )
            if chunks > 1:
                kernels.binary_nodes_parallel(*args, first, count)
            else:
                kernels.binary_nodes(*args, 0, first, first + count)
        return sums

    def _bottom_by_table(self) -> bool:
        return not self.is_labels and self.levels == 1

    def a_b(self, level: int) -> tuple[np.ndarray, np.ndarray]:
        """``a``, ``b`` (bits) of every node of level ``level``: new arrays of its shape."""
        shape = self.level_shape(level)
        if level == self.depth - 1 and self._bottom_by_table():
            a, b, _ = self._bottom_tables()
            return self._lookup(a, np.float64), self._lookup(b, np.float64)
        a = np.empty(shape)
        b = np.empty(shape)
        self._run(level, count_kernels.WRITE_AB, out_a=a.reshape(-1), out_b=b.reshape(-1))
        return a, b

    def level_values(self, level: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`a_b` of a level, computed once and kept (read-only)."""
        if level not in self._values:
            a, b = self.a_b(level)
            a.flags.writeable = False
            b.flags.writeable = False
            self._values[level] = (a, b)
        return self._values[level]

    def a_b_at(self, level: int, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``a``, ``b`` of the nodes at C-order indices ``flat`` of level ``level``: shape (n,)."""
        flat = np.ascontiguousarray(flat, dtype=np.int64)
        if level in self._values:
            a, b = self._values[level]
            return a.reshape(-1)[flat], b.reshape(-1)[flat]
        if level == self.depth - 1 and self._bottom_by_table():
            a, b, _ = self._bottom_tables()
            return self.lookup_at(a, flat), self.lookup_at(b, flat)
        a = np.empty(flat.size)
        b = np.empty(flat.size)
        if flat.size:
            self._run(level, count_kernels.GATHER_AB, flat=flat, out_a=a, out_b=b)
        return a, b

    def sums(self) -> tuple[float, float]:
        """``(I(X;Y), H(X))`` in bits: the sums of ``a`` and of ``b`` over all interior nodes
        (computed once; a Q pass computes them on the way)."""
        if self._sums is None:
            self._set_sums(
                {
                    level: self._run(level, count_kernels.WRITE_AB)
                    for level in range(self.depth)
                    if not self._by_histogram(level)
                }
            )
        return self._sums

    def _by_histogram(self, level: int) -> bool:
        if level == self.depth - 2:
            return self._patterns is not None
        return level == self.depth - 1 and self._bottom_by_table() and self._hist is not None

    def _set_sums(self, per_level: dict) -> None:
        """Keep ``(I(X;Y), H(X))`` from the per-chunk sums of every level (those of the level
        above the cells of a binary map come from its histogram of ``(n, S)``)."""
        total_a: list[float] = []
        total_b: list[float] = []
        for level in range(self.depth):
            if self._by_histogram(level) and level == self.depth - 2:
                a, b, _ = self._pattern_tables()
                total_a.extend((a * self._patterns).tolist() + [self._part_sums[0]])
                total_b.extend((b * self._patterns).tolist() + [self._part_sums[1]])
            elif self._by_histogram(level):
                a, b, _ = self._bottom_tables()
                # Products of exact integers and table values, summed compensated.
                total_a.extend((a * self._hist).reshape(-1).tolist())
                total_b.extend((b * self._hist).reshape(-1).tolist())
            else:
                total_a.extend(per_level[level][:, 0].tolist())
                total_b.extend(per_level[level][:, 1].tolist())
        self._sums = (math.fsum(total_a), math.fsum(total_b))

    def pieces(self, count: int) -> int:
        """How many pieces a parallel kernel over ``count`` nodes (or leaves) of a binary
        map's slabs splits them into: 1 below ``8 * parallel_from`` (by default
        :data:`_LONG_PARALLEL_FROM`)."""
        return (
            self._chunks(count, count) if count >= self._parallel_from * (_LONG_PARALLEL_FROM // _PARALLEL_FROM) else 1
        )


def _threads() -> int:
    import numba

    return numba.get_num_threads()
