"""The query engine: many shortest-path queries on one grid, answered by compiled code.

:class:`Planner` is built once per (map, abstraction) and answers each query with one call of
compiled code (:func:`~ibtree.planning.search_kernels.jps_search`: jump point search under the
MovingAI rules, guided by landmarks):

* ``exact=True``: a shortest path of the full grid;
* ``exact=False`` (fast): the heuristic is weighted by ``weight`` (:data:`FAST_WEIGHT`), so the
  search expands far fewer jump points, for a path at most about ``weight`` times the
  shortest.

What every query reuses is built in the constructor:

* the padded grid and its connected components: a query between two components answers
  ``found=False`` without searching, and every other query finds its path;
* the landmarks (ALT, Goldberg and Harrelson 2005): the distances from a few cells far apart,
  chosen farthest-first, to every cell. Their triangle bound ``|d(L, x) - d(L, goal)|`` is a
  lower bound of the distance that is far tighter than the octile distance around
  obstacles, so a search expands few jump points off the shortest path;
* the straight scans' shortcuts through the abstraction's leaves whose cells are all free;
* the search's work space (one per planner: queries on one planner run one at a time, under a
  lock).
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ..core.abstraction import Abstraction
from ..errors import InputError
from .grid import GridGraph
from .planner import PlanResult
from .search_kernels import DIAGONAL, HEAP_FULL, KERNELS

__all__ = ["FAST_WEIGHT", "LANDMARKS", "LANDMARK_BYTES", "Planner"]

#: Heuristic weight of the fast mode: paths at most about 2 % longer than the shortest.
FAST_WEIGHT = 1.02
#: Landmarks a :class:`Planner` places by default, at most.
LANDMARKS = 16
#: Bytes the landmarks' table may take by default (4 bytes a cell and landmark): a 512 x 512
#: map gets all 16, a 2048 x 2048 one 3, a 4096 x 4096 one none (the octile distance alone).
LANDMARK_BYTES = 64 * 2**20


class Planner:
    """Plans many queries on one grid, using the abstraction's all-free leaves.

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction with the grid's shape (its leaves whose cells are all traversable
        let the scans jump; any abstraction gives the same paths).
    traversable : GridGraph or array_like of bool, shape (rows, columns)
        The cells an agent may stand on (see :func:`~ibtree.planning.grid.traversable_cells`:
        unknown cells are not traversable unless asked).
    weight : float, optional
        Heuristic weight of the fast mode (``exact=False``), >= 1. Default :data:`FAST_WEIGHT`.
    landmarks : int, optional
        Landmarks to place (0: the octile distance alone guides the search). Each costs one
        search of the whole grid in the constructor and 4 bytes a cell. Default:
        :data:`LANDMARKS`, fewer on maps so large that their table would pass
        :data:`LANDMARK_BYTES`.

    Attributes
    ----------
    grid : GridGraph
    preprocessing_s : float
        Seconds the constructor took.

    Examples
    --------
    A wall along row 4 with a gap in column 7: 11 straight and 5 diagonal steps.

    >>> import ibtree
    >>> occupancy = np.zeros((8, 8)); occupancy[4, :7] = 1
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100)
    >>> planner = Planner(tree, occupancy < 0.5)
    >>> result = planner.plan((0, 0), (7, 0), exact=True)
    >>> result.found, round(result.length, 4), result.cells[0].tolist(), result.cells[-1].tolist()
    (True, 18.0711, [0, 0], [7, 0])
    >>> planner.plan((0, 0), (0, 0)).cells.tolist()
    [[0, 0]]
    """

    def __init__(
        self, abstraction: Abstraction, traversable, *, weight: float = FAST_WEIGHT, landmarks: int | None = None
    ) -> None:
        began = time.perf_counter()
        grid = traversable if isinstance(traversable, GridGraph) else GridGraph(traversable)
        if abstraction.shape != grid.shape:
            raise InputError(f"plan: the abstraction's grid {abstraction.shape} is not the map's {grid.shape}")
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight >= 1.0):
            raise InputError(f"plan: weight must be a finite number >= 1, got {weight!r}")
        if landmarks is None:
            landmarks = min(LANDMARKS, LANDMARK_BYTES // (4 * (grid.shape[0] + 2) * (grid.shape[1] + 2)))
        if not (isinstance(landmarks, int) and landmarks >= 0):
            raise InputError(f"plan: landmarks must be an integer >= 0, got {landmarks!r}")
        rows, columns = grid.shape
        cells = (rows + 2) * (columns + 2)
        if cells >= 2**31:
            raise InputError(f"plan: a {rows} x {columns} grid is too large for the search (2^31 cells)")
        self.abstraction = abstraction
        self.grid = grid
        self.weight = float(weight)
        self._width = columns + 2
        padded = np.zeros((rows + 2, columns + 2), dtype=np.uint8)
        padded[1:-1, 1:-1] = grid.traversable
        self._free = padded.ravel()
        # Compiled whatever the size: a planner answers many queries (plain Python without Numba).
        self._kernels = KERNELS.compiled()
        self._skip = np.zeros((4, cells), dtype=np.int32)
        lower, upper = abstraction.leaf_boxes()
        traversable_count = np.bincount(
            abstraction.encoder.ravel(), weights=grid.traversable.ravel(), minlength=abstraction.n_leaves
        )
        all_free = traversable_count == np.prod(upper - lower, axis=1)
        self._kernels.leaf_skips(
            self._width, lower.astype(np.int64), upper.astype(np.int64), all_free, self._free, self._skip
        )
        self._components = grid.labels
        self._landmarks = self._place_landmarks(landmarks)
        self._g = np.zeros(cells, dtype=np.float64)
        self._seen = np.zeros(cells, dtype=np.int32)
        self._closed = np.zeros(cells, dtype=np.int32)
        self._parent = np.zeros(cells, dtype=np.int32)
        self._epoch = 0
        self._heap_size = max(64, cells // 4)
        self._heap = self._new_heap(self._heap_size)
        self._leaf_of = np.ascontiguousarray(abstraction.encoder, dtype=np.int64).ravel()
        self._cells = np.empty((cells, 2), dtype=np.int64)
        self._leaves = np.empty(cells, dtype=np.int64)
        self._lock = threading.Lock()
        self.preprocessing_s = time.perf_counter() - began

    def _place_landmarks(self, count: int) -> np.ndarray:
        """Distances (float32, shape (cells, count)) from ``count`` landmarks: the first the
        cell farthest from a cell of the largest component, each next one the cell farthest
        from those chosen (0 where a landmark does not reach)."""
        cells = self._free.size
        table = np.zeros((cells, count), dtype=np.float32)
        if count == 0 or not self.grid.traversable.any():
            return table
        labels = self._components
        largest = int(np.bincount(labels.ravel())[1:].argmax()) + 1
        row, column = np.argwhere(labels == largest)[0]
        source = (int(row) + 1) * self._width + int(column) + 1
        distance = np.empty(cells, dtype=np.float64)
        head = np.empty(4, dtype=np.int64)
        pool = 4 * cells
        entry_cell, entry_next = np.empty(pool, dtype=np.int32), np.empty(pool, dtype=np.int32)
        nearest = np.full(cells, np.inf)
        scratch = np.zeros((cells, 1), dtype=np.float32)
        for k in range(-1, count):
            while (
                self._kernels.distances_from(self._free, self._width, source, distance, head, entry_cell, entry_next)
                < 0
            ):  # pragma: no cover - 4 entries a cell suffice
                pool *= 2
                entry_cell, entry_next = np.empty(pool, dtype=np.int32), np.empty(pool, dtype=np.int32)
            # The first search only finds a far cell to start from: the first landmark.
            source = self._kernels.store_landmark(
                distance, table if k >= 0 else scratch, max(k, 0), nearest if k >= 0 else np.full(cells, np.inf)
            )
        return table

    @staticmethod
    def _new_heap(size: int):
        return np.empty(size, dtype=np.float64), np.empty(size, dtype=np.float64), np.empty(size, dtype=np.int32)

    def plan(self, start, goal, *, exact: bool | None = None) -> PlanResult:
        """A path from ``start`` to ``goal``: ``found`` exactly when one exists.

        Parameters
        ----------
        start, goal : (row, column)
            Traversable cells of the grid.
        exact : bool, optional
            A shortest path of the full grid (True), or the fast mode (False). Default: exact
            for the ``beta = inf`` tree of a search (an agent without computational limits),
            fast otherwise.

        Returns
        -------
        PlanResult
            ``abstract_leaves``: the leaves the path passes through, in order.

        Raises
        ------
        InputError
            Start or goal outside the grid or not traversable.
        """
        grid = self.grid
        start = grid.check_cell(start, "start")
        goal = grid.check_cell(goal, "goal")
        if exact is None:
            exact = _unlimited(self.abstraction)
        weight = 1.0 if exact else self.weight
        began = time.perf_counter()
        cells = np.empty((0, 2), dtype=np.int64)
        leaves = np.empty(0, dtype=np.int64)
        length = math.inf
        width = self._width
        if self._components[start] == self._components[goal]:
            source = (start[0] + 1) * width + start[1] + 1
            target = (goal[0] + 1) * width + goal[1] + 1
            with self._lock:
                if self._search(source, target, weight) < 0:  # pragma: no cover - the components say a path exists
                    raise RuntimeError(f"plan: no path found from {start} to {goal} in one component")
                count, diagonal, runs = self._kernels.trace_path(
                    self._parent, width, target, self._leaf_of, self._cells, self._leaves
                )
                cells = self._cells[:count].copy()
                leaves = self._leaves[:runs].copy()
            # The length of the cells (as path_length counts it), not the search's sum.
            length = float(count - 1 - diagonal) + diagonal * DIAGONAL
        done = time.perf_counter()
        return PlanResult(
            start=start,
            goal=goal,
            found=bool(math.isfinite(length)),
            length=float(length),
            cells=cells,
            abstract_leaves=leaves,
            abstract_length=math.nan,
            n_leaves=self.abstraction.n_leaves,
            beta=math.nan if self.abstraction.hard_budget else float(self.abstraction.beta),
            corridor_cells=0,
            rings=0,
            fallback=False,
            timing={"abstract": 0.0, "refine": done - began, "total": done - began},
        )

    def _search(self, source: int, target: int, weight: float) -> float:
        """One search under the lock: its length (the path is in ``_parent``); the heap grows
        when it overflows."""
        while True:
            self._epoch += 1
            if self._epoch == 2**31 - 1:  # the marks would overflow: start again from zero
                self._seen[:] = 0
                self._closed[:] = 0
                self._epoch = 1
            key, cost, node = self._heap
            length = self._kernels.jps_search(
                self._free,
                self._skip,
                self._landmarks,
                self._width,
                source,
                target,
                weight,
                self._g,
                self._seen,
                self._closed,
                self._parent,
                self._epoch,
                key,
                cost,
                node,
            )
            if length != HEAP_FULL:
                return length
            self._heap_size *= 2
            self._heap = self._new_heap(self._heap_size)


def _unlimited(abstraction: Abstraction) -> bool:
    """Whether the abstraction is the ``beta = inf`` tree of a search (not a hard-budget one)."""
    return math.isinf(abstraction.beta) and not abstraction.hard_budget
