"""The full-resolution grid an agent moves on: traversable cells and their 8-connected graph.

Movement follows the MovingAI benchmark rules: 8-connected, cost 1 for a straight step and
sqrt(2) for a diagonal one, and a diagonal step only when both orthogonal neighbours it
passes are traversable (no corner cutting). Graphs are built with array operations; searches
use ``scipy.sparse.csgraph``.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from ..errors import InputError

__all__ = [
    "DIAGONAL_COST",
    "GridGraph",
    "free_threshold",
    "grid_graph",
    "path_length",
    "int32_indices",
    "traversable_cells",
    "walk",
]


#: Cost of a diagonal step (a straight one costs 1).
DIAGONAL_COST = math.sqrt(2.0)


#: The 8 moves (row, column) in a fixed order: 4 straight, then 4 diagonal.
_MOVES = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)], dtype=np.int64)


# -- traversable cells -----------------------------------------------------------------------
def free_threshold(map_data) -> float:
    """The occupancy below which a cell of ``map_data`` is free: ROS ``free_thresh``, else 0.5.

    >>> from ibtree.io import MapData
    >>> free_threshold(MapData(occupancy=None, meta={"format": "ros", "free_thresh": 0.196}))
    0.196
    """
    if map_data.meta.get("format") == "ros":
        return float(map_data.meta["free_thresh"])
    return 0.5


def _known_cells(map_data) -> np.ndarray | None:
    """Which cells are known (None: all of them).

    ``MapData.known``: the reader's mask of observed cells (ROS unknown pixels are not).
    """
    return None if map_data.known is None else np.asarray(map_data.known, dtype=bool)


def traversable_cells(map_data, *, unknown_traversable: bool = False) -> np.ndarray:
    """The cells an agent may stand on: ``p(occupied | x)`` below the map's free threshold.

    Parameters
    ----------
    map_data : ibtree.io.MapData
        A 2-D binary map (occupancy, or ``p_y_given_x`` with K = 2, class 1 occupied).
        MovingAI ``. G S`` cells have occupancy 0 and are traversable, ``@ O T W`` are not.
    unknown_traversable : bool, optional
        Whether unknown cells (ROS unknown pixels) count as traversable. They do not by
        default: unknown is not free.

    Returns
    -------
    traversable : ndarray of bool, shape (rows, columns)

    Raises
    ------
    InputError
        A map that is not 2-D or has more than two classes.

    Examples
    --------
    >>> from ibtree.io import MapData
    >>> traversable_cells(MapData(occupancy=np.array([[0.0, 0.4, 0.5, 1.0]]))).tolist()
    [[True, True, False, False]]
    """
    if map_data.occupancy is not None:
        occupancy = np.asarray(map_data.occupancy, dtype=np.float64)
    else:
        conditional = np.asarray(map_data.p_y_given_x)
        if conditional.shape[-1] != 2:
            raise InputError(
                f"{map_data.source}: planning needs an occupancy map (K = 2), this one has "
                f"K = {conditional.shape[-1]} classes"
            )
        occupancy = conditional[..., 1]
    if occupancy.ndim != 2:
        raise InputError(f"{map_data.source}: planning needs a 2-D map, this one is {occupancy.ndim}-D")
    traversable = occupancy < free_threshold(map_data)
    known = _known_cells(map_data)
    if known is not None:
        traversable = np.where(known, traversable, bool(unknown_traversable))
    return traversable


# -- the full-resolution grid graph ------------------------------------------------------------
def grid_graph(traversable):
    """The MovingAI movement graph of a grid: 8-connected, no corner cutting.

    Parameters
    ----------
    traversable : array_like of bool, shape (rows, columns)

    Returns
    -------
    graph : scipy.sparse.csr_array of float64, shape (rows * columns,) * 2
        Vertex ``r * columns + c`` is cell ``(r, c)``. Between traversable cells, a straight
        step costs 1 and a diagonal one sqrt(2), the latter only when both cells it passes
        beside are traversable. Symmetric; obstacles have no edges.

    Examples
    --------
    >>> graph = grid_graph([[True, True], [False, True]])
    >>> graph.toarray().round(4).tolist()
    [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
    """
    traversable = np.asarray(traversable, dtype=bool)
    rows, columns = traversable.shape
    cells = np.flatnonzero(traversable)
    return _graph_on(traversable.ravel(), rows, columns, cells)


def _graph_on(flat: np.ndarray, rows: int, columns: int, cells: np.ndarray):
    """The movement graph of the grid (vertex ``r * columns + c``) with edges out of ``cells``
    (sorted linear indices of traversable cells): CSR built directly, row by row."""
    from scipy import sparse

    n_cells = rows * columns
    row, column = np.divmod(cells, columns)
    target = np.empty((cells.size, 8), dtype=np.int64)
    valid = np.empty((cells.size, 8), dtype=bool)
    for k, (dr, dc) in enumerate(_MOVES):
        inside = (row + dr >= 0) & (row + dr < rows) & (column + dc >= 0) & (column + dc < columns)
        neighbour = np.where(inside, cells + dr * columns + dc, 0)
        ok = inside & flat[neighbour]
        if dr and dc:
            # No corner cutting: both cells beside a diagonal step must be traversable.
            ok &= flat[np.where(inside, cells + dr * columns, 0)] & flat[np.where(inside, cells + dc, 0)]
        target[:, k] = neighbour
        valid[:, k] = ok
    weights = np.broadcast_to(np.array([1.0] * 4 + [DIAGONAL_COST] * 4), valid.shape)
    counts = np.zeros(n_cells, dtype=np.int64)
    counts[cells] = valid.sum(axis=1)
    indptr = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    return int32_indices(sparse.csr_array((weights[valid], target[valid], indptr), shape=(n_cells, n_cells)))


def int32_indices(graph):
    """The same CSR graph with int32 ``indices`` and ``indptr`` when they fit.

    ``scipy.sparse.csgraph`` works with int32 indices and converts any other graph on every
    call, which costs O(edges) per search: convert once.
    """
    if graph.nnz < 2**31 - 1 and graph.shape[0] < 2**31 - 1:
        graph.indices = graph.indices.astype(np.int32, copy=False)
        graph.indptr = graph.indptr.astype(np.int32, copy=False)
    return graph


def path_length(cells) -> float:
    """Length of a cell path under the MovingAI costs (1 straight, sqrt(2) diagonal).

    Steps are not checked (see :meth:`GridGraph.check_path`).

    >>> round(path_length([[0, 0], [1, 1], [1, 2]]), 6)
    2.414214
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if cells.shape[0] < 2:
        return 0.0
    diagonal = (np.abs(np.diff(cells, axis=0)) == 1).all(axis=1)
    n_diagonal = int(diagonal.sum())
    return float(cells.shape[0] - 1 - n_diagonal) + n_diagonal * DIAGONAL_COST


def walk(predecessors: np.ndarray, source: int, target: int) -> np.ndarray:
    """Vertex sequence source -> target from a Dijkstra predecessor array."""
    sequence = [target]
    vertex = target
    while vertex != source:
        vertex = int(predecessors[vertex])
        sequence.append(vertex)
    return np.array(sequence[::-1], dtype=np.int64)


class GridGraph:
    """The full-resolution grid an agent moves on, with what every search of it reuses.

    Parameters
    ----------
    traversable : array_like of bool, shape (rows, columns)

    Attributes
    ----------
    traversable : ndarray of bool, read-only
    shape : tuple of int

    Notes
    -----
    The movement graph (:attr:`graph`) and the connected components (:attr:`components`) are
    computed on first use and kept: build one :class:`GridGraph` per map and reuse it for
    every query.

    Examples
    --------
    Going round a wall: the diagonal steps past its end would cut corners, so the path takes
    six straight steps (2 + 2 sqrt(2) = 4.83 with corner cutting).

    >>> grid = GridGraph([[True, True, True], [False, False, True], [True, True, True]])
    >>> length, cells = grid.search((0, 0), (2, 0))
    >>> length, cells.tolist()
    (6.0, [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2], [2, 1], [2, 0]])
    """

    def __init__(self, traversable) -> None:
        traversable = np.array(traversable, dtype=bool)
        if traversable.ndim != 2 or 0 in traversable.shape:
            raise InputError(f"traversable: expected a non-empty 2-D grid, got shape {traversable.shape}")
        traversable.flags.writeable = False
        self.traversable = traversable
        self.shape = tuple(traversable.shape)
        self._flat = traversable.ravel()

    @cached_property
    def graph(self):
        """The movement graph of :func:`grid_graph` (CSR, vertex ``r * columns + c``)."""
        return grid_graph(self.traversable)

    @cached_property
    def labels(self) -> np.ndarray:
        """Connected-component label of every cell, shape (rows, columns); 0 on the cells
        that are not traversable.

        The components of the 4-connected grid (``scipy.ndimage.label``): without corner
        cutting a diagonal step needs both cells beside it, so it joins nothing that two
        straight steps do not. No movement graph is built.

        >>> GridGraph([[True, False], [False, True]]).labels.tolist()
        [[1, 0], [0, 2]]
        """
        from scipy import ndimage

        labels, _count = ndimage.label(self.traversable)
        labels.flags.writeable = False
        return labels

    @cached_property
    def components(self) -> np.ndarray:
        """Connected-component label of every cell, shape (rows * columns,)."""
        from scipy.sparse import csgraph

        _count, labels = csgraph.connected_components(self.graph, directed=False)
        return labels

    def vertex(self, cell) -> int:
        """Vertex number of a cell ``(row, column)``."""
        return int(cell[0]) * self.shape[1] + int(cell[1])

    def check_cell(self, cell, what: str = "cell") -> tuple[int, int]:
        """``cell`` as a tuple of two ints, or :class:`InputError` if it is off the grid or not
        traversable."""
        try:
            if len(cell) != 2:
                raise ValueError
            row, column = int(cell[0]), int(cell[1])
        except (TypeError, ValueError):
            raise InputError(f"{what}: expected a cell (row, column), got {cell!r}") from None
        if not (0 <= row < self.shape[0] and 0 <= column < self.shape[1]):
            raise InputError(f"{what}: cell ({row}, {column}) is outside the {self.shape[0]} x {self.shape[1]} grid")
        if not self.traversable[row, column]:
            raise InputError(f"{what}: cell ({row}, {column}) is not traversable (an obstacle or unknown)")
        return row, column

    def reachable(self, start, goal) -> bool:
        """Whether a path joins two traversable cells."""
        labels = self.components
        return bool(labels[self.vertex(start)] == labels[self.vertex(goal)])

    def search(self, start, goal, *, limit: float | None = None) -> tuple[float, np.ndarray]:
        """Shortest path on the whole grid: ``(length, cells)``; ``(inf, empty)`` if none.

        Parameters
        ----------
        start, goal : (row, column)
        limit : float, optional
            Settle only cells at most this far from the start (scipy's ``limit``): with the
            goal's true distance it settles exactly what a Dijkstra search stopping at the
            goal settles.
        """
        from scipy.sparse import csgraph

        source, target = self.vertex(start), self.vertex(goal)
        distances, predecessors = csgraph.dijkstra(
            self.graph, indices=source, return_predecessors=True, limit=np.inf if limit is None else limit
        )
        if not np.isfinite(distances[target]):
            return math.inf, np.empty((0, 2), dtype=np.int64)
        vertices = walk(predecessors, source, target)
        return float(distances[target]), np.column_stack(np.divmod(vertices, self.shape[1]))

    def search_within(self, cells: np.ndarray, start, goal) -> tuple[float, np.ndarray]:
        """Shortest path using only ``cells`` (distinct linear indices holding the start and
        the goal; non-traversable ones are dropped).

        Returns ``(length, cells)`` or ``(inf, empty)``. The corridor's graph is cut out of
        :attr:`graph` (scipy's row and column selection, work proportional to the cells).
        """
        from scipy.sparse import csgraph

        source, target = self.vertex(start), self.vertex(goal)
        cells = np.sort(np.asarray(cells, dtype=np.int64))
        cells = cells[self._flat[cells]]
        local_source, local_target = np.searchsorted(cells, [source, target])
        if local_target >= cells.size or cells[local_source] != source or cells[local_target] != target:
            raise ValueError("search_within: the cells must hold the start and the goal")
        graph = int32_indices(self.graph[cells][:, cells])
        distances, predecessors = csgraph.dijkstra(graph, indices=int(local_source), return_predecessors=True)
        if not np.isfinite(distances[local_target]):
            return math.inf, np.empty((0, 2), dtype=np.int64)
        vertices = cells[walk(predecessors, int(local_source), int(local_target))]
        return float(distances[local_target]), np.column_stack(np.divmod(vertices, self.shape[1]))

    def check_path(self, cells, start, goal) -> None:
        """Raise ``ValueError`` unless ``cells`` is a valid path from start to goal.

        Valid: every cell traversable, consecutive cells 8-adjacent, no diagonal step past a
        non-traversable cell, first cell ``start`` and last ``goal``.
        """
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if cells.shape[0] == 0:
            raise ValueError("empty path")
        if tuple(cells[0]) != tuple(start) or tuple(cells[-1]) != tuple(goal):
            raise ValueError(
                f"path runs from {tuple(cells[0])} to {tuple(cells[-1])}, not {tuple(start)} to {tuple(goal)}"
            )
        inside = ((cells >= 0) & (cells < np.asarray(self.shape))).all(axis=1)
        if not inside.all() or not self.traversable[tuple(cells.T)].all():
            raise ValueError("path leaves the traversable cells")
        step = np.diff(cells, axis=0)
        if (np.abs(step).max(axis=1, initial=0) != 1).any():
            raise ValueError("consecutive cells are not 8-adjacent")
        diagonal = np.flatnonzero((np.abs(step) == 1).all(axis=1))
        here = cells[diagonal]
        beside_a = self.traversable[here[:, 0] + step[diagonal, 0], here[:, 1]]
        beside_b = self.traversable[here[:, 0], here[:, 1] + step[diagonal, 1]]
        if not (beside_a & beside_b).all():
            raise ValueError("a diagonal step cuts a corner")
