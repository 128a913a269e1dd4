"""Shortest paths of a grid by Dijkstra's wavefront, a whole front at a time: array
operations, no compiled code.

A :class:`~ibtree.planning.engine.Planner` answers its first query on a small map with
:func:`wavefront_path` while Numba is not loaded (loading it costs about a second even with
its machine code cached; see :mod:`ibtree.core.jit`). Every step costs at least 1, so the
cells whose tentative distance to the goal lies in ``[t, t + 1)``, ``t`` the least tentative
distance, are all final (Dijkstra with buckets of width 1, Dial 1969): each bucket is settled
and relaxes its neighbours in one array step. Two searches run as one, from the goal and from
the start, on two entries per cell; they stop when twice the least tentative
distance reaches the shortest path through a cell both have reached (bidirectional Dijkstra's
rule), which is then the shortest. The path steps from that cell to a neighbour of least
``distance + step`` down each search's distances (each step keeps to exact distances).

The buckets are about half the path's length, each some thirty array operations over the
fronts, so on a maze (a path of thousands, fronts of tens of cells) the operations' own cost
is what counts: the two searches' distances are interleaved in one array (a cell's entry in
the other search is its index ``^ 1``, one operation, not a modulo), the best path through a
cell both have reached and a search's exhaustion are looked for every 4 buckets (over the
entries lowered since), settled entries need no marks (no relaxation lowers them), and the
path is walked in plain Python (a few scalars a cell, where array operations would cost some
5 us each).

Movement follows the MovingAI rules (8-connected, 1 straight, sqrt(2) diagonal, no corner
cutting), as in :mod:`ibtree.planning.grid`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["WAVEFRONT_BUCKETS", "legal_moves", "wavefront_path"]

#: Buckets (units of distance) after which :func:`wavefront_path` gives up by default, so that
#: a query with a path longer than this is left to another search (a planner's first query
#: passes its own, :func:`~ibtree.planning.engine.plain_buckets`).
WAVEFRONT_BUCKETS = 4096

_DIAGONAL = math.sqrt(2.0)
#: The 8 moves (row, column): straight ones first.
_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))
_COSTS = np.array([1.0] * 4 + [_DIAGONAL] * 4)
_BITS = np.uint8(1) << np.arange(8, dtype=np.uint8)
#: Row ``m``: which moves a cell whose :func:`legal_moves` byte is ``m`` may make.
_LEGAL = (np.arange(256)[:, None] & _BITS) != 0
#: The same as lists of move numbers, for the path's walk in plain Python.
_MOVE_LISTS = [[k for k in range(8) if m >> k & 1] for m in range(256)]


def legal_moves(free: np.ndarray) -> np.ndarray:
    """Bit ``k`` of every cell: whether move ``k`` of :data:`_MOVES` is legal from it.

    Parameters
    ----------
    free : ndarray of bool, shape (rows, columns)
        Traversable cells; the first and last row and column must be blocked (a ring of
        padding), so that no move leaves the grid.

    Returns
    -------
    ndarray of uint8, shape (rows, columns)

    Examples
    --------
    >>> free = np.zeros((4, 4), dtype=bool); free[1:3, 1:3] = True
    >>> [int(m) for m in legal_moves(free)[1:3, 1:3].ravel()]   # down, right, down-right; ...
    [138, 70, 41, 21]
    """
    moves = np.zeros(free.shape, dtype=np.uint8)
    inner = free[1:-1, 1:-1]
    for k, (dr, dc) in enumerate(_MOVES):
        rows, columns = slice(1 + dr, free.shape[0] - 1 + dr), slice(1 + dc, free.shape[1] - 1 + dc)
        legal = inner & free[rows, columns]
        if dr and dc:  # no corner cutting
            legal &= free[rows, 1:-1] & free[1:-1, columns]
        moves[1:-1, 1:-1] |= np.where(legal, _BITS[k], 0).astype(np.uint8)
    return moves


def wavefront_path(
    free: np.ndarray, start: tuple[int, int], goal: tuple[int, int], buckets: int = WAVEFRONT_BUCKETS
) -> np.ndarray | None:
    """A shortest path between two traversable cells of a padded grid.

    Parameters
    ----------
    free : ndarray of bool, shape (rows, columns)
        As :func:`legal_moves` takes it.
    start, goal : (row, column)
        Traversable cells of ``free``.
    buckets : int
        Units of distance to search before giving up.

    Returns
    -------
    ndarray of int64, shape (n, 2), or None
        The cells from ``start`` to ``goal`` (``free``'s indices); empty when no path joins
        them; None when the start is farther than ``buckets``.

    Examples
    --------
    >>> free = np.zeros((5, 6), dtype=bool); free[1:4, 1:5] = True; free[2, 2:4] = False
    >>> wavefront_path(free, (1, 1), (3, 4)).tolist()   # one of the two shortest (5 steps)
    [[1, 1], [1, 2], [1, 3], [1, 4], [2, 4], [3, 4]]
    """
    rows, columns = free.shape
    size = free.size
    if start == goal:
        return np.array([start], dtype=np.int64)
    # Both searches in one, interleaved: cell x's distance to the goal at 2x, to the start at
    # 2x + 1, so that an entry's twin in the other search is its index ^ 1.
    moves = np.repeat(legal_moves(free).ravel(), 2)
    offsets = 2 * np.array([dr * columns + dc for dr, dc in _MOVES], dtype=np.int64)
    distance = np.full(2 * size, np.inf)
    rank = np.empty(2 * size, dtype=np.int64)  # read only where just written
    source, target = start[0] * columns + start[1], goal[0] * columns + goal[1]
    distance[2 * target] = distance[2 * source + 1] = 0.0
    front = np.array([2 * target, 2 * source + 1], dtype=np.int64)
    shortest, meeting = math.inf, -1  # the best path through a cell both searches reached
    pending = []  # the entries lowered since that best was last looked for
    tentative = distance[front]
    steps = 0
    while True:
        low = float(tentative.min(initial=math.inf))
        steps += 1
        # Every 4 buckets (or to stop), not each: the stop comes at most 4 buckets late.
        if not steps % 4 or 2.0 * low >= shortest:
            lowered = np.concatenate(pending) if pending else front[:0]
            pending = []
            if lowered.size:
                through = distance[lowered] + distance[lowered ^ 1]
                best = int(through.argmin())
                if through[best] < shortest:
                    shortest, meeting = float(through[best]), int(lowered[best]) >> 1
            # Every path through a cell reached by one search alone is at least 2 low long.
            if 2.0 * low >= shortest:
                break
            if meeting < 0 and not 0 < np.count_nonzero(front & 1) < front.size:
                break  # one search has reached all it can, the other's cells not among them
        if low > buckets / 2.0:
            return None
        now = tentative < low + 1.0
        bucket = front[now]
        front = front[~now]
        order = np.arange(bucket.size)
        rank[bucket] = order
        bucket = bucket[rank[bucket] == order]  # each entry once
        legal = _LEGAL[moves[bucket]]
        neighbours = (bucket[:, None] + offsets)[legal]
        reached = (distance[bucket][:, None] + _COSTS)[legal]
        # Never a settled entry (reached >= low + 1, rounded as its distance was): the front
        # holds none, so it needs no marks of them.
        better = reached < distance[neighbours]
        neighbours, reached = neighbours[better], reached[better]
        np.minimum.at(distance, neighbours, reached)
        pending.append(neighbours)
        front = np.concatenate([front, neighbours])
        tentative = distance[front]
    if meeting < 0:
        return np.empty((0, 2), dtype=np.int64)
    # From the meeting cell down each search's distances, to the start, then to the goal: a
    # step to a neighbour of least distance + step cost keeps to exact distances. Plain
    # Python (a few scalars a step), not arrays: a maze's path has thousands of cells.
    flat_moves = moves[::2]
    steps = [int(offset) // 2 for offset in offsets]
    costs = _COSTS.tolist()
    halves = []
    for side, end in ((1, source), (0, target)):
        cells, cell = [meeting], meeting
        while cell != end:
            best_value, best_cell = math.inf, cell
            for k in _MOVE_LISTS[flat_moves[cell]]:
                value = distance[2 * (cell + steps[k]) + side] + costs[k]
                if value < best_value:
                    best_value, best_cell = value, cell + steps[k]
            cell = best_cell
            cells.append(cell)
        halves.append(cells)
    cells = halves[0][::-1] + halves[1][1:]
    return np.column_stack(np.divmod(np.array(cells, dtype=np.int64), columns))
