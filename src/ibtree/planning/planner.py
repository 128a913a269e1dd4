"""Planning on an abstraction: search the leaf graph, then refine on the full-resolution grid.

The agent of the paper builds an abstraction because it cannot afford to plan on every cell.
:func:`plan` does what such an agent does:

1. it finds the start's and the goal's leaves and searches the leaf graph
   (:meth:`~ibtree.Abstraction.leaf_graph`) over the *traversable* leaves,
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
computational limits; not for a hard-budget tree of :func:`~ibtree.best_tree`) the
corridor's path length ``U`` bounds a Dijkstra search of the whole grid (``limit=U``): the
result is a shortest path of the full grid.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.abstraction import Abstraction
from ..errors import InputError
from .grid import GridGraph, int32_indices, path_length, walk

__all__ = ["CorridorPlanner", "PlanResult", "plan"]


# -- planning on the abstraction ---------------------------------------------------------------
@dataclass(eq=False, slots=True)
class PlanResult:
    """What :func:`plan`, :meth:`CorridorPlanner.plan` and
    :meth:`~ibtree.planning.engine.Planner.plan` return (to be read, not changed: not frozen,
    because a frozen dataclass costs several microseconds a query to build).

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


class CorridorPlanner:
    """Plans many queries on one abstraction of one grid (leaf graph built once), as the
    paper's agent plans: on the leaves, then on the corridor of the abstract path.

    :class:`~ibtree.planning.engine.Planner` (``ibtree.Planner``) answers the same queries
    faster on the full grid; this planner is the one whose paths depend on the abstraction
    (its threshold and risk weight).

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

    def __init__(
        self,
        abstraction: Abstraction,
        grid,
        *,
        threshold: float = 0.5,
        risk_weight: float = 0.0,
        connectivity: int = 8,
        rings: int = 2,
    ) -> None:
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
        self._cost = int32_indices(sparse.csr_array((cost, (coo.row, coo.col)), shape=adjacency.shape))
        # Entering a leaf needs it traversable; leaving any leaf is allowed, so that a start
        # standing in a non-traversable leaf still gets out.
        keep = self.leaf_traversable[coo.col]
        self._search_graph = int32_indices(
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
            start=start,
            goal=goal,
            found=bool(np.isfinite(length)),
            length=float(length),
            cells=cells,
            abstract_leaves=leaves,
            abstract_length=float(abstract_length),
            n_leaves=self.abstraction.n_leaves,
            beta=math.nan if self.abstraction.hard_budget else float(self.abstraction.beta),
            corridor_cells=corridor_cells,
            rings=rings,
            fallback=fallback,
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
                path = walk(predecessors, start_leaf, last)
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
    tree of a search. A hard-budget tree (:func:`~ibtree.best_tree`) also has ``beta = inf``,
    but only because no beta chose it: its agent is limited, so it plans on its corridor.
    """
    return math.isinf(abstraction.beta) and not abstraction.hard_budget


def plan(
    abstraction: Abstraction,
    start,
    goal,
    *,
    traversable,
    threshold: float = 0.5,
    risk_weight: float = 0.0,
    connectivity: int = 8,
    exact: bool | None = None,
) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` on an abstraction, refined on the full grid.

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction of an occupancy map.
    start, goal : (row, column)
        Cell indices of the grid; both must be traversable.
    traversable : GridGraph or array_like of bool, shape ``abstraction.shape``
        The full-resolution traversable cells (see :func:`traversable_cells`). Pass a
        :class:`GridGraph`, or use a :class:`CorridorPlanner`, to reuse work across queries.
    threshold, risk_weight, connectivity
        See :class:`CorridorPlanner`.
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
    return CorridorPlanner(
        abstraction, traversable, threshold=threshold, risk_weight=risk_weight, connectivity=connectivity
    ).plan(start, goal, exact=exact)
