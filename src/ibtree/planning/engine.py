"""The query engine: many shortest-path queries on one grid, answered by compiled code.

:class:`Planner` is built once per (map, abstraction) and answers each query with one call of
compiled code (:func:`~ibtree.planning.search_kernels.query`):

* ``exact=True``: a shortest path of the full grid;
* ``exact=False`` (fast): the heuristic is weighted by ``weight`` (:data:`FAST_WEIGHT`), so the
  search expands far fewer jump points, for a path at most about ``weight`` times the
  shortest.

The search is jump point search under the MovingAI rules, guided by landmarks
(:func:`~ibtree.planning.search_kernels.jps_search`). What every query reuses is built in the
constructor:

* the padded grid and its connected components (compiled): a query between two components
  answers ``found=False`` without searching, and every other query finds its path;
* the landmarks (ALT, Goldberg and Harrelson 2005): the distances from a few cells far apart,
  chosen farthest-first, to every cell. Their triangle bound ``|d(L, x) - d(L, goal)|`` is a
  lower bound of the distance that is far tighter than the octile distance around
  obstacles, so a search expands few jump points off the shortest path;
* the straight scans' shortcuts through the abstraction's leaves whose cells are all free;
* on a map of at most :data:`PATH_TABLE_CELLS` free cells, a path database instead of the
  search: the first move of a shortest path between every two free cells (one byte a pair,
  one search from each cell), so that a query only follows moves (both modes: exact paths);
* the search's work space (one per planner: queries on one planner run one at a time, under a
  lock).

All of that is compiled code, and loading Numba costs about a second per process even with
its machine code cached. So a new planner on a map of at most :data:`PLAIN_FIRST_CELLS` cells,
in a process that has not loaded the compiled search yet, defers it: its first query is a
shortest path by array operations (:func:`~ibtree.planning.wavefront.wavefront_path`, exact in
both modes), and its second builds the compiled search and the guides.

The landmarks and the path database (the *guides*) are the costly part (on a 512 x 512 map 17
searches of the whole grid, some 0.2 s, against some 10 ms for a query guided by the octile
distance alone), and they pay only over many queries: a new planner answers its first
:data:`GUIDES_AFTER` queries with the octile distance (an exact lower bound too: exact paths
stay shortest, fast ones within the weight) and builds them on the next, or on
:meth:`Planner.refresh`. A process that asks one query does not pay for them.

:meth:`Planner.update` follows a map that changes (as :class:`~ibtree.LiveAbstraction` does):
it redoes the shortcuts of the leaves that changed and the components, and keeps the
landmarks while they stay lower bounds (cells only blocked); when cells are freed, queries
use the octile distance alone until the landmarks are rebuilt, after
:data:`REBUILD_AFTER` queries or on :meth:`Planner.refresh`.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from ..core.abstraction import Abstraction
from ..core.graph import leaf_boxes
from ..errors import InputError
from .grid import GridGraph
from .planner import PlanResult
from .search_kernels import DIAGONAL, KERNELS
from .wavefront import wavefront_path

__all__ = [
    "FAST_WEIGHT",
    "GUIDES_AFTER",
    "LANDMARKS",
    "LANDMARK_BYTES",
    "PATH_TABLE_CELLS",
    "PLAIN_BUCKETS",
    "PLAIN_FIRST_CELLS",
    "Planner",
    "REBUILD_AFTER",
    "plain_buckets",
]

#: Heuristic weight of the fast mode: paths at most about 2 % longer than the shortest.
FAST_WEIGHT = 1.02
#: Landmarks a :class:`Planner` places by default, at most.
LANDMARKS = 16
#: Bytes the landmarks' table may take by default (4 bytes a cell and landmark): a 512 x 512
#: map gets all 16, a 2048 x 2048 one 3, a 4096 x 4096 one none (the octile distance alone).
LANDMARK_BYTES = 64 * 2**20
#: Free cells up to which a :class:`Planner` keeps a path database by default (one byte a
#: pair: 16 MiB, and one search of the map from each free cell to build), on a grid of at
#: most four times as many cells, the ring of padding included.
PATH_TABLE_CELLS = 4096
#: Queries after an update that freed cells before the landmarks (and the path database) are
#: rebuilt: a stream of updates does not pay a rebuild each, a stream of queries soon gets
#: them back.
REBUILD_AFTER = 64
#: Queries a new :class:`Planner` answers before it builds its landmarks (or path database):
#: guided by the octile distance alone, so that one query does not wait for them.
GUIDES_AFTER = 1
#: Cells up to which a new planner, in a process whose compiled search is not loaded yet,
#: answers its first query without it (:func:`~ibtree.planning.wavefront.wavefront_path`, a
#: shortest path) and builds the compiled search on its second. Loading Numba with the
#: search's cached machine code costs about a second per process (1.04 s measured by
#: ``benchmarks/planner_start.py`` on a quiet machine). The wavefront's cost follows the
#: path's length (one array step per unit of distance, both searches at once) and the cells
#: it settles: on a loaded machine (load 5) 0.2 s for the 512 x 512 maze's path of 7,269
#: (``benchmarks/plan.py --unseen``), 0.04-0.2 s for the shared maps' longest paths (700-2,800
#: long). A path past :func:`plain_buckets` units is found by scipy's Dijkstra over the whole
#: grid, whose cost is its import and the cells (0.45-0.5 s on 512 x 512 on the same machine).
PLAIN_FIRST_CELLS = 1 << 20
#: Units of distance a plain first query's wavefront goes on any map before it leaves the
#: path to scipy (see :func:`plain_buckets`).
PLAIN_BUCKETS = 12000

_EMPTY_CELLS = np.empty((0, 2), dtype=np.int64)
_EMPTY_LEAVES = np.empty(0, dtype=np.int64)
_NO_TABLE = np.empty((0, 0), dtype=np.uint8)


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
    path_table : bool, optional
        Keep a path database (the first move of a shortest path between every two free
        cells) and answer queries from it instead of searching. Default: when the map has at
        most :data:`PATH_TABLE_CELLS` free cells and at most four times as many cells.

    Attributes
    ----------
    grid : GridGraph
    preprocessing_s : float
        Seconds of what is built once per (map, abstraction): the constructor's, then also
        the guides' (landmarks, path database) once they are built, by the query after the
        first :data:`GUIDES_AFTER` ones or by :meth:`refresh`.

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
        self,
        abstraction: Abstraction,
        traversable,
        *,
        weight: float = FAST_WEIGHT,
        landmarks: int | None = None,
        path_table: bool | None = None,
    ) -> None:
        began = time.perf_counter()
        grid = traversable if isinstance(traversable, GridGraph) else GridGraph(traversable)
        _check_fit(abstraction, grid)
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight >= 1.0):
            raise InputError(f"plan: weight must be a finite number >= 1, got {weight!r}")
        if landmarks is None:
            landmarks = min(LANDMARKS, LANDMARK_BYTES // (4 * (grid.shape[0] + 2) * (grid.shape[1] + 2)))
        if not (isinstance(landmarks, int) and landmarks >= 0):
            raise InputError(f"plan: landmarks must be an integer >= 0, got {landmarks!r}")
        if path_table not in (None, True, False):
            raise InputError(f"plan: path_table must be True, False or None, got {path_table!r}")
        rows, columns = grid.shape
        cells = (rows + 2) * (columns + 2)
        if cells >= 2**31:
            raise InputError(f"plan: a {rows} x {columns} grid is too large for the search (2^31 cells)")
        self.weight = float(weight)
        self._landmark_count = landmarks
        self._path_table = path_table
        self._rows, self._columns = rows, columns
        self._width = columns + 2
        padded = np.zeros((rows + 2, columns + 2), dtype=np.uint8)
        padded[1:-1, 1:-1] = grid.traversable
        self._free = padded.ravel()
        self._set_tree(abstraction, grid)
        self._lock = threading.Lock()
        self._kernels = None
        # A new planner on a small map in a process without the compiled search answers its
        # first query by array operations (:func:`wavefront_path`), and builds the rest then
        # (see :data:`PLAIN_FIRST_CELLS`).
        self._plain_first = not KERNELS.is_compiled and rows * columns <= PLAIN_FIRST_CELLS
        self._plain_pending = self._plain_first
        self._after_plain = False
        if not self._plain_first:
            self._build_search()
        self.preprocessing_s = time.perf_counter() - began

    def _build_search(self, after_plain: bool = False) -> None:
        """What the compiled queries reuse: the leaves' shortcuts, the components, the work
        space (the constructor's, or deferred: ``after_plain``, a plain first query's
        follower's, which then builds the guides too, as a second query does)."""
        began = time.perf_counter()
        cells = self._free.size
        # Compiled whatever the size: a planner answers many queries (plain Python without Numba).
        self._kernels = KERNELS.compiled()
        self._skip = np.zeros((4, cells), dtype=np.int32)
        self._labels = np.empty(cells, dtype=np.int32)
        lower, upper = self.abstraction.leaf_boxes()
        self._kernels.leaf_skips(self._width, lower, upper, self._free, self._skip, False)
        self._relabel()
        self._drop_guides()
        # Nothing to build (no landmarks asked, no path database): current from the start.
        self._queries_to_rebuild = (0 if after_plain else GUIDES_AFTER) if self._wants_guides() else -1
        self._guides_built = False
        self._g = np.zeros(cells, dtype=np.float64)
        self._seen = np.zeros(cells, dtype=np.int32)
        self._closed = np.zeros(cells, dtype=np.int32)
        self._parent = np.zeros(cells, dtype=np.int32)
        self._epoch = 0
        self._heap = self._new_heap(max(64, cells // 4))
        self._cells = np.empty((cells, 2), dtype=np.int64)
        self._leaves = np.empty(cells, dtype=np.int64)
        if self._plain_first:
            self.preprocessing_s += time.perf_counter() - began

    # -- what the queries reuse --------------------------------------------------------------
    def _set_tree(self, abstraction: Abstraction, grid: GridGraph) -> None:
        self.abstraction = abstraction
        self.grid = grid
        self._leaf_of = np.ascontiguousarray(abstraction.encoder, dtype=np.int64).ravel()
        self._n_leaves = abstraction.n_leaves
        self._beta = math.nan if abstraction.hard_budget else float(abstraction.beta)
        self._default_exact = _unlimited(abstraction)

    def _relabel(self) -> None:
        self._kernels.label_components(self._free, self._width, self._labels, np.empty(self._free.size, np.int64))

    def _drop_guides(self) -> None:
        """No landmarks and no path database: queries guided by the octile distance alone."""
        self._landmarks = np.zeros((self._free.size, 0), dtype=np.float32)
        self._table = _NO_TABLE
        self._index_of = np.empty(0, dtype=np.int32)

    def _wants_path_table(self, members: int) -> bool:
        # Each of its searches clears the whole grid: a small grid only, not few free cells.
        wanted = self._path_table
        return bool(
            wanted or (wanted is None and self._free.size <= 4 * PATH_TABLE_CELLS and members <= PATH_TABLE_CELLS)
        )

    def _wants_guides(self) -> bool:
        return self._landmark_count > 0 or self._wants_path_table(int(np.count_nonzero(self._free)))

    def _build_guides(self) -> None:
        """The landmarks' table (float32, shape (cells, L)) and the path database, from the
        current grid; the first build's seconds join :attr:`preprocessing_s`."""
        began = time.perf_counter()
        cells = self._free.size
        self._drop_guides()
        self._queries_to_rebuild = -1  # the guides are current
        members = np.flatnonzero(self._free)
        if self._wants_path_table(members.size):
            index_of = np.full(cells, -1, dtype=np.int32)
            index_of[members] = np.arange(members.size, dtype=np.int32)
            table = np.empty((members.size, members.size), dtype=np.uint8)
            self._kernels.path_table(self._free, self._width, members, index_of, table)
            self._table, self._index_of = table, index_of
        elif self._landmark_count:
            table = np.zeros((cells, self._landmark_count), dtype=np.float32)
            self._kernels.place_landmarks(self._free, self._width, self._labels, table)
            self._landmarks = table
        if not self._guides_built:
            self._guides_built = True
            self.preprocessing_s += time.perf_counter() - began

    @staticmethod
    def _new_heap(size: int):
        return np.empty(size, dtype=np.float64), np.empty(size, dtype=np.float64), np.empty(size, dtype=np.int32)

    # -- queries -----------------------------------------------------------------------------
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
        began = time.perf_counter()
        # The common case is checked here with a few comparisons; anything else goes through
        # the grid's checks, which say what is wrong.
        try:
            start_row, start_column = start
            goal_row, goal_column = goal
            start_row, start_column = int(start_row), int(start_column)
            goal_row, goal_column = int(goal_row), int(goal_column)
        except (TypeError, ValueError):
            start_row = goal_row = -1
        rows, columns = self._rows, self._columns
        if not (
            0 <= start_row < rows
            and 0 <= start_column < columns
            and 0 <= goal_row < rows
            and 0 <= goal_column < columns
        ):
            self.grid.check_cell(start, "start")
            self.grid.check_cell(goal, "goal")
        if exact is None:
            exact = self._default_exact
        width = self._width
        source = (start_row + 1) * width + start_column + 1
        target = (goal_row + 1) * width + goal_column + 1
        with self._lock:
            count, diagonal, runs = self._query(source, target, 1.0 if exact else self.weight)
            if count > 0:
                cells = self._cells[:count].copy()
                leaves = self._leaves[:runs].copy()
        if count < 0:
            self.grid.check_cell(start, "start")
            self.grid.check_cell(goal, "goal")
        if count == 0:
            cells, leaves, length = _EMPTY_CELLS.copy(), _EMPTY_LEAVES.copy(), math.inf
        else:
            # The length of the cells (as path_length counts it), not the search's sum.
            length = float(count - 1 - diagonal) + diagonal * DIAGONAL
        total = time.perf_counter() - began
        return PlanResult(
            (start_row, start_column),
            (goal_row, goal_column),
            bool(count > 0),
            length,
            cells,
            leaves,
            math.nan,
            self._n_leaves,
            self._beta,
            0,
            0,
            False,
            {"abstract": 0.0, "refine": total, "total": total},
        )

    def _query(self, source: int, target: int, weight: float) -> tuple[int, int, int]:
        """One query under the lock: ``(cells, diagonal steps, leaves)`` of
        :func:`~ibtree.planning.search_kernels.query` (the path in ``_cells``, its leaves in
        ``_leaves``); the heap grows when it overflows. A planner's first query may be plain
        (:func:`wavefront_path`, a shortest path): then the compiled search is built on the next."""
        if self._kernels is None:
            if self._plain_pending:
                self._plain_pending = False
                found = self._plain_query(source, target)
                if found is not None:
                    self._after_plain = True
                    return found
            self._build_search(self._after_plain)
        if self._queries_to_rebuild >= 0:
            if self._queries_to_rebuild == 0:
                self._build_guides()
            else:
                self._queries_to_rebuild -= 1
        while True:
            self._epoch += 1
            if self._epoch == 2**31 - 1:  # the marks would overflow: start again from zero
                self._seen[:] = 0
                self._closed[:] = 0
                self._epoch = 1
            key, cost, node = self._heap
            found = self._kernels.query(
                self._free,
                self._skip,
                self._landmarks,
                self._labels,
                self._table,
                self._index_of,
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
                self._leaf_of,
                self._cells,
                self._leaves,
            )
            if found[0] != -3:
                return found
            self._heap = self._new_heap(2 * key.size)

    def _plain_query(self, source: int, target: int) -> tuple[int, int, int] | None:
        """The first query by :func:`wavefront_path`, in the compiled query's form; a path too
        long for it (past :func:`plain_buckets`) by scipy's Dijkstra over the whole grid
        (:meth:`GridGraph.search`)."""
        width = self._width
        if not (self._free[source] and self._free[target]):
            return -1, 0, 0
        free = self._free.reshape(-1, width).view(bool)
        path = wavefront_path(free, divmod(source, width), divmod(target, width), plain_buckets(free.size))
        if path is None:
            start, goal = (tuple(x - 1 for x in divmod(v, width)) for v in (source, target))  # unpadded
            length, cells = self.grid.search(start, goal)
            path = cells + 1 if math.isfinite(length) else np.empty((0, 2), dtype=np.int64)
        if path.size == 0:
            return 0, 0, 0
        diagonal = int((np.abs(np.diff(path, axis=0)) == 1).all(axis=1).sum())
        self._cells = path - 1
        leaves = self._leaf_of[self._cells[:, 0] * self._columns + self._cells[:, 1]]
        self._leaves = leaves[np.concatenate([[True], leaves[1:] != leaves[:-1]])]
        return path.shape[0], diagonal, self._leaves.size

    # -- a map that changes ------------------------------------------------------------------
    def update(self, abstraction: Abstraction, traversable, changes=None) -> None:
        """Follow a change of the map: the new abstraction and traversable cells.

        Parameters
        ----------
        abstraction : Abstraction
            The abstraction of the changed map (``LiveAbstraction.abstraction``).
        traversable : GridGraph or array_like of bool, shape (rows, columns)
            The changed map's traversable cells (the same shape).
        changes : optional
            What the abstraction's update changed (``LiveAbstraction.update``'s return value:
            ``added`` rows ``(level, i, j)``): only these leaves and the leaves holding cells
            whose traversability changed get their shortcuts redone. Default: every leaf.

        Notes
        -----
        The components are relabelled (one compiled pass of the grid). The landmarks stay
        while every changed cell was blocked (distances only grow, so their bounds stay lower
        bounds, and consistent); once a cell is freed they would overestimate, so queries use
        the octile distance alone until they are rebuilt, after :data:`REBUILD_AFTER` queries
        or on :meth:`refresh`. A path database is dropped the same way on any change. Paths
        stay exact in exact mode throughout.

        Raises
        ------
        InputError
            An abstraction or grid of another shape.

        Examples
        --------
        >>> import ibtree
        >>> occupancy = np.zeros((6, 6)); occupancy[3, :5] = 1
        >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100)
        >>> planner = Planner(tree, occupancy < 0.5)
        >>> round(planner.plan((5, 0), (0, 0), exact=True).length, 4)
        13.2426
        >>> occupancy[3, 0] = 0  # a gap opens
        >>> planner.update(ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100), occupancy < 0.5)
        >>> planner.plan((5, 0), (0, 0), exact=True).length
        5.0
        """
        grid = traversable if isinstance(traversable, GridGraph) else GridGraph(traversable)
        if grid.shape != self.grid.shape:
            raise InputError(f"plan: the changed map's grid {grid.shape} is not the planner's {self.grid.shape}")
        _check_fit(abstraction, grid)
        if changes is not None:
            added = np.asarray(changes.added, dtype=np.int64).reshape(-1, 3)
        changed = np.flatnonzero(grid.traversable.ravel() != self.grid.traversable.ravel())
        with self._lock:
            if self._kernels is None:
                self._build_search()
            self._set_tree(abstraction, grid)
            row, column = np.divmod(changed, self._columns)
            padded = (row + 1) * self._width + column + 1
            self._free[padded] = grid.traversable.ravel()[changed]
            if changes is None:
                lower, upper = abstraction.leaf_boxes()
            else:
                holding = abstraction.leaves[np.unique(self._leaf_of[changed])]
                lower, upper = leaf_boxes(np.concatenate([added, holding]), abstraction.depth, grid.shape)
            self._kernels.leaf_skips(self._width, lower, upper, self._free, self._skip, True)
            if changed.size:
                self._relabel()
                freed = bool(grid.traversable.ravel()[changed].any())
                if self._table.size or (freed and self._landmarks.shape[1]):
                    # Stale guides: the octile distance alone until the rebuild.
                    self._drop_guides()
                    self._queries_to_rebuild = REBUILD_AFTER
                elif self._queries_to_rebuild >= 0:
                    self._queries_to_rebuild = REBUILD_AFTER

    def refresh(self) -> None:
        """Build the landmarks (and the path database) now, if they are not current: not yet
        built (a new planner builds them on a later query, see :data:`GUIDES_AFTER`) or left
        stale by an :meth:`update`."""
        with self._lock:
            if self._kernels is None:
                self._build_search()
            if self._queries_to_rebuild >= 0:
                self._build_guides()

    @property
    def guides_current(self) -> bool:
        """Whether the landmarks and the path database match the current map (False from the
        construction, or an :meth:`update` that made them stale, to their build)."""
        if self._kernels is None:  # the compiled search is not built yet
            return not self._wants_guides()
        return self._queries_to_rebuild < 0


def plain_buckets(cells: int) -> int:
    """Units of distance after which a plain first query on a grid of ``cells`` (the padding
    included) leaves the wavefront for scipy's Dijkstra: about where the wavefront has cost
    what scipy would (see :data:`PLAIN_FIRST_CELLS`). Measured on a loaded machine, the
    wavefront took some 27 us a unit of a maze's path and scipy 0.45-0.5 s on 512 x 512 (its
    import, then some 0.6 us a cell): :data:`PLAIN_BUCKETS`, plus a unit per 64 cells.

    >>> plain_buckets(514 * 514)
    16128
    """
    return int(PLAIN_BUCKETS + cells // 64)


def _check_fit(abstraction: Abstraction, grid: GridGraph) -> None:
    if abstraction.shape != grid.shape:
        raise InputError(f"plan: the abstraction's grid {abstraction.shape} is not the map's {grid.shape}")


def _unlimited(abstraction: Abstraction) -> bool:
    """Whether the abstraction is the ``beta = inf`` tree of a search (not a hard-budget one)."""
    return math.isinf(abstraction.beta) and not abstraction.hard_budget
