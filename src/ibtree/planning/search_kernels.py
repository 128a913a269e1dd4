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
times slower). This module only defines them, so importing it is light (numpy only). It is longer than
600 lines because what one query runs compiles as one unit: the kernels call each other by
name (the query, the search, its scans and heap, the path database and the distance searches
that the landmarks and the database are made of).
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
    "bucket_queue",
    "grown_queue",
    "label_components",
    "leaf_runs",
    "leaf_skips",
    "legal_moves",
    "octile",
    "path_table",
    "place_landmarks",
    "query",
    "scan_straight",
    "step_of",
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


def leaf_skips(width, lower, upper, free, skip, clear):
    """Fill ``skip`` (int32, shape (4, cells)) with how far a straight scan may jump inside
    the given leaves, and mark the cells concerned with 2 in ``free``.

    ``skip[k, x]`` for the directions east, west, south, north (k = 0..3): the number of
    cells from ``x`` to the first cell past the far side of ``x``'s leaf, when that leaf's
    cells are all free and ``x`` lies on a row (for east and west) or column (south and
    north) strictly inside it; 0 otherwise. ``lower``, ``upper``: leaf boxes of the map (not
    padded), shape (leaves, 2). With ``clear``, each box's entries and marks are reset first
    (a leaf whose cells or extent changed); otherwise ``skip`` and the marks start at zero.
    """
    for leaf in range(lower.shape[0]):
        r0 = lower[leaf, 0] + 1
        c0 = lower[leaf, 1] + 1
        r1 = upper[leaf, 0] + 1
        c1 = upper[leaf, 1] + 1
        all_free = True
        for r in range(r0, r1):
            for c in range(c0, c1):
                x = r * width + c
                if free[x] == 0:
                    all_free = False
                elif clear:
                    free[x] = 1
                if clear:
                    for k in range(4):
                        skip[k, x] = 0
        if not all_free:
            continue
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


def label_components(free, width, labels, stack):
    """Connected components of the free cells (4-connected: without corner cutting a
    diagonal step joins nothing that two straight ones do not) into ``labels`` (int32, 0 on
    blocked cells, 1, 2, ... in scan order); ``stack``: work space of the grid's size.
    Returns the number of components."""
    count = 0
    for x in range(free.shape[0]):
        labels[x] = 0
    for x in range(free.shape[0]):
        if free[x] == 0 or labels[x] != 0:
            continue
        count += 1
        labels[x] = count
        top = 0
        stack[0] = x
        top = 1
        while top > 0:
            top -= 1
            y = stack[top]
            for d in (1, -1, width, -width):
                z = y + d
                if free[z] != 0 and labels[z] == 0:
                    labels[z] = count
                    stack[top] = z
                    top += 1
    return count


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


def distances_from(moves, width, source, distance, queue, via):
    """Shortest distances from ``source`` to every cell, into ``distance`` (inf: unreachable).

    Dial's buckets of width 1, the shortest step: a cell in the lowest bucket cannot be
    improved by another cell of that bucket, so it is final when taken (exact, no heap).
    Steps are shorter than 2, so a cell of bucket ``b`` only adds to buckets ``b + 1`` and
    ``b + 2``: ``queue`` (int32, shape (4, capacity)) holds 4 buckets in turn, each filled
    and read in order (no linked list to chase). ``via`` (uint8, the grid's size, or empty:
    not recorded): the step number ``k`` (:func:`step_of`) of the last step into each cell on
    a shortest path from ``source``, so that ``x - step_of(via[x], width)`` is one step
    nearer the source. ``moves``: each cell's legal steps (:func:`legal_moves`), read once a
    cell instead of the free cells around it. Returns 0, or -1 when a bucket outgrows
    ``queue`` (grow it and call again).
    """
    distance[:] = np.inf
    distance[source] = 0.0
    buckets = queue.shape[0]
    capacity = queue.shape[1]
    filled = np.zeros(buckets, dtype=np.int64)
    step = np.array([1, -1, width, -width, width + 1, width - 1, -width + 1, -width - 1])
    record = via.shape[0] > 0
    queue[0, 0] = source
    filled[0] = 1
    bucket = 0
    idle = 0
    while idle < buckets:
        slot = bucket % buckets
        if filled[slot] == 0:
            idle += 1
            bucket += 1
            continue
        idle = 0
        for i in range(filled[slot]):
            x = queue[slot, i]
            gx = distance[x]
            if int(gx) != bucket:
                continue  # improved since into an earlier bucket: this entry is stale
            legal = moves[x]
            for k in range(8):
                if (legal >> k) & 1 == 0:
                    continue
                y = x + step[k]
                gy = gx + (DIAGONAL if k >= 4 else 1.0)
                if gy < distance[y]:
                    distance[y] = gy
                    if record:
                        via[y] = k
                    slot_y = int(gy) % buckets
                    if filled[slot_y] == capacity:
                        return -1
                    queue[slot_y, filled[slot_y]] = y
                    filled[slot_y] += 1
        filled[slot] = 0
        bucket += 1
    return 0


def legal_moves(free, width, moves):
    """Each cell's legal steps under the MovingAI rules into ``moves`` (uint8, the grid's
    size): bit ``k`` set when step number ``k`` (:func:`step_of`) leads to a free cell, and,
    for a diagonal step, both cells beside it are free (no corner cutting); 0 for a blocked
    cell. One pass, so that the searches of the whole grid read one byte a cell."""
    step = np.array([1, -1, width, -width, width + 1, width - 1, -width + 1, -width - 1])
    # A diagonal step also needs the two cells beside it (side_a, side_b) free.
    side_a = np.array([0, 0, 0, 0, 1, -1, 1, -1])
    side_b = np.array([0, 0, 0, 0, width, width, -width, -width])
    for x in range(free.shape[0]):
        legal = 0
        if free[x] != 0:  # never a cell of the ring of padding: its neighbours exist
            for k in range(8):
                if free[x + step[k]] != 0 and (k < 4 or (free[x + side_a[k]] != 0 and free[x + side_b[k]] != 0)):
                    legal |= 1 << k
        moves[x] = legal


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
    return count, diagonal, leaf_runs(cells, count, encoder, width - 2, leaves)


def leaf_runs(cells, count, encoder, columns, leaves):
    """The leaves that the first ``count`` cells pass through, in order and each run once,
    into ``leaves``; their number."""
    runs = 0
    for i in range(count):
        leaf = encoder[cells[i, 0] * columns + cells[i, 1]]
        if runs == 0 or leaves[runs - 1] != leaf:
            leaves[runs] = leaf
            runs += 1
    return runs


def step_of(k, width):
    """The offset of step number ``k`` of :func:`distances_from` on a grid of ``width``: east,
    west, south, north, then south-east, south-west, north-east, north-west."""
    if k == 0:
        return 1
    if k == 1:
        return -1
    if k == 2:
        return width
    if k == 3:
        return -width
    if k == 4:
        return width + 1
    if k == 5:
        return width - 1
    if k == 6:
        return -width + 1
    return -width - 1


def bucket_queue(cells):
    """A work space for :func:`distances_from` on a grid of ``cells`` cells."""
    return np.empty((4, max(64, cells // 4)), dtype=np.int32)


def grown_queue(queue):
    """The work space of :func:`distances_from`, twice as large."""
    return np.empty((queue.shape[0], 2 * queue.shape[1]), dtype=np.int32)


def place_landmarks(free, width, labels, table):
    """Fill ``table`` (float32, shape (cells, L), zeros) with the distances from L landmarks
    (0 where a landmark does not reach): the first the cell farthest from a cell of the
    largest component (``labels``: :func:`label_components`), each next one the cell
    farthest from those chosen (farthest-first)."""
    cells = free.shape[0]
    count = table.shape[1]
    if count == 0:
        return
    sizes = np.zeros(cells + 1, dtype=np.int64)
    for x in range(cells):
        sizes[labels[x]] += 1
    largest = 1
    for label in range(2, cells + 1):
        if sizes[label] > sizes[largest]:
            largest = label
    if sizes[largest] == 0:
        return
    source = 0
    while labels[source] != largest:
        source += 1
    distance = np.empty(cells, dtype=np.float64)
    queue = bucket_queue(cells)
    no_via = np.empty(0, dtype=np.uint8)
    nearest = np.full(cells, np.inf)
    moves = np.empty(cells, dtype=np.uint8)
    legal_moves(free, width, moves)
    for k in range(-1, count):
        while distances_from(moves, width, source, distance, queue, no_via) < 0:
            queue = grown_queue(queue)
        if k < 0:
            # The first search only finds a far cell to start from: the first landmark.
            far = -1.0
            for x in range(cells):
                if distance[x] < np.inf and distance[x] > far:
                    far = distance[x]
                    source = x
        else:
            source = store_landmark(distance, table, k, nearest)


def path_table(free, width, members, index_of, table):
    """The first moves of every shortest path between free cells (a path database):
    ``table[i, j]`` (uint8, shape (n, n)) is the step number (:func:`step_of`) such that
    ``members[j] - step_of(table[i, j], width)`` is one step nearer ``members[i]`` on a
    shortest path; 255 where ``j`` is ``i`` or does not reach it. ``members``: the free
    cells (padded numbers, int64, shape (n,)); ``index_of``: each cell's position in
    ``members`` (-1 elsewhere). One search from each cell (moves are symmetric)."""
    cells = free.shape[0]
    distance = np.empty(cells, dtype=np.float64)
    queue = bucket_queue(cells)
    via = np.zeros(cells, dtype=np.uint8)
    moves = np.empty(cells, dtype=np.uint8)
    legal_moves(free, width, moves)
    for i in range(members.shape[0]):
        while distances_from(moves, width, members[i], distance, queue, via) < 0:
            queue = grown_queue(queue)
        for j in range(members.shape[0]):
            x = members[j]
            table[i, j] = 255 if (j == i or distance[x] == np.inf) else via[x]


def query(
    free,
    skip,
    landmarks,
    labels,
    table,
    index_of,
    width,
    start,
    goal,
    weight,
    g,
    seen,
    closed,
    parent,
    epoch,
    key,
    cost,
    node,
    encoder,
    cells,
    leaves,
):
    """One query, from ``start`` to ``goal`` (padded cells): the path's cells and leaves into
    ``cells`` and ``leaves`` (see :func:`trace_path`).

    With a path database (``table``, non-empty: :func:`path_table`) the path follows its first
    moves; otherwise it is found by :func:`jps_search` (the other arguments are its own).
    Returns ``(cells, diagonal steps, leaves)``; ``cells`` is 0 when no path joins the two
    (``labels`` differ), -1 or -2 when the start or the goal is not free, -3 when the heap is
    full (grow it and ask again).
    """
    if free[start] == 0:
        return -1, 0, 0
    if free[goal] == 0:
        return -2, 0, 0
    if labels[start] != labels[goal]:
        return 0, 0, 0
    if table.shape[0] == 0:
        length = jps_search(
            free, skip, landmarks, width, start, goal, weight, g, seen, closed, parent, epoch, key, cost, node
        )
        if length == HEAP_FULL:
            return -3, 0, 0
        return trace_path(parent, width, goal, encoder, cells, leaves)
    row = index_of[goal]
    x = start
    count = 0
    diagonal = 0
    while True:
        cells[count, 0] = x // width - 1
        cells[count, 1] = x % width - 1
        count += 1
        if x == goal:
            break
        k = table[row, index_of[x]]
        if k >= 4:
            diagonal += 1
        x -= step_of(k, width)
    return count, diagonal, leaf_runs(cells, count, encoder, width - 2, leaves)


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    "ibtree.planning.search_kernels",
    serial=[
        "octile",
        "heuristic",
        "distances_from",
        "legal_moves",
        "store_landmark",
        "heap_push",
        "heap_pop",
        "leaf_skips",
        "scan_straight",
        "jump",
        "jps_search",
        "trace_path",
        "leaf_runs",
        "label_components",
        "step_of",
        "bucket_queue",
        "grown_queue",
        "place_landmarks",
        "path_table",
        "query",
    ],
)
