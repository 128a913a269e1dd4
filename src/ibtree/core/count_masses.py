"""``p(t, y)`` of the nodes of a discrete map from its counts, and the counts themselves: the
part of :class:`~ibtree.core.counting.LevelCounts` that reads node masses and the levels of
counts (one of which may be built on first read). :class:`CountMasses` is a mixin: its
methods read the counts and kernels :class:`~ibtree.core.counting.LevelCounts` builds."""

from __future__ import annotations

import numpy as np

__all__ = ["PENDING", "CountMasses", "LazyCounts"]

#: A level of counts still to build (see :class:`LazyCounts`), told apart by identity.
PENDING = np.zeros(0, dtype=np.uint8)


class CountMasses:
    """``p(t, y)`` of a level or of listed nodes, table lookups by ``(n, S)`` at the level
    above the cells, and the cells under nodes (a mixin of ``LevelCounts``)."""

    def lookup_at(self, table: np.ndarray, flat: np.ndarray) -> np.ndarray:
        """``table[n, S]`` of the nodes at C-order indices ``flat`` of the level above the cells."""
        level = self.depth - 1
        if self.weighted is None and self.ndim == 2:  # one pass, no arrays of n and S
            out = np.empty(len(flat), dtype=table.dtype)
            flat = np.ascontiguousarray(flat, dtype=np.int64)
            self._kernels.lookup_at_2d(flat, self.counts[level][0], table, 2, self.shape, out)
            return out
        s = self.counts[level][0].reshape(-1)[flat]
        if self.weighted is not None:
            n = self.weighted[level].reshape(-1)[flat]
        else:
            n = self._geometry_at(level, flat)
        return table[n, s]

    def _geometry_at(self, level: int, flat: np.ndarray) -> np.ndarray:
        """Cells under the nodes at C-order indices ``flat`` of level ``level`` (no mask)."""
        size = 1 << (self.depth - level)
        shape = self.level_shape(level)
        if all(side % size == 0 for side in self.shape):
            # Every node of the level is whole: one count for all, no array per node.
            return np.broadcast_to(np.int64(size**self.ndim), flat.shape)
        n = np.ones(flat.size, dtype=np.int64)
        for axis, index in enumerate(np.unravel_index(flat, shape)):
            n *= np.minimum(size, self.shape[axis] - index * size)
        return n

    def masses(self, level: int) -> np.ndarray:
        """``p(t, y)`` of every node of level ``level``: shape ``(K, *level_shape)``."""
        shape = self.level_shape(level)
        counts = self.counts[level]
        if self.is_labels:
            return counts * self.unit
        total = self._weighted_cells(level, shape) * self.levels
        mass = np.empty((2,) + shape)
        np.subtract(total, counts[0], out=mass[0], dtype=np.float64, casting="unsafe")
        mass[0] *= self.unit
        np.multiply(counts[0], self.unit, out=mass[1])
        return mass

    def masses_at(self, level: int, flat: np.ndarray) -> np.ndarray:
        """``p(t, y)`` of the nodes at C-order indices ``flat``: shape ``(K, n)``."""
        counts = self.counts[level].reshape(self.counts[level].shape[0], -1)[:, flat]
        if self.is_labels:
            return counts * self.unit
        if self.weighted is not None:
            n = self.weighted[level].reshape(-1)[flat].astype(np.int64)
        else:
            n = self._geometry_at(level, flat)
        s = counts[0].astype(np.int64)
        return np.stack([(self.levels * n - s) * self.unit, s * self.unit])

    def _weighted_cells(self, level: int, shape) -> np.ndarray:
        if self.weighted is not None:
            return self.weighted[level].astype(np.int64)
        size = 1 << (self.depth - level)
        n = np.ones(shape, dtype=np.int64)
        for axis, side in enumerate(self.shape):
            along = np.minimum(size, side - np.arange(shape[axis]) * size)
            n *= along.reshape((-1,) + (1,) * (len(shape) - axis - 1))
        return n


class LazyCounts:
    """``LevelCounts.counts``: a read-only sequence of every level's counts, of which a level
    held as :data:`PENDING` is built on first read by ``build(level)`` (two threads reading
    it at once may each build it: the same array).

    >>> counts = LazyCounts([np.ones(1), PENDING], lambda level: np.zeros(4))
    >>> len(counts), counts[-1].tolist()
    (2, [0.0, 0.0, 0.0, 0.0])
    """

    __slots__ = ("_build", "_levels")

    def __init__(self, levels: list, build) -> None:
        self._levels = levels
        self._build = build

    def __len__(self) -> int:
        return len(self._levels)

    def __getitem__(self, level: int) -> np.ndarray:
        array = self._levels[level]
        if array is PENDING:
            array = self._build(level)
            self._levels[level] = array
        return array

    def __iter__(self):
        return (self[level] for level in range(len(self._levels)))
