"""Loop kernels of the hard budgets (:mod:`ibtree.core.budget`).

The tree knapsack's merges and splits level by level (``merge_level``, ``split_level``, with
``concave_lattice`` deciding when a merge may take the concave shortcut), the greedy fill of a
bit budget (``greedy_fill``) and the best-first expansion (``best_first``). Plain Python here;
compiled through :data:`KERNELS` (see :mod:`ibtree.core.jit`).
"""

from __future__ import annotations

import numpy as np

from .jit import KernelSet

__all__ = [
    "KERNELS",
    "best_first",
    "concave_lattice",
    "greedy_fill",
    "lagrange_bounds",
    "lagrangian",
    "leaf_knapsack",
    "leaf_split",
]


def concave_lattice(first_index, first_values, first_base, first_count, second_index, second_values, second_count):
    """Whether two sequences of finite entries lie on one lattice (equal spacing, the same
    for both when both have two or more entries) with non-increasing increments.
    ``first_values`` is indexed by position (``first_values[first_index[k] - first_base]``),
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
        increment = first_values[first_index[k] - first_base] - first_values[first_index[k - 1] - first_base]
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


def lagrangian(gain, shift, child_start, child_index, lam, value, leaves):
    """The Lagrangian relaxation of the leaf budget at multiplier ``lam >= 0``, bottom-up.

    Nodes are numbered top-down (children after their parent); node ``m`` has gain
    ``gain[m]``, ``shift[m]`` children without a gain below (one leaf each) and the gain
    children ``child_index[child_start[m]:child_start[m + 1]]``. Fills ``value[m]``, the
    largest ``I(T;Y) - lam * leaves`` of ``m``'s subtree, and ``leaves[m]``, the leaves of
    the tree attaining it (fewest on ties).
    """
    for m in range(gain.size - 1, -1, -1):
        total = gain[m] - lam * shift[m]
        count = shift[m]
        for slot in range(child_start[m], child_start[m + 1]):
            child = child_index[slot]
            total += value[child]
            count += leaves[child]
        if count >= 2 and total > -lam:
            value[m] = total
            leaves[m] = count
        else:
            value[m] = -lam
            leaves[m] = 1


def lagrange_bounds(gain, shift, child_start, child_index, cap, value, leaves):
    """The multiplier ``lam`` that minimises the Lagrangian bound of the ``cap``-leaf
    problem, with that bound (``ub``) and the value of a tree within ``cap`` leaves (``lb``):
    ``lb <= optimum <= ub``. Leaves ``value`` and ``leaves`` filled at ``lam`` (see
    :func:`lagrangian`); returns ``lam, ub, lb, steps``.

    ``ub(lam) = value[0] + lam * cap`` is convex and piecewise linear in ``lam``, with slope
    ``cap - leaves[0]``; its minimum is found by intersecting the tangents at a ``lam`` whose
    tree is too large and one whose tree fits (Kelley's cutting planes, exact in finitely many
    steps: each step finds a new tree or proves the intersection optimal). The tree of ``lb``
    is the fitting one, grown by whole subtrees of the too-large one (those hanging from its
    leaves), best ratio of value to leaves first, while they fit.
    """
    count = gain.size
    low_value = np.empty(count)
    low_leaves = np.empty(count, dtype=np.int64)
    high_value = np.empty(count)
    high_leaves = np.empty(count, dtype=np.int64)
    lagrangian(gain, shift, child_start, child_index, 0.0, low_value, low_leaves)
    if low_leaves[0] <= cap:  # the unconstrained optimum fits
        lagrangian(gain, shift, child_start, child_index, 0.0, value, leaves)
        return 0.0, low_value[0], low_value[0], 0
    low_lam = 0.0
    high_lam = 1.0
    for m in range(count):
        high_lam += gain[m]
    lagrangian(gain, shift, child_start, child_index, high_lam, high_value, high_leaves)
    best_lam = high_lam
    ub = high_value[0] + high_lam * cap
    steps = 0
    work_value = np.empty(count)
    work_leaves = np.empty(count, dtype=np.int64)
    for _ in range(200):
        low_tree = low_value[0] + low_lam * low_leaves[0]
        high_tree = high_value[0] + high_lam * high_leaves[0]
        lam = (low_tree - high_tree) / (low_leaves[0] - high_leaves[0])
        if not (low_lam < lam < high_lam):
            break
        steps += 1
        lagrangian(gain, shift, child_start, child_index, lam, work_value, work_leaves)
        bound = work_value[0] + lam * cap
        if bound < ub:
            ub = bound
            best_lam = lam
        # Both trees optimal at the intersection: it is the minimum of the bound.
        line = low_tree - lam * low_leaves[0]
        done = work_value[0] <= line + 1e-12 * (abs(line) + lam * cap)
        if work_leaves[0] > cap:  # keep the new tree in place of the old one (swap buffers)
            low_lam = lam
            low_value, work_value = work_value, low_value
            low_leaves, work_leaves = work_leaves, low_leaves
        else:
            high_lam = lam
            high_value, work_value = work_value, high_value
            high_leaves, work_leaves = work_leaves, high_leaves
        if done or high_leaves[0] == cap:
            break
    # The fitting tree, grown by the too-large tree's subtrees below its leaves.
    reached = np.zeros(count, dtype=np.bool_)
    reached[0] = True
    roots = np.empty(count, dtype=np.int64)
    ratio = np.empty(count)
    n_roots = 0
    for m in range(count):
        if not reached[m]:
            continue
        if high_leaves[m] >= 2:
            for slot in range(child_start[m], child_start[m + 1]):
                reached[child_index[slot]] = True
        elif low_leaves[m] >= 2:
            roots[n_roots] = m
            ratio[n_roots] = -(low_value[m] + low_lam * low_leaves[m]) / (low_leaves[m] - 1)
            n_roots += 1
    lb = high_value[0] + high_lam * high_leaves[0]
    room = cap - high_leaves[0]
    order = np.argsort(ratio[:n_roots])
    for i in range(n_roots):
        m = roots[order[i]]
        if low_leaves[m] - 1 <= room:
            room -= low_leaves[m] - 1
            lb += low_value[m] + low_lam * low_leaves[m]
    lagrangian(gain, shift, child_start, child_index, best_lam, value, leaves)
    return best_lam, ub, lb, steps


def leaf_knapsack(gain, shift, child_start, child_index, useful, cap, lam, value, slack, concave):
    """The tree knapsack with unit weights, bottom-up over all nodes in one call.

    Node ``m`` (numbered as in :func:`lagrangian`) gets the vector ``f_m[j]``, the largest
    ``I(T;Y)`` of its subtree with exactly ``j`` leaves (``-inf``: none), for ``j`` in a
    window ``lo[m] .. hi[m]`` (``j <= min(useful[m], cap)``), stored at ``pool[offset[m] + j -
    lo[m]]``. Children are merged one at a time by max-plus convolution; a prefix of merged
    children and each child's vector keep only the entries whose Lagrangian value at ``lam``
    is within ``slack`` of its best, ``value[m]`` (the entries that can still be part of a
    tree within ``cap`` leaves worth the known lower bound; ``slack = inf`` keeps all). For
    the reconstruction (:func:`leaf_split`), every merge (of child ``i >= 1`` of a node into
    the prefix of the children before it) keeps that prefix: entry ``r`` (``-inf``: none) at
    ``prefix_pool[prefix_offset[e] + r - prefix_lo[e]]`` for ``r < prefix_lo[e] +
    prefix_count[e]``, merge ``e``; ``merge_start[m]`` is node ``m``'s first merge. With
    ``concave``, merges of two concave sequences on a common lattice take the linear-time
    path (the same vectors).

    Returns ``lo, hi, offset, pool, merge_start, prefix_lo, prefix_count, prefix_offset,
    prefix_pool``.
    """
    count = gain.size
    inf = np.inf
    lo = np.ones(count, dtype=np.int64)
    hi = np.zeros(count, dtype=np.int64)
    offset = np.zeros(count, dtype=np.int64)
    merge_start = np.zeros(count + 1, dtype=np.int64)
    pool_size = 0
    prefix_size = 0
    for m in range(count):
        limit = min(useful[m], cap)
        pool_size += limit + 1
        width = child_start[m + 1] - child_start[m]
        merge_start[m + 1] = merge_start[m] + max(width - 1, 0)
        prefix_size += max(width - 1, 0) * (limit + 1)
    pool = np.empty(pool_size)
    prefix_lo = np.zeros(merge_start[count], dtype=np.int64)
    prefix_count = np.zeros(merge_start[count], dtype=np.int64)
    prefix_offset = np.zeros(merge_start[count], dtype=np.int64)
    prefix_pool = np.empty(prefix_size)
    previous = np.empty(cap + 2)
    current = np.empty(cap + 2)
    finite_index = np.empty(cap + 2, dtype=np.int64)
    finite_value = np.empty(cap + 2)
    previous_index = np.empty(cap + 2, dtype=np.int64)
    pool_end = 0
    prefix_end = 0
    for m in range(count - 1, -1, -1):
        limit = cap - shift[m]  # largest leaf count of the merged children
        top = min(useful[m], cap)
        # previous[r - first .. last - first]: best over the children merged so far with r leaves.
        first = 0
        last = 0
        previous[0] = 0.0
        reach = 0.0  # their Lagrangian best
        empty = limit < 0
        merge = merge_start[m]
        for slot in range(child_start[m], child_start[m + 1]):
            if empty:
                break
            child = child_index[slot]
            base = offset[child]
            c_lo = lo[child]
            c_hi = hi[child]
            if c_lo > c_hi:
                empty = True
                break
            finite = 0
            for j in range(c_lo, c_hi + 1):
                entry = pool[base + j - c_lo]
                if entry > -inf:
                    finite_index[finite] = j
                    finite_value[finite] = entry
                    finite += 1
            new_first = first + c_lo
            new_last = min(last + c_hi, limit)
            if new_first > new_last or finite == 0:
                empty = True
                break
            reach += value[child]
            if slot == child_start[m]:
                for r in range(new_first, new_last + 1):
                    current[r - new_first] = pool[base + r - c_lo]
            else:
                for r in range(new_last - new_first + 1):
                    current[r] = -inf
                prefix_lo[merge] = first
                prefix_count[merge] = last - first + 1
                prefix_offset[merge] = prefix_end
                for r in range(last - first + 1):
                    prefix_pool[prefix_end + r] = previous[r]
                prefix_end += last - first + 1
                merge += 1
                before = 0
                for r in range(first, last + 1):
                    if previous[r - first] > -inf:
                        previous_index[before] = r
                        before += 1
                if concave and concave_lattice(
                    previous_index, previous, first, before, finite_index, finite_value, finite
                ):
                    # Both concave on one lattice: the max-plus convolution is the merge of
                    # their increments (a Minkowski sum), in linear time.
                    step = 1
                    if finite > 1:
                        step = finite_index[1] - finite_index[0]
                    elif before > 1:
                        step = previous_index[1] - previous_index[0]
                    i = 0
                    q = 0
                    r = previous_index[0] + finite_index[0]
                    while r <= new_last:
                        here = previous[previous_index[i] - first]
                        current[r - new_first] = here + finite_value[q]
                        if i + 1 < before and (
                            q + 1 >= finite
                            or previous[previous_index[i + 1] - first] - here >= finite_value[q + 1] - finite_value[q]
                        ):
                            i += 1
                        elif q + 1 < finite:
                            q += 1
                        else:
                            break
                        r += step
                else:
                    for k in range(before):
                        r_before = previous_index[k]
                        value_before = previous[r_before - first]
                        for q in range(finite):
                            r = r_before + finite_index[q]
                            if r > new_last:
                                break
                            total = value_before + finite_value[q]
                            if total > current[r - new_first]:
                                current[r - new_first] = total
            # Keep the entries that may still reach the lower bound; trim the window.
            kept_first = new_last + 1
            kept_last = new_first - 1
            for r in range(new_first, new_last + 1):
                entry = current[r - new_first]
                if entry > -inf:
                    if reach - (entry - lam * r) > slack:
                        current[r - new_first] = -inf
                    else:
                        if kept_first > r:
                            kept_first = r
                        kept_last = r
            if kept_first > kept_last:
                empty = True
                break
            for r in range(kept_first, kept_last + 1):
                previous[r - kept_first] = current[r - new_first]
            first = kept_first
            last = kept_last
        # This node's vector: a leaf (j = 1, worth 0) or expanded (j = r + shift >= 2).
        node_lo = top + 1
        node_hi = 0
        start = pool_end
        if value[m] - (0.0 - lam) <= slack:
            node_lo = 1
            node_hi = 1
        if not empty:
            for r in range(first, last + 1):
                j = r + shift[m]
                entry = previous[r - first]
                if j >= 2 and j <= top and entry > -inf and value[m] - (gain[m] + entry - lam * j) <= slack:
                    if node_lo > j:
                        node_lo = j
                    node_hi = j
        if node_lo <= node_hi:
            for j in range(node_lo, node_hi + 1):
                pool[start + j - node_lo] = -inf
            if node_lo == 1:
                pool[start] = 0.0
            if not empty:
                for r in range(first, last + 1):
                    j = r + shift[m]
                    entry = previous[r - first]
                    if j >= 2 and j <= node_hi and j >= node_lo and entry > -inf:
                        if value[m] - (gain[m] + entry - lam * j) <= slack:
                            pool[start + j - node_lo] = gain[m] + entry
            pool_end += node_hi - node_lo + 1
        lo[m] = node_lo
        hi[m] = node_hi
        offset[m] = start
    return lo, hi, offset, pool, merge_start, prefix_lo, prefix_count, prefix_offset, prefix_pool


def leaf_split(
    target,
    shift,
    child_start,
    child_index,
    merge_start,
    prefix_lo,
    prefix_count,
    prefix_offset,
    prefix_pool,
    lo,
    hi,
    offset,
    pool,
    tolerance,
):
    """The reconstruction, top-down: ``target[m]`` leaves of node ``m``'s subtree (0: not
    reached, 1: a leaf, >= 2: interior; set for the root) give its children theirs, in place.

    A node's ``r`` leaves below it are split from its last child to its first: the child
    gets the fewest ``q`` whose sum ``prefix[r - q] + f_child[q]`` is within ``tolerance``
    (bits) of the best split's: one rule for every optimum that is not unique, the rule of
    :func:`~ibtree.core.budget_arrays.leaf_budget_interior` too, so that both programs
    return one tree.
    """
    for m in range(target.size):
        j = target[m]
        if j < 2:
            continue
        r = j - shift[m]
        width = child_start[m + 1] - child_start[m]
        for i in range(width - 1, 0, -1):
            merge = merge_start[m] + i - 1
            child = child_index[child_start[m] + i]
            p_lo = prefix_lo[merge]
            p_hi = p_lo + prefix_count[merge] - 1
            base = prefix_offset[merge]
            best = -np.inf
            for q in range(max(lo[child], r - p_hi), min(hi[child], r - p_lo) + 1):
                total = prefix_pool[base + r - q - p_lo] + pool[offset[child] + q - lo[child]]
                if total > best:
                    best = total
            share = -1
            for q in range(max(lo[child], r - p_hi), min(hi[child], r - p_lo) + 1):
                total = prefix_pool[base + r - q - p_lo] + pool[offset[child] + q - lo[child]]
                if total >= best - tolerance:
                    share = q
                    break
            target[child] = share
            r -= share
        if width >= 1:
            target[child_index[child_start[m]]] = r
    return target


def greedy_fill(order, parent, cost, in_tree, remaining):
    """Add units (in ``order``) whose parent unit is in the tree and whose cost fits."""
    for unit in order:
        if in_tree[unit]:
            continue
        up = parent[unit]
        if (up < 0 or in_tree[up]) and cost[unit] <= remaining:
            in_tree[unit] = True
            remaining -= cost[unit]
    return in_tree


def best_first(gain, cost, child_start, child_index, remaining):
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


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    __name__,
    serial=(
        "concave_lattice",
        "lagrangian",
        "lagrange_bounds",
        "leaf_knapsack",
        "leaf_split",
        "greedy_fill",
        "best_first",
    ),
)
