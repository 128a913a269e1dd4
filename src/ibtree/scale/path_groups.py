"""One chunk's beta-path, and the group merging of the nodes above the chunks.

See :mod:`ibtree.scale.path` for how they add up to the in-memory path.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.kernels import KERNELS, LARGEST, SMALLEST
from ..core.levels import compute_levels, level_shape
from ..core.path import critical_groups
from ..core.problem import Problem, tree_depth
from .chunks import read_chunk

__all__ = [
    "GROUP_COLUMNS",
    "ChunkGroups",
    "greedy_top",
    "join_equal_keys",
    "path_chunk",
    "qtree_top",
    "top_levels",
    "top_masses",
]

GROUP_COLUMNS = ("keys", "gains", "costs", "leaves")


# -- one chunk -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ChunkGroups:
    """One chunk's path, as the top needs it (local scale: multiply ``a``, ``b`` by ``W_c / W``).

    Attributes
    ----------
    index : tuple of int
    weight, occupied : float
        ``W_c = sum w(x)`` and ``sum p(y=1|x) w(x)`` over the chunk.
    chain : int
        Levels between the chunk's node and the root of its own (smaller) grid, for a chunk
        cut by the map's edge: those nodes have one child, ``a = b = 0``.
    n_groups : int
    groups : tuple of 4 arrays or str
        ``(keys, gains, costs, leaves)`` sorted by key, or the folder of their ``.npy`` files.
    beta_star : tuple of arrays or str or None
        The chunk's own critical values per level (its own grid's levels), or the ``.npz``
        file holding them; None when no node table is asked for.
    """

    index: tuple[int, ...]
    weight: float
    occupied: float
    chain: int
    n_groups: int
    groups: object
    beta_star: object = None

    def load_groups(self) -> tuple[np.ndarray, ...]:
        """The groups, memory-mapped when spilled (only what is read is paged in)."""
        if isinstance(self.groups, str):
            return tuple(np.load(Path(self.groups) / f"{name}.npy", mmap_mode="r") for name in GROUP_COLUMNS)
        return self.groups

    def load_beta_star(self) -> tuple[np.ndarray, ...]:
        if isinstance(self.beta_star, str):
            with np.load(self.beta_star) as archive:
                return tuple(archive[f"level_{k}"] for k in range(len(archive.files)))
        return self.beta_star


def path_chunk(source, index, side, algorithm, spill_dir=None, keep_nodes=False, compiled=False) -> ChunkGroups:
    """The path of one chunk on its own (see :class:`ChunkGroups`)."""
    if compiled:
        KERNELS.compiled()
    index = tuple(int(i) for i in index)
    lower = tuple(i * side for i in index)
    upper = tuple(min(a + side, s) for a, s in zip(lower, source.shape))
    chunk = read_chunk(source, lower, upper)
    chain = side.bit_length() - 1 - tree_depth(chunk.shape)
    if chunk.problem is None:
        return ChunkGroups(index, 0.0, 0.0, chain, 0, tuple(np.empty(0) for _ in GROUP_COLUMNS))
    total, occupied = chunk.weight, chunk.occupied
    levels = compute_levels(chunk.problem)
    beta_star, groups = critical_groups(levels, algorithm=algorithm)
    del levels
    groups = join_equal_keys(*(np.ascontiguousarray(column[order]) for column, order in _sorted(groups)))
    count = int(groups[0].size)
    name = "chunk-" + "-".join(map(str, index))
    if spill_dir is not None:
        folder = Path(spill_dir) / name
        folder.mkdir()
        for column, values in zip(GROUP_COLUMNS, groups):
            np.save(folder / f"{column}.npy", values)
        groups = str(folder)
    stars = None
    if keep_nodes:
        stars = beta_star
        if spill_dir is not None:
            path = Path(spill_dir) / f"{name}-nodes.npz"
            np.savez(path, **{f"level_{k}": values for k, values in enumerate(beta_star)})
            stars = str(path)
    return ChunkGroups(index, total, occupied, chain, count, groups, stars)


def _sorted(groups):
    order = np.argsort(groups[0], kind="stable")
    return [(column, order) for column in groups]


def join_equal_keys(keys, gains, costs, leaves):
    """Sorted groups with equal critical values summed into one (repeated blocks of a map).

    Groups of one critical value always fall in the same breakpoint, and a node above
    absorbs all of them or none (absorbing one leaves its value above the others), so one
    group stands for them: the top and the table then hold a map's distinct values, not its
    nodes.

    >>> join_equal_keys(np.array([1.0, 2.0, 2.0]), np.ones(3), np.ones(3), np.array([1, 3, 3]))
    (array([1., 2.]), array([1., 2.]), array([1., 2.]), array([1, 6]))
    """
    if not keys.size:
        return keys, gains, costs, leaves
    starts = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))
    if starts.size == keys.size:
        return keys, gains, costs, leaves
    return keys[starts], np.add.reduceat(gains, starts), np.add.reduceat(costs, starts), np.add.reduceat(leaves, starts)


# -- the top of the tree --------------------------------------------------------------------
def _ratio(gain: float, cost: float) -> float:
    """``cost / gain`` as a critical value, as the in-memory kernels compute it."""
    if gain > 0.0:
        value = cost / gain
        if value > LARGEST:
            return LARGEST
        if value == 0.0 and cost > 0.0:
            return SMALLEST
        return value
    return math.inf


def _leaf_gains(shape, depth, level) -> np.ndarray:
    """Change in leaves on expanding each node of ``level`` (its children inside the grid - 1)."""
    below = level_shape(shape, depth, level + 1)
    children = np.array(1, dtype=np.int64)
    for size, child_size in zip(level_shape(shape, depth, level), below):
        index = np.arange(size, dtype=np.int64)
        children = np.multiply.outer(children, 1 + (2 * index + 1 < child_size))
    return children - 1


class _Group:
    """A top node's group: compensated sums of ``a`` and ``b`` (bits), leaves."""

    __slots__ = ("a", "a_lo", "b", "b_lo", "leaves")

    def __init__(self, a, b, leaves) -> None:
        self.a, self.a_lo, self.b, self.b_lo, self.leaves = float(a), 0.0, float(b), 0.0, int(leaves)

    def add(self, a, b, leaves) -> None:
        self.a, self.a_lo = _neumaier(self.a, self.a_lo, a)
        self.b, self.b_lo = _neumaier(self.b, self.b_lo, b)
        self.leaves += int(leaves)

    @property
    def key(self) -> float:
        return _ratio(self.a + self.a_lo, self.b + self.b_lo)


def _neumaier(total, compensation, value):
    s = total + value
    if abs(total) >= abs(value):
        compensation += (total - s) + value
    else:
        compensation += (value - s) + total
    return s, compensation


def top_masses(summaries, grid, total):
    scale = np.zeros(grid)
    occupied = np.zeros(grid)
    for summary in summaries:
        scale[summary.index] = summary.weight / total
        occupied[summary.index] = summary.occupied / total
    return scale, occupied


def top_levels(scale, occupied, k0):
    """``a``, ``b`` (bits) of the nodes above the chunks, from the chunks' masses."""
    if k0 == 0:
        return [], []
    with np.errstate(invalid="ignore", divide="ignore"):
        p_occupied = np.where(scale > 0, occupied / np.where(scale > 0, scale, 1.0), 0.5)
    p_occupied = np.clip(p_occupied, 0.0, 1.0)
    levels = compute_levels(Problem.from_conditional(np.stack([1 - p_occupied, p_occupied], axis=-1), prior=scale))
    return [levels.a[k] for k in range(k0)], [levels.b[k] for k in range(k0)]


def qtree_top(summaries, columns, shares, shape, depth, k0, a_top, b_top):
    """Group merging over the nodes above the chunks, each chunk's sorted groups as its heap.

    Returns the top's final groups, the number of groups read from each chunk (a prefix)
    and each chunk root's critical value.
    """
    ndim = len(shape)
    by_index = {summary.index: position for position, summary in enumerate(summaries)}
    popped = [0] * len(summaries)
    first_owner = [None] * len(summaries)
    keys: dict = {}
    groups: dict = {}
    owner: dict = {}
    tie = 0
    heaps: dict = {}  # node -> list of heap entries (key, tie, kind, ref)

    def chunk_entry(position):
        nonlocal tie
        tie += 1
        return (float(columns[position][0][popped[position]]), tie, 1, position)

    offsets = list(np.ndindex(*(2,) * ndim))
    for level in range(k0 - 1, -1, -1):
        here = level_shape(shape, depth, level)
        below = level_shape(shape, depth, level + 1)
        gains = _leaf_gains(shape, depth, level)
        for node in np.ndindex(*here):
            heap: list = []
            for offset in offsets:
                kid = tuple(2 * i + o for i, o in zip(node, offset))
                if any(c >= s for c, s in zip(kid, below)):
                    continue
                if level + 1 == k0:
                    position = by_index.get(kid)
                    if position is not None and summaries[position].n_groups:
                        heap.append(chunk_entry(position))
                else:
                    heap.extend(heaps.pop((level + 1, kid)))
            heapq.heapify(heap)
            group = _Group(a_top[level][node], b_top[level][node], gains[node])
            value = group.key
            name = (level, node)
            while heap and heap[0][0] < value:
                _key, _tie, kind, ref = heapq.heappop(heap)
                if kind == 1:
                    position = ref
                    j = popped[position]
                    if j == 0:
                        first_owner[position] = name
                    share = shares[position]
                    group.add(columns[position][1][j] * share, columns[position][2][j] * share, columns[position][3][j])
                    popped[position] = j + 1
                    if j + 1 < summaries[position].n_groups:
                        heapq.heappush(heap, chunk_entry(position))
                else:
                    owner[ref] = name
                    other = groups[ref]
                    group.add(other.a, other.b, other.leaves)
                    group.add(other.a_lo, other.b_lo, 0)
                value = group.key
            keys[name] = value
            groups[name] = group
            tie += 1
            heapq.heappush(heap, (value, tie, 0, name))
            heaps[name] = heap
    # Owners are ancestors: resolve from the root down.
    beta_star = {}
    for level in range(k0):
        for node in np.ndindex(*level_shape(shape, depth, level)):
            name = (level, node)
            beta_star[name] = keys[name] if name not in owner else beta_star[owner[name]]
    root_values = []
    for position, summary in enumerate(summaries):
        if first_owner[position] is not None:
            root_values.append(beta_star[first_owner[position]])
        elif summary.n_groups:
            root_values.append(float(columns[position][0][0]))
        else:
            root_values.append(math.inf)
    final = [(keys[n], g.a + g.a_lo, g.b + g.b_lo, g.leaves) for n, g in groups.items() if n not in owner]
    final = [row for row in final if row[0] < math.inf]
    return beta_star, final, popped, root_values


def greedy_top(summaries, shape, depth, k0, a_top, b_top):
    beta_star = {}
    final = []
    for level in range(k0):
        gains = _leaf_gains(shape, depth, level)
        for node in np.ndindex(*level_shape(shape, depth, level)):
            value = _ratio(a_top[level][node], b_top[level][node])
            if level > 0:
                value = max(value, beta_star[(level - 1, tuple(i // 2 for i in node))])
            beta_star[(level, node)] = value
            if value < math.inf:
                final.append((value, float(a_top[level][node]), float(b_top[level][node]), int(gains[node])))
    root_values = []
    for summary in summaries:
        parent = 0.0 if k0 == 0 else beta_star[(k0 - 1, tuple(i // 2 for i in summary.index))]
        # A chunk cut into a smaller cube: its chain nodes have a = 0, so Greedy stops there.
        root_values.append(math.inf if summary.chain else parent)
    return beta_star, final, [0] * len(summaries), root_values
