"""Loop kernels of a live tree's critical betas: kept along the changed nodes, and a move of
beta by them.

The *critical beta* of a node ``t`` here is ``c(t) = inf {beta : Q(t; beta) > 0}``: the beta
at which its ``Q`` turns positive. ``Q(t; beta)`` is non-decreasing in beta, so ``Q(t) > 0``
iff ``beta > c(t)``; it depends on ``t``'s subtree only, so a change of some cells changes
``c`` only on their paths to the root. A node is interior iff ``beta > c`` holds for it and
every ancestor, so its critical beta in the sense of :func:`ibtree.beta_path` is
``beta*(t) = max(c(t), beta*(parent))``.

How ``c(t)`` is found. Unrolling ``Q(t) = max(0, a(t) - b(t) / beta + sum Q(children))``,
``Q(t; beta) > 0`` iff ``beta > B(beta) / A(beta)``, where ``A`` and ``B`` sum ``a`` and
``b`` over ``t`` and the *open* nodes below it: those whose path up to ``t``'s child holds
only nodes with ``c < beta`` (their ``Q`` is positive and adds up into ``Q(t)``). The ratio
``h(rho) = B(rho) / A(rho)`` is at least ``c(t)`` for every ``rho`` (it is a mean of
``b / a`` of ``t`` and of groups that open no earlier than ``c(t)``, or a prefix of the
groups ``t`` absorbs) and below ``rho`` iff ``rho > c(t)``. So from a start ``rho`` (the
node's previous ``c``, or ``b / a``), ``rho = h(rho)`` once if that does not lower it, then
``rho = h(rho)`` while it lowers it, ends at ``c(t)``: each step opens fewer nodes, and the
last is a fixed point. The work is the open nodes below ``t`` near ``c(t)``: the group of
nodes that opens with ``t`` (the same groups as the heaps of :func:`ibtree.beta_path` keep).

Layout as in :mod:`ibtree.live.kernels` (levels ``0 .. depth - 1`` one after another, each
a 3-axis C-order array from ``offsets[level]``).
"""

from __future__ import annotations

import numpy as np

from ..core.jit import KernelSet

__all__ = ["KERNELS", "critical_values", "move_beta"]

#: Codes of the changes :func:`move_beta` reports (``id * 3 + code``), as
#: :mod:`ibtree.live.kernels` has them.
REMOVED, ADDED = 0, 1


def grow(buffer, count, value):
    """Append ``value`` to ``buffer`` holding ``count`` entries (doubled when full)."""
    if count == buffer.shape[0]:
        bigger = np.empty(2 * buffer.shape[0] + 16, dtype=np.int64)
        bigger[:count] = buffer[:count]
        buffer = bigger
    buffer[count] = value
    return buffer, count + 1


def level_of(offsets, node):
    """The level of a node id."""
    level = 0
    while level + 1 < offsets.shape[0] and offsets[level + 1] <= node:
        level += 1
    return level


def open_sums(a, b, crit, shapes, offsets, node, rho, stack):
    """Sums of ``a`` and ``b`` over the open nodes below ``node`` at ``rho`` (reached from
    it through nodes with ``crit < rho``); returns them and the (possibly grown) stack."""
    depth = shapes.shape[0] - 1
    sum_a = 0.0
    sum_b = 0.0
    stack, count = grow(stack, 0, node)
    while count > 0:
        count -= 1
        parent = stack[count]
        level = level_of(offsets, parent)
        if level + 1 >= depth:
            continue
        local = parent - offsets[level]
        pdeep, pcols = shapes[level, 2], shapes[level, 1]
        pk = local % pdeep
        pj = (local // pdeep) % pcols
        pi = local // (pdeep * pcols)
        rows, cols, deep = shapes[level + 1, 0], shapes[level + 1, 1], shapes[level + 1, 2]
        start = offsets[level + 1]
        for di in range(2):
            i = 2 * pi + di
            if i >= rows:
                break
            for dj in range(2):
                j = 2 * pj + dj
                if j >= cols:
                    break
                for dk in range(2):
                    k = 2 * pk + dk
                    if k >= deep:
                        break
                    child = start + (i * cols + j) * deep + k
                    if crit[child] < rho:
                        sum_a += a[child]
                        sum_b += b[child]
                        stack, count = grow(stack, count, child)
    return sum_a, sum_b, stack


def ratio(cost, gain):
    """``cost / gain``; ``inf`` without gain (the node never opens)."""
    if gain > 0.0:
        return cost / gain
    return np.inf


def critical_value(a, b, crit, shapes, offsets, node, stack):
    """``c(node)`` from its children's kept ``crit`` (see the module), starting from the
    node's stored value; returns it and the stack."""
    own = ratio(b[node], a[node])
    rho = crit[node]
    if own < rho:
        rho = own
    sum_a, sum_b, stack = open_sums(a, b, crit, shapes, offsets, node, rho, stack)
    value = ratio(b[node] + sum_b, a[node] + sum_a)
    if not value < rho:  # the start was at or below c: one step up, to at least c
        rho = value
        sum_a, sum_b, stack = open_sums(a, b, crit, shapes, offsets, node, rho, stack)
        value = ratio(b[node] + sum_b, a[node] + sum_a)
    while value < rho:
        rho = value
        sum_a, sum_b, stack = open_sums(a, b, crit, shapes, offsets, node, rho, stack)
        value = ratio(b[node] + sum_b, a[node] + sum_a)
    return rho, stack


def critical_values(a, b, crit, stamp, token, shapes, offsets, lower, upper):
    """Recompute ``crit`` of the ancestors of boxes of cells, bottom-up, each node once.

    Parameters
    ----------
    a, b : (n,) float64
        The nodes' ``a`` and ``b`` (current).
    crit : (n,) float64
        The nodes' ``c`` (updated in place; ``inf`` is a valid start for any node).
    stamp : (n,) int64
        Marks of the nodes done (set to ``token``; a node already marked is skipped, so
        that the overlapping ancestors of many boxes are computed once).
    token : int
        A value not in ``stamp`` before the call.
    shapes : (depth + 1, 3) int64
    offsets : (depth + 1,) int64
    lower, upper : (m, 3) int64
        Boxes of changed cells (first and past-last indices).
    """
    depth = shapes.shape[0] - 1
    stack = np.empty(64, dtype=np.int64)
    lo = np.empty((lower.shape[0], 3), dtype=np.int64)
    hi = np.empty((lower.shape[0], 3), dtype=np.int64)
    for box in range(lower.shape[0]):
        for axis in range(3):
            lo[box, axis] = lower[box, axis]
            hi[box, axis] = upper[box, axis]
    for level in range(depth - 1, -1, -1):
        start = offsets[level]
        cols, deep = shapes[level, 1], shapes[level, 2]
        for box in range(lower.shape[0]):
            for axis in range(3):
                lo[box, axis] = lo[box, axis] >> 1
                hi[box, axis] = ((hi[box, axis] - 1) >> 1) + 1
            for i in range(lo[box, 0], hi[box, 0]):
                for j in range(lo[box, 1], hi[box, 1]):
                    for k in range(lo[box, 2], hi[box, 2]):
                        node = start + (i * cols + j) * deep + k
                        if stamp[node] != token:
                            stamp[node] = token
                            crit[node], stack = critical_value(a, b, crit, shapes, offsets, node, stack)


def move_beta(interior, crit, shapes, offsets, beta):
    """Set the interior status for ``beta`` from ``crit`` (interior iff ``beta > crit`` here
    and above), visiting only the nodes of the old and the new tree; return the leaf changes
    ``id * 3 + code`` (:data:`REMOVED`, :data:`ADDED`)."""
    depth = shapes.shape[0] - 1
    changes = np.empty(16, dtype=np.int64)
    n_changes = 0
    if depth == 0:
        return changes[:0].copy()
    # Nodes to visit, with the old and new status of their parent (both True: the root's).
    frontier = np.zeros(1, dtype=np.int64)
    parent_was = np.ones(1, dtype=np.bool_)
    parent_now = np.ones(1, dtype=np.bool_)
    n_frontier = 1
    for level in range(depth + 1):
        rows, cols, deep = shapes[level, 0], shapes[level, 1], shapes[level, 2]
        start = offsets[level]
        following = np.empty(16, dtype=np.int64)
        n_following = 0
        for index in range(n_frontier):
            node = frontier[index]
            if level < depth:
                was = interior[node]
                now = parent_now[index] and beta > crit[node]
                interior[node] = now
            else:
                was = now = False
            leaf_was = parent_was[index] and not was
            leaf_now = parent_now[index] and not now
            if leaf_was and not leaf_now:
                changes, n_changes = grow(changes, n_changes, node * 3 + REMOVED)
            elif leaf_now and not leaf_was:
                changes, n_changes = grow(changes, n_changes, node * 3 + ADDED)
            if (was or now) and level < depth:
                following, n_following = grow(following, n_following, node * 4 + 2 * int(was) + int(now))
        if level == depth:
            break
        # The children of the nodes interior before or after, with their parent's statuses.
        above = start
        pcols, pdeep = cols, deep
        rows, cols, deep = shapes[level + 1, 0], shapes[level + 1, 1], shapes[level + 1, 2]
        start = offsets[level + 1] if level + 1 < depth else offsets[depth]
        frontier = np.empty(max(8 * n_following, 1), dtype=np.int64)
        parent_was = np.empty(frontier.shape[0], dtype=np.bool_)
        parent_now = np.empty(frontier.shape[0], dtype=np.bool_)
        n_frontier = 0
        for index in range(n_following):
            code = following[index]
            parent = code // 4
            local = parent - above
            pk = local % pdeep
            pj = (local // pdeep) % pcols
            pi = local // (pdeep * pcols)
            for di in range(2):
                i = 2 * pi + di
                if i >= rows:
                    break
                for dj in range(2):
                    j = 2 * pj + dj
                    if j >= cols:
                        break
                    for dk in range(2):
                        k = 2 * pk + dk
                        if k >= deep:
                            break
                        frontier[n_frontier] = start + (i * cols + j) * deep + k
                        parent_was[n_frontier] = (code & 2) != 0
                        parent_now[n_frontier] = (code & 1) != 0
                        n_frontier += 1
    return changes[:n_changes].copy()


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    __name__,
    serial=("grow", "level_of", "open_sums", "ratio", "critical_value", "critical_values", "move_beta"),
)
