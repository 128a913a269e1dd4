"""Reference grid paths for the planning tests: Dijkstra by hand (heapq) under the MovingAI
rules, and a checker that a path obeys them."""

from __future__ import annotations

import heapq
import math

import numpy as np

ROOT2 = math.sqrt(2.0)


def reference_distances(free: np.ndarray, start) -> np.ndarray:
    """Distances from ``start`` under the MovingAI rules: a plain heap Dijkstra, cell by cell."""
    rows, columns = free.shape
    distance = np.full(free.shape, math.inf)
    distance[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > distance[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == dc == 0:
                    continue
                nr, nc = r + dr, c + dc
                if not (0 <= nr < rows and 0 <= nc < columns) or not free[nr, nc]:
                    continue
                if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                    continue  # would cut a corner
                step = ROOT2 if dr and dc else 1.0
                if d + step < distance[nr, nc]:
                    distance[nr, nc] = d + step
                    heapq.heappush(heap, (d + step, (nr, nc)))
    return distance


def assert_valid_path(free: np.ndarray, cells: np.ndarray, start, goal) -> float:
    """Check a path cell by cell (independently of GridGraph.check_path); return its length."""
    cells = [tuple(int(v) for v in cell) for cell in cells]
    assert cells[0] == tuple(start) and cells[-1] == tuple(goal)
    length = 0.0
    for (r, c), (nr, nc) in zip(cells, cells[1:]):
        assert free[nr, nc] and free[r, c]
        dr, dc = nr - r, nc - c
        assert max(abs(dr), abs(dc)) == 1, "not 8-adjacent"
        if dr and dc:
            assert free[r + dr, c] and free[r, c + dc], "corner cut"
            length += ROOT2
        else:
            length += 1.0
    return length
