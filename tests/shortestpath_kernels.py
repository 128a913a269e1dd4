"""A* on the grid graph, compiled, for the MovingAI test: the length of one shortest path.

Compiled through ibtree's one kernel mechanism (:class:`ibtree.core.jit.KernelSet`); this
module is longer on loops than on numpy because Numba compiles it (``*kernels*.py``). Why it
exists: the MovingAI test checks 18,492 scenarios on maps of up to a million cells, and a
Dijkstra search from the start settles every cell closer than the goal; A* ordered by the
octile distance to the goal (a lower bound of every path under the MovingAI moves, and
consistent, so the goal's distance is final when it is popped) settles a fraction of them.
On every 40th scenario of each map it took 0.57 of the CPU time of scipy's bounded Dijkstra in
all (a quarter to a third on the 512 x 512 maps, half on Aurora, about the same on the
maze-like orz900d). It searches the graph the planner searches
(:attr:`ibtree.planning.grid.GridGraph.graph`), edges and weights as given; the test checks it
against scipy's Dijkstra, the planner's engine, on a sample of the same scenarios.
"""

import numpy as np

#: sqrt(2) - 1: the octile distance is max(dr, dc) + (sqrt(2) - 1) min(dr, dc).
DIAGONAL_EXTRA = 0.41421356237309515


def heap_push(keys, values, size, key, value):
    """Push (key, value) on the binary min-heap ``keys[:size]``, ``values[:size]``; new size."""
    i = size
    keys[i] = key
    values[i] = value
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        values[parent], values[i] = values[i], values[parent]
        i = parent
    return size + 1


def heap_pop(keys, values, size):
    """Drop the heap's smallest entry (read ``keys[0]``, ``values[0]`` first); new size."""
    size -= 1
    keys[0] = keys[size]
    values[0] = values[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        values[child], values[i] = values[i], values[child]
        i = child
    return size


def octile_astar(indptr, indices, weights, row, column, sources, targets, limit, distance, touched, keys, values):
    """Shortest-path length from ``sources[q]`` to ``targets[q]`` for every q, inf when it is
    more than ``limit[q]``.

    ``indptr, indices, weights`` are the CSR graph; ``row``, ``column`` each node's cell.
    Work arrays: ``distance`` (n, all inf, and inf again on return), ``touched`` (n), ``keys``
    and ``values`` (one more than the number of edges: the heap holds stale entries).
    """
    result = np.full(sources.shape[0], np.inf)
    for q in range(sources.shape[0]):
        source = sources[q]
        target = targets[q]
        target_row = row[target]
        target_column = column[target]
        count = 1
        touched[0] = source
        distance[source] = 0.0
        dr = abs(row[source] - target_row)
        dc = abs(column[source] - target_column)
        size = heap_push(keys, values, 0, max(dr, dc) + DIAGONAL_EXTRA * min(dr, dc), source)
        while size > 0:
            estimate = keys[0]
            node = values[0]
            size = heap_pop(keys, values, size)
            if estimate > limit[q]:
                break
            d = distance[node]
            dr = abs(row[node] - target_row)
            dc = abs(column[node] - target_column)
            if estimate > d + max(dr, dc) + DIAGONAL_EXTRA * min(dr, dc) + 1e-9:
                continue  # a stale entry: the node was reached more cheaply since
            if node == target:
                result[q] = d
                break
            for edge in range(indptr[node], indptr[node + 1]):
                other = indices[edge]
                candidate = d + weights[edge]
                if candidate < distance[other]:
                    if distance[other] == np.inf:
                        touched[count] = other
                        count += 1
                    distance[other] = candidate
                    dr = abs(row[other] - target_row)
                    dc = abs(column[other] - target_column)
                    size = heap_push(keys, values, size, candidate + max(dr, dc) + DIAGONAL_EXTRA * min(dr, dc), other)
        for i in range(count):
            distance[touched[i]] = np.inf
    return result
