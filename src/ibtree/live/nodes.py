"""Node bookkeeping of a live tree: rows ``(level, i_0, ...)`` of nodes and their C-order
(flat) indices in a level's array, with the set operations the updates need."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.levels import level_shape, upsample
from .kernels import ADDED, REFRESHED, REMOVED

__all__ = [
    "LeafChanges",
    "c_order",
    "changes_between",
    "changes_of_codes",
    "ids_of_rows",
    "leaf_rows",
    "leaves_over",
    "node_rows",
    "rows_in",
    "rows_of_ids",
    "sorted_rows",
]


def c_order(cells, known, shape) -> np.ndarray:
    """The order that sorts the known cells of some blocks by their C-order cell index."""
    flat = np.ravel_multi_index(tuple(np.broadcast_to(a, known.shape)[known] for a in cells), shape)
    return np.argsort(flat, kind="stable")


def node_rows(level: int, flat: np.ndarray, shape) -> np.ndarray:
    rows = np.empty((flat.size, 1 + len(shape)), dtype=np.int64)
    rows[:, 0] = level
    for axis, index in enumerate(np.unravel_index(flat, shape), start=1):
        rows[:, axis] = index
    return rows


def changes_of_codes(codes: np.ndarray, offsets: np.ndarray, shapes: np.ndarray, ndim: int) -> LeafChanges:
    """:class:`LeafChanges` of the codes ``id * 3 + kind`` of
    :func:`~ibtree.live.kernels.update_tree` (ids as :func:`rows_of_ids` reads them).

    >>> offsets, shapes = np.array([0, 1]), np.array([[1, 1, 1], [2, 1, 1]])
    >>> changes = changes_of_codes(np.array([0 * 3 + 0, 2 * 3 + 1, 1 * 3 + 1]), offsets, shapes, 1)
    >>> changes.removed.tolist(), changes.added.tolist(), changes.refreshed.tolist()
    ([[0, 0]], [[1, 0], [1, 1]], [])
    """
    # One sort and one conversion for all three kinds: sorted codes are sorted by id, and a
    # stable partition by kind keeps each kind's ids in order.
    codes = np.sort(codes)
    kind = codes % 3
    order = np.argsort(kind, kind="stable")
    rows = rows_of_ids(codes[order] // 3, offsets, shapes, ndim)
    bounds = np.searchsorted(kind[order], (REMOVED, ADDED, REFRESHED, 3))
    removed, added, refreshed = (rows[bounds[k] : bounds[k + 1]] for k in range(3))
    return LeafChanges(removed=removed, added=added, refreshed=refreshed)


def rows_of_ids(ids: np.ndarray, offsets: np.ndarray, shapes: np.ndarray, ndim: int) -> np.ndarray:
    """Rows ``(level, i_0, ..., i_{d-1})`` of node ids (:mod:`ibtree.live.kernels`: levels
    ``0 .. depth - 1`` one after another from ``offsets``, then the cells; ``shapes`` the
    levels' 3-axis shapes), in the order of ``ids``.

    >>> offsets, shapes = np.array([0, 1]), np.array([[1, 1, 1], [2, 1, 1]])
    >>> rows_of_ids(np.array([0, 2]), offsets, shapes, 1).tolist()
    [[0, 0], [1, 1]]
    """
    rows = np.empty((ids.size, 1 + ndim), dtype=np.int64)
    if not ids.size:
        return rows
    level = np.searchsorted(offsets, ids, side="right") - 1
    rows[:, 0] = level
    local = ids - offsets[level]
    deep = shapes[level, 2]
    cols = shapes[level, 1]
    index = (local // deep // cols, local // deep % cols, local % deep)
    for axis in range(ndim):
        rows[:, 1 + axis] = index[axis]
    return rows


def ids_of_rows(rows: np.ndarray, offsets: np.ndarray, shapes: np.ndarray, ndim: int) -> np.ndarray:
    """Node ids of rows ``(level, i_0, ...)`` of nodes above the cells: the inverse of
    :func:`rows_of_ids`.

    >>> offsets, shapes = np.array([0, 1, 3]), np.array([[1, 1, 1], [2, 1, 1], [4, 1, 1]])
    >>> ids_of_rows(np.array([[0, 0], [1, 1]]), offsets, shapes, 1).tolist()
    [0, 2]
    """
    level_shapes = shapes[rows[:, 0]]
    ids = rows[:, 1].copy()
    for axis in (1, 2):
        ids *= level_shapes[:, axis]
        if axis < ndim:
            ids += rows[:, 1 + axis]
    ids += offsets[rows[:, 0]]
    return ids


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


@dataclass(frozen=True, eq=False)
class LeafChanges:
    """What an update changed in the tree: the return value of
    :meth:`~ibtree.live.LiveAbstraction.update` and of its ``set_beta``.

    The tree after the change is the tree before it, less the ``removed`` leaves, plus the
    ``added`` ones (the two never share a row). Rows are ``(level, i_0, ..., i_{d-1})``:
    level 0 is the root, level ``depth`` the cells, and the node of level ``k`` with index
    ``i`` covers cells ``[i * 2**(depth - k), (i + 1) * 2**(depth - k))`` on each axis. Every
    array is int64 and sorted lexicographically (level first); this layout is kept stable
    for code that follows a live tree (a planner's leaf graph).

    Attributes
    ----------
    removed, added : ndarray of int64, shape (n, 1 + d)
        Leaves that left the tree and that joined it.
    refreshed : ndarray of int64, shape (m, 1 + d)
        Leaves that stayed but hold changed cells (their ``p(t, y)`` changed; empty after
        ``set_beta``).
    """

    removed: np.ndarray
    added: np.ndarray
    refreshed: np.ndarray

    @property
    def n_changed(self) -> int:
        """Leaves removed plus leaves added."""
        return int(self.removed.shape[0] + self.added.shape[0])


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
