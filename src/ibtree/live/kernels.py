"""Loop kernels of a live tree: one update (the changed cells' ancestors bottom-up, then the
interior status top-down) in one call, over a box of cells (:func:`update_tree`) or a list of
changed cells (:func:`update_cells`); and, for a grid stream, finding a message's changed
cells (:func:`grid_changes`) and painting leaves (:func:`draw_leaves`, :func:`paint_leaves`).

Every kernel is plain Python compiled through :data:`KERNELS` (:mod:`ibtree.core.jit`), so a
stream of updates costs one call each instead of some hundred whole-array numpy operations
per update (measured: about 5 ms an update of a 40 x 65 patch on a 1024 x 768 map with
numpy, against 0.1 ms here once compiled).

Layout. The nodes of levels ``0 .. depth - 1`` are stored level after level in flat arrays
(C order within a level, each level a 3-axis array ``(s0, s1, s2)``, 1- and 2-D grids with
trailing axes of size 1); level ``k`` starts at ``offsets[k]``, and ``offsets[depth]`` is the
count of those nodes. A node's *id* is its position there; a cell's id is
``offsets[depth]`` plus its C-order index. Ids sort as the rows ``(level, i_0, ...)`` do.

The sums are the level pass's, in its order (children summed axis 0 first, then 1, then 2,
as :func:`ibtree.core.levels.sum_children` and the fused kernels of
:mod:`ibtree.core.kernels` sum them), and each node's ``a``, ``b`` and ``Q`` come from its
children's stored values: nothing is accumulated across updates, so nothing drifts.
This module is longer than most because each kernel spells its loops out by hand.
"""

from __future__ import annotations

import numpy as np

from ..core.jit import KernelSet

__all__ = [
    "KERNELS",
    "REMOVED",
    "ADDED",
    "REFRESHED",
    "draw_leaves",
    "grid_changes",
    "node_gain_cost",
    "paint_leaves",
    "tree_leaves",
    "update_cells",
    "update_tree",
]

#: Codes of the changes :func:`update_tree` reports (``id * 3 + code``).
REMOVED, ADDED, REFRESHED = 0, 1, 2
#: Marks of :func:`update_cells`: a node recomputed, a node whose interior status changed.
DIRTY, FLIPPED = 1, 2
#: Bits per nat.
BITS_PER_NAT = 1.0 / np.log(2.0)


def phi(value):
    """``v log v`` in nats with ``0 log 0 = 0``."""
    if value > 0.0:
        return value * np.log(value)
    return 0.0


def node_gain_cost(sum_f, sum_g, node_f, node_g, tolerance):
    """A node's ``(a, b)`` in nats from its children's sums of ``f = sum_y phi(p(t, y))`` and
    ``g = phi(p(t))`` and its own: ``a = sum_f - sum_g - node_f + node_g``, ``b = node_g -
    sum_g``, each set to 0 where it is within ``tolerance`` of the magnitudes of its terms
    (rounding, not information). One definition for the compiled update and the numpy
    engine's node-by-node small boxes, so that the two give the same bits.

    >>> node_gain_cost(-2.0, -1.0, -1.5, -0.2, 1e-12)
    (0.3, 0.8)
    >>> node_gain_cost(-2.0, -1.0, -1.5, -0.4999999999999999, 1e-12)  # a gain of 1e-16: rounding
    (0.0, 0.5000000000000001)
    """
    gain = sum_f - sum_g
    gain -= node_f
    gain += node_g
    cost = node_g - sum_g
    # The rounding tolerance relative to the magnitudes of the terms.
    scale = abs(sum_f) + abs(sum_g)
    scale += abs(node_g)
    if cost <= tolerance * scale:
        cost = 0.0
    scale += abs(node_f)
    if gain <= tolerance * scale:
        gain = 0.0
    return gain, cost


def children_sum(values, start, rows, cols, deep, i, j, k):
    """Sum of the children of node ``(i, j, k)`` in the level of shape ``(rows, cols, deep)``
    stored flat in ``values`` from ``start``, in the level pass's order."""
    total = 0.0
    for dk in range(2):
        kk = 2 * k + dk
        if kk >= deep:
            break
        t = 0.0
        for dj in range(2):
            jj = 2 * j + dj
            if jj >= cols:
                break
            u = 0.0
            for di in range(2):
                ii = 2 * i + di
                if ii >= rows:
                    break
                u += values[start + (ii * cols + jj) * deep + kk]
            t += u
        total += t
    return total


def children_sums2(f, g, mass, q, start, rows, cols, deep, i, j, k):
    """:func:`children_sum` of ``f``, ``g``, both rows of ``mass`` and ``q`` at once (two
    classes), reading each child once: the same sums, bit for bit."""
    sf = sg = s0 = s1 = sq = 0.0
    for dk in range(2):
        kk = 2 * k + dk
        if kk >= deep:
            break
        tf = tg = t0 = t1 = tq = 0.0
        for dj in range(2):
            jj = 2 * j + dj
            if jj >= cols:
                break
            uf = ug = u0 = u1 = uq = 0.0
            for di in range(2):
                ii = 2 * i + di
                if ii >= rows:
                    break
                index = start + (ii * cols + jj) * deep + kk
                uf += f[index]
                ug += g[index]
                u0 += mass[0, index]
                u1 += mass[1, index]
                uq += q[index]
            tf += uf
            tg += ug
            t0 += u0
            t1 += u1
            tq += uq
        sf += tf
        sg += tg
        s0 += t0
        s1 += t1
        sq += tq
    return sf, sg, s0, s1, sq


def cell_term(cells, occupancy, weight, uniform, reference, what, ii, jj, kk):
    """One cell's ``p(x, y)`` (``what = y``), ``F`` (``what = K``) or ``G`` (``what = K + 1``).

    ``occupancy``: ``cells[0]`` holds ``p(y=1|x)`` and ``p(y=0|x) = 1 - p(y=1|x)``; else
    ``cells[y]`` holds ``p(y|x)``. ``uniform > 0``: every cell weighs that (``weight`` not
    read); else ``weight / reference`` (1 is not divided by).
    """
    classes = 2 if occupancy else cells.shape[0]
    if uniform > 0.0:
        w = uniform
    else:
        w = weight[ii, jj, kk]
        if reference != 1.0:
            w = w / reference
    if what == classes + 1:
        return phi(w)
    if occupancy:
        q1 = cells[0, ii, jj, kk]
        q0 = 1.0 - q1
        if what == 0:
            return q0 * w
        if what == 1:
            return q1 * w
        # One class holding all of p(x): F = G exactly (as the level pass has it).
        if q0 == 0.0 or q1 == 0.0:
            return phi(w)
        return phi(q0 * w) + phi(q1 * w)
    if what < classes:
        return cells[what, ii, jj, kk] * w
    f = phi(cells[0, ii, jj, kk] * w)
    for y in range(1, classes):
        f += phi(cells[y, ii, jj, kk] * w)
    return f


def cells_sum(cells, occupancy, weight, uniform, reference, what, i, j, k):
    """:func:`children_sum` of a cell quantity (:func:`cell_term`) over the cells of node
    ``(i, j, k)`` of the level above the cells."""
    rows, cols, deep = cells.shape[1], cells.shape[2], cells.shape[3]
    total = 0.0
    for dk in range(2):
        kk = 2 * k + dk
        if kk >= deep:
            break
        t = 0.0
        for dj in range(2):
            jj = 2 * j + dj
            if jj >= cols:
                break
            u = 0.0
            for di in range(2):
                ii = 2 * i + di
                if ii >= rows:
                    break
                u += cell_term(cells, occupancy, weight, uniform, reference, what, ii, jj, kk)
            t += u
        total += t
    return total


def occupancy_node(cells, weight, uniform, reference, i, j, k, last_w, last_phi):
    """``p(t, y=0)``, ``p(t, y=1)`` and the children's summed ``F`` and ``G`` of node
    ``(i, j, k)`` of the level above the cells of an occupancy map, reading each cell once
    (the sums of :func:`cells_sum`, bit for bit). ``phi`` of the last weight seen is kept
    (``last_w``, ``last_phi``, returned updated): a known mask has one weight."""
    rows, cols, deep = cells.shape[1], cells.shape[2], cells.shape[3]
    s0 = s1 = sf = sg = 0.0
    for dk in range(2):
        kk = 2 * k + dk
        if kk >= deep:
            break
        t0 = t1 = tf = tg = 0.0
        for dj in range(2):
            jj = 2 * j + dj
            if jj >= cols:
                break
            u0 = u1 = uf = ug = 0.0
            for di in range(2):
                ii = 2 * i + di
                if ii >= rows:
                    break
                if uniform > 0.0:
                    w = uniform
                else:
                    w = weight[ii, jj, kk]
                    if reference != 1.0:
                        w = w / reference
                if w != last_w:
                    last_w = w
                    last_phi = phi(w)
                q1 = cells[0, ii, jj, kk]
                q0 = 1.0 - q1
                p0 = q0 * w
                p1 = q1 * w
                u0 += p0
                u1 += p1
                if q0 == 0.0 or q1 == 0.0:
                    uf += last_phi
                else:
                    uf += phi(p0) + phi(p1)
                ug += last_phi
            t0 += u0
            t1 += u1
            tf += uf
            tg += ug
        s0 += t0
        s1 += t1
        sf += tf
        sg += tg
    return s0, s1, sf, sg, last_w, last_phi


def push(buffer, count, value):
    """Append ``value`` to ``buffer`` holding ``count`` entries (doubled when full)."""
    if count == buffer.shape[0]:
        bigger = np.empty(2 * buffer.shape[0] + 16, dtype=np.int64)
        bigger[:count] = buffer[:count]
        buffer = bigger
    buffer[count] = value
    return buffer, count + 1


def level_boxes(shapes, depth, lower, upper):
    """The boxes of a box of cells' ancestors: ``(depth + 1, 3)`` arrays of first and past-last
    indices per level (the cells' own last)."""
    lo = np.empty((depth + 1, 3), dtype=np.int64)
    hi = np.empty((depth + 1, 3), dtype=np.int64)
    for axis in range(3):
        lo[depth, axis] = lower[axis]
        hi[depth, axis] = upper[axis]
    for level in range(depth - 1, -1, -1):
        for axis in range(3):
            lo[level, axis] = lo[level + 1, axis] >> 1
            hi[level, axis] = ((hi[level + 1, axis] - 1) >> 1) + 1
    return lo, hi


def refresh_node(
    cells,
    occupancy,
    weight,
    uniform,
    reference,
    mass,
    f,
    g,
    a,
    b,
    q,
    shapes,
    offsets,
    level,
    i,
    j,
    k,
    beta,
    tolerance,
    last_w,
    last_phi,
):
    """Recompute node ``(i, j, k)`` of ``level`` from its children (the cells, on the level
    above them): its ``p(t, y)``, ``phi`` sums, ``a``, ``b`` and ``Q`` (arguments as
    :func:`update_tree`'s); returns ``last_w, last_phi`` (see :func:`occupancy_node`)."""
    depth = shapes.shape[0] - 1
    classes = mass.shape[0]
    cols, deep = shapes[level, 1], shapes[level, 2]
    node = offsets[level] + (i * cols + j) * deep + k
    if level == depth - 1 and occupancy:
        m0, m1, sum_f, sum_g, last_w, last_phi = occupancy_node(
            cells, weight, uniform, reference, i, j, k, last_w, last_phi
        )
        mass[0, node] = m0
        mass[1, node] = m1
        sum_q = 0.0
    elif level == depth - 1:
        sum_f = cells_sum(cells, occupancy, weight, uniform, reference, classes, i, j, k)
        sum_g = cells_sum(cells, occupancy, weight, uniform, reference, classes + 1, i, j, k)
        for y in range(classes):
            mass[y, node] = cells_sum(cells, occupancy, weight, uniform, reference, y, i, j, k)
        sum_q = 0.0
    elif classes == 2:
        below = offsets[level + 1]
        brows, bcols, bdeep = shapes[level + 1, 0], shapes[level + 1, 1], shapes[level + 1, 2]
        sum_f, sum_g, m0, m1, sum_q = children_sums2(f, g, mass, q, below, brows, bcols, bdeep, i, j, k)
        mass[0, node] = m0
        mass[1, node] = m1
    else:
        below = offsets[level + 1]
        brows, bcols, bdeep = shapes[level + 1, 0], shapes[level + 1, 1], shapes[level + 1, 2]
        sum_f = children_sum(f, below, brows, bcols, bdeep, i, j, k)
        sum_g = children_sum(g, below, brows, bcols, bdeep, i, j, k)
        for y in range(classes):
            mass[y, node] = children_sum(mass[y], below, brows, bcols, bdeep, i, j, k)
        sum_q = children_sum(q, below, brows, bcols, bdeep, i, j, k)
    node_f = phi(mass[0, node])
    p_t = mass[0, node]
    for y in range(1, classes):
        node_f += phi(mass[y, node])
        p_t += mass[y, node]
    node_g = phi(p_t)
    gain, cost = node_gain_cost(sum_f, sum_g, node_f, node_g, tolerance)
    f[node] = node_f
    g[node] = node_g
    a[node] = gain * BITS_PER_NAT
    b[node] = cost * BITS_PER_NAT
    value = (a[node] - b[node] / beta) + sum_q
    q[node] = value if value > 0.0 else 0.0
    return last_w, last_phi


def update_tree(
    cells,
    occupancy,
    weight,
    uniform,
    reference,
    mass,
    f,
    g,
    a,
    b,
    q,
    interior,
    shapes,
    offsets,
    lower,
    upper,
    refresh_lower,
    refresh_upper,
    changed,
    beta,
    tolerance,
):
    """Recompute the ancestors of the cells of a box, then the interior status; report the
    leaves that changed.

    Parameters
    ----------
    cells : (C, *cells) float64
        ``p(y=1|x)`` (``occupancy``, C = 1) or ``p(y|x)`` (C = K), the current cells.
    occupancy : bool
    weight : (*cells) float64
        Prior weights (read only if ``uniform <= 0``), ``p(x) = weight / reference``.
    uniform : float
        Every cell's ``p(x)``, or 0.
    reference : float
    mass : (K, n) float64
        ``p(t, y)`` of every node (``n = offsets[depth]``); ``f``, ``g``, ``a``, ``b``, ``q``:
        (n,) float64, the nodes' ``phi`` sums, ``a``, ``b`` (bits) and ``Q``; ``interior``:
        (n,) bool. All updated in place.
    shapes : (depth + 1, 3) int64
        Level shapes, the cells' last.
    offsets : (depth + 1,) int64
    lower, upper : (3,) int64
        The box of changed cells (past-last upper bounds).
    refresh_lower, refresh_upper : (3,) int64
        The cells whose leaves count as refreshed (a box inside the first).
    changed : bool array, C order, shape ``upper - lower`` or of size 0
        Which cells of the box changed: a node none of whose descendants in the box changed
        keeps its stored values (those a recomputation gives, bit for bit, while nothing
        else moved them: a rescale, or ``Q`` of another beta). Size 0: every cell did.
    beta, tolerance : float

    Returns
    -------
    (m,) int64
        ``id * 3 + code`` of every change (:data:`REMOVED`, :data:`ADDED`, :data:`REFRESHED`).
    """
    depth = shapes.shape[0] - 1
    lo, hi = level_boxes(shapes, depth, lower, upper)
    rlo, rhi = level_boxes(shapes, depth, refresh_lower, refresh_upper)
    # Bottom-up: the boxes of the ancestors (of the changed cells only, when told which).
    last_w, last_phi = 0.0, 0.0
    everything = changed.size == 0
    dirty_below = changed.reshape(-1) if not everything else np.ones(1, dtype=np.bool_)
    for level in range(depth - 1, -1, -1):
        n1, n2 = hi[level, 1] - lo[level, 1], hi[level, 2] - lo[level, 2]
        dirty = np.zeros((hi[level, 0] - lo[level, 0]) * n1 * n2, dtype=np.bool_)
        b0, b1, b2 = lo[level + 1, 0], lo[level + 1, 1], lo[level + 1, 2]
        e0, e1, e2 = hi[level + 1, 0], hi[level + 1, 1], hi[level + 1, 2]
        for i in range(lo[level, 0], hi[level, 0]):
            for j in range(lo[level, 1], hi[level, 1]):
                for k in range(lo[level, 2], hi[level, 2]):
                    if not everything:
                        moved = False
                        for ii in range(max(2 * i, b0), min(2 * i + 2, e0)):
                            for jj in range(max(2 * j, b1), min(2 * j + 2, e1)):
                                for kk in range(max(2 * k, b2), min(2 * k + 2, e2)):
                                    if dirty_below[((ii - b0) * (e1 - b1) + jj - b1) * (e2 - b2) + kk - b2]:
                                        moved = True
                        if not moved:
                            continue
                    dirty[((i - lo[level, 0]) * n1 + j - lo[level, 1]) * n2 + k - lo[level, 2]] = True
                    last_w, last_phi = refresh_node(
                        cells,
                        occupancy,
                        weight,
                        uniform,
                        reference,
                        mass,
                        f,
                        g,
                        a,
                        b,
                        q,
                        shapes,
                        offsets,
                        level,
                        i,
                        j,
                        k,
                        beta,
                        tolerance,
                        last_w,
                        last_phi,
                    )
        dirty_below = dirty
    # Top-down: the status where Q or the parent's status may have changed.
    changes = np.empty(64, dtype=np.int64)
    count = 0
    outside = np.empty(0, dtype=np.int64)  # ids of status changes outside the box, level above
    n_outside = 0
    before = np.ones(1, dtype=np.bool_)  # the old status of the box of the level above
    for level in range(depth + 1):
        start = offsets[level]
        rows, cols, deep = shapes[level, 0], shapes[level, 1], shapes[level, 2]
        cells_level = level == depth
        if level == 0:
            r0, r1, c0, c1, d0, d1 = 0, 1, 0, 1, 0, 1
        else:
            r0, r1 = 2 * lo[level - 1, 0], min(2 * hi[level - 1, 0], rows)
            c0, c1 = 2 * lo[level - 1, 1], min(2 * hi[level - 1, 1], cols)
            d0, d1 = 2 * lo[level - 1, 2], min(2 * hi[level - 1, 2], deep)
        pcols = shapes[level - 1, 1] if level > 0 else 1
        pdeep = shapes[level - 1, 2] if level > 0 else 1
        plo0, plo1, plo2 = (lo[level - 1, 0], lo[level - 1, 1], lo[level - 1, 2]) if level > 0 else (0, 0, 0)
        pw1 = (hi[level - 1, 1] - plo1) if level > 0 else 1
        pw2 = (hi[level - 1, 2] - plo2) if level > 0 else 1
        own_lo0, own_lo1, own_lo2 = lo[level, 0], lo[level, 1], lo[level, 2]
        own_hi0, own_hi1, own_hi2 = hi[level, 0], hi[level, 1], hi[level, 2]
        now_before = np.empty((own_hi0 - own_lo0) * (own_hi1 - own_lo1) * (own_hi2 - own_lo2), dtype=np.bool_)
        next_outside = np.empty(16, dtype=np.int64)
        n_next = 0
        for i in range(r0, r1):
            for j in range(c0, c1):
                for k in range(d0, d1):
                    if level == 0:
                        parent_now = True
                        parent_was = True
                    else:
                        parent = offsets[level - 1] + ((i >> 1) * pcols + (j >> 1)) * pdeep + (k >> 1)
                        parent_now = interior[parent]
                        parent_was = before[(((i >> 1) - plo0) * pw1 + (j >> 1) - plo1) * pw2 + (k >> 1) - plo2]
                    node = start + (i * cols + j) * deep + k
                    if cells_level:
                        was = now = False
                    else:
                        was = interior[node]
                        now = q[node] > 0.0 and parent_now
                        interior[node] = now
                    mine = own_lo0 <= i < own_hi0 and own_lo1 <= j < own_hi1 and own_lo2 <= k < own_hi2
                    if mine:
                        now_before[
                            ((i - own_lo0) * (own_hi1 - own_lo1) + j - own_lo1) * (own_hi2 - own_lo2) + k - own_lo2
                        ] = was
                    elif was != now:
                        next_outside, n_next = push(next_outside, n_next, node)
                    leaf_was = parent_was and not was
                    leaf_now = parent_now and not now
                    if leaf_was and not leaf_now:
                        changes, count = push(changes, count, node * 3 + REMOVED)
                    elif leaf_now and not leaf_was:
                        changes, count = push(changes, count, node * 3 + ADDED)
                    elif (
                        leaf_now
                        and rlo[level, 0] <= i < rhi[level, 0]
                        and rlo[level, 1] <= j < rhi[level, 1]
                        and rlo[level, 2] <= k < rhi[level, 2]
                    ):
                        changes, count = push(changes, count, node * 3 + REFRESHED)
        # The children of status changes outside the box above: their parent flipped.
        if level > 0:
            above = offsets[level - 1]
            pcols_, pdeep_ = shapes[level - 1, 1], shapes[level - 1, 2]
            for index in range(n_outside):
                parent = outside[index]
                local = parent - above
                pk = local % pdeep_
                pj = (local // pdeep_) % pcols_
                pi = local // (pdeep_ * pcols_)
                parent_now = interior[parent]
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
                            node = start + (i * cols + j) * deep + k
                            if cells_level:
                                was = now = False
                            else:
                                was = interior[node]
                                now = q[node] > 0.0 and parent_now
                                interior[node] = now
                                if was != now:
                                    next_outside, n_next = push(next_outside, n_next, node)
                            leaf_was = (not parent_now) and not was
                            leaf_now = parent_now and not now
                            if leaf_was and not leaf_now:
                                changes, count = push(changes, count, node * 3 + REMOVED)
                            elif leaf_now and not leaf_was:
                                changes, count = push(changes, count, node * 3 + ADDED)
        outside, n_outside = next_outside, n_next
        before = now_before
    return changes[:count].copy()


def unravel(local, cols, deep):
    """``(i, j, k)`` of C-order index ``local`` in a level of shape ``(*, cols, deep)``
    (one integer division, not three, on a 2-D grid's levels)."""
    if deep == 1:
        i = local // cols
        return i, local - i * cols, 0
    rest = local // deep
    i = rest // cols
    return i, rest - i * cols, local - rest * deep


def node_status(interior, q, marks, node, parent):
    """Set node ``node``'s interior status from its ``Q`` and its parent's status (``parent``:
    the parent's id, or -1 for the root; a parent marked :data:`FLIPPED` had the other status
    before). Returns ``(was_leaf, is_leaf, flipped)``."""
    if parent < 0:
        parent_now = parent_was = True
    else:
        parent_now = interior[parent]
        parent_was = parent_now != ((marks[parent] & FLIPPED) != 0)
    was = interior[node]
    now = q[node] > 0.0 and parent_now
    interior[node] = now
    return parent_was and not was, parent_now and not now, was != now


def update_cells(
    cells,
    occupancy,
    weight,
    uniform,
    reference,
    mass,
    f,
    g,
    a,
    b,
    q,
    interior,
    shapes,
    offsets,
    changed,
    marks,
    beta,
    tolerance,
):
    """:func:`update_tree` for a list of changed cells: the work of their ancestors and of
    the nodes whose status changes, not of a box (a patch of some thousands of cells, some
    tens of which change, costs those tens).

    Parameters
    ----------
    changed : (m,) int64
        C-order indices of the changed cells in the 3-axis grid ``shapes[depth]``, each once.
    marks : (offsets[depth],) uint8
        Zero; used for :data:`DIRTY` and :data:`FLIPPED` nodes, and zero again on return.
    cells, occupancy, weight, uniform, reference, mass, f, g, a, b, q, interior, shapes, offsets, beta, tolerance
        As :func:`update_tree`'s.

    Returns
    -------
    removed : (r, 4) int64
        Rows ``(level, i, j, k)`` of the leaves that left the tree.
    drawn : (n, 4) int64
        The leaves that joined it, and those that stayed and hold a changed cell.
    drawn_mass : (n, K) float64
        Their ``p(t, y)`` on the stored scale (``weight / reference``).
    lower, upper : (3,) int64
        The box of the changed cells (first and past-last indices).
    """
    depth = shapes.shape[0] - 1
    classes = mass.shape[0]
    m = changed.shape[0]
    # Bottom-up: each level's ancestors of the changed cells (ids, each once: marked dirty),
    # in ``dirty`` from ``begin[level]`` to ``end[level]``, recomputed from their children.
    dirty = np.empty(max(m, 1) * max(depth, 1), dtype=np.int64)
    begin = np.zeros(depth + 1, dtype=np.int64)
    end = np.zeros(depth + 1, dtype=np.int64)
    used = 0
    last_w, last_phi = 0.0, 0.0
    for level in range(depth - 1, -1, -1):
        cols, deep = shapes[level, 1], shapes[level, 2]
        bcols, bdeep = shapes[level + 1, 1], shapes[level + 1, 2]
        begin[level] = used
        below = m if level == depth - 1 else end[level + 1] - begin[level + 1]
        for index in range(below):
            if level == depth - 1:
                local = changed[index]
            else:
                local = dirty[begin[level + 1] + index] - offsets[level + 1]
            i, j, k = unravel(local, bcols, bdeep)
            parent = offsets[level] + ((i >> 1) * cols + (j >> 1)) * deep + (k >> 1)
            if marks[parent] == 0:
                marks[parent] = DIRTY
                dirty[used] = parent
                used += 1
        end[level] = used
        for index in range(begin[level], end[level]):
            i, j, k = unravel(dirty[index] - offsets[level], cols, deep)
            last_w, last_phi = refresh_node(
                cells, occupancy, weight, uniform, reference, mass, f, g, a, b, q, shapes, offsets,
                level, i, j, k, beta, tolerance, last_w, last_phi,
            )  # fmt: skip
    # Top-down: a node's status can change only where its Q did (a dirty node) or its
    # parent's status did (a child of a flipped node); its being a leaf, the same.
    removed = np.empty(16, dtype=np.int64)
    drawn = np.empty(16, dtype=np.int64)
    flipped = np.empty(16, dtype=np.int64)
    n_removed = n_drawn = n_flipped = 0
    lower = shapes[depth].copy()  # the box of the changed cells
    upper = np.zeros(3, dtype=np.int64)
    first_flipped = 0  # where the level above's flipped nodes start in ``flipped``
    for level in range(depth + 1):
        cols, deep = shapes[level, 1], shapes[level, 2]
        pcols, pdeep = (shapes[level - 1, 1], shapes[level - 1, 2]) if level > 0 else (1, 1)
        rows = shapes[level, 0]
        above_flipped = n_flipped
        if level == depth:
            for index in range(m):
                i, j, k = unravel(changed[index], cols, deep)
                lower[0], lower[1], lower[2] = min(lower[0], i), min(lower[1], j), min(lower[2], k)
                upper[0], upper[1], upper[2] = max(upper[0], i + 1), max(upper[1], j + 1), max(upper[2], k + 1)
        if level == depth == 0:
            for index in range(m):  # the one cell, the root: a leaf
                drawn, n_drawn = push(drawn, n_drawn, changed[index])
        elif level == depth:
            # A cell is a leaf iff its parent is interior: a changed cell under a parent that
            # kept its status stays what it was; the children of flipped parents follow them.
            for index in range(m):
                i, j, k = unravel(changed[index], cols, deep)
                parent = offsets[level - 1] + ((i >> 1) * pcols + (j >> 1)) * pdeep + (k >> 1)
                if (marks[parent] & FLIPPED) == 0 and interior[parent]:
                    drawn, n_drawn = push(drawn, n_drawn, offsets[depth] + changed[index])
        else:
            for index in range(begin[level], end[level]):
                node = dirty[index]
                parent = -1
                if level > 0:
                    i, j, k = unravel(node - offsets[level], cols, deep)
                    parent = offsets[level - 1] + ((i >> 1) * pcols + (j >> 1)) * pdeep + (k >> 1)
                was_leaf, is_leaf, flips = node_status(interior, q, marks, node, parent)
                if flips:
                    flipped, n_flipped = push(flipped, n_flipped, node)
                if was_leaf and not is_leaf:
                    removed, n_removed = push(removed, n_removed, node)
                elif is_leaf:
                    drawn, n_drawn = push(drawn, n_drawn, node)
        if level > 0:
            for index in range(first_flipped, above_flipped):
                parent = flipped[index]
                pi, pj, pk = unravel(parent - offsets[level - 1], pcols, pdeep)
                for i in range(2 * pi, min(2 * pi + 2, rows)):
                    for j in range(2 * pj, min(2 * pj + 2, cols)):
                        for k in range(2 * pk, min(2 * pk + 2, deep)):
                            node = offsets[level] + (i * cols + j) * deep + k
                            if level == depth:
                                if interior[parent]:
                                    drawn, n_drawn = push(drawn, n_drawn, node)
                                else:
                                    removed, n_removed = push(removed, n_removed, node)
                                continue
                            if marks[node] & DIRTY:
                                continue  # visited as a dirty node
                            was_leaf, is_leaf, flips = node_status(interior, q, marks, node, parent)
                            if flips:
                                flipped, n_flipped = push(flipped, n_flipped, node)
                            if was_leaf and not is_leaf:
                                removed, n_removed = push(removed, n_removed, node)
                            elif is_leaf and not was_leaf:
                                drawn, n_drawn = push(drawn, n_drawn, node)
        # Flipped nodes of this level are marked once the whole level is set (their
        # children read the mark as "the parent had the other status").
        for index in range(above_flipped, n_flipped):
            marks[flipped[index]] |= FLIPPED
        first_flipped = above_flipped
    for index in range(used):
        marks[dirty[index]] = 0
    for index in range(n_flipped):
        marks[flipped[index]] = 0
    # The rows, and the masses of the drawn leaves (a cell's from the cell).
    removed_rows = np.empty((n_removed, 4), dtype=np.int64)
    drawn_rows = np.empty((n_drawn, 4), dtype=np.int64)
    drawn_mass = np.empty((n_drawn, classes))
    for index in range(n_removed + n_drawn):
        node = removed[index] if index < n_removed else drawn[index - n_removed]
        level = np.searchsorted(offsets, node, side="right") - 1
        i, j, k = unravel(node - offsets[level], shapes[level, 1], shapes[level, 2])
        row = removed_rows[index] if index < n_removed else drawn_rows[index - n_removed]
        row[0], row[1], row[2], row[3] = level, i, j, k
        if index >= n_removed:
            for y in range(classes):
                if level == depth:
                    value = cell_term(cells, occupancy, weight, uniform, reference, y, i, j, k)
                else:
                    value = mass[y, node]
                drawn_mass[index - n_removed, y] = value
    return removed_rows, drawn_rows, drawn_mass, lower, upper


def tree_leaves(interior, shapes, offsets):
    """The ids of the leaves of the tree of ``interior`` (see :func:`update_tree`), sorted:
    the nodes whose parent is interior (the root: always) and that are not. Top-down
    through the interior nodes only (the work of the tree, not of ``T_W``)."""
    depth = shapes.shape[0] - 1
    out = np.empty(16, dtype=np.int64)
    count = 0
    if depth == 0 or not interior[0]:
        out[0] = 0
        return out[:1].copy()
    frontier = np.zeros(1, dtype=np.int64)  # interior nodes of the level above, ids
    n_frontier = 1
    for level in range(1, depth + 1):
        rows, cols, deep = shapes[level, 0], shapes[level, 1], shapes[level, 2]
        start = offsets[level]
        above = offsets[level - 1]
        pcols, pdeep = shapes[level - 1, 1], shapes[level - 1, 2]
        following = np.empty(16, dtype=np.int64)
        n_following = 0
        for index in range(n_frontier):
            local = frontier[index] - above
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
                        node = start + (i * cols + j) * deep + k
                        if level < depth and interior[node]:
                            following, n_following = push(following, n_following, node)
                        else:
                            out, count = push(out, count, node)
        frontier, n_frontier = following, n_following
    return np.sort(out[:count])


def paint_leaves(levels, rows_, cols_, values, cells, out, depth):
    """Write leaf values into a grid: every known cell (``cells >= 0``) of leaf ``n`` (level
    ``levels[n]``, index ``rows_[n], cols_[n]``) gets ``values[n]``, every unknown one -1
    (``out``: int8, array order, the shape of ``cells``). Returns ``(r0, c0, r1, c1)``, the box of the cells
    whose value changed (``r1 = 0`` if none)."""
    height, width = out.shape
    r0, c0, r1, c1 = height, width, 0, 0
    for n in range(levels.shape[0]):
        side = 1 << (depth - levels[n])
        top = rows_[n] * side
        left = cols_[n] * side
        for r in range(top, min(top + side, height)):
            for c in range(left, min(left + side, width)):
                new = values[n] if cells[r, c] >= 0 else -1
                if out[r, c] != new:
                    out[r, c] = new
                    r0 = min(r0, r)
                    c0 = min(c0, c)
                    r1 = max(r1, r + 1)
                    c1 = max(c1, c + 1)
    return r0, c0, r1, c1


def draw_leaves(leaves, mass, total, count_halves, cells, out, depth, changed):
    """Draw leaves of a 2-D tree into a grid's values (``out``: int8, array order, the shape
    of ``cells``, the input grid: ``-1`` unknown): every known cell of a leaf with mass gets
    ``rint(100 p(y=1|t))``, every unknown one -1; the changed cells that are unknown, -1.

    Parameters
    ----------
    leaves : (n, 3) int64
        Rows ``(level, i, j)``.
    mass : (n, 2) float64
        Their ``p(t, y)``.
    total : float
        The prior's total: with ``count_halves`` every known cell weighs ``1 / total``.
    count_halves : bool
    cells, out : (height, width) int8
    depth : int
    changed : (m,) int64
        C-order indices of the cells that changed.

    Returns
    -------
    r0, c0, r1, c1 : int
        The box of the values that changed (``r1 = 0``: none).
    near : (k,) int64
        The leaves whose ``100 p(y=1|t)`` lies within 1e-7 of an integer and a half, not
        drawn (their rounding needs the exact sums).
    half : (n,) bool
        With ``count_halves``: whether a leaf's exact value is an integer and a half (its
        known cells and their summed percentages, whole numbers, recovered from its mass).
    """
    height, width = out.shape
    r0, c0, r1, c1 = height, width, 0, 0
    n = leaves.shape[0]
    half = np.zeros(n, dtype=np.bool_)
    near = np.empty(n, dtype=np.int64)
    n_near = 0
    for index in range(n):
        m0, m1 = mass[index, 0], mass[index, 1]
        if count_halves:
            count = np.int64(np.rint(m0 * total + m1 * total))
            percent = np.int64(np.rint(100.0 * (m1 * total)))
            half[index] = count > 0 and (2 * percent) % max(2 * count, 1) == count
        p_t = m0 + m1
        if not p_t > 0.0:
            continue
        exact = 100.0 * (m1 / p_t)
        if abs(exact - np.floor(exact) - 0.5) < 1e-7:
            near[n_near] = index
            n_near += 1
            continue
        value = np.int8(np.rint(exact))
        side = 1 << (depth - leaves[index, 0])
        top, left = leaves[index, 1] * side, leaves[index, 2] * side
        for r in range(top, min(top + side, height)):
            for c in range(left, min(left + side, width)):
                new = value if cells[r, c] >= 0 else np.int8(-1)
                if out[r, c] != new:
                    out[r, c] = new
                    r0, c0, r1, c1 = min(r0, r), min(c0, c), max(r1, r + 1), max(c1, c + 1)
    for index in range(changed.shape[0]):
        r = changed[index] // width
        c = changed[index] - r * width
        if cells[r, c] < 0 and out[r, c] != -1:
            out[r, c] = -1
            r0, c0, r1, c1 = min(r0, r), min(c0, c), max(r1, r + 1), max(c1, c + 1)
    return r0, c0, r1, c1, near[:n_near].copy(), half


def grid_changes(data, cells, top, left, uncertain):
    """The cells of a grid message's patch that change the grid, written into it.

    ``data``: int8 (height, width), ROS order (row 0 the bottom), ``-1`` unknown or percent;
    ``cells``: the grid (int8, array order), its rows ``top .. top + height`` (bottom row
    last) and columns ``left ..`` the patch's. Returns the changed cells' C-order indices in
    ``cells`` (sorted) and what a search sees there, as
    :func:`ibtree.live.grids.grid_problem_arrays` has it: ``p(y=1|x)`` (``v / 100``; 0 or,
    ``uncertain``, 0.5 where unknown), the known flag and the weight (1 or 0; read unless
    ``uncertain``).
    """
    height, width = data.shape
    grid_width = cells.shape[1]
    ids = np.empty(height * width, dtype=np.int64)
    occupancy = np.empty(height * width)
    known = np.empty(height * width, dtype=np.bool_)
    weight = np.empty(height * width)
    n = 0
    for r in range(height):
        row = top + r
        source = height - 1 - r
        for c in range(width):
            value = data[source, c]
            if value != cells[row, left + c]:
                cells[row, left + c] = value
                ids[n] = row * grid_width + left + c
                seen = value >= 0
                known[n] = seen
                weight[n] = 1.0 if seen else 0.0
                if seen:
                    occupancy[n] = np.float64(value) / 100.0
                else:
                    occupancy[n] = 0.5 if uncertain else 0.0
                n += 1
    return ids[:n].copy(), occupancy[:n].copy(), known[:n].copy(), weight[:n].copy()


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    __name__,
    serial=(
        "phi",
        "node_gain_cost",
        "children_sum",
        "children_sums2",
        "cell_term",
        "cells_sum",
        "occupancy_node",
        "push",
        "level_boxes",
        "refresh_node",
        "update_tree",
        "unravel",
        "node_status",
        "update_cells",
        "tree_leaves",
        "paint_leaves",
        "draw_leaves",
        "grid_changes",
    ),
)
