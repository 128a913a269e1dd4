"""Loop kernels of the level pass, the searches and the beta-path.

Every kernel is a module-level function, so that Numba can cache its machine code on disk
(``cache=True``: the second process that uses a kernel loads it instead of compiling it).
Without Numba (the ``speed`` extra not installed, or ``sys.modules["numba"] = None`` in the
tests) the same functions run as plain Python: correct, some fifty times slower. They are
compiled through :data:`KERNELS` (see :mod:`ibtree.core.jit`); this module only defines them,
so importing it is light (numpy only).

Kernels of :mod:`ibtree.core.path` (pairing heaps for the critical betas of Q-tree search, the
breakpoint accumulation), of :mod:`ibtree.core.levels` (the fused level pass for K = 2) and of
:mod:`ibtree.core.search` (one level of Q).
"""

from __future__ import annotations

import numpy as np

from .jit import KernelSet

__all__ = [
    "KERNELS",
    "LARGEST",
    "SMALLEST",
    "accumulate_breakpoints",
    "fused_cells",
    "fused_level",
    "phi",
    "q_level",
    "qtree_critical_values",
]

#: Largest finite float64. A group with ``A > 0`` whose ratio ``B / A`` overflows gets this
#: critical value, so that it is still expanded at ``beta = inf`` (as the direct searches do).
LARGEST = float(np.finfo(np.float64).max)
#: Smallest positive float64 (subnormal): the critical value of a positive cost over a gain
#: so large that the ratio underflows.
SMALLEST = float(np.nextafter(0.0, 1.0))


def ratio(gain, cost):
    """``cost / gain`` as a critical beta: inf for no gain; 0 only for no cost.

    Overflow is clamped to the largest finite float (still expanded at ``beta = inf``) and
    underflow to the smallest positive one (``beta* = 0`` exactly when the cost is 0).
    """
    if gain > 0.0:
        value = cost / gain
        if value > LARGEST:
            value = LARGEST
        elif value == 0.0 and cost > 0.0:
            value = SMALLEST
        return value
    return np.inf


def precedes(first, second, key):
    """Heap order: smaller critical value first; ties to the lower node id (an ancestor)."""
    return key[first] < key[second] or (key[first] == key[second] and first < second)


def meld(first, second, key, child, sibling):
    """Meld two pairing-heap roots (either may be -1: empty); return the new root."""
    if first < 0:
        return second
    if second < 0:
        return first
    if precedes(second, first, key):
        first, second = second, first
    sibling[second] = child[first]
    child[first] = second
    return first


def pop(root, key, child, sibling):
    """Remove the root of a pairing heap (two-pass pairing); return the new root."""
    current = child[root]
    pending = -1  # results of the first pass, chained through ``sibling``, last first
    while current >= 0:
        second = sibling[current]
        if second < 0:
            sibling[current] = pending
            pending = current
            break
        following = sibling[second]
        merged = meld(current, second, key, child, sibling)
        sibling[merged] = pending
        pending = merged
        current = following
    if pending < 0:
        return -1
    result = pending
    pending = sibling[result]
    while pending >= 0:
        following = sibling[pending]
        result = meld(result, pending, key, child, sibling)
        pending = following
    return result


def two_sum_add(hi, lo, value_hi, value_lo):
    """``(hi + lo) + (value_hi + value_lo)`` as a new unevaluated pair (TwoSum)."""
    total = hi + value_hi
    virtual = total - hi
    lo = lo + (hi - (total - virtual)) + (value_hi - virtual) + value_lo
    return total, lo


def qtree_critical_values(gain, cost, leaf_gain, first_child, child, sibling, owner, heap):
    """Group merging over all interior nodes of ``T_W``, bottom-up.

    Nodes are numbered level by level (root 0), each level in Z order (Morton order of the
    nodes that exist), so that the children of node ``m`` are the contiguous range
    ``first_child[m] .. first_child[m + 1] - 1`` (empty at the level above the cells), and
    every child is numbered after its parent. ``gain``, ``cost`` and ``leaf_gain`` are ``a``,
    ``b`` and the change in the number of leaves on expanding the node in that numbering;
    ``first_child`` has one entry more than the node count. ``child``, ``sibling`` (``-1``),
    ``owner`` and ``heap`` are work arrays of the node count. Returns ``beta*`` of every node,
    and for every final group with a finite critical value: that value, its summed ``a``,
    ``b`` and its change in the number of leaves.
    """
    count = gain.size
    key = np.empty(count)
    gain_hi = np.empty(count)
    gain_lo = np.empty(count)
    cost_hi = np.empty(count)
    cost_lo = np.empty(count)
    leaves = np.empty(count, dtype=np.int64)
    # Children are numbered after their parents: decreasing ids visit them first.
    for node in range(count - 1, -1, -1):
        root = -1
        for below in range(first_child[node], first_child[node + 1]):
            root = meld(root, heap[below], key, child, sibling)
        # Group sums as unevaluated pairs hi + lo, so that neither B / A nor the
        # information plane accumulates rounding over millions of nodes.
        a_hi, a_lo = gain[node], 0.0
        b_hi, b_lo = cost[node], 0.0
        n_leaf = int(leaf_gain[node])
        value = ratio(a_hi, b_hi)
        while root >= 0 and key[root] < value:
            absorbed = root
            owner[absorbed] = node
            a_hi, a_lo = two_sum_add(a_hi, a_lo, gain_hi[absorbed], gain_lo[absorbed])
            b_hi, b_lo = two_sum_add(b_hi, b_lo, cost_hi[absorbed], cost_lo[absorbed])
            n_leaf += leaves[absorbed]
            root = pop(absorbed, key, child, sibling)
            value = ratio(a_hi + a_lo, b_hi + b_lo)
        key[node] = value
        gain_hi[node] = a_hi
        gain_lo[node] = a_lo
        cost_hi[node] = b_hi
        cost_lo[node] = b_lo
        leaves[node] = n_leaf
        child[node] = -1
        heap[node] = meld(root, node, key, child, sibling)
    # An absorbing node is an ancestor, hence numbered lower: resolve in increasing order.
    beta_star = np.empty(count)
    n_groups = 0
    for node in range(count):
        if owner[node] < 0:
            beta_star[node] = key[node]
            if key[node] < np.inf:
                n_groups += 1
        else:
            beta_star[node] = beta_star[owner[node]]
    group_key = np.empty(n_groups)
    group_gain = np.empty(n_groups)
    group_cost = np.empty(n_groups)
    group_leaves = np.empty(n_groups, dtype=np.int64)
    position = 0
    for node in range(count):
        if owner[node] < 0 and key[node] < np.inf:
            group_key[position] = key[node]
            group_gain[position] = gain_hi[node] + gain_lo[node]
            group_cost[position] = cost_hi[node] + cost_lo[node]
            group_leaves[position] = leaves[node]
            position += 1
    return beta_star, group_key, group_gain, group_cost, group_leaves


def neumaier_add(total, compensation, value):
    """Add ``value`` to the compensated sum ``total + compensation`` (Neumaier)."""
    s = total + value
    if abs(total) >= abs(value):
        compensation += (total - s) + value
    else:
        compensation += (value - s) + total
    return s, compensation


def accumulate_breakpoints(order, keys, gains, costs, leaves, tolerance):
    """Walk groups in increasing critical value; emit the tree's measures after each value.

    Critical values within a relative ``tolerance`` above the first value of a run are one
    breakpoint, at that first value (rounding splits exact ties). Sums are compensated
    (Neumaier), so each ``I`` is within about one rounding of the exact sum of the groups'
    values, and made non-decreasing (the exact sums of non-negative terms are). Also
    returns the values that moved to the first value of their run, and that value.
    """
    size = order.size
    beta = np.empty(size)
    n_leaves = np.empty(size, dtype=np.int64)
    i_tx = np.empty(size)
    i_ty = np.empty(size)
    moved_from = np.empty(size)
    moved_to = np.empty(size)
    emitted = 0
    moved = 0
    total_leaves = 1
    y_sum, y_comp = 0.0, 0.0
    x_sum, x_comp = 0.0, 0.0
    last_x, last_y = 0.0, 0.0
    first = keys[order[0]] if size else 0.0
    for rank in range(size):
        group = order[rank]
        value = keys[group]
        if value != first:
            if moved == 0 or moved_from[moved - 1] != value:
                moved_from[moved] = value
                moved_to[moved] = first
                moved += 1
        total_leaves += leaves[group]
        y_sum, y_comp = neumaier_add(y_sum, y_comp, gains[group])
        x_sum, x_comp = neumaier_add(x_sum, x_comp, costs[group])
        if rank == size - 1 or keys[order[rank + 1]] > first * (1.0 + tolerance):
            last_x = max(last_x, x_sum + x_comp)
            last_y = max(last_y, y_sum + y_comp)
            beta[emitted] = first
            n_leaves[emitted] = total_leaves
            i_tx[emitted] = last_x
            i_ty[emitted] = last_y
            emitted += 1
            if rank < size - 1:
                first = keys[order[rank + 1]]
    return (
        beta[:emitted].copy(),
        n_leaves[:emitted].copy(),
        i_tx[:emitted].copy(),
        i_ty[:emitted].copy(),
        moved_from[:moved].copy(),
        moved_to[:moved].copy(),
    )


# -- the fused level pass (K = 2) -----------------------------------------------------------------
#: Bits per nat.
BITS_PER_NAT = 1.0 / np.log(2.0)


def phi(value):
    """``v log v`` in nats with ``0 log 0 = 0``."""
    if value > 0.0:
        return value * np.log(value)
    return 0.0


def finish_node(m0, m1, sum_f, sum_g, tolerance):
    """``F``, ``G``, ``a`` and ``b`` (bits) of a node from its masses and its children's sums.

    The same operations, in the same order, as the numpy pass of :mod:`ibtree.core.levels`.
    """
    f = phi(m0) + phi(m1)
    g = phi(m0 + m1)
    a = sum_f - sum_g
    a -= f
    a += g
    b = g - sum_g
    scale = sum_f + sum_g
    scale += g
    if b <= -tolerance * scale:
        b = 0.0
    scale += f
    if a <= -tolerance * scale:
        a = 0.0
    return f, g, a * BITS_PER_NAT, b * BITS_PER_NAT


def fused_cells(c0, c1, weight, uniform, offset, scale, pm0, pm1, pa, pb, m0, m1, f, g, a, b, tolerance, start, stop):
    """The two levels above the cells of a K = 2 map, reading every cell once (rows
    ``start .. stop - 1`` of the upper level along axis 0; serial, see
    :func:`fused_cells_parallel`).

    ``c0``, ``c1`` (``p(y|x)``) and ``weight`` (``p(x)``, any strides, a broadcast view
    included) have the grid's shape as 3 axes (1-D and 2-D grids with trailing axes of size
    1); ``uniform > 0`` is the weight of every cell when the prior is uniform (``weight`` is
    then not read). ``p(y=0|x)`` is ``offset + scale * c0``: ``c0`` itself for ``(0, 1)``,
    and for a map given as occupancy ``1 - c1`` exactly, passing ``c1`` as ``c0`` with
    ``(1, -1)`` (the rounding of :attr:`ibtree.core.problem.Problem.conditional`; arithmetic, not
    a branch: a branch here measured a third slower).

    The cells' parents get their masses ``pm0``, ``pm1`` (``p(t, y)``) and ``pa``, ``pb``
    (``a``, ``b``); their ``phi`` sums go straight into their parents' and are never
    stored (a quarter of the memory the level pass would write and read back). The upper
    level gets ``m0``, ``m1``, ``f``, ``g`` (the ``phi`` sums the level above needs) and
    ``a``, ``b``. Children are summed axis 0 first, then 1, then 2, as
    :func:`ibtree.core.levels.sum_children` does, so that the sums are the numpy pass's: that is
    why the loops are nested by hand, here and in :func:`fused_level` and :func:`q_level`.

    A cell's ``G = phi(p(x))`` and ``F = sum_y phi(p(x, y))``; when one class has
    probability 0 the other has exactly 1 and ``F = G``. So a uniform prior costs no
    logarithm for ``G``, and a cell known free or occupied none at all.
    """
    rows, cols, deep = c0.shape
    prows, pcols, pdeep = pm0.shape
    phi_uniform = phi(uniform)
    for i in range(start, stop):
        for j in range(m0.shape[1]):
            for k in range(m0.shape[2]):
                s0 = s1 = sf = sg = 0.0
                for pk in range(2):
                    kp = 2 * k + pk
                    if kp >= pdeep:
                        break
                    t0 = t1 = tf = tg = 0.0
                    for pj in range(2):
                        jp = 2 * j + pj
                        if jp >= pcols:
                            break
                        u0 = u1 = uf = ug = 0.0
                        for pi in range(2):
                            ip = 2 * i + pi
                            if ip >= prows:
                                break
                            # The parent (ip, jp, kp), from its cells.
                            x0 = x1 = xf = xg = 0.0
                            for dk in range(2):
                                kk = 2 * kp + dk
                                if kk >= deep:
                                    break
                                y0 = y1 = yf = yg = 0.0
                                for dj in range(2):
                                    jj = 2 * jp + dj
                                    if jj >= cols:
                                        break
                                    z0 = z1 = zf = zg = 0.0
                                    for di in range(2):
                                        ii = 2 * ip + di
                                        if ii >= rows:
                                            break
                                        if uniform > 0.0:
                                            w = uniform
                                            cell_g = phi_uniform
                                        else:
                                            w = weight[ii, jj, kk]
                                            if w == 0.0:  # no mass: adds exactly nothing
                                                continue
                                            cell_g = phi(w)
                                        q0 = offset + scale * c0[ii, jj, kk]
                                        q1 = c1[ii, jj, kk]
                                        p0 = q0 * w
                                        p1 = q1 * w
                                        z0 += p0
                                        z1 += p1
                                        if q0 == 0.0 or q1 == 0.0:
                                            zf += cell_g
                                        else:
                                            zf += phi(p0) + phi(p1)
                                        zg += cell_g
                                    y0 += z0
                                    y1 += z1
                                    yf += zf
                                    yg += zg
                                x0 += y0
                                x1 += y1
                                xf += yf
                                xg += yg
                            pm0[ip, jp, kp] = x0
                            pm1[ip, jp, kp] = x1
                            node_f, node_g, node_a, node_b = finish_node(x0, x1, xf, xg, tolerance)
                            pa[ip, jp, kp] = node_a
                            pb[ip, jp, kp] = node_b
                            u0 += x0
                            u1 += x1
                            uf += node_f
                            ug += node_g
                        t0 += u0
                        t1 += u1
                        tf += uf
                        tg += ug
                    s0 += t0
                    s1 += t1
                    sf += tf
                    sg += tg
                m0[i, j, k] = s0
                m1[i, j, k] = s1
                node_f, node_g, node_a, node_b = finish_node(s0, s1, sf, sg, tolerance)
                f[i, j, k] = node_f
                g[i, j, k] = node_g
                a[i, j, k] = node_a
                b[i, j, k] = node_b


def fused_level(c0, c1, cf, cg, m0, m1, f, g, a, b, tolerance, start, stop):
    """One level above another of a K = 2 map: as :func:`fused_cells`, from the children's
    masses ``c0``, ``c1`` and ``phi`` sums ``cf``, ``cg`` (3-axis views of that level)."""
    rows, cols, deep = c0.shape
    for i in range(start, stop):
        for j in range(m0.shape[1]):
            for k in range(m0.shape[2]):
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
                            u0 += c0[ii, jj, kk]
                            u1 += c1[ii, jj, kk]
                            uf += cf[ii, jj, kk]
                            ug += cg[ii, jj, kk]
                        t0 += u0
                        t1 += u1
                        tf += uf
                        tg += ug
                    s0 += t0
                    s1 += t1
                    sf += tf
                    sg += tg
                m0[i, j, k] = s0
                m1[i, j, k] = s1
                node_f, node_g, node_a, node_b = finish_node(s0, s1, sf, sg, tolerance)
                f[i, j, k] = node_f
                g[i, j, k] = node_g
                a[i, j, k] = node_a
                b[i, j, k] = node_b


def fused_cells_parallel(
    c0, c1, weight, uniform, offset, scale, pm0, pm1, pa, pb, m0, m1, f, g, a, b, tolerance, chunks
):
    """:func:`fused_cells` over all upper rows in ``chunks`` pieces, in parallel once
    compiled (a parallel region costs a thread wake-up: worth it for large levels only)."""
    rows = m0.shape[0]
    for chunk in numba_prange(chunks):
        fused_cells(
            c0,
            c1,
            weight,
            uniform,
            offset,
            scale,
            pm0,
            pm1,
            pa,
            pb,
            m0,
            m1,
            f,
            g,
            a,
            b,
            tolerance,
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def fused_level_parallel(c0, c1, cf, cg, m0, m1, f, g, a, b, tolerance, chunks):
    """:func:`fused_level` over all parent rows in ``chunks`` pieces, in parallel."""
    rows = m0.shape[0]
    for chunk in numba_prange(chunks):
        fused_level(c0, c1, cf, cg, m0, m1, f, g, a, b, tolerance, chunk * rows // chunks, (chunk + 1) * rows // chunks)


# -- Q-tree search ---------------------------------------------------------------------------------
def q_level(a, b, beta, below, out):
    """``Q(t) = max(a(t) - b(t) / beta + sum_c Q(c), 0)`` for one level (3-axis views).

    ``below`` is ``Q`` of the level below (its shape), summed as
    :func:`ibtree.core.levels.sum_children` sums, so that the values are bit for bit those of the
    numpy expression ``maximum((a - b / beta) + sum_children(below), 0)``.
    """
    rows, cols, deep = below.shape
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            for k in range(out.shape[2]):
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
                            u += below[ii, jj, kk]
                        t += u
                    total += t
                value = (a[i, j, k] - b[i, j, k] / beta) + total
                out[i, j, k] = value if value > 0.0 else 0.0


#: ``range`` in plain Python; ``numba.prange`` once compiled.
numba_prange = range


# -- compilation -------------------------------------------------------------------------------
#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    __name__,
    serial=(
        "ratio",
        "precedes",
        "meld",
        "pop",
        "two_sum_add",
        "qtree_critical_values",
        "neumaier_add",
        "accumulate_breakpoints",
        "phi",
        "finish_node",
        "fused_cells",
        "fused_level",
        "q_level",
    ),
    parallel=("fused_cells_parallel", "fused_level_parallel"),
)
