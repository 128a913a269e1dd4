"""Loop kernels of the grid search: jump point search (JPS) under the MovingAI rules.

The grid is a flat ``uint8`` array of a map padded with one ring of obstacles, so that no
kernel tests bounds: cell ``(r, c)`` of the map is ``(r + 1) * width + c + 1`` with ``width =
columns + 2``. Moves: 8-connected, 1 straight and sqrt(2) diagonal, a diagonal step only when
both cells beside it are free (no corner cutting).

JPS (Harabor and Grastien 2011) is A* over *jump points*: from a node it scans straight and
diagonal lines and stops only where a shortest path may turn, at a *forced neighbour* (with
no corner cutting: a straight scan stops at a cell whose side cell is free while the side
cell one step back is blocked; a diagonal scan stops where either straight scan from it
stops). Every cell it passes is one A* would have expanded, with no heap operation.

The abstraction makes the scans shorter: inside a leaf whose cells are all free, a straight
scan along a row (column) strictly inside the leaf cannot meet an obstacle or a forced
neighbour, so it jumps to the leaf's far side in one step (:func:`leaf_skips`).

Every kernel is a module-level function compiled through :data:`KERNELS` (see
:mod:`ibtree.core.jit`); without Numba they run as plain Python (same results, some hundred
times slower). This module only defines them, so importing it is light (numpy only).
"""

from __future__ import annotations

import numpy as np

from ..core.jit import KernelSet

__all__ = [
    "DIAGONAL",
    "KERNELS",
    "HEAP_FULL",
    "NOT_FOUND",
    "distances_from",
    "heap_pop",
    "heap_push",
    "heuristic",
    "jps_search",
    "jump",
    "leaf_skips",
    "octile",
    "scan_straight",
    "store_landmark",
    "trace_path",
]

#: Cost of a diagonal step, sqrt(2) to the last bit.
DIAGONAL = 1.4142135623730951
#: :func:`jps_search` found no path.
NOT_FOUND = -1.0
#: :func:`jps_search` ran out of heap: grow it and search again.
HEAP_FULL = -2.0


def octile(a, b, width):
    """Octile distance between padded cells ``a`` and ``b``: the length of a shortest path
    with no obstacle, a lower bound of every path between them."""
    ar = a // width
    br = b // width
    dr = abs(ar - br)
    dc = abs((a - ar * width) - (b - br * width))
    if dr < dc:
        return dr * DIAGONAL + (dc - dr)
    return dc * DIAGONAL + (dr - dc)


def heuristic(x, goal, width, landmarks, at_goal):
    """A lower bound of the distance from ``x`` to ``goal``: the octile distance, or the
    landmarks' triangle bound ``|d(L, x) - d(L, goal)|`` when larger (ALT).

    The landmarks' distances are float32: the bound is lowered by their rounding error
    (``2^-24`` of each), so that it stays a lower bound and exact searches stay exact.
    """
    best = octile(x, goal, width)
    for k in range(at_goal.shape[0]):
        here = landmarks[x, k]
        there = at_goal[k]
        bound = here - there if here > there else there - here
        bound -= (here + there) * 1.2e-7
        if bound > best:
            best = bound
    return best


def heap_push(key, cost, node, size, new_key, new_cost, new_node):
    """Insert into the binary min-heap ``key[:size]`` (ties: larger ``cost`` first, the node
    nearer the goal). The caller increments ``size``."""
    i = size
    while i > 0:
        up = (i - 1) >> 1
        if key[up] < new_key or (key[up] == new_key and cost[up] >= new_cost):
            break
        key[i] = key[up]
        cost[i] = cost[up]
        node[i] = node[up]
        i = up
    key[i] = new_key
    cost[i] = new_cost
    node[i] = new_node


def heap_pop(key, cost, node, size):
    """Remove the root of the heap of ``size`` entries (read it before). The caller
    decrements ``size``."""
    size -= 1
    last_key = key[size]
    last_cost = cost[size]
    last_node = node[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and (
            key[child + 1] < key[child] or (key[child + 1] == key[child] and cost[child + 1] > cost[child])
        ):
            child += 1
        if key[child] > last_key or (key[child] == last_key and cost[child] <= last_cost):
            break
        key[i] = key[child]
        cost[i] = cost[child]
        node[i] = node[child]
        i = child
    key[i] = last_key
    cost[i] = last_cost
    node[i] = last_node


def leaf_skips(width, lower, upper, all_free, free, skip):
    """Fill ``skip`` (int32, shape (4, cells), zeros) with how far a straight scan may jump,
    and mark the cells concerned with 2 in ``free``.

    ``skip[k, x]`` for the directions east, west, south, north (k = 0..3): the number of
    cells from ``x`` to the first cell past the far side of ``x``'s leaf, when that leaf's
    cells are all free (``all_free``) and ``x`` lies on a row (for east and west) or column
    (south and north) strictly inside it; 0 otherwise. ``lower``, ``upper``: leaf boxes of the
    map (not padded), shape (leaves, 2).
    """
    for leaf in range(lower.shape[0]):
        if not all_free[leaf]:
            continue
        r0 = lower[leaf, 0] + 1
        c0 = lower[leaf, 1] + 1
        r1 = upper[leaf, 0] + 1
        c1 = upper[leaf, 1] + 1
        for r in range(r0, r1):
            inner_row = r0 < r < r1 - 1
            for c in range(c0, c1):
                inner_column = c0 < c < c1 - 1
                x = r * width + c
                if inner_row or inner_column:
                    free[x] = 2  # the scans read skip only here: it stays out of the cache elsewhere
                if inner_row:
                    skip[0, x] = c1 - c
                    skip[1, x] = c - c0 + 1
                if inner_column:
                    skip[2, x] = r1 - r
                    skip[3, x] = r - r0 + 1


def scan_straight(free, skip, width, x, d, k, goal):
    """Scan from cell ``x`` in the straight direction ``d`` (number ``k`` of :func:`leaf_skips`):
    the first jump point (the goal, or a cell with a forced neighbour), or -1 at an obstacle."""
    side = width if (d == 1 or d == -1) else 1
    while True:
        if free[x] == 0:
            return -1
        if x == goal:
            return x
        if (free[x + side] != 0 and free[x + side - d] == 0) or (free[x - side] != 0 and free[x - side - d] == 0):
            return x
        if free[x] == 2 and skip[k, x] > 1:
            jump_by = skip[k, x]
            # The cells skipped are free and have no forced neighbour; stop at the goal.
            row = x // width
            column = x - row * width
            goal_row = goal // width
            goal_column = goal - goal_row * width
            if side == width and goal_row == row and 0 < (goal_column - column) * d < jump_by:
                return goal
            if side == 1 and goal_column == column and 0 < (goal_row - row) * (d // width) < jump_by:
                return goal
            x += jump_by * d
        else:
            x += d


def jump(free, skip, width, x, dr, dc, goal):
    """The jump point reached from ``x`` by steps ``(dr, dc)`` (straight or diagonal); -1 if
    none."""
    if dr == 0:
        return scan_straight(free, skip, width, x + dc, dc, 0 if dc > 0 else 1, goal)
    if dc == 0:
        return scan_straight(free, skip, width, x + dr * width, dr * width, 2 if dr > 0 else 3, goal)
    vertical = dr * width
    k_horizontal = 0 if dc > 0 else 1
    k_vertical = 2 if dr > 0 else 3
    while True:
        # A diagonal step needs both cells beside it free (no corner cutting).
        if free[x + vertical] == 0 or free[x + dc] == 0 or free[x + vertical + dc] == 0:
            return -1
        x += vertical + dc
        if x == goal:
            return x
        if (
            scan_straight(free, skip, width, x + dc, dc, k_horizontal, goal) >= 0
            or scan_straight(free, skip, width, x + vertical, vertical, k_vertical, goal) >= 0
        ):
            return x


def jps_search(free, skip, landmarks, width, start, goal, weight, g, seen, closed, parent, epoch, key, cost, node):
    """Jump point search from ``start`` to ``goal`` (padded cells); the path's length.

    Parameters
    ----------
    free : ndarray of uint8, shape (cells,)
    skip : ndarray of int32, shape (4, cells)
        From :func:`leaf_skips` (zeros: no skipping).
    landmarks : ndarray of float32, shape (cells, L)
        Distances from L landmark cells (:func:`distances_from`; 0 where unreachable: a
        search never leaves the start's component). L may be 0.
    width : int
    start, goal : int
    weight : float
        Heuristic weight: 1 for a shortest path; ``w > 1`` expands fewer nodes for a path at
        most about ``w`` times longer.
    g, seen, closed, parent : ndarray, shape (cells,)
        Work space: costs, and the ``epoch`` of the search that last saw (closed) a cell, so
        that they need no clearing between searches; ``parent`` holds the jump points' chain.
    epoch : int
        This search's number, larger than any in ``seen`` and ``closed``.
    key, cost, node : ndarray
        The heap's work space (same length).

    Returns
    -------
    length : float
        :data:`NOT_FOUND` or :data:`HEAP_FULL` when negative.
    """
    at_goal = landmarks[goal].copy()
    seen[start] = epoch
    g[start] = 0.0
    parent[start] = -1
    size = 0
    heap_push(key, cost, node, size, weight * heuristic(start, goal, width, landmarks, at_goal), 0.0, start)
    size += 1
    directions = np.empty((8, 2), dtype=np.int64)
    while size > 0:
        x = node[0]
        gx = cost[0]
        heap_pop(key, cost, node, size)
        size -= 1
        if closed[x] == epoch:
            continue
        closed[x] = epoch
        if x == goal:
            return gx
        count = 0
        p = parent[x]
        if p < 0:
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    if dr != 0 or dc != 0:
                        directions[count, 0] = dr
                        directions[count, 1] = dc
                        count += 1
        else:
            xr = x // width
            pr = p // width
            dr = int(xr > pr) - int(xr < pr)
            dc = int((x - xr * width) > (p - pr * width)) - int((x - xr * width) < (p - pr * width))
            if dr != 0 and dc != 0:
                # Diagonal: the two straight moves and the diagonal one (no forced
                # neighbours without corner cutting).
                directions[0, 0] = 0
                directions[0, 1] = dc
                directions[1, 0] = dr
                directions[1, 1] = 0
                directions[2, 0] = dr
                directions[2, 1] = dc
                count = 3
            else:
                directions[0, 0] = dr
                directions[0, 1] = dc
                count = 1
                d = dr * width + dc
                side = width if dr == 0 else 1
                for sign in (1, -1):
                    # Forced: the side cell is free but the one beside the parent is not.
                    if free[x + sign * side] != 0 and free[x - d + sign * side] == 0:
                        sr = sign if dr == 0 else 0
                        sc = sign if dc == 0 else 0
                        directions[count, 0] = sr
                        directions[count, 1] = sc
                        directions[count + 1, 0] = dr + sr
                        directions[count + 1, 1] = dc + sc
                        count += 2
        for i in range(count):
            y = jump(free, skip, width, x, directions[i, 0], directions[i, 1], goal)
            if y < 0 or closed[y] == epoch:
                continue
            gy = gx + octile(x, y, width)
            if seen[y] != epoch or gy < g[y]:
                seen[y] = epoch
                g[y] = gy
                parent[y] = x
                if size == key.shape[0]:
                    return HEAP_FULL
                heap_push(key, cost, node, size, gy + weight * heuristic(y, goal, width, landmarks, at_goal), gy, y)
                size += 1
    return NOT_FOUND


def distances_from(free, width, source, distance, head, entry_cell, entry_next):
    """Shortest distances from ``source`` to every cell, into ``distance`` (inf: unreachable).

    Dial's buckets of width 1, the shortest step: a cell in the lowest bucket cannot be
    improved by another cell of that bucket, so it is final when taken (exact, no heap).
    ``head``: 4 bucket heads (steps are < 2 long, so 3 live buckets suffice);
    ``entry_cell``, ``entry_next``: the entries' pool. Returns the entries used, or -1 when
    the pool is too small.
    """
    distance[:] = np.inf
    distance[source] = 0.0
    buckets = head.shape[0]
    for i in range(buckets):
        head[i] = -1
    # The 8 steps; a diagonal one also needs the two cells beside it (side_a, side_b) free.
    step = np.array([1, -1, width, -width, width + 1, width - 1, -width + 1, -width - 1])
    side_a = np.array([0, 0, 0, 0, 1, -1, 1, -1])
    side_b = np.array([0, 0, 0, 0, width, width, -width, -width])
    entry_cell[0] = source
    entry_next[0] = -1
    head[0] = 0
    used = 1
    pending = 1
    bucket = 0
    while pending > 0:
        slot = bucket % buckets
        e = head[slot]
        if e < 0:
            bucket += 1
            continue
        head[slot] = entry_next[e]
        pending -= 1
        x = entry_cell[e]
        gx = distance[x]
        if int(gx) != bucket:
            continue  # improved since: this entry is stale
        for k in range(8):
            y = x + step[k]
            if free[y] == 0:
                continue
            if k >= 4:
                if free[x + side_a[k]] == 0 or free[x + side_b[k]] == 0:
                    continue
                gy = gx + DIAGONAL
            else:
                gy = gx + 1.0
            if gy < distance[y]:
                distance[y] = gy
                if used == entry_cell.shape[0]:
                    return -1
                slot_y = int(gy) % buckets
                entry_cell[used] = y
                entry_next[used] = head[slot_y]
                head[slot_y] = used
                used += 1
                pending += 1
    return used


def store_landmark(distance, table, k, nearest):
    """Column ``k`` of ``table`` from ``distance`` (0 where inf), ``nearest`` lowered to it;
    returns the next landmark: the reached cell farthest from every landmark so far."""
    farthest = -1
    far = -1.0
    for x in range(distance.shape[0]):
        d = distance[x]
        if d < np.inf:
            table[x, k] = d
            if d < nearest[x]:
                nearest[x] = d
            if nearest[x] > far:
                far = nearest[x]
                farthest = x
    return farthest


def trace_path(parent, width, goal, encoder, cells, leaves):
    """The path ending at ``goal`` (padded), start first: its cells ``(row, column)`` of the
    map (not padded) into ``cells`` (int64, shape (n, 2)), and the leaves it passes through,
    in order and each run once, into ``leaves`` (``encoder``: the leaf of every map cell,
    flat). Returns ``(cells, diagonal steps, leaves)``.

    Follows the chain of jump points back from ``goal`` and fills in the straight or diagonal
    run between consecutive ones.
    """
    count = 1
    diagonal = 0
    x = goal
    while parent[x] >= 0:
        p = parent[x]
        xr = x // width
        pr = p // width
        rows = abs(xr - pr)
        columns = abs((x - xr * width) - (p - pr * width))
        count += max(rows, columns)
        if rows != 0 and columns != 0:
            diagonal += rows
        x = p
    i = count - 1
    x = goal
    cells[i, 0] = x // width - 1
    cells[i, 1] = x % width - 1
    while parent[x] >= 0:
        p = parent[x]
        xr = x // width
        pr = p // width
        dr = int(pr > xr) - int(pr < xr)
        dc = int((p - pr * width) > (x - xr * width)) - int((p - pr * width) < (x - xr * width))
        step = dr * width + dc
        while x != p:
            x += step
            i -= 1
            cells[i, 0] = x // width - 1
            cells[i, 1] = x % width - 1
    columns = width - 2
    runs = 0
    for i in range(count):
        leaf = encoder[cells[i, 0] * columns + cells[i, 1]]
        if runs == 0 or leaves[runs - 1] != leaf:
            leaves[runs] = leaf
            runs += 1
    return count, diagonal, runs


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    "ibtree.planning.search_kernels",
    serial=[
        "octile",
        "heuristic",
        "distances_from",
        "store_landmark",
        "heap_push",
        "heap_pop",
        "leaf_skips",
        "scan_straight",
        "jump",
        "jps_search",
        "trace_path",
    ],
)
