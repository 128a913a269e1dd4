"""Planning on an abstraction: search the leaf graph, then refine on the full-resolution grid.

The agent of the paper builds an abstraction because it cannot afford to plan on every cell.
:func:`plan` does what such an agent does:

1. it finds the start's and the goal's leaves and searches the leaf graph
   (:meth:`~ibtree.abstraction.Abstraction.leaf_graph`) over the *traversable* leaves,
   ``p(occupied | t) <= threshold``, with edge cost ``distance * (1 + risk_weight * (p_u +
   p_v) / 2)``: the abstract path, a sequence of leaves;
2. it refines that path into grid cells on the full-resolution map, searching only the
   *corridor*: the cells of the abstract path's leaves and of their neighbours. When the
   corridor holds no path it is widened by one ring of neighbouring leaves at a time and
   finally replaced by the whole grid. Whether the goal can be reached at all is known
   beforehand from the connected components of the grid (computed once per map), so a path
   is found exactly when one exists on the full grid.

Movement on the grid follows the MovingAI benchmark rules: 8-connected, cost 1 for a
straight step and sqrt(2) for a diagonal one, and a diagonal step only when both orthogonal
neighbours it passes are traversable (no corner cutting). Searches use
``scipy.sparse.csgraph.dijkstra``; graphs are built with array operations.

With ``exact=True`` (the default for the ``beta = inf`` tree of a search, an agent without
computational limits; not for a hard-budget tree of :func:`~ibtree.budget.best_tree`) the corridor's path length ``U`` bounds a Dijkstra search of the whole
grid (``limit=U``): the result is a shortest path of the full grid.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .abstraction import Abstraction
from .budget import BUDGET_ALGORITHM
from .errors import InputError

__all__ = [
    "DIAGONAL_COST",
    "GridGraph",
    "PlanResult",
    "Planner",
    "free_threshold",
    "grid_graph",
    "path_length",
    "plan",
    "traversable_cells",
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
    return _int32_indices(sparse.csr_array((weights[valid], target[valid], indptr), shape=(n_cells, n_cells)))


def _int32_indices(graph):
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


def _walk(predecessors: np.ndarray, source: int, target: int) -> np.ndarray:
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
            row, column = (int(v) for v in cell)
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
        vertices = _walk(predecessors, source, target)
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
        graph = _int32_indices(self.graph[cells][:, cells])
        distances, predecessors = csgraph.dijkstra(graph, indices=int(local_source), return_predecessors=True)
        if not np.isfinite(distances[local_target]):
            return math.inf, np.empty((0, 2), dtype=np.int64)
        vertices = cells[_walk(predecessors, int(local_source), int(local_target))]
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
            raise ValueError(f"path runs from {tuple(cells[0])} to {tuple(cells[-1])}, not {tuple(start)} to {tuple(goal)}")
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


# -- planning on the abstraction ---------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PlanResult:
    """What :func:`plan` returns.

    Attributes
    ----------
    start, goal : tuple of int
        Cells ``(row, column)``.
    found : bool
        Whether a path exists on the full grid (and so was found).
    length : float
        Length of :attr:`cells` (inf when not found).
    cells : ndarray of int64, shape (n, 2)
        The path from start to goal on the full grid (empty when not found).
    abstract_leaves : ndarray of int64, shape (m,)
        The abstract path: leaf numbers from the start's leaf to the goal's (empty when the
        leaf graph holds no path).
    abstract_length : float
        Its length in the leaf graph (distances between leaf centres, times the risk factor).
    n_leaves : int
        Leaves of the abstraction.
    beta : float
        The abstraction's beta; nan for a hard-budget tree (no beta chose it).
    corridor_cells : int
        Traversable cells of the last corridor searched (the whole grid's for a fallback).
    rings : int
        Rings of neighbouring leaves around the abstract path in the last corridor (0 when the
        whole grid was searched).
    fallback : bool
        Whether the whole grid was searched.
    timing : dict
        Seconds: ``abstract`` (leaf lookup and leaf-graph search), ``refine`` (corridors and
        full-grid searches), ``total``.
    """

    start: tuple[int, int]
    goal: tuple[int, int]
    found: bool
    length: float
    cells: np.ndarray
    abstract_leaves: np.ndarray
    abstract_length: float
    n_leaves: int
    beta: float
    corridor_cells: int
    rings: int
    fallback: bool
    timing: dict = field(default_factory=dict)


class Planner:
    """Plans many queries on one abstraction of one grid (leaf graph built once).

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction of a binary map (K = 2) with the grid's shape.
    grid : GridGraph or array_like of bool
        The full-resolution traversable cells.
    threshold : float, optional
        Leaves with ``p(occupied | t) <= threshold`` are traversable in the leaf graph
        (leaves without mass, ``p(t) = 0``, never are). Default 0.5.
    risk_weight : float, optional
        Leaf-graph edge cost ``distance * (1 + risk_weight * (p_u + p_v) / 2)`` with ``p`` the
        leaves' ``p(occupied | t)``. Default 0 (distance only).
    connectivity : {4, 8}, optional
        Leaf adjacency (default 8: corners count).
    rings : int, optional
        Widenings of the corridor (one ring of neighbouring leaves each) before the whole grid
        is searched. Default 2.
    """

    def __init__(self, abstraction: Abstraction, grid, *, threshold: float = 0.5, risk_weight: float = 0.0,
                 connectivity: int = 8, rings: int = 2) -> None:
        from scipy import sparse

        if not isinstance(grid, GridGraph):
            grid = GridGraph(grid)
        if abstraction.shape != grid.shape:
            raise InputError(f"plan: the abstraction's grid {abstraction.shape} is not the map's {grid.shape}")
        if abstraction.p_y_given_t.shape[1] != 2:
            raise InputError("plan: needs an abstraction of an occupancy map (K = 2)")
        if not (math.isfinite(threshold) and 0.0 <= threshold <= 1.0):
            raise InputError(f"plan: threshold must be in [0, 1], got {threshold!r}")
        if not (math.isfinite(risk_weight) and risk_weight >= 0):
            raise InputError(f"plan: risk_weight must be a finite number >= 0, got {risk_weight!r}")
        if rings < 0:
            raise InputError(f"plan: rings must be >= 0, got {rings!r}")
        self.abstraction = abstraction
        self.grid = grid
        self.threshold = float(threshold)
        self.risk_weight = float(risk_weight)
        self.rings = int(rings)
        adjacency = abstraction.leaf_graph(connectivity=connectivity)
        self.adjacency = adjacency
        occupied = abstraction.p_y_given_t[:, 1]
        with np.errstate(invalid="ignore"):
            self.leaf_traversable = np.where(np.isnan(occupied), False, occupied <= threshold)
        risk = np.nan_to_num(occupied, nan=1.0)
        coo = adjacency.tocoo()
        cost = coo.data * (1.0 + self.risk_weight * (risk[coo.row] + risk[coo.col]) / 2.0)
        self._cost = _int32_indices(sparse.csr_array((cost, (coo.row, coo.col)), shape=adjacency.shape))
        # Entering a leaf needs it traversable; leaving any leaf is allowed, so that a start
        # standing in a non-traversable leaf still gets out.
        keep = self.leaf_traversable[coo.col]
        self._search_graph = _int32_indices(
            sparse.csr_array((cost[keep], (coo.row[keep], coo.col[keep])), shape=adjacency.shape)
        )
        self._lower, self._upper = abstraction.leaf_boxes()
        self._encoder = abstraction.encoder
        self._centres = (self._lower + self._upper) / 2.0

    def plan(self, start, goal, *, exact: bool | None = None) -> PlanResult:
        """Plan one query; see :func:`plan`."""
        from scipy.sparse import csgraph

        grid = self.grid
        start = grid.check_cell(start, "start")
        goal = grid.check_cell(goal, "goal")
        if exact is None:
            exact = _unlimited(self.abstraction)
        began = time.perf_counter()
        encoder = self._encoder
        start_leaf, goal_leaf = int(encoder[start]), int(encoder[goal])
        leaves, abstract_length = self._abstract_path(start_leaf, goal_leaf, csgraph)
        abstract_done = time.perf_counter()

        corridor_cells, rings, fallback = 0, 0, False
        length, cells = math.inf, np.empty((0, 2), dtype=np.int64)
        if grid.reachable(start, goal):
            if leaves.size:
                corridor = leaves
                for ring in range(1, self.rings + 2):
                    corridor = self._widen(corridor)
                    if corridor.size == self.abstraction.n_leaves:
                        break  # the corridor is the whole grid: the fallback's search
                    linear = self._cells_of(corridor)
                    length, cells = grid.search_within(linear, start, goal)
                    corridor_cells, rings = int(grid._flat[linear].sum()), ring
                    if np.isfinite(length):
                        break
            if not np.isfinite(length):
                fallback, rings = True, 0
                corridor_cells = int(grid._flat.sum())
                length, cells = grid.search(start, goal)
            elif exact:
                # The corridor's length bounds the full-grid search: it settles only cells
                # closer than that, so this costs about what a goal-stopping Dijkstra does.
                better, better_cells = grid.search(start, goal, limit=length * (1 + 1e-12) + 1e-9)
                if better < length:
                    length, cells = better, better_cells
            length = path_length(cells)
        done = time.perf_counter()
        return PlanResult(
            start=start, goal=goal, found=bool(np.isfinite(length)), length=float(length), cells=cells,
            abstract_leaves=leaves, abstract_length=float(abstract_length), n_leaves=self.abstraction.n_leaves,
            beta=math.nan if self.abstraction.algorithm == BUDGET_ALGORITHM else float(self.abstraction.beta),
            corridor_cells=corridor_cells, rings=rings, fallback=fallback,
            timing={"abstract": abstract_done - began, "refine": done - abstract_done, "total": done - began},
        )

    def _abstract_path(self, start_leaf: int, goal_leaf: int, csgraph) -> tuple[np.ndarray, float]:
        """Leaf sequence and length from the start's leaf to the goal's; empty if none.

        scipy's Dijkstra has no goal test, so it is run with a ``limit``: first a little above
        the straight-line distance between the two centres (a lower bound of any leaf path's
        cost), doubled until the goal is settled or the reachable leaves are exhausted. A
        result within the limit is exact; the searches cost about twice the last one.
        """
        if start_leaf == goal_leaf:
            return np.array([start_leaf], dtype=np.int64), 0.0
        goal_traversable = bool(self.leaf_traversable[goal_leaf])
        if not goal_traversable:
            # A goal in a non-traversable leaf is entered from its best traversable neighbour.
            row = slice(self._cost.indptr[goal_leaf], self._cost.indptr[goal_leaf + 1])
            neighbours, entry_cost = self._cost.indices[row], self._cost.data[row]
            if neighbours.size == 0:
                return np.empty(0, dtype=np.int64), math.inf
        bound = 1.25 * float(np.linalg.norm(self._centres[start_leaf] - self._centres[goal_leaf])) + 1.0
        settled = -1
        while True:
            distances, predecessors = csgraph.dijkstra(
                self._search_graph, indices=start_leaf, return_predecessors=True, limit=bound
            )
            if goal_traversable:
                last, total = goal_leaf, float(distances[goal_leaf])
            else:
                totals = distances[neighbours] + entry_cost
                best = int(np.argmin(totals))
                last, total = int(neighbours[best]), float(totals[best])
            if total <= bound:
                path = _walk(predecessors, start_leaf, last)
                return (path if goal_traversable else np.append(path, goal_leaf)), total
            count = int(np.isfinite(distances).sum())
            if count == settled:
                return np.empty(0, dtype=np.int64), math.inf
            settled, bound = count, 2.0 * bound

    def _widen(self, leaves: np.ndarray) -> np.ndarray:
        """The leaves plus every leaf adjacent to one of them."""
        indptr, indices = self.adjacency.indptr, self.adjacency.indices
        starts, stops = indptr[leaves], indptr[leaves + 1]
        counts = stops - starts
        offsets = np.repeat(stops - np.cumsum(counts), counts) + np.arange(counts.sum())
        member = np.zeros(self.abstraction.n_leaves, dtype=bool)
        member[leaves] = True
        member[indices[offsets]] = True
        return np.flatnonzero(member)

    def _cells_of(self, leaves: np.ndarray) -> np.ndarray:
        """Linear indices of every cell of the given leaves."""
        lower, upper = self._lower[leaves], self._upper[leaves]
        extent = upper - lower
        counts = extent[:, 0] * extent[:, 1]
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        width = np.repeat(extent[:, 1], counts)
        row = np.repeat(lower[:, 0], counts) + local // width
        column = np.repeat(lower[:, 1], counts) + local % width
        return row * self.grid.shape[1] + column


def _unlimited(abstraction: Abstraction) -> bool:
    """Whether the abstraction is an agent's without computational limits: the ``beta = inf``
    tree of a search. A hard-budget tree (:func:`~ibtree.budget.best_tree`) also has ``beta =
    inf``, but only because no beta chose it: its agent is limited, so it plans on its corridor.
    """
    return math.isinf(abstraction.beta) and abstraction.algorithm != BUDGET_ALGORITHM


def plan(abstraction: Abstraction, start, goal, *, traversable, threshold: float = 0.5, risk_weight: float = 0.0,
         connectivity: int = 8, exact: bool | None = None) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` on an abstraction, refined on the full grid.

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction of an occupancy map.
    start, goal : (row, column)
        Cell indices of the grid; both must be traversable.
    traversable : GridGraph or array_like of bool, shape ``abstraction.shape``
        The full-resolution traversable cells (see :func:`traversable_cells`). Pass a
        :class:`GridGraph`, or use a :class:`Planner`, to reuse work across queries.
    threshold, risk_weight, connectivity
        See :class:`Planner`.
    exact : bool, optional
        Finish with a full-grid search bounded by the corridor's length, so that the path is
        a shortest one of the full grid. Default: only when ``abstraction.beta`` is inf and
        the abstraction is not a hard-budget tree (``algorithm == "budget"``).

    Returns
    -------
    PlanResult

    Raises
    ------
    InputError
        Start or goal outside the grid or not traversable; an abstraction that does not fit.

    Examples
    --------
    A wall along row 4 with a gap in column 7: the shortest path takes 11 straight and 5
    diagonal steps, 11 + 5 sqrt(2), since it may not cut the wall's corner.

    >>> import ibtree
    >>> occupancy = np.zeros((8, 8)); occupancy[4, :7] = 1
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100)
    >>> result = plan(tree, (0, 0), (7, 0), traversable=occupancy < 0.5)
    >>> result.found, round(result.length, 4), result.cells[0].tolist(), result.cells[-1].tolist()
    (True, 18.0711, [0, 0], [7, 0])
    """
    return Planner(abstraction, traversable, threshold=threshold, risk_weight=risk_weight,
                   connectivity=connectivity).plan(start, goal, exact=exact)
