"""The leaf budget's tree knapsack as whole-level array operations: no compiled code.

The same dynamic program as the compiled one of :mod:`ibtree.core.budget` (see its module
docstring): the Lagrangian bound and the best Lagrangian tree by Kelley's cutting planes, then
every node's vector ``f_t[j]`` (the largest ``I(T;Y)`` of its subtree with exactly ``j``
leaves), keeping only the entries whose Lagrangian value is within a slack of their node's
best, then the split of the root's best count down the tree. Here each step runs over a whole
level at once: a level's vectors are the rows of one array (``-inf`` for an entry not kept,
padded to the level's widest window), a merge of a child into its parent's prefix is one array
operation per entry of the narrower window. The slack is first one leaf's worth of the
multiplier, and widened to the gap that the tree found leaves when that tree is not proven
optimal (see :func:`leaf_budget_interior`). It gives the compiled program's optimum (every
kept entry is a sum of the same gains) at array speed, so that a process can answer a budget
without loading Numba (about a second with its machine code cached):
:func:`~ibtree.core.budget.best_within_leaves` takes it for a process's first leaf budget on a
small map (:data:`~ibtree.core.budget.PLAIN_BUDGET_CELLS`).
"""

from __future__ import annotations

import math

import numpy as np

from .structure import TreeStructure

__all__ = ["leaf_budget_interior", "level_lagrangian"]

_KELLEY_STEPS = 200


def level_lagrangian(structure: TreeStructure, lam: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The Lagrangian relaxation of the leaf budget at multiplier ``lam >= 0``, level by level.

    Parameters
    ----------
    structure : TreeStructure
        The gain nodes of every level (:func:`~ibtree.core.structure.tree_structure`).
    lam : float

    Returns
    -------
    value, leaves : list of ndarray, one per level (over its gain nodes)
        ``value[k][m]``: the largest ``I(T;Y) - lam * leaves`` of the subtree of gain node
        ``m`` of level ``k``; ``leaves[k][m]``: the leaves of the tree attaining it (fewest on
        ties), as :func:`~ibtree.core.budget_kernels.lagrangian` computes them.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.core.structure import tree_structure
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    >>> value, leaves = level_lagrangian(tree_structure(levels), 0.0)
    >>> int(leaves[0][0]), round(float(value[0][0]), 4)   # every gain taken: I(X;Y), 10 leaves
    (10, 0.3568)
    >>> round(levels.mutual_information, 4)
    0.3568
    """
    depth = len(structure.gain)
    values: list[np.ndarray] = [np.empty(0)] * depth
    leaves: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * depth
    for k in range(depth - 1, -1, -1):
        total = structure.gain[k] - lam * structure.shift[k]
        count = structure.shift[k].astype(np.int64)
        if k + 1 < depth:
            # A missing child (index -1) reads the appended 0: adding it changes nothing.
            below_value, below_leaves = np.append(values[k + 1], 0.0), np.append(leaves[k + 1], 0)
            for slot in structure.children[k].T:  # in slot order, as the compiled pass adds
                total = total + below_value[slot]
                count = count + below_leaves[slot]
        expand = (count >= 2) & (total > -lam)
        values[k] = np.where(expand, total, -lam)
        leaves[k] = np.where(expand, count, 1)
    return values, leaves


def _bounds(structure: TreeStructure, cap: int):
    """``lam`` minimising the Lagrangian bound of the ``cap``-leaf problem, the bound ``ub``,
    the value ``lb`` of a tree within ``cap`` leaves, and the Lagrangian values at ``lam``:
    the steps of :func:`~ibtree.core.budget_kernels.lagrange_bounds`, level by level."""
    low_value, low_leaves = level_lagrangian(structure, 0.0)
    if low_leaves[0][0] <= cap:  # the unconstrained optimum fits
        return 0.0, float(low_value[0][0]), float(low_value[0][0]), low_value
    low_lam = 0.0
    high_lam = 1.0 + float(sum(gain.sum() for gain in structure.gain))
    high_value, high_leaves = level_lagrangian(structure, high_lam)
    best_lam, ub = high_lam, float(high_value[0][0]) + high_lam * cap
    for _ in range(_KELLEY_STEPS):
        low_tree = float(low_value[0][0]) + low_lam * int(low_leaves[0][0])
        high_tree = float(high_value[0][0]) + high_lam * int(high_leaves[0][0])
        lam = (low_tree - high_tree) / int(low_leaves[0][0] - high_leaves[0][0])
        if not (low_lam < lam < high_lam):
            break
        work_value, work_leaves = level_lagrangian(structure, lam)
        bound = float(work_value[0][0]) + lam * cap
        if bound < ub:
            ub, best_lam = bound, lam
        line = low_tree - lam * int(low_leaves[0][0])
        done = float(work_value[0][0]) <= line + 1e-12 * (abs(line) + lam * cap)
        if work_leaves[0][0] > cap:
            low_lam, low_value, low_leaves = lam, work_value, work_leaves
        else:
            high_lam, high_value, high_leaves = lam, work_value, work_leaves
        if done or high_leaves[0][0] == cap:
            break
    # The fitting tree, grown by whole subtrees of the too-large one below its leaves, best
    # ratio of value to leaves first, while they fit.
    lb = float(high_value[0][0]) + high_lam * int(high_leaves[0][0])
    reached = np.ones(1, dtype=bool)
    ratios, sizes, gains = [], [], []
    for k in range(len(structure.gain)):
        grown = reached & (high_leaves[k] < 2) & (low_leaves[k] >= 2)
        worth = low_value[k][grown] + low_lam * low_leaves[k][grown]
        ratios.append(-worth / (low_leaves[k][grown] - 1))
        sizes.append(low_leaves[k][grown] - 1)
        gains.append(worth)
        if k + 1 < len(structure.gain):
            below = np.zeros(structure.gain[k + 1].size, dtype=bool)
            kids = structure.children[k][reached & (high_leaves[k] >= 2)]
            below[kids[kids >= 0]] = True
            reached = below
    order = np.argsort(np.concatenate(ratios), kind="stable")
    room = cap - int(high_leaves[0][0])
    for size, worth in zip(np.concatenate(sizes)[order].tolist(), np.concatenate(gains)[order].tolist()):
        if size <= room:
            room -= size
            lb += worth
    value, _leaves = level_lagrangian(structure, best_lam)
    return best_lam, ub, lb, value


def _trimmed(table: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``table`` (entry ``j`` of row ``m`` at column ``j - lo[m]``, ``-inf``: none)
    shifted so that each starts at its first finite entry, the width cut to the widest."""
    finite = np.isfinite(table)
    has = finite.any(axis=1)
    first = np.where(has, finite.argmax(axis=1), 0)
    last = np.where(has, table.shape[1] - 1 - finite[:, ::-1].argmax(axis=1), -1)
    width = max(int((last - first).max(initial=-1)) + 1, 1)
    columns = first[:, None] + np.arange(width)
    inside = columns <= last[:, None]
    rows = np.arange(table.shape[0])[:, None]
    out = np.where(inside, table[rows, np.minimum(columns, table.shape[1] - 1)], -np.inf)
    return out, lo + first


def _merged(prefix: np.ndarray, part: np.ndarray) -> np.ndarray:
    """The max-plus convolution of every row of ``prefix`` with the same row of ``part``
    (entry ``r`` at column ``r - lo``), one array step per column of the narrower (a merge of
    all sums at once, in a skewed view, measured no faster: its larger arrays cost page faults
    in a fresh process)."""
    if part.shape[1] > prefix.shape[1]:
        prefix, part = part, prefix
    n, width = prefix.shape
    merged = np.full((n, width + part.shape[1] - 1), -np.inf)
    total = np.empty_like(prefix)
    for q in range(part.shape[1]):
        np.add(prefix, part[:, q : q + 1], out=total)
        window = merged[:, q : q + width]
        np.maximum(window, total, out=window)
    return merged


def _program(structure: TreeStructure, cap: int, lam: float, value: list[np.ndarray], slack: float):
    """The bottom-up pass: per level the vectors (rows, ``lo``) and, per child slot, what
    was merged (the prefix before it and the child's vector, for the split)."""
    depth = len(structure.gain)
    tables: list = [None] * depth
    merges: list = [None] * depth
    for k in range(depth - 1, -1, -1):
        n = structure.gain[k].size
        shift = structure.shift[k].astype(np.int64)
        limit = cap - shift  # largest leaf count of the merged children
        prefix = np.zeros((n, 1))  # the children merged so far: r = 0 leaves, worth 0
        prefix_lo = np.zeros(n, dtype=np.int64)
        reach = np.zeros(n)  # their Lagrangian best
        level_merges = []
        if k + 1 < depth:
            # A missing child (index -1) reads the appended identity of the merge: 0 leaves,
            # worth 0, Lagrangian best 0.
            child_table, child_lo = tables[k + 1]
            identity = np.full((1, child_table.shape[1]), -np.inf)
            identity[0, 0] = 0.0
            child_table, child_lo = np.concatenate([child_table, identity]), np.append(child_lo, 0)
            child_value = np.append(value[k + 1], 0.0)
            for slot in structure.children[k].T:
                part, part_lo = child_table[slot], child_lo[slot]
                reach = reach + child_value[slot]
                merged = _merged(prefix, part)
                merged_lo = prefix_lo + part_lo
                r = merged_lo[:, None] + np.arange(merged.shape[1])
                # Entries that cannot reach the lower bound (reach - (entry - lam r) > slack),
                # or past the children's limit.
                np.copyto(merged, -np.inf, where=merged < (reach - slack)[:, None] + lam * r)
                if (merged_lo + merged.shape[1] - 1 > limit).any():
                    merged[r > limit[:, None]] = -np.inf
                level_merges.append((prefix, prefix_lo, part, part_lo))
                finite = np.isfinite(merged).any(axis=0)
                if finite.any():
                    first, last = int(finite.argmax()), finite.size - int(finite[::-1].argmax())
                    merged, merged_lo = merged[:, first:last], merged_lo + first
                prefix, prefix_lo = merged, merged_lo
        merges[k] = level_merges
        # This node's vector: a leaf (j = 1, worth 0) or expanded (j = r + shift >= 2).
        top = np.minimum(structure.useful[k], cap)
        j = prefix_lo[:, None] + shift[:, None] + np.arange(prefix.shape[1])
        expanded = structure.gain[k][:, None] + prefix
        keep = (j >= 2) & (j <= top[:, None]) & np.isfinite(prefix)
        keep &= value[k][:, None] - (expanded - lam * j) <= slack
        as_leaf = value[k] + lam <= slack
        # Column c is j = lo + c: lo is 1 where a leaf is kept, else the first kept j.
        first = np.where(keep.any(axis=1), np.where(keep, j, cap + 1).min(axis=1), 1)
        lo = np.where(as_leaf, 1, first)
        width = max(
            int(np.where(keep, j, 0).max(initial=1) - lo.min(initial=1)) + 1, 1
        )  # a level may have no gain node
        table = np.full((n, width), -np.inf)
        table[as_leaf, 0] = 0.0
        rows = np.broadcast_to(np.arange(n)[:, None], j.shape)
        table[rows[keep], (j - lo[:, None])[keep]] = expanded[keep]
        tables[k] = _trimmed(table, lo)
    return tables, merges


def _split(prefix, prefix_lo, part, part_lo, r: np.ndarray, tolerance: float) -> np.ndarray:
    """The child's leaves in a best split of ``r`` leaves between ``prefix`` and ``part``
    (rows as in :func:`_merged`, one per node): the same sums as the merge, so the best is
    the merged entry itself; the fewest leaves among the splits within ``tolerance`` (bits)
    of it, the rule of :func:`~ibtree.core.budget_kernels.leaf_split`."""
    q = np.arange(part.shape[1])
    column = r[:, None] - prefix_lo[:, None] - part_lo[:, None] - q
    inside = (column >= 0) & (column < prefix.shape[1])
    rows = np.arange(r.size)[:, None]
    total = np.where(inside, prefix[rows, np.clip(column, 0, prefix.shape[1] - 1)] + part, -np.inf)
    best = total.max(axis=1)
    return part_lo + (total >= (best - tolerance)[:, None]).argmax(axis=1)


def leaf_budget_interior(
    structure: TreeStructure, max_leaves: int, tie_tolerance: float, split_tolerance: float = 0.0
) -> list[np.ndarray]:
    """The interior gain nodes of the best tree with at most ``max_leaves`` leaves (fewest on
    ties within ``tie_tolerance``, relative), per level: what the compiled program of
    :func:`~ibtree.core.budget.best_within_leaves` chooses, by whole-level array steps.

    Parameters
    ----------
    structure : TreeStructure
        The gain nodes (at least the root).
    max_leaves : int
        ``K >= 1``.
    tie_tolerance : float
    split_tolerance : float, optional
        Splits of a node's leaves whose sums are within this distance of the best split's
        (relative to the root's best) are ties: the child split last gets the fewest leaves
        among them (:data:`~ibtree.core.budget.SPLIT_TOLERANCE`).

    Returns
    -------
    list of ndarray of bool
        Per level ``k < depth``, over its gain nodes: interior.

    Examples
    --------
    One occupied cell of 16: isolating it (all of ``I(X;Y) = H(Y)``) takes the root's split
    and its quadrant's, 7 leaves; within 5, the root's split alone.

    >>> import numpy as np, ibtree
    >>> from ibtree.core.structure import tree_structure
    >>> occupancy = np.zeros((4, 4)); occupancy[0, 0] = 1
    >>> structure = tree_structure(ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy)))
    >>> [[mask.tolist() for mask in leaf_budget_interior(structure, k, 1e-12)] for k in (5, 7)]
    [[[True], [False]], [[True], [True]]]
    """
    cap = int(max_leaves)
    lam, ub, lb, value = _bounds(structure, cap)
    # Rounding: the same sums in other orders differ by far less than this margin.
    margin = 1e-9 * (abs(ub) + lam * cap)
    # A tree whose Lagrangian value falls short of the bound by at most ``slack`` keeps all its
    # entries, so the program finds the best of them, ``found``; the optimum is among them once
    # ``ub - found <= slack``. The greedy tree's gap ``ub - lb`` always holds it, but is often
    # far wider than the optimum's (on the shared maps up to 1000 times): try one leaf's worth
    # (``lam``) first, a far cheaper program, then the gap that the tree it found leaves.
    slack = min(ub - lb, lam)
    while True:
        tables, merges = _program(structure, cap, lam, value, slack + margin)
        root, root_lo = tables[0]
        found = float(root[np.isfinite(root)].max(initial=-math.inf))
        if ub - found <= slack or slack >= ub - lb:
            break
        slack = ub - max(found, lb)
    if not np.isfinite(root).any():  # cannot happen (the optimum is kept); be safe
        tables, merges = _program(structure, cap, 0.0, value, math.inf)
        root, root_lo = tables[0]
    root = root[0]
    best = float(root.max())
    count = int(root_lo[0]) + int(np.flatnonzero(root >= best - tie_tolerance * abs(best))[0])
    tolerance = split_tolerance * abs(best)
    depth = len(structure.gain)
    target = np.array([count], dtype=np.int64)
    interior = []
    for k in range(depth):
        interior.append(target >= 2)
        if k + 1 == depth:
            break
        below = np.zeros(structure.gain[k + 1].size, dtype=np.int64)
        split = np.flatnonzero(target >= 2)
        r = target[split] - structure.shift[k][split]
        for slot, (prefix, prefix_lo, part, part_lo) in zip(structure.children[k].T[::-1], merges[k][::-1]):
            share = _split(prefix[split], prefix_lo[split], part[split], part_lo[split], r, tolerance)
            child = slot[split]
            below[child[child >= 0]] = share[child >= 0]
            r = r - share
        target = below
    return interior
