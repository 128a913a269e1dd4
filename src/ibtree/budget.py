"""Hard budgets: the best tree within ``K`` leaves or ``R`` bits of ``I(T;X)``.

An agent's limit is usually hard (memory for at most ``K`` leaves, a link that carries at
most ``R`` bits), and the beta-path of :mod:`ibtree.path` jumps: between two breakpoints no
beta gives a tree, so a budget that falls between them gets the smaller tree. This module
solves the constrained problems themselves, over all pruned trees of ``T_W``.

* ``max_leaves=K``: maximise ``I(T;Y) = sum_{t interior} a(t)`` over pruned trees with at most
  ``K`` leaves (leaves entirely outside the original grid are not counted). This is the tree
  knapsack with unit weights, solved exactly by a dynamic program over the tree: for every
  node, ``f_t[j]`` is the largest ``I(T;Y)`` of its subtree using exactly ``j`` leaves, with
  ``f_t[1] = 0`` (``t`` a leaf) and, for ``j >= 2``, ``f_t[j] = a(t) + (f_{c_1} (+) ... (+)
  f_{c_m})[j]`` where ``(+)`` is the max-plus convolution over the children that meet the
  grid. Vectors are capped at ``K`` and at the subtree's own largest useful leaf count, so
  the classic size-bounded merge argument makes the whole pass ``O(N K)`` for ``N`` nodes;
  a subtree with ``a = 0`` everywhere in it needs no vector at all (it stays one leaf).
* ``max_bits=R``: maximise ``I(T;Y)`` subject to ``I(T;X) = sum_{t interior} b(t) <= R``, a
  knapsack with real weights (NP-hard in general). The default gives a feasible tree and a
  certified upper bound from the Lagrangian dual, which the beta-path computes exactly (see
  :func:`best_tree`, Notes); ``exact=True`` solves the 0/1 program with HiGHS (``highspy``).

The kernels are compiled with Numba (``cache=True``) when it is installed (the ``speed``
extra), and otherwise run as plain Python, correct but far slower.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from numbers import Integral, Real
from types import SimpleNamespace

import numpy as np

from .abstraction import Abstraction, abstraction_from_masks, child_offsets
from .errors import InputError
from .levels import Levels
from .path import beta_path
from .problem import Problem
from .search import _levels_of

__all__ = ["BudgetResult", "best_tree", "leaf_budget_curve", "MAX_EXACT_NODES", "BUDGET_ALGORITHM"]

#: The ``algorithm`` of every :class:`~ibtree.abstraction.Abstraction` that
#: :func:`best_tree` returns (its ``beta`` is ``inf``: no beta chose it).
BUDGET_ALGORITHM = "budget"

#: ``exact=True`` refuses bit-budget problems with more candidate nodes than this (nodes of
#: ``T_W`` with some gain in their subtree): beyond it HiGHS takes minutes to hours.
MAX_EXACT_NODES = 20_000

#: Trees whose ``I(T;Y)`` is within this relative distance of the best count as ties (the
#: one with fewest leaves is returned): sums of the same gains in different orders differ by
#: rounding only.
TIE_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class BudgetResult:
    """The tree chosen within a hard budget, and what is known about the optimum.

    Attributes
    ----------
    abstraction : Abstraction
        The tree. Its ``algorithm`` is ``"budget"`` and its ``beta`` is ``inf`` (no beta
        chose it; so its ``lagrangian`` equals ``I_TY``); the JSON writes ``beta`` as null.
    budget : str
        ``"max_leaves"`` or ``"max_bits"``.
    limit : float
        The budget: ``K`` leaves or ``R`` bits.
    upper_bound : float
        An upper bound on the best ``I(T;Y)`` within the budget, in bits. For leaf budgets
        and ``exact=True`` it is the optimum itself (``I_TY`` of the tree).
    gap : float
        ``upper_bound - abstraction.I_TY >= 0``, in bits: how much better any tree within
        the budget could be. 0 means proven optimal.
    method : str
        ``"dp"`` (leaf budget, exact), ``"hull"`` (bit budget: Lagrangian bound and the
        feasible tree of :func:`best_tree`, Notes) or ``"milp"`` (bit budget, HiGHS: exact
        unless it reached its time limit, see ``gap``).
    """

    abstraction: Abstraction
    budget: str
    limit: float
    upper_bound: float
    gap: float
    method: str

    @property
    def optimal(self) -> bool:
        """Whether the tree is proven optimal within the budget (``gap == 0``)."""
        return self.gap == 0.0


# -- kernels -------------------------------------------------------------------------------
def _build_kernels(jit):
    """The loop kernels, compiled with ``jit`` (``numba.njit(cache=True)``, or identity)."""

    @jit
    def _concave_lattice(first_index, first_values, first_count, second_index, second_values, second_count):
        """Whether two sequences of finite entries lie on one lattice (equal spacing, the same
        for both when both have two or more entries) with non-increasing increments.
        ``first_values`` is indexed by position (``first_values[first_index[k]]``),
        ``second_values`` by entry (``second_values[k]``)."""
        if first_count == 0 or second_count == 0:
            return False
        step = 0
        if first_count > 1:
            step = first_index[1] - first_index[0]
        if second_count > 1:
            other = second_index[1] - second_index[0]
            if step != 0 and other != step:
                return False
            step = other
        last = np.inf
        for k in range(1, first_count):
            if first_index[k] - first_index[k - 1] != step:
                return False
            increment = first_values[first_index[k]] - first_values[first_index[k - 1]]
            if increment > last:
                return False
            last = increment
        last = np.inf
        for k in range(1, second_count):
            if second_index[k] - second_index[k - 1] != step:
                return False
            increment = second_values[k] - second_values[k - 1]
            if increment > last:
                return False
            last = increment
        return True

    @jit
    def _merge_level(gain, shift, children, lengths, cap, child_offset, child_length, child_pool, concave):
        """One level of the tree knapsack, bottom-up.

        For the ``n`` nodes of this level that have a gain in their subtree: ``gain`` (n,)
        is ``a(t)``; ``shift`` (n,) the number of children that meet the grid but have no
        gain below them (each is one leaf, worth 0); ``children`` (n, 2**d) the other
        children, as indices into the level below (-1: none); ``lengths`` (n,) the longest
        vector each node needs (``min(useful leaves, cap)``). The level below's vectors are
        ``child_pool[child_offset[c] + j]`` for ``j = 0 .. child_length[c]``.

        Returns this level's vectors (``f[0] = -inf``: no tree has 0 leaves; ``f[1] = 0``:
        the node is a leaf) and, for the reconstruction, ``choice``: for every node and
        every prefix ``i >= 2`` of its children merged in order, the number of leaves the
        ``i``-th child gets in the best split of each total. With ``concave``, merges of two
        concave sequences on a common lattice take the linear-time path (same result).
        """
        count = gain.size
        width = children.shape[1]
        offset = np.zeros(count + 1, dtype=np.int64)
        choice_offset = np.zeros(count + 1, dtype=np.int64)
        for node in range(count):
            offset[node + 1] = offset[node] + lengths[node] + 1
            limit = cap - shift[node]
            total = 0
            merged = 0
            size = 0
            for slot in range(width):
                below = children[node, slot]
                if below >= 0:
                    total += child_length[below]
                    merged += 1
                    if merged >= 2 and limit >= 0:
                        size += min(total, limit) + 1
            choice_offset[node + 1] = choice_offset[node] + size
        pool = np.full(offset[count], -np.inf)
        choice = np.zeros(choice_offset[count], dtype=np.int32)
        previous = np.empty(cap + 1)
        current = np.empty(cap + 1)
        finite_index = np.empty(cap + 1, dtype=np.int64)
        finite_value = np.empty(cap + 1)
        previous_index = np.empty(cap + 1, dtype=np.int64)
        for node in range(count):
            start = offset[node]
            pool[start + 1] = 0.0
            limit = cap - shift[node]
            if limit < 0:
                continue
            # previous[r]: best over the children merged so far using exactly r leaves.
            previous[0] = 0.0
            top = 0
            merged = 0
            position = choice_offset[node]
            for slot in range(width):
                below = children[node, slot]
                if below < 0:
                    continue
                merged += 1
                base = child_offset[below]
                length = child_length[below]
                new_top = min(top + length, limit)
                if merged == 1:
                    for r in range(new_top + 1):
                        current[r] = child_pool[base + r]
                else:
                    # The child's feasible entries only (in 2-D every third count or so).
                    finite = 0
                    for j in range(1, length + 1):
                        value = child_pool[base + j]
                        if value > -np.inf:
                            finite_index[finite] = j
                            finite_value[finite] = value
                            finite += 1
                    for r in range(new_top + 1):
                        current[r] = -np.inf
                    # Both sequences concave on a common lattice: the max-plus convolution is
                    # the merge of their increments (a Minkowski sum), in linear time.
                    before = 0
                    for r in range(top + 1):
                        if previous[r] > -np.inf:
                            previous_index[before] = r
                            before += 1
                    if concave and _concave_lattice(previous_index, previous, before, finite_index,
                                                    finite_value, finite):
                        step = finite_index[1] - finite_index[0] if finite > 1 else (
                            previous_index[1] - previous_index[0] if before > 1 else 1)
                        i = 0
                        q = 0
                        r = previous_index[0] + finite_index[0]
                        while r <= new_top:
                            current[r] = previous[previous_index[i]] + finite_value[q]
                            choice[position + r] = finite_index[q]
                            if i + 1 < before and (q + 1 >= finite or previous[previous_index[i + 1]]
                                                   - previous[previous_index[i]]
                                                   >= finite_value[q + 1] - finite_value[q]):
                                i += 1
                            elif q + 1 < finite:
                                q += 1
                            else:
                                break
                            r += step
                        position += new_top + 1
                        previous, current = current, previous
                        top = new_top
                        continue
                    for r_before in range(top + 1):
                        value_before = previous[r_before]
                        if value_before == -np.inf:
                            continue
                        for q in range(finite):
                            r = r_before + finite_index[q]
                            if r > new_top:
                                break
                            value = value_before + finite_value[q]
                            if value > current[r]:
                                current[r] = value
                                choice[position + r] = finite_index[q]
                    position += new_top + 1
                previous, current = current, previous
                top = new_top
            for j in range(2, lengths[node] + 1):
                r = j - shift[node]
                if 0 <= r <= top and previous[r] > -np.inf:
                    pool[start + j] = gain[node] + previous[r]
        return offset, pool, choice_offset, choice

    @jit
    def _split_level(target, shift, children, cap, child_length, choice_offset, choice, n_below):
        """One level of the reconstruction, top-down: the leaves each child gets.

        ``target`` (n,) is the number of leaves of each node's subtree in the chosen tree
        (0: not reached; 1: a leaf; >= 2: interior). Returns the same for the level below
        (its nodes with a gain below them, ``n_below`` of them).
        """
        width = children.shape[1]
        out = np.zeros(n_below, dtype=np.int64)
        ids = np.empty(width, dtype=np.int64)
        starts = np.empty(width, dtype=np.int64)
        for node in range(target.size):
            j = target[node]
            if j < 2:
                continue
            limit = cap - shift[node]
            merged = 0
            total = 0
            position = choice_offset[node]
            for slot in range(width):
                below = children[node, slot]
                if below < 0:
                    continue
                ids[merged] = below
                total += child_length[below]
                if merged >= 1:
                    starts[merged] = position
                    position += min(total, limit) + 1
                merged += 1
            r = j - shift[node]
            for index in range(merged - 1, 0, -1):
                part = choice[starts[index] + r]
                out[ids[index]] = part
                r -= part
            if merged >= 1:
                out[ids[0]] = r
        return out

    @jit
    def _greedy_fill(order, parent, cost, in_tree, remaining):
        """Add units (in ``order``) whose parent unit is in the tree and whose cost fits."""
        for unit in order:
            if in_tree[unit]:
                continue
            up = parent[unit]
            if (up < 0 or in_tree[up]) and cost[unit] <= remaining:
                in_tree[unit] = True
                remaining -= cost[unit]
        return in_tree

    @jit
    def _best_first(gain, cost, child_start, child_index, remaining):
        """Expand, from the root (node 0), the expandable node with the largest ``a / b``
        whose cost still fits, until none fits. Children of node ``m`` are
        ``child_index[child_start[m]:child_start[m + 1]]``. Returns the expanded flags."""
        count = gain.size
        expanded = np.zeros(count, dtype=np.bool_)
        key = np.empty(count)
        for node in range(count):
            key[node] = gain[node] / cost[node] if cost[node] > 0 else np.inf
        heap = np.empty(count, dtype=np.int64)
        size = 1
        heap[0] = 0
        while size > 0:
            top = heap[0]
            size -= 1
            heap[0] = heap[size]
            position = 0
            while True:  # sift down
                left = 2 * position + 1
                if left >= size:
                    break
                best = left
                if left + 1 < size and key[heap[left + 1]] > key[heap[left]]:
                    best = left + 1
                if key[heap[best]] <= key[heap[position]]:
                    break
                heap[best], heap[position] = heap[position], heap[best]
                position = best
            if cost[top] > remaining:
                continue
            expanded[top] = True
            remaining -= cost[top]
            for slot in range(child_start[top], child_start[top + 1]):
                node = child_index[slot]
                heap[size] = node
                position = size
                size += 1
                while position > 0:  # sift up
                    parent = (position - 1) // 2
                    if key[heap[parent]] >= key[heap[position]]:
                        break
                    heap[parent], heap[position] = heap[position], heap[parent]
                    position = parent
        return expanded

    return SimpleNamespace(
        concave_lattice=_concave_lattice,
        merge_level=_merge_level, split_level=_split_level, greedy_fill=_greedy_fill, best_first=_best_first
    )


@functools.cache
def _kernels() -> SimpleNamespace:
    """The kernels, compiled with Numba if it is installed (imported on first use)."""
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - plain Python fallback
        return _build_kernels(lambda function: function)
    return _build_kernels(njit(cache=True))


# -- tree structure over the (possibly cropped) levels --------------------------------------
def _level_shapes(levels: Levels) -> list[tuple[int, ...]]:
    """Shape of every level ``0 .. depth`` (the cells last), as the arrays hold them."""
    return [tuple(levels.a[k].shape) for k in range(levels.depth)] + [tuple(levels.mass[levels.depth].shape[1:])]


def _children_of(array: np.ndarray, parent_shape: tuple[int, ...], fill) -> np.ndarray:
    """Values of the ``2**d`` children of every node of a level, shape ``(2**d, *parent_shape)``.

    ``array`` holds the level below, of any shape up to ``2 * parent_shape``: child index
    ``2 i + c`` exists iff it is within that shape on every axis, else it gets ``fill``.
    """
    padded = np.full(tuple(2 * s for s in parent_shape), fill, dtype=array.dtype)
    padded[tuple(slice(0, s) for s in array.shape)] = array
    ndim = len(parent_shape)
    return np.stack(
        [padded[tuple(slice(c, None, 2) for c in offset)] for offset in child_offsets(ndim)]
    )


def _inside(shape: tuple[int, ...], level: int, depth: int, grid: tuple[int, ...]) -> np.ndarray:
    """Whether each node of a level meets the original grid (bool, ``shape``)."""
    inside = np.array(True)
    for size, extent in zip(shape, grid):
        inside = np.logical_and.outer(inside, (np.arange(size) << (depth - level)) < extent)
    return inside


@dataclass(frozen=True)
class _Structure:
    """Per level ``k < depth``: the nodes with a gain in their subtree, flat (C order)."""

    shapes: list
    nodes: list        # flat indices of the gain nodes of level k
    gain: list         # a(t) of those nodes
    cost: list         # b(t)
    children: list     # (n_k, 2**d): index among the gain nodes of level k+1, or -1
    shift: list        # children meeting the grid with no gain below (one leaf each)
    useful: list       # largest useful leaf count of each gain node (uncapped)


def _inside_children(shape: tuple[int, ...], level: int, depth: int, grid: tuple[int, ...],
                     below: tuple[int, ...]) -> np.ndarray:
    """Number of children of each node of a level that exist (index within ``below``, the
    next level's shape) and meet the grid: an outer product of per-axis counts (int64)."""
    count = np.array(1, dtype=np.int64)
    for size, extent, next_size in zip(shape, grid, below):
        index = np.arange(size, dtype=np.int64)
        per_axis = np.zeros(size, dtype=np.int64)
        for c in (0, 1):
            child = 2 * index + c
            per_axis += (child < next_size) & ((child << (depth - level - 1)) < extent)
        count = np.multiply.outer(count, per_axis)
    return count


def _structure(levels: Levels) -> _Structure:
    depth = levels.depth
    grid = levels.problem.shape
    shapes = _level_shapes(levels)
    width = len(child_offsets(levels.ndim))
    has_gain: list = [None] * depth
    useful: list = [None] * depth
    n_inside: list = [None] * depth
    # The cells have no gain and are one leaf each if inside: level depth - 1 needs no
    # gather over the (largest) cell level.
    for k in range(depth - 1, -1, -1):
        n_inside[k] = _inside_children(shapes[k], k, depth, grid, shapes[k + 1])
        if k == depth - 1:
            has_gain[k] = np.asarray(levels.a[k]) > 0
            below_useful = n_inside[k]
        else:
            has_gain[k] = (np.asarray(levels.a[k]) > 0) | _children_of(has_gain[k + 1], shapes[k], False).any(axis=0)
            below_useful = _children_of(useful[k + 1], shapes[k], 0).sum(axis=0)
        inside = _inside(shapes[k], k, depth, grid)
        useful[k] = np.where(has_gain[k], below_useful, inside.astype(np.int64))
    nodes, gain, cost, children, shift, useful_out = [], [], [], [], [], []
    for k in range(depth):
        flat = np.flatnonzero(has_gain[k].reshape(-1))
        nodes.append(flat)
        gain.append(np.asarray(levels.a[k]).reshape(-1)[flat])
        cost.append(np.asarray(levels.b[k]).reshape(-1)[flat])
        if k == depth - 1:
            child_rank = np.full((flat.size, width), -1, dtype=np.int64)
        else:
            below_flat = np.flatnonzero(has_gain[k + 1].reshape(-1))
            rank = np.full(shapes[k + 1], -1, dtype=np.int64)
            rank.reshape(-1)[below_flat] = np.arange(below_flat.size)
            child_rank = _children_of(rank, shapes[k], -1).reshape(width, -1)[:, flat].T
        children.append(np.ascontiguousarray(child_rank))
        # Children meeting the grid with no gain below them: one leaf each, worth 0.
        shift.append(n_inside[k].reshape(-1)[flat] - (child_rank >= 0).sum(axis=1))
        useful_out.append(useful[k].reshape(-1)[flat])
    return _Structure(shapes, nodes, gain, cost, children, shift, useful_out)


def _masks_from_flat(structure: _Structure, chosen: list[np.ndarray]) -> list[np.ndarray]:
    """Per-level interior masks (level shapes) from per-level bool arrays over gain nodes."""
    masks = []
    for k, picked in enumerate(chosen):
        mask = np.zeros(structure.shapes[k], dtype=bool)
        mask.reshape(-1)[structure.nodes[k][picked]] = True
        masks.append(mask)
    return masks


# -- the leaf budget -------------------------------------------------------------------------
def _leaf_program(levels: Levels, max_leaves: int, structure: _Structure, concave: bool = True):
    """The bottom-up pass of the tree knapsack: the root's vector (``root[j]`` = best
    ``I(T;Y)`` with exactly ``j`` leaves, ``-inf`` if none) and what the reconstruction needs."""
    depth = levels.depth
    kernels = _kernels()
    cap = int(max_leaves)
    lengths = [np.minimum(u, cap).astype(np.int64) for u in structure.useful]
    saved = [None] * depth
    child_offset = np.zeros(1, dtype=np.int64)
    child_length = np.zeros(0, dtype=np.int64)
    child_pool = np.zeros(0)
    for k in range(depth - 1, -1, -1):
        offset, pool, choice_offset, choice = kernels.merge_level(
            structure.gain[k], structure.shift[k], structure.children[k], lengths[k], cap,
            child_offset, child_length, child_pool, concave,
        )
        saved[k] = (choice_offset, choice, child_length)
        child_offset, child_length, child_pool = offset, lengths[k], pool
    return child_pool[: int(child_length[0]) + 1], saved


def _best_within_leaves(levels: Levels, max_leaves: int, concave: bool = True) -> list[np.ndarray]:
    """Interior masks of the best tree with at most ``max_leaves`` leaves (fewest on ties)."""
    depth = levels.depth
    structure = _structure(levels)
    if depth == 0 or structure.nodes[0].size == 0:
        return _masks_from_flat(structure, [np.zeros(n.size, dtype=bool) for n in structure.nodes])
    kernels = _kernels()
    cap = int(max_leaves)
    root, saved = _leaf_program(levels, cap, structure, concave)
    best = float(root[1:].max())
    count = int(np.flatnonzero(root >= best - TIE_TOLERANCE * abs(best))[0])
    chosen = []
    target = np.array([count], dtype=np.int64)
    for k in range(depth):
        chosen.append(target >= 2)
        choice_offset, choice, below_length = saved[k]
        if k + 1 < depth:
            target = kernels.split_level(
                target, structure.shift[k], structure.children[k], cap, below_length,
                choice_offset, choice, structure.nodes[k + 1].size,
            )
    return _masks_from_flat(structure, chosen)


def leaf_budget_curve(problem: Problem | Levels, max_leaves) -> np.ndarray:
    """The best ``I(T;Y)`` within every leaf budget ``K = 1 .. max_leaves``, from one pass.

    Parameters
    ----------
    problem : Problem or Levels
    max_leaves : int
        Largest budget ``>= 1``.

    Returns
    -------
    ndarray of float64, shape (max_leaves,)
        Entry ``K - 1`` is ``best_tree(problem, max_leaves=K).abstraction.I_TY`` (bits, up to
        rounding), non-decreasing.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> leaf_budget_curve(ibtree.Problem.from_occupancy(occupancy), 8).round(4).tolist()
    [0.0, 0.0, 0.0, 0.1796, 0.1796, 0.1796, 0.3038, 0.3038]
    """
    cap = _validate_leaves(max_leaves)
    levels = _levels_of(problem)
    structure = _structure(levels)
    curve = np.zeros(cap)
    if levels.depth == 0 or structure.nodes[0].size == 0:
        return curve
    root, _saved = _leaf_program(levels, cap, structure)
    curve[: root.size - 1] = root[1:]
    return np.maximum.accumulate(np.maximum(curve, 0.0))


# -- the bit budget --------------------------------------------------------------------------
def _hull(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(I(T;X), I(T;Y))`` of the upper concave hull of all trees: the root alone,
    then the tree just above every breakpoint of the Q-tree beta-path."""
    table = path.breakpoints
    return np.concatenate([[0.0], table.I_TX]), np.concatenate([[0.0], table.I_TY])


def _hull_bound(xs: np.ndarray, ys: np.ndarray, max_bits: float) -> tuple[int, float]:
    """The last hull vertex within ``max_bits`` and the hull's value at ``max_bits``."""
    index = int(np.searchsorted(xs, max_bits, side="right")) - 1
    if index + 1 >= xs.size:
        return index, float(ys[-1])
    slope = (ys[index + 1] - ys[index]) / (xs[index + 1] - xs[index])
    return index, float(ys[index] + (max_bits - xs[index]) * slope)


def _units(path) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Maximal connected sets of nodes with one critical value (the path's groups, joined
    when a parent and child group share a value): per-level unit ids (-1: never expanded),
    and per unit its critical value, parent unit (-1 at the root), summed ``a`` and ``b``."""
    levels = path.levels
    ids: list[np.ndarray] = []
    keys, parents, gains, costs = [], [], [], []
    total = 0
    for k, value in enumerate(path.beta_star):
        finite = np.isfinite(value)
        if k == 0:
            parent_value = np.full(value.shape, np.nan)
            parent_id = np.full(value.shape, -1, dtype=np.int64)
        else:
            parent_value = _upsampled(path.beta_star[k - 1], value.shape)
            parent_id = _upsampled(ids[-1], value.shape)
        root = finite & ~(value == parent_value)
        unit = np.where(finite, parent_id, -1)
        new = int(root.sum())
        unit[root] = np.arange(total, total + new)
        ids.append(unit)
        keys.append(value[root])
        parents.append(parent_id[root])
        total += new
    for k, unit in enumerate(ids):
        finite = unit >= 0
        gains.append(np.bincount(unit[finite], np.asarray(levels.a[k])[finite], minlength=total))
        costs.append(np.bincount(unit[finite], np.asarray(levels.b[k])[finite], minlength=total))
    return ids, np.concatenate(keys), np.concatenate(parents), sum(gains), sum(costs)


def _upsampled(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Each node's parent's entry of ``array`` (the level above), for a level of ``shape``."""
    for axis in range(array.ndim):
        array = np.repeat(array, 2, axis=axis)
    return array[tuple(slice(0, s) for s in shape)]


def _feasible_within_bits(path, max_bits: float) -> tuple[list[np.ndarray], float]:
    """A tree with ``I(T;X) <= max_bits`` and the Lagrangian upper bound at ``max_bits``."""
    xs, ys = _hull(path)
    index, bound = _hull_bound(xs, ys, max_bits)
    table = path.breakpoints
    beta = float(table.beta[index]) if index < len(table) else math.inf
    ids, keys, parents, _gains, costs = _units(path)
    in_tree = keys < beta
    # Spend what the hull tree leaves of the budget on further units, cheapest ratio first
    # (increasing critical value: a parent unit always comes before its children).
    spent = float(costs[in_tree].sum())
    order = np.argsort(keys, kind="stable")
    order = order[~in_tree[order]]
    in_tree = _kernels().greedy_fill(order, parents, costs, in_tree.copy(), max_bits - spent)
    if keys.size == 0:  # nothing is ever expanded
        return [np.zeros(unit.shape, dtype=bool) for unit in ids], bound
    masks = [np.where(unit >= 0, in_tree[np.maximum(unit, 0)], False) for unit in ids]
    return masks, bound


def _best_first_within_bits(levels: Levels, max_bits: float) -> list[np.ndarray]:
    """Interior masks of the best-first expansion by ``a / b`` within ``max_bits``."""
    structure = _structure(levels)
    sizes = [n.size for n in structure.nodes]
    if not sizes or sizes[0] == 0:
        return _masks_from_flat(structure, [np.zeros(n, dtype=bool) for n in sizes])
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    rows = []
    for k in range(levels.depth):
        kids = structure.children[k]
        rows.append(np.where(kids >= 0, kids + (starts[k + 1] if k + 1 < levels.depth else 0), -1))
    kids = np.concatenate(rows)
    valid = kids >= 0
    child_start = np.concatenate([[0], np.cumsum(valid.sum(axis=1))]).astype(np.int64)
    expanded = _kernels().best_first(
        np.concatenate(structure.gain), np.concatenate(structure.cost), child_start, kids[valid], max_bits
    )
    return _masks_from_flat(structure, [expanded[starts[k]:starts[k + 1]] for k in range(levels.depth)])


def _precedence_pairs(structure: _Structure) -> tuple[np.ndarray, np.ndarray]:
    """``(child, parent)`` column pairs of the candidate nodes (numbered level by level):
    the rows ``x_child <= x_parent`` of the 0/1 program of a pruned tree."""
    sizes = [n.size for n in structure.nodes]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    child_cols, parent_cols = [], []
    for k in range(len(sizes) - 1):
        kids = structure.children[k]
        parent = np.repeat(np.arange(sizes[k]), kids.shape[1]).reshape(kids.shape)
        valid = kids >= 0
        child_cols.append(kids[valid] + starts[k + 1])
        parent_cols.append(parent[valid] + starts[k])
    if not child_cols:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(child_cols), np.concatenate(parent_cols)


def _exact_within_bits(
    levels: Levels, max_bits: float, warm_start: list[np.ndarray], time_limit: float
) -> tuple[list[np.ndarray], float]:
    """The 0/1 program ``max sum a x`` s.t. ``x_child <= x_parent``, ``sum b x <= R``, by
    HiGHS. Returns the interior masks of the best solution found and HiGHS's dual bound
    (equal to its value when solved to optimality within ``time_limit`` seconds)."""
    try:
        import highspy
    except ImportError:
        raise InputError("max bits: exact solves need highspy (pip install 'ibtree[milp]')") from None

    structure = _structure(levels)
    sizes = [n.size for n in structure.nodes]
    count = int(sum(sizes))
    if count > MAX_EXACT_NODES:
        raise InputError(
            f"max bits: exact solve needs {count} candidate nodes (nodes with a gain below them), "
            f"more than the limit of {MAX_EXACT_NODES}; leave out exact to get a feasible tree and "
            "a certified bound"
        )
    if count == 0:  # no gain anywhere: the root alone is optimal
        return _masks_from_flat(structure, [np.zeros(0, dtype=bool) for _ in sizes]), 0.0
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    gain = np.concatenate(structure.gain)
    cost = np.concatenate(structure.cost)
    # Precedence rows x_child - x_parent <= 0, then the budget row sum b x <= R.
    child_cols, parent_cols = _precedence_pairs(structure)
    n_prec = child_cols.size
    row_start = np.concatenate([2 * np.arange(n_prec + 1), [2 * n_prec + count]]).astype(np.int32)
    index = np.concatenate([np.column_stack([child_cols, parent_cols]).reshape(-1), np.arange(count)])
    value = np.concatenate([np.tile([1.0, -1.0], n_prec), cost])

    lp = highspy.HighsLp()
    lp.num_col_ = count
    lp.num_row_ = n_prec + 1
    # Costs of order 1, so that HiGHS's absolute tolerances are relative to the largest gain.
    scale = 1.0 / gain.max() if gain.size and gain.max() > 0 else 1.0
    lp.col_cost_ = gain * scale
    lp.col_lower_ = np.zeros(count)
    lp.col_upper_ = np.ones(count)
    lp.row_lower_ = np.full(n_prec + 1, -highspy.kHighsInf)
    lp.row_upper_ = np.concatenate([np.zeros(n_prec), [max_bits if math.isfinite(max_bits) else highspy.kHighsInf]])
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = row_start
    lp.a_matrix_.index_ = index.astype(np.int32)
    lp.a_matrix_.value_ = value
    lp.integrality_ = [highspy.HighsVarType.kInteger] * count
    solver = _quiet_highs(highspy)
    solver.setOptionValue("output_flag", False)
    solver.setOptionValue("mip_rel_gap", 0.0)
    solver.setOptionValue("mip_abs_gap", 0.0)
    solver.setOptionValue("mip_feasibility_tolerance", 1e-10)
    solver.setOptionValue("primal_feasibility_tolerance", 1e-10)
    if math.isfinite(time_limit):
        solver.setOptionValue("time_limit", float(time_limit))
    solver.passModel(lp)
    start = np.concatenate(
        [mask.reshape(-1)[nodes] for mask, nodes in zip(warm_start, structure.nodes)]
    ).astype(np.float64)
    solution = highspy.HighsSolution()
    solution.col_value = start
    solver.setSolution(solution)
    solver.run()
    status = solver.getModelStatus()
    if status not in (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kTimeLimit):
        raise RuntimeError(f"HiGHS did not solve the bit budget: {solver.modelStatusToString(status)}")
    x = np.asarray(solver.getSolution().col_value) > 0.5
    chosen = [x[starts[k]:starts[k + 1]] for k in range(levels.depth)]
    return _masks_from_flat(structure, chosen), float(solver.getInfo().mip_dual_bound) / scale


def _quiet_highs(highspy):
    """A ``highspy.Highs`` built with file descriptor 1 pointing at the null device: its C++
    constructor prints a banner on standard output, which would corrupt the CLI's output."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            solver = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    return solver


# -- public API ------------------------------------------------------------------------------
def _validate_leaves(value) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise InputError(f"max leaves: expected an integer >= 1, got {value!r}")
    if value < 1:
        raise InputError(f"max leaves: expected an integer >= 1, got {int(value)}")
    return int(value)


def _validate_bits(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputError(f"max bits: expected a number >= 0, got {value!r}")
    result = float(value)
    if math.isnan(result) or result < 0:
        raise InputError(f"max bits: expected a number >= 0 (inf allowed), got {result!r}")
    return result


def best_tree(
    problem: Problem | Levels, *, max_leaves=None, max_bits=None, exact: bool = False, time_limit: float = 600.0
) -> BudgetResult:
    """The pruned tree with the most relevant information ``I(T;Y)`` within a hard budget.

    Parameters
    ----------
    problem : Problem or Levels
        The map (or its precomputed :func:`~ibtree.levels.compute_levels`).
    max_leaves : int, optional
        Budget ``K >= 1`` on the number of leaves (those with a cell in the original grid).
    max_bits : float, optional
        Budget ``R >= 0`` on ``I(T;X) = H(T)``, in bits (``inf`` allowed). Give exactly one
        of ``max_leaves`` and ``max_bits``.
    exact : bool, optional
        Bit budgets only: solve the 0/1 program exactly with HiGHS (``highspy``); refused
        with :class:`InputError` beyond :data:`MAX_EXACT_NODES` candidate nodes. Leaf
        budgets are always solved exactly.
    time_limit : float, optional
        Seconds HiGHS may take with ``exact=True`` (``inf``: no limit). When it stops at the
        limit, the result holds the best tree it found and its proven bound (``gap > 0``).

    Returns
    -------
    BudgetResult
        The tree, an upper bound on the optimum and the gap (bits).

    Raises
    ------
    InputError
        For a bad or missing budget, both budgets, or an exact bit budget too large.

    Notes
    -----
    *Leaf budget.* Among the trees with at most ``K`` leaves, one with the largest
    ``I(T;Y)``; among those (within a relative :data:`TIE_TOLERANCE`), one with the fewest
    leaves. Exact (tree knapsack dynamic program, see the module docstring).

    *Bit budget, default.* The Q-tree beta-path gives the vertices ``(x_j, y_j)`` of the upper
    concave hull of the points ``(I(T;X), I(T;Y))`` of all pruned trees (the tree for each
    beta maximises ``L(T; beta) = I(T;Y) - I(T;X) / beta``). For any tree ``T`` with
    ``I(T;X) <= R`` and any ``beta > 0``,

        ``I(T;Y) = L(T; beta) + I(T;X) / beta <= L*(beta) + R / beta``,

    where ``L*(beta)`` is the optimum of the Lagrangian. Minimising over beta gives the hull's
    value at ``R``: the linear interpolation between the last vertex with ``x_j <= R`` and the
    next (with ``1 / beta`` their slope), or ``y`` of the last vertex beyond it. That is the
    ``upper_bound``. The tree is the better of two feasible trees: the hull vertex within
    ``R``, greedily extended, in order of critical beta, by the path's groups (connected sets
    of nodes sharing a critical beta) whose parent is already in the tree and whose cost still
    fits; and a best-first expansion from the root, by ``a(t) / b(t)``, of every node whose
    parent is interior and whose cost still fits.

    *Bit budget, exact.* ``max sum a(t) x_t`` over ``x_t in {0, 1}`` for the nodes with some
    gain in their subtree, ``x_child <= x_parent``, ``sum b(t) x_t <= R``, solved by HiGHS
    with zero gap tolerance (feasibility tolerance ``1e-10`` bits), warm-started with the
    default tree.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> problem = ibtree.Problem.from_occupancy(occupancy)
    >>> result = ibtree.best_tree(problem, max_leaves=5)
    >>> result.abstraction.n_leaves, round(result.abstraction.I_TY, 4), result.gap
    (4, 0.1796, 0.0)

    The beta-path has no tree between 1 and 7 leaves, so its answer to the same budget is the
    root alone, with no relevant information:

    >>> ibtree.beta_path(problem).with_max_leaves(5).n_leaves
    1

    Within 2 bits: splitting the root costs exactly 2 bits. The hull runs from the root
    ``(0, 0)`` to the path's first tree ``(2.5, 0.3038)``, so the bound at 2 bits is
    ``0.3038 * 2 / 2.5``:

    >>> bits = ibtree.best_tree(problem, max_bits=2)
    >>> bits.abstraction.I_TX, round(bits.abstraction.I_TY, 4), round(bits.upper_bound, 4)
    (2.0, 0.1796, 0.243)
    >>> round(ibtree.best_tree(problem, max_bits=2, exact=True).abstraction.I_TY, 4)
    0.1796
    """
    if (max_leaves is None) == (max_bits is None):
        raise InputError("budget: give exactly one of max_leaves and max_bits")
    if isinstance(time_limit, bool) or not isinstance(time_limit, Real) or not time_limit > 0:
        raise InputError(f"time limit: expected a number of seconds > 0, got {time_limit!r}")
    levels = _levels_of(problem)
    if max_leaves is not None:
        limit = _validate_leaves(max_leaves)
        masks = _best_within_leaves(levels, limit)
        tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM)
        return BudgetResult(tree, "max_leaves", float(limit), tree.I_TY, 0.0, "dp")
    limit = _validate_bits(max_bits)
    path = beta_path(levels)
    masks, bound = _feasible_within_bits(path, limit)
    tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM)
    other_masks = _best_first_within_bits(levels, limit)
    other = abstraction_from_masks(levels, other_masks, beta=math.inf, algorithm=BUDGET_ALGORITHM)
    if other.I_TY > tree.I_TY:
        tree, masks = other, other_masks
    method = "hull"
    if exact:
        masks, milp_bound = _exact_within_bits(levels, limit, masks, float(time_limit))
        bound = min(bound, milp_bound)
        tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM)
        method = "milp"
    bound = max(bound, tree.I_TY)
    if method == "milp":
        bound = tree.I_TY if bound - tree.I_TY <= 1e-9 * max(1.0, tree.I_TY) else bound
    return BudgetResult(tree, "max_bits", limit, bound, bound - tree.I_TY, method)
