"""Loop kernels of the hard budgets (:mod:`ibtree.core.budget`).

The tree knapsack's merges and splits level by level (``merge_level``, ``split_level``, with
``concave_lattice`` deciding when a merge may take the concave shortcut), the greedy fill of a
bit budget (``greedy_fill``) and the best-first expansion (``best_first``). Plain Python here;
compiled through :data:`KERNELS` (see :mod:`ibtree.core.jit`).
"""

from __future__ import annotations

import numpy as np

from .jit import KernelSet

__all__ = ["KERNELS", "best_first", "concave_lattice", "greedy_fill", "merge_level", "split_level"]


def concave_lattice(first_index, first_values, first_count, second_index, second_values, second_count):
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


def merge_level(gain, shift, children, lengths, cap, child_offset, child_length, child_pool, concave):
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
                if concave and concave_lattice(previous_index, previous, before, finite_index, finite_value, finite):
                    step = (
                        finite_index[1] - finite_index[0]
                        if finite > 1
                        else (previous_index[1] - previous_index[0] if before > 1 else 1)
                    )
                    i = 0
                    q = 0
                    r = previous_index[0] + finite_index[0]
                    while r <= new_top:
                        current[r] = previous[previous_index[i]] + finite_value[q]
                        choice[position + r] = finite_index[q]
                        if i + 1 < before and (
                            q + 1 >= finite
                            or previous[previous_index[i + 1]] - previous[previous_index[i]]
                            >= finite_value[q + 1] - finite_value[q]
                        ):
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


def split_level(target, shift, children, cap, child_length, choice_offset, choice, n_below):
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
KERNELS = KernelSet(__name__, serial=("concave_lattice", "merge_level", "split_level", "greedy_fill", "best_first"))
