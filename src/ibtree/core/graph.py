"""The leaf graph of an abstraction: which leaves touch, and how far apart their centres are.

An agent that plans on an abstraction moves from leaf to leaf. This module works on the leaf
rows ``(level, i_0, ..., i_{d-1})`` of a pruned tree, its depth and the grid shape only (the
same arrays :class:`~ibtree.core.abstraction.Abstraction` holds), so it sits below the abstraction
module; :meth:`Abstraction.leaf_of <ibtree.core.abstraction.Abstraction.leaf_of>` and
:meth:`Abstraction.leaf_graph <ibtree.core.abstraction.Abstraction.leaf_graph>` delegate here.

Leaf ``j`` at level ``k`` covers the cells ``i * 2**(depth - k) <= index < (i + 1) *
2**(depth - k)`` on every axis, cropped to the grid. Two leaves are adjacent when their boxes
share a face (connectivity 4 in 2-D, 6 in 3-D) or, for connectivity 8 (2-D) or 26 (3-D), also
when they touch only at a corner or an edge; leaves of any size ratio are compared.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import InputError

__all__ = ["CONNECTIVITIES", "leaf_boxes", "leaf_centres", "leaf_graph", "leaf_of", "neighbour_offsets"]

#: Connectivities per grid dimension: face-sharing first, then face, edge or corner.
CONNECTIVITIES = {1: (2,), 2: (4, 8), 3: (6, 26)}


def neighbour_offsets(ndim: int, connectivity: int) -> np.ndarray:
    """The cell offsets ``o`` with ``o > 0`` in lexicographic order, one of each pair ``+-o``.

    Parameters
    ----------
    ndim : int
        Grid dimensions d (1 to 3).
    connectivity : int
        ``2`` (1-D), ``4`` or ``8`` (2-D), ``6`` or ``26`` (3-D).

    Returns
    -------
    offsets : ndarray of int64, shape (connectivity // 2, ndim)

    Examples
    --------
    >>> neighbour_offsets(2, 4).tolist()
    [[0, 1], [1, 0]]
    >>> neighbour_offsets(2, 8).tolist()
    [[0, 1], [1, -1], [1, 0], [1, 1]]
    """
    if connectivity not in CONNECTIVITIES.get(ndim, ()):
        allowed = " or ".join(map(str, CONNECTIVITIES.get(ndim, ())))
        raise InputError(f"connectivity: {ndim}-D grids take {allowed}, got {connectivity!r}")
    full = connectivity == CONNECTIVITIES[ndim][-1]
    rows = []
    for offset in itertools.product((-1, 0, 1), repeat=ndim):
        nonzero = [v for v in offset if v != 0]
        # Keep one of each pair: the first non-zero component positive.
        if not nonzero or nonzero[0] < 0:
            continue
        if full or len(nonzero) == 1:
            rows.append(offset)
    return np.array(rows, dtype=np.int64).reshape(-1, ndim)


def leaf_boxes(leaves, depth: int, shape) -> tuple[np.ndarray, np.ndarray]:
    """Cell boxes of leaf rows, cropped to the grid.

    Parameters
    ----------
    leaves : array_like of int, shape (n_leaves, 1 + d)
        Rows ``(level, i_0, ..., i_{d-1})``.
    depth : int
    shape : tuple of int, length d

    Returns
    -------
    lower, upper : ndarray of int64, shape (n_leaves, d)
        Leaf ``j`` covers cells ``lower[j] <= index < upper[j]``.

    Examples
    --------
    >>> lower, upper = leaf_boxes([[1, 0, 1], [2, 3, 0]], 2, (3, 3))
    >>> lower.tolist(), upper.tolist()
    ([[0, 2], [3, 0]], [[2, 3], [3, 1]])
    """
    # C order whatever the rows' order (a tree read from a file may be column-major): the
    # boxes keep their operands' order, and the planner's kernel compiles for one layout.
    leaves = np.ascontiguousarray(leaves, dtype=np.int64)
    size = (np.int64(1) << (depth - leaves[:, 0]))[:, None]
    lower = leaves[:, 1:] * size
    upper = np.minimum(lower + size, np.asarray(shape, dtype=np.int64))
    return lower, upper


def leaf_centres(leaves, depth: int, shape) -> np.ndarray:
    """Centres of the leaves' boxes cropped to the grid, in cells, shape (n_leaves, d).

    Cell ``i`` spans ``[i, i + 1)``, so a single cell's centre is ``i + 0.5``.

    >>> leaf_centres([[1, 0, 1], [2, 1, 1]], 2, (3, 3)).tolist()
    [[1.0, 2.5], [1.5, 1.5]]
    """
    lower, upper = leaf_boxes(leaves, depth, shape)
    return (lower + upper) / 2.0


def leaf_of(leaves, depth: int, shape, points) -> np.ndarray:
    """The leaf (row number of ``leaves``) holding each cell.

    Parameters
    ----------
    leaves : array_like of int, shape (n_leaves, 1 + d)
        Leaf rows of a pruned tree whose leaves cover the grid (any order).
    depth : int
    shape : tuple of int, length d
    points : array_like of int, shape (n, d) or (d,)
        Cell indices in array axis order (row, column[, slice]).

    Returns
    -------
    leaf : ndarray of int64, shape (n,) (a scalar array for a single point of shape (d,))

    Raises
    ------
    InputError
        A point outside the grid, or not of d integer coordinates.

    Notes
    -----
    For every level ``k`` that has leaves, the point's ancestor at level ``k`` is
    ``point >> (depth - k)``; a sorted search finds it among that level's leaves. Work is
    ``O(n log n_leaves)`` per level, independent of the grid size.

    Examples
    --------
    >>> leaves = [[1, 0, 0], [1, 0, 1], [1, 1, 0], [2, 2, 2], [2, 2, 3], [2, 3, 2], [2, 3, 3]]
    >>> leaf_of(leaves, 2, (4, 4), [[0, 0], [3, 1], [2, 3]]).tolist()
    [0, 2, 4]
    """
    leaves = np.asarray(leaves, dtype=np.int64)
    shape = tuple(int(s) for s in shape)
    ndim = len(shape)
    array = np.asarray(points)
    single = array.ndim == 1
    if array.size == 0:
        return np.empty(0, dtype=np.int64)
    points = np.atleast_2d(array)
    if points.ndim != 2 or points.shape[1] != ndim:
        raise InputError(f"points: expected cell indices of shape (n, {ndim}), got shape {array.shape}")
    if not np.issubdtype(points.dtype, np.integer):
        if not (np.isfinite(points).all() and (points == np.round(points)).all()):
            raise InputError("points: cell indices must be integers")
        points = points.astype(np.int64)
    points = points.astype(np.int64, copy=False)
    outside = ((points < 0) | (points >= np.asarray(shape))).any(axis=1)
    if outside.any():
        first = points[np.flatnonzero(outside)[0]].tolist()
        raise InputError(f"points: cell {first} is outside the grid of shape {shape}")
    result = np.full(points.shape[0], -1, dtype=np.int64)
    levels = leaves[:, 0]
    for level in np.unique(levels):
        here = np.flatnonzero(levels == level)
        keys = _keys(leaves[here, 1:], depth)
        order = np.argsort(keys, kind="stable")
        keys, here = keys[order], here[order]
        wanted = _keys(points >> (depth - int(level)), depth)
        slot = np.minimum(np.searchsorted(keys, wanted), keys.size - 1)
        hit = (keys[slot] == wanted) & (result < 0)
        result[hit] = here[slot[hit]]
    if (result < 0).any():
        first = points[np.flatnonzero(result < 0)[0]].tolist()
        raise InputError(f"points: no leaf holds cell {first} (the leaves do not cover the grid)")
    return result[0] if single else result


def _keys(indices: np.ndarray, depth: int) -> np.ndarray:
    """One int64 per index row, in the row's lexicographic order (``depth`` bits per axis)."""
    key = np.zeros(indices.shape[0], dtype=np.int64)
    for axis in range(indices.shape[1]):
        key = (key << depth) | indices[:, axis]
    return key


def leaf_graph(leaves, depth: int, shape, *, connectivity: int | None = None, encoder=None):
    """Adjacency of the leaves as a symmetric ``scipy.sparse`` CSR matrix.

    Parameters
    ----------
    leaves : array_like of int, shape (n_leaves, 1 + d)
        Leaf rows (only leaves meeting the grid; leaves entirely in the padding are not
        vertices).
    depth : int
    shape : tuple of int, length d
    connectivity : int, optional
        4 or 8 in 2-D (default 8), 6 or 26 in 3-D (default 26), 2 in 1-D.
    encoder : ndarray of int, shape ``shape``, optional
        Each cell's leaf number, if already known (it is computed with :func:`leaf_of`
        otherwise).

    Returns
    -------
    graph : scipy.sparse.csr_array of float64, shape (n_leaves, n_leaves)
        ``graph[u, v]`` is the Euclidean distance in cells between the centres of the boxes
        of leaves ``u`` and ``v`` (cropped to the grid) when they are adjacent; no entry
        otherwise (the diagonal is empty).

    Notes
    -----
    Two boxes share a face exactly when some cell of one and some cell of the other differ by
    a unit step along one axis, and they touch at all (face, edge or corner) exactly when two
    such cells differ by a step in ``{-1, 0, 1}^d``. So the encoder is compared with its
    shifted copies, one per offset of :func:`neighbour_offsets`, and the differing pairs
    are kept once: ``O(cells * connectivity)`` array work, no loop over leaves.

    Examples
    --------
    The four cells of a 2 x 2 grid: face neighbours 1 apart, the diagonal ones sqrt(2).

    >>> graph = leaf_graph([[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]], 1, (2, 2), connectivity=4)
    >>> graph.toarray().tolist()
    [[0.0, 1.0, 1.0, 0.0], [1.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 1.0, 0.0]]
    >>> round(float(leaf_graph([[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]], 1, (2, 2))[0, 3]), 4)
    1.4142
    """
    from scipy import sparse

    leaves = np.asarray(leaves, dtype=np.int64)
    shape = tuple(int(s) for s in shape)
    ndim = len(shape)
    if connectivity is None:
        connectivity = CONNECTIVITIES.get(ndim, (0,))[-1]
    offsets = neighbour_offsets(ndim, connectivity)
    n_leaves = leaves.shape[0]
    if encoder is None:
        cells = np.indices(shape).reshape(ndim, -1).T
        encoder = leaf_of(leaves, depth, shape, cells).reshape(shape)
    encoder = np.asarray(encoder)
    if encoder.shape != shape:
        raise InputError(f"encoder: shape {encoder.shape} does not match the grid {shape}")
    pairs = []
    for offset in offsets:
        here = tuple(slice(max(0, -o), s - max(0, o)) for o, s in zip(offset, shape))
        there = tuple(slice(max(0, o), s - max(0, -o)) for o, s in zip(offset, shape))
        a, b = encoder[here], encoder[there]
        differ = a != b
        if differ.any():
            u, v = a[differ].astype(np.int64), b[differ].astype(np.int64)
            pairs.append(np.minimum(u, v) * n_leaves + np.maximum(u, v))
    if pairs:
        keys = np.unique(np.concatenate(pairs))
        u, v = np.divmod(keys, n_leaves)
    else:
        u = v = np.empty(0, dtype=np.int64)
    centres = leaf_centres(leaves, depth, shape)
    weight = np.sqrt(((centres[u] - centres[v]) ** 2).sum(axis=1))
    rows = np.concatenate([u, v])
    cols = np.concatenate([v, u])
    graph = sparse.csr_array((np.concatenate([weight, weight]), (rows, cols)), shape=(n_leaves, n_leaves))
    graph.sort_indices()
    return graph
