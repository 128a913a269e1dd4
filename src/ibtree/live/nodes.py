"""Node bookkeeping of a live tree: rows ``(level, i_0, ...)`` of nodes and their C-order
(flat) indices in a level's array, with the set operations the updates need."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.levels import level_shape, upsample

__all__ = [
    "EMPTY",
    "LeafChanges",
    "changes_between",
    "c_order",
    "children_flat",
    "leaf_rows",
    "leaves_over",
    "node_rows",
    "region_rows",
    "rows_in",
    "sorted_rows",
]

#: No flat indices.
EMPTY = np.empty(0, dtype=np.int64)


def region_rows(level: int, mask: np.ndarray, start) -> np.ndarray:
    """Rows ``(level, i...)`` of the True entries of ``mask``, a region at ``start``."""
    local = np.nonzero(mask)
    rows = np.empty((local[0].size, 1 + mask.ndim), dtype=np.int64)
    rows[:, 0] = level
    for axis, (index, offset) in enumerate(zip(local, start, strict=True), start=1):
        rows[:, axis] = index + offset
    return rows


def c_order(cells, known, shape) -> np.ndarray:
    """The order that sorts the known cells of some blocks by their C-order cell index."""
    flat = np.ravel_multi_index(tuple(np.broadcast_to(a, known.shape)[known] for a in cells), shape)
    return np.argsort(flat, kind="stable")


def children_flat(parent_flat: np.ndarray, parent_shape, shape) -> np.ndarray:
    if not parent_flat.size:
        return np.empty(0, dtype=np.int64)
    ndim = len(shape)
    coords = np.unravel_index(parent_flat, parent_shape)
    flat = np.zeros((parent_flat.size, 1 << ndim), dtype=np.int64)
    inside = np.ones(flat.shape, dtype=bool)
    for axis, size in enumerate(shape):
        offsets = (np.arange(1 << ndim) >> (ndim - 1 - axis)) & 1
        index = 2 * coords[axis][:, None] + offsets[None, :]
        inside &= index < size
        flat *= size
        flat += index
    out = flat[inside]
    out.sort()
    return out


def node_rows(level: int, flat: np.ndarray, shape) -> np.ndarray:
    rows = np.empty((flat.size, 1 + len(shape)), dtype=np.int64)
    rows[:, 0] = level
    for axis, index in enumerate(np.unravel_index(flat, shape), start=1):
        rows[:, axis] = index
    return rows


def sorted_rows(rows: np.ndarray) -> np.ndarray:
    if rows.shape[0] < 2:
        return rows
    order = np.lexsort(rows.T[::-1])
    return rows[order]


def rows_in(rows: np.ndarray, table: np.ndarray) -> np.ndarray:
    if not table.size or not rows.size:
        return np.zeros(rows.shape[0], dtype=bool)
    view = lambda x: np.ascontiguousarray(x).view([("", x.dtype)] * x.shape[1]).reshape(-1)  # noqa: E731
    return np.isin(view(rows), view(table))


def leaf_rows(interior, shape, depth) -> np.ndarray:
    rows = []
    parent = np.ones((1,) * len(shape), dtype=bool)
    for level in range(depth + 1):
        here_shape = level_shape(shape, depth, level)
        if level > 0:
            parent = upsample(interior[level - 1], here_shape)
        here = interior[level] if level < depth else np.zeros(here_shape, dtype=bool)
        leaf = parent & ~here
        rows.append(node_rows(level, np.flatnonzero(leaf), here_shape))
    return sorted_rows(np.concatenate(rows))


def leaves_over(interior, shapes, corner, size) -> np.ndarray:
    """Sorted leaf rows of the tree of per-level ``interior`` masks (level shapes
    ``shapes``, cells last) that hold cells of the box at ``corner`` of ``size``."""
    depth = len(shapes) - 1
    rows = []
    lower = list(corner)
    upper = [c + s for c, s in zip(corner, size, strict=True)]
    boxes = []
    for level in range(depth, -1, -1):
        boxes.append((level, tuple(slice(lo, hi) for lo, hi in zip(lower, upper, strict=True))))
        lower = [x >> 1 for x in lower]
        upper = [((x - 1) >> 1) + 1 for x in upper]
    for level, box in reversed(boxes):
        shape = shapes[level]
        if level == 0:
            parent = np.ones((1,) * len(corner), dtype=bool)
        else:
            parent = interior[level - 1][np.ix_(*[np.arange(s.start, s.stop) >> 1 for s in box])]
        here = interior[level][box] if level < depth else np.zeros(parent.shape, dtype=bool)
        leaf = parent & ~here
        if leaf.any():
            local = np.nonzero(leaf)
            flat = np.ravel_multi_index(tuple(i + s.start for i, s in zip(local, box, strict=True)), shape)
            rows.append(node_rows(level, flat, shape))
    if not rows:
        return np.empty((0, 1 + len(corner)), dtype=np.int64)
    return sorted_rows(np.concatenate(rows))


@dataclass(frozen=True, eq=False)
class LeafChanges:
    """What an update changed in the tree.

    Attributes
    ----------
    removed, added : ndarray of int64, shape (n, 1 + d)
        Leaves ``(level, i_0, ..., i_{d-1})`` that left the tree and that joined it, sorted.
    refreshed : ndarray of int64, shape (m, 1 + d)
        Leaves that stayed but hold changed cells (their ``p(t, y)`` changed), sorted.
    """

    removed: np.ndarray
    added: np.ndarray
    refreshed: np.ndarray

    @property
    def n_changed(self) -> int:
        """Leaves removed plus leaves added."""
        return int(self.removed.shape[0] + self.added.shape[0])


def changes_between(before, after, shape, depth: int, shapes, box) -> LeafChanges:
    """The leaves removed and added between two trees' interior masks (``before``, ``after``:
    one bool array per level), and the leaves of ``after`` over the cells of ``box`` (a tuple
    of slices) whose values may have changed (``refreshed``, the added ones left out)."""
    corner = tuple(s.start for s in box)
    size = tuple(s.stop - s.start for s in box)
    old = leaf_rows(before, shape, depth)
    new = leaf_rows(after, shape, depth)
    removed = sorted_rows(old[~rows_in(old, new)])
    added = sorted_rows(new[~rows_in(new, old)])
    refreshed = leaves_over(after, shapes, corner, size)
    if added.size and refreshed.size:
        refreshed = refreshed[~rows_in(refreshed, added)]
    return LeafChanges(removed=removed, added=added, refreshed=refreshed)
