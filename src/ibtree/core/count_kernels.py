"""Loop kernels of the counting level pass: discrete maps under a prior uniform over their
weighted cells.

Compiled through :data:`KERNELS` (see :mod:`ibtree.core.jit`); this module only defines them.

Every node quantity of such a map depends only on integer counts under the node, in units
``u`` of mass: ``u = 1 / (L N)`` for a map of values ``v / L`` (``L = 1``: binary) over ``N``
weighted cells, ``u = 1 / N`` for class labels. With ``phi(x) = x log x`` of integers (a table
for the counts near the cells) and ``log u`` parts that cancel:

* a node of a binary (``L``-level) map with ``n`` weighted cells whose values sum to ``S`` has
  the ``phi`` sums ``f = phi(S) + phi(L n - S)`` and ``g = phi(L n)`` (its ``F`` and ``G`` of
  the float pass are ``u f + L n u log u`` and ``u g + L n u log u``); a label map's node
  with class counts ``c_y`` has ``f = sum_y phi(c_y)``, ``g = phi(n)``;
* ``a(t) = u ((sum_c f_c - sum_c g_c) - (f_t - g_t))`` and ``b(t) = u (g_t - sum_c g_c)``.

The zero tolerance of the float pass is applied to the same magnitude it uses (the sum of the
absolute values of the float terms, ``log u`` parts included), so that both passes call the
same values zero. A cell of a binary or label map has ``f = g = 0`` (``phi(0) = phi(1) =
0``), so the level above the cells of such a map depends on its own counts alone, and
lookup tables indexed by ``(n, S)`` give its ``a``, ``b`` and ``Q``.

Grids are 3-axis views (trailing axes of size 1) except in the ``*_2d`` kernels, which take
1-D and 2-D maps as 2-D arrays: explicit 2-D indexing streams several times faster than
3-axis indexing with a trailing axis of size 1 (measured: 9 ms against 53 ms for the block
sums of 8192^2 cells), and those kernels run over every cell.

Longer than 600 lines would allow a plain module: the kernels are written out loop by loop
(Numba compiles explicit loops, and a helper that takes arrays costs reference counting on
every call, measured at ten times a node's own work, so array reads stay inline).
"""

from __future__ import annotations

import numpy as np

from .jit import KernelSet

__all__ = [
    "BITS_PER_NAT",
    "BLOCK_DIGIT",
    "GATHER_AB",
    "GATHER_Q",
    "CLASS_LANES",
    "KERNELS",
    "LANE_CLASSES",
    "PHI_TABLE",
    "PHI_TABLE_SIZE",
    "TREE_INTERIOR",
    "WHOLE_BLOCK_KEYS",
    "Q_VALUES",
    "WRITE_AB",
    "finish",
    "gain_without_cancellation",
    "phi_int",
    "relative_entropy_term",
]

BITS_PER_NAT = 1.0 / np.log(2.0)
#: ``x log x`` (nats) of the integers below its size: every count of the levels near the
#: cells. A global, so that Numba compiles it in as a constant and no kernel passes it.
PHI_TABLE_SIZE = 1 << 16
_X = np.arange(PHI_TABLE_SIZE, dtype=np.float64)
PHI_TABLE = _X * np.log(np.maximum(_X, 1.0))
PHI_TABLE.flags.writeable = False
del _X

#: What :func:`binary_nodes` and :func:`label_nodes` do with each node's ``a`` and ``b``.
WRITE_AB = 0  #: write them (unless the outputs are empty) and sum them
GATHER_AB = 1  #: write them for the nodes of ``flat`` only
Q_VALUES = 2  #: write ``Q(t) = max(a - b / beta + sum_c Q(c), 0)``
GATHER_Q = 3  #: write ``Q`` of the nodes of ``flat`` only

#: ``range`` in plain Python; ``numba.prange`` once compiled.
numba_prange = range


def phi_int(x):
    """``x log x`` of a non-negative integer (nats): from :data:`PHI_TABLE` when it holds ``x``."""
    if x < PHI_TABLE_SIZE:
        return PHI_TABLE[x]
    v = float(x)
    return v * np.log(v)


def extent(index, size, side):
    """Cells along one axis under node ``index`` of block side ``size`` in a grid of ``side``."""
    low = index * size
    high = low + size
    if high > side:
        high = side
    return high - low


def finish(sf, sg, ft, gt, n, levels, unit, neg_log_unit, tolerance):
    """``a`` and ``b`` (bits) of a node from its integer ``phi`` sums and its children's.

    ``sf``, ``sg``: sums over the children of their ``f`` and ``g``; ``ft``, ``gt``: the node's;
    ``n`` its weighted cells. As the float pass, ``b`` is zeroed when at most ``tolerance``
    times ``|sum_c F_c| + |sum_c G_c| + |G_t|`` and ``a`` with ``|F_t|`` added, where in
    integer terms ``|F| = u (L n (-log u) - f)`` (every float term is ``<= 0``).
    """
    if n == 0:
        return 0.0, 0.0
    a = (sf - sg) - (ft - gt)
    b = gt - sg
    big = levels * n * neg_log_unit
    scale_b = 3.0 * big - sf - sg - gt
    if b <= tolerance * scale_b:
        b = 0.0
    if a <= tolerance * (scale_b + big - ft):
        a = 0.0
    return a * unit * BITS_PER_NAT, b * unit * BITS_PER_NAT


def neumaier_add(total, compensation, value):
    """Add ``value`` to the compensated sum ``total + compensation`` (Neumaier)."""
    s = total + value
    if abs(total) >= abs(value):
        compensation += (total - s) + value
    else:
        compensation += (value - s) + total
    return s, compensation


def relative_entropy_term(e):
    """``(1 + e) log(1 + e) - e`` (nats) for ``e >= -1``: ``r log r - r + 1`` at ``r = 1 + e``,
    the non-negative summand of a relative entropy. Near 0, where the two terms of the
    formula cancel, from its series ``sum_{k >= 2} (-e)^k / (k (k - 1))``: within 1e-14
    relative for every ``e`` (the formula's error, about ``2 eps / |e|`` relative, is
    largest at the switch, ``|e| = 0.1``)."""
    if e <= -1.0:
        return 1.0
    if abs(e) < 0.1:
        # The first term dominates (each is at most 0.1 times the one before): 20 terms
        # bring the remainder below 1e-20 of the sum.
        total = 0.0
        power = e * e
        for k in range(2, 22):
            total += power / (k * (k - 1))
            power *= -e
        return total
    return (1.0 + e) * np.log1p(e) - e


def gain_without_cancellation(child_s, child_n, s_t, n_t, levels, unit):
    """``a(t)`` (bits) of a node of a binary (``L``-level) map from its children's counts,
    as a sum of non-negative terms: no difference of nearly equal sums.

    ``a(t) = sum_c p(c) KL(p(y|c) || p(y|t)) = sum_c sum_y p(c) p(y|t) g(e_cy)`` with
    ``g(e) = (1 + e) log(1 + e) - e`` (:func:`relative_entropy_term`) and
    ``e_cy = p(y|c) / p(y|t) - 1 = (k_cy K_t - k_ty K_c) / (K_c k_ty)``, where ``k`` are the
    integer class masses (``S`` and ``L n - S``) and ``K = L n``: the numerator is an exact
    integer, so ``e`` is correct to rounding even where it is nearly 0, and ``a(t)`` within
    about 1e-14 relative, also where it is nearly 0 (where the ``phi`` sums of
    :func:`finish` leave residues of ``1e-16`` of their terms; tested against 60-digit
    decimals, not used by the level pass, whose zeros follow the float pass's). ``child_s``, ``child_n``:
    the children's sums and weighted cells (1-D arrays); ``s_t``, ``n_t`` the node's; counts
    below ``2**31``."""
    big_t = levels * n_t
    total = 0.0
    for c in range(child_s.shape[0]):
        big_c = levels * np.int64(child_n[c])
        if big_c == 0:
            continue
        s_c = np.int64(child_s[c])
        for y in range(2):
            k_c = s_c if y == 1 else big_c - s_c
            k_t = s_t if y == 1 else big_t - s_t
            if k_t == 0:  # then k_c = 0 too: no term
                continue
            if k_c == 0:
                term = 1.0
            else:
                term = relative_entropy_term((k_c * big_t - k_t * big_c) / (big_c * k_t))
            total += (big_c * (k_t / big_t)) * term
    return total * unit * BITS_PER_NAT


# -- counts ----------------------------------------------------------------------------------------
def cell_sums_2d(values, out_s, hist, start, stop):
    """Rows ``start .. stop - 1`` of the level above the cells of a 1-D or 2-D map with every
    cell weighted: ``out_s`` the sum of the values of every 2 x 2 block; ``hist[n, s]`` (when
    not empty) counts the blocks of ``n`` cells and sum ``s``."""
    rows, cols = values.shape
    counting = hist.size > 0
    for i in range(start, stop):
        if 2 * i + 1 < rows:
            for j in range(cols // 2):
                s = (
                    np.int64(values[2 * i, 2 * j])
                    + values[2 * i, 2 * j + 1]
                    + values[2 * i + 1, 2 * j]
                    + values[2 * i + 1, 2 * j + 1]
                )
                out_s[i, j] = s
                if counting:
                    hist[4, s] += 1
            if cols % 2:
                j = cols // 2
                s = np.int64(values[2 * i, 2 * j]) + values[2 * i + 1, 2 * j]
                out_s[i, j] = s
                if counting:
                    hist[2, s] += 1
        else:  # the last, lone row of an odd number of rows (a 1-D map is one row)
            for j in range(out_s.shape[1]):
                s = np.int64(values[2 * i, 2 * j])
                n = 1
                if 2 * j + 1 < cols:
                    s += values[2 * i, 2 * j + 1]
                    n = 2
                out_s[i, j] = s
                if counting:
                    hist[n, s] += 1


def cell_sums(values, mask, has_mask, out_s, out_n, hist, start, stop):
    """Rows ``start .. stop - 1`` of the level above the cells (3-axis views): ``out_s`` the
    sum of the weighted cells' values of every block, ``out_n`` (with a mask) their number,
    ``hist[n, s]`` (when not empty) the blocks of each ``(n, s)``."""
    rows, cols, deep = values.shape
    counting = hist.size > 0
    for i in range(start, stop):
        ni = min(2, rows - 2 * i)
        for j in range(out_s.shape[1]):
            nj = min(2, cols - 2 * j)
            for k in range(out_s.shape[2]):
                nk = min(2, deep - 2 * k)
                s = 0
                n = 0
                for di in range(ni):
                    for dj in range(nj):
                        for dk in range(nk):
                            if has_mask and not mask[2 * i + di, 2 * j + dj, 2 * k + dk]:
                                continue
                            s += np.int64(values[2 * i + di, 2 * j + dj, 2 * k + dk])
                            n += 1
                out_s[i, j, k] = s
                if has_mask:
                    out_n[i, j, k] = n
                if counting:
                    hist[n, s] += 1


def cell_labels(labels, mask, has_mask, out_c, start, stop):
    """Rows ``start .. stop - 1`` of the level above the cells of a label map (3-axis views):
    the class counts ``out_c[y]`` of the weighted cells of every block."""
    rows, cols, deep = labels.shape
    for i in range(start, stop):
        ni = min(2, rows - 2 * i)
        for j in range(out_c.shape[2]):
            nj = min(2, cols - 2 * j)
            for k in range(out_c.shape[3]):
                nk = min(2, deep - 2 * k)
                for y in range(out_c.shape[0]):
                    out_c[y, i, j, k] = 0
                for di in range(ni):
                    for dj in range(nj):
                        for dk in range(nk):
                            if has_mask and not mask[2 * i + di, 2 * j + dj, 2 * k + dk]:
                                continue
                            out_c[labels[2 * i + di, 2 * j + dj, 2 * k + dk], i, j, k] += 1


def level_sums_2d(child, out, start, stop):
    """Rows ``start .. stop - 1`` of a 2-D level of counts: every node the sum of its children."""
    rows, cols = child.shape
    for i in range(start, stop):
        if 2 * i + 1 < rows:
            for j in range(cols // 2):
                out[i, j] = (
                    np.int64(child[2 * i, 2 * j])
                    + child[2 * i, 2 * j + 1]
                    + child[2 * i + 1, 2 * j]
                    + child[2 * i + 1, 2 * j + 1]
                )
            if cols % 2:
                out[i, cols // 2] = np.int64(child[2 * i, cols - 1]) + child[2 * i + 1, cols - 1]
        else:
            for j in range(out.shape[1]):
                total = np.int64(child[2 * i, 2 * j])
                if 2 * j + 1 < cols:
                    total += child[2 * i, 2 * j + 1]
                out[i, j] = total


def level_sums(child, out, start, stop):
    """Rows ``start .. stop - 1`` of a level of counts from the level below (4 axes, the first
    the classes or of length 1): every node the sum of its children."""
    rows, cols, deep = child.shape[1], child.shape[2], child.shape[3]
    for y in range(out.shape[0]):
        for i in range(start, stop):
            ni = min(2, rows - 2 * i)
            for j in range(out.shape[2]):
                nj = min(2, cols - 2 * j)
                for k in range(out.shape[3]):
                    nk = min(2, deep - 2 * k)
                    total = 0
                    for di in range(ni):
                        for dj in range(nj):
                            for dk in range(nk):
                                total += np.int64(child[y, 2 * i + di, 2 * j + dj, 2 * k + dk])
                    out[y, i, j, k] = total


def lookup_level(node_s, node_n, has_mask, table, size, shape, out, start, stop):
    """``out[i, j, k] = table[n, s]`` for rows ``start .. stop - 1`` of the level above the
    cells of a binary map (``n`` stored, or from the geometry)."""
    for i in range(start, stop):
        ni = extent(i, size[0], shape[0])
        for j in range(out.shape[1]):
            nij = ni * extent(j, size[1], shape[1])
            for k in range(out.shape[2]):
                if has_mask:
                    n = np.int64(node_n[i, j, k])
                else:
                    n = nij * extent(k, size[2], shape[2])
                out[i, j, k] = table[n, node_s[i, j, k]]


# -- node quantities -------------------------------------------------------------------------------
def binary_nodes(
    values,
    mask,
    cell_f,
    child_s,
    child_n,
    node_s,
    node_nn,
    has_mask,
    from_cells,
    levels,
    child_size,
    size,
    shape,
    unit,
    neg_log_unit,
    tolerance,
    mode,
    flat,
    beta,
    below,
    below_row,
    child_q,
    out_a,
    out_b,
    out_offset,
    sums,
    chunk,
    start,
    stop,
):
    """``a``, ``b`` (or ``Q``) of the nodes at positions ``start .. stop - 1`` of a level of a
    binary (``L``-level) map.

    Positions are C-order indices of the level (``mode`` WRITE_AB or Q_VALUES) or entries of
    ``flat`` (GATHER_AB). The children are the cells (``from_cells``: ``values``, ``mask``,
    ``cell_f[v]`` the ``f`` of a cell of value ``v``; only ``L > 1`` reads them) or the level
    below (``child_s``, ``child_n``). In Q_VALUES mode a child's ``Q`` is ``below`` there, or
    ``child_q[n, s]`` when that table is not empty (children that are the level above the
    cells of an ``L = 1`` map). ``below`` may hold a slab of its level: its row 0 is row
    ``below_row``; Q_VALUES writes position ``p`` at ``out_a[p - out_offset]`` (so a level
    can be computed a slab at a time), GATHER_Q the ``Q`` of the nodes of ``flat``.
    ``sums[chunk]`` gets the compensated sums of ``a`` and ``b`` of the positions (WRITE_AB
    and Q_VALUES: a search gives the level's sums for free).
    """
    cols, deep = node_s.shape[1], node_s.shape[2]
    if from_cells:
        rows_c, cols_c, deep_c = values.shape
    else:
        rows_c, cols_c, deep_c = child_s.shape
    inverse = 1.0 / beta
    phi_l = phi_int(levels)
    read_children = not from_cells or levels > 1
    q_table = child_q.shape[0] > 0
    # Children that are whole blocks of a 2-D map without mask: rows and columns of the
    # level below whose blocks lie inside the grid.
    plain_2d = not from_cells and not has_mask and deep_c == 1 and shape[2] == 1
    cells_2d = from_cells and levels > 1 and not has_mask and deep_c == 1
    full_rows = shape[0] // child_size[0]
    full_cols = shape[1] // child_size[1]
    full_cells = child_size[0] * child_size[1]
    full_total = levels * full_cells
    phi_full = phi_int(full_total)
    gathering = mode == GATHER_AB or mode == GATHER_Q
    q_mode = mode == Q_VALUES or mode == GATHER_Q
    total_a = comp_a = total_b = comp_b = 0.0
    # (i, j, k) of the first position, then stepped in C order (no division per node).
    index = start
    if gathering and start < stop:
        index = flat[start]
    i = index // (cols * deep)
    j = (index // deep) % cols
    k = index % deep - 1
    for position in range(start, stop):
        if gathering:
            index = flat[position]
            i = index // (cols * deep)
            j = (index // deep) % cols
            k = index % deep
        else:
            k += 1
            if k == deep:
                k = 0
                j += 1
                if j == cols:
                    j = 0
                    i += 1
        sf = 0.0
        sg = 0.0
        q_below = 0.0
        n = 0
        if plain_2d and 2 * i + 1 < full_rows and 2 * j + 1 < full_cols:
            # Four whole children of a 2-D level of counts (the common case), unrolled.
            for di in range(2):
                for dj in range(2):
                    s = np.int64(child_s[2 * i + di, 2 * j + dj, 0])
                    sf += phi_int(s) + phi_int(full_total - s)
                    if q_mode:
                        if q_table:
                            q_below += child_q[full_cells, s]
                        else:
                            q_below += below[2 * i + di - below_row, 2 * j + dj, 0]
            sg = 4.0 * phi_full
            n = 4 * full_cells
        elif cells_2d and 2 * i + 1 < rows_c and 2 * j + 1 < cols_c:
            # Four cells of a 2-D grey-level map without mask (the common case), unrolled.
            sf = (
                cell_f[values[2 * i, 2 * j, 0]]
                + cell_f[values[2 * i, 2 * j + 1, 0]]
                + cell_f[values[2 * i + 1, 2 * j, 0]]
                + cell_f[values[2 * i + 1, 2 * j + 1, 0]]
            )
            sg = 4.0 * phi_l
            n = 4
        elif read_children:
            ni = min(2, rows_c - 2 * i)
            nj = min(2, cols_c - 2 * j)
            nk = min(2, deep_c - 2 * k)
            for di in range(ni):
                ii = 2 * i + di
                for dj in range(nj):
                    jj = 2 * j + dj
                    for dk in range(nk):
                        kk = 2 * k + dk
                        if from_cells:
                            if has_mask and not mask[ii, jj, kk]:
                                continue
                            sf += cell_f[values[ii, jj, kk]]
                            sg += phi_l
                        else:
                            s = np.int64(child_s[ii, jj, kk])
                            if has_mask:
                                m = np.int64(child_n[ii, jj, kk])
                            else:
                                m = (
                                    np.int64(extent(ii, child_size[0], shape[0]))
                                    * extent(jj, child_size[1], shape[1])
                                    * extent(kk, child_size[2], shape[2])
                                )
                            t = levels * m
                            sf += phi_int(s) + phi_int(t - s)
                            sg += phi_int(t)
                            if q_mode:
                                if q_table:
                                    q_below += child_q[m, s]
                                else:
                                    q_below += below[ii - below_row, jj, kk]
        if has_mask:
            n = np.int64(node_nn[i, j, k])
        elif n == 0:
            n = np.int64(extent(i, size[0], shape[0])) * extent(j, size[1], shape[1]) * extent(k, size[2], shape[2])
        s = np.int64(node_s[i, j, k])
        t = levels * n
        a, b = finish(sf, sg, phi_int(s) + phi_int(t - s), phi_int(t), n, levels, unit, neg_log_unit, tolerance)
        if mode == GATHER_AB:
            out_a[position] = a
            out_b[position] = b
            continue
        if q_mode:
            value = a - b * inverse + q_below
            if mode == GATHER_Q:
                out_a[position] = value if value > 0.0 else 0.0
                continue
            out_a[position - out_offset] = value if value > 0.0 else 0.0
        elif out_a.size:
            out_a[position] = a
            out_b[position] = b
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    if not gathering:
        sums[chunk, 0] = total_a + comp_a
        sums[chunk, 1] = total_b + comp_b


def label_nodes(
    child_c,
    node_c,
    from_cells,
    unit,
    neg_log_unit,
    tolerance,
    mode,
    flat,
    beta,
    below,
    out_a,
    out_b,
    sums,
    chunk,
    start,
    stop,
):
    """As :func:`binary_nodes` for a level of a label map (class counts ``(K, ...)``, 4 axes;
    a cell has ``f = g = 0``, so the level above the cells reads only its own counts)."""
    n_classes, cols, deep = node_c.shape[0], node_c.shape[2], node_c.shape[3]
    rows_c, cols_c, deep_c = child_c.shape[1], child_c.shape[2], child_c.shape[3]
    inverse = 1.0 / beta
    total_a = comp_a = total_b = comp_b = 0.0
    index = start
    if mode == GATHER_AB and start < stop:
        index = flat[start]
    i = index // (cols * deep)
    j = (index // deep) % cols
    k = index % deep - 1
    for position in range(start, stop):
        if mode == GATHER_AB:
            index = flat[position]
            i = index // (cols * deep)
            j = (index // deep) % cols
            k = index % deep
        else:
            k += 1
            if k == deep:
                k = 0
                j += 1
                if j == cols:
                    j = 0
                    i += 1
        sf = 0.0
        sg = 0.0
        q_below = 0.0
        if not from_cells:
            ni = min(2, rows_c - 2 * i)
            nj = min(2, cols_c - 2 * j)
            nk = min(2, deep_c - 2 * k)
            for di in range(ni):
                ii = 2 * i + di
                for dj in range(nj):
                    jj = 2 * j + dj
                    for dk in range(nk):
                        kk = 2 * k + dk
                        m = 0
                        for y in range(n_classes):
                            c = np.int64(child_c[y, ii, jj, kk])
                            sf += phi_int(c)
                            m += c
                        sg += phi_int(m)
                        if mode == Q_VALUES:
                            q_below += below[ii, jj, kk]
        ft = 0.0
        n = 0
        for y in range(n_classes):
            c = np.int64(node_c[y, i, j, k])
            ft += phi_int(c)
            n += c
        a, b = finish(sf, sg, ft, phi_int(n), n, 1, unit, neg_log_unit, tolerance)
        if mode == GATHER_AB:
            out_a[position] = a
            out_b[position] = b
            continue
        if mode == Q_VALUES:
            value = a - b * inverse + q_below
            out_a[position] = value if value > 0.0 else 0.0
        elif out_a.size:
            out_a[position] = a
            out_b[position] = b
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    if mode != GATHER_AB:
        sums[chunk, 0] = total_a + comp_a
        sums[chunk, 1] = total_b + comp_b


# -- binary 2-D maps without mask: the three levels above the cells in one pass ----------------
def pattern_index(s00, s01, s10, s11):
    """The index ``125 s00 + 25 s01 + 5 s10 + s11`` of a node of level ``depth - 2`` whose
    four children are whole 2 x 2 blocks of a binary map (sums ``0 .. 4``, C order)."""
    return 125 * s00 + 25 * s01 + 5 * s10 + s11


def pattern_tables(q_cells, unit, neg_log_unit, tolerance, beta, out_a, out_b, out_q):
    """``a``, ``b`` and ``Q`` of a whole node of level ``depth - 2`` of a binary map (16
    cells) for each of the 625 :func:`pattern_index` of its children's sums, computed as
    :func:`binary_nodes` computes them (same terms, same order: the same bits);
    ``q_cells[4, s]`` is the ``Q`` of a child of sum ``s``."""
    inverse = 1.0 / beta
    phi_4 = phi_int(4)
    for s00 in range(5):
        for s01 in range(5):
            for s10 in range(5):
                for s11 in range(5):
                    sf = 0.0
                    q_below = 0.0
                    for s in (s00, s01, s10, s11):
                        sf += phi_int(s) + phi_int(4 - s)
                        q_below += q_cells[4, s]
                    total = s00 + s01 + s10 + s11
                    a, b = finish(
                        sf,
                        4.0 * phi_4,
                        phi_int(total) + phi_int(16 - total),
                        phi_int(16),
                        16,
                        1,
                        unit,
                        neg_log_unit,
                        tolerance,
                    )
                    index = pattern_index(s00, s01, s10, s11)
                    out_a[index] = a
                    out_b[index] = b
                    value = a - b * inverse + q_below
                    out_q[index] = value if value > 0.0 else 0.0


def binary_bottom_2d(
    values, words, s1, pairs, s2, s3, hist, patterns, part_sums, unit, neg_log_unit, tolerance, chunk, start, stop
):
    """Rows ``start .. stop - 1`` of level ``depth - 3`` of a binary 2-D map without mask,
    with the two levels below it, in one pass over the cells (four rows at a time).

    ``s1``, ``s2``, ``s3``: the sums of levels ``depth - 1``, ``depth - 2``, ``depth - 3``.
    A whole node of level ``depth - 2`` (16 cells) is counted in ``patterns[j & 1, index]``
    by the :func:`pattern_index` of its children (two histograms, so that runs of one
    pattern do not wait on one counter); of any other, the children are counted in
    ``hist[n, s]`` and its own ``a``, ``b`` added to ``part_sums[chunk]`` (compensated).

    When the width is a multiple of 4, ``words`` is ``values`` seen as ``uint32`` (four
    cells a word) and ``pairs`` is ``s1`` seen as ``uint16``; else both are empty. Then the
    sums of a whole node are taken four cells at a time within the words (cells are 0 or 1,
    so no byte of a sum carries into the next): about a third of the time of 16 byte loads.
    """
    rows, cols = values.shape
    rows1, cols1 = s1.shape
    rows2, cols2 = s2.shape
    total_a = comp_a = total_b = comp_b = 0.0
    for i3 in range(start, stop):
        for i2 in range(2 * i3, min(2 * i3 + 2, rows2)):
            whole_row = 4 * i2 + 4 <= rows
            whole_cols = cols // 4 if whole_row else 0
            if whole_row:
                r0 = values[4 * i2]
                r1 = values[4 * i2 + 1]
                r2 = values[4 * i2 + 2]
                r3 = values[4 * i2 + 3]
                t0 = s1[2 * i2]
                t1 = s1[2 * i2 + 1]
                u = s2[i2]
                if words.shape[1] > 0:
                    w0 = words[4 * i2]
                    w1 = words[4 * i2 + 1]
                    w2 = words[4 * i2 + 2]
                    w3 = words[4 * i2 + 3]
                    p0 = pairs[2 * i2]
                    p1 = pairs[2 * i2 + 1]
                    # Two loops: the sums without the histogram (a loop of word arithmetic
                    # the compiler vectorises), then the histogram from the pairs written.
                    for j2 in range(whole_cols):
                        x = w0[j2] + w1[j2]  # bytes: the column sums of the two upper rows
                        y = w2[j2] + w3[j2]
                        x = (x + (x >> 8)) & 0x00FF00FF  # 16-bit lanes: s00 low, s01 high
                        y = (y + (y >> 8)) & 0x00FF00FF
                        p0[j2] = (x | (x >> 8)) & 0xFFFF  # bytes s00, s01 (little-endian)
                        p1[j2] = (y | (y >> 8)) & 0xFFFF
                        x += y
                        u[j2] = (x + (x >> 16)) & 0xFF
                    for j2 in range(whole_cols):
                        upper = np.int64(p0[j2])
                        lower = np.int64(p1[j2])
                        index = 125 * (upper & 0xFF) + 25 * (upper >> 8) + 5 * (lower & 0xFF) + (lower >> 8)
                        patterns[j2 & 1, index] += 1
                    whole_cols_done = whole_cols
                else:
                    whole_cols_done = 0
                for j2 in range(whole_cols_done, whole_cols):
                    c = 4 * j2
                    s00 = np.int64(r0[c]) + r0[c + 1] + r1[c] + r1[c + 1]
                    s01 = np.int64(r0[c + 2]) + r0[c + 3] + r1[c + 2] + r1[c + 3]
                    s10 = np.int64(r2[c]) + r2[c + 1] + r3[c] + r3[c + 1]
                    s11 = np.int64(r2[c + 2]) + r2[c + 3] + r3[c + 2] + r3[c + 3]
                    t0[2 * j2] = s00
                    t0[2 * j2 + 1] = s01
                    t1[2 * j2] = s10
                    t1[2 * j2 + 1] = s11
                    u[j2] = s00 + s01 + s10 + s11
                    patterns[j2 & 1, pattern_index(s00, s01, s10, s11)] += 1
            for j2 in range(whole_cols, cols2):
                # A node at the grid's edge: its children one by one, as binary_nodes does.
                sf = 0.0
                sg = 0.0
                total = 0
                n = 0
                for di in range(min(2, rows1 - 2 * i2)):
                    i1 = 2 * i2 + di
                    for dj in range(min(2, cols1 - 2 * j2)):
                        j1 = 2 * j2 + dj
                        s = 0
                        m = 0
                        for ei in range(min(2, rows - 2 * i1)):
                            for ej in range(min(2, cols - 2 * j1)):
                                s += np.int64(values[2 * i1 + ei, 2 * j1 + ej])
                                m += 1
                        s1[i1, j1] = s
                        hist[m, s] += 1
                        sf += phi_int(s) + phi_int(m - s)
                        sg += phi_int(m)
                        total += s
                        n += m
                s2[i2, j2] = total
                a, b = finish(
                    sf, sg, phi_int(total) + phi_int(n - total), phi_int(n), n, 1, unit, neg_log_unit, tolerance
                )
                total_a, comp_a = neumaier_add(total_a, comp_a, a)
                total_b, comp_b = neumaier_add(total_b, comp_b, b)
        for j3 in range(s3.shape[1]):
            total = 0
            for i2 in range(2 * i3, min(2 * i3 + 2, rows2)):
                for j2 in range(2 * j3, min(2 * j3 + 2, cols2)):
                    total += np.int64(s2[i2, j2])
            s3[i3, j3] = total
    part_sums[chunk, 0] = total_a + comp_a
    part_sums[chunk, 1] = total_b + comp_b


def binary_q3_2d(
    s1,
    s2,
    s3,
    q_cells,
    q_patterns,
    shape,
    beta,
    unit,
    neg_log_unit,
    tolerance,
    flat,
    out_q,
    out_offset,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of the nodes at positions ``start .. stop - 1`` of level ``depth - 3`` of a
    binary 2-D map without mask, from the sums of the three levels above the cells.

    Positions are C-order indices of the level (``flat`` empty: position ``p`` is written at
    ``out_q[p - out_offset]``, so that the level can be computed a slab at a time, and
    ``sums[chunk]`` gets the compensated sums of their ``a`` and ``b``) or entries of
    ``flat`` (written at ``out_q[p]``). A whole child (16 cells) has its ``Q`` from
    ``q_patterns`` (:func:`pattern_tables`), any other is computed from its children (``Q``
    of a child of ``m`` cells and sum ``s``: ``q_cells[m, s]``), as :func:`binary_nodes`
    computes them (same terms, same order)."""
    rows, cols = shape[0], shape[1]
    rows1, cols1 = s1.shape
    rows2, cols2 = s2.shape
    cols3 = s3.shape[1]
    gathering = flat.size > 0
    inverse = 1.0 / beta
    phi_16 = phi_int(16)
    total_a = comp_a = total_b = comp_b = 0.0
    i3 = start // cols3
    j3 = start % cols3 - 1
    for position in range(start, stop):
        if gathering:
            index = flat[position]
            i3 = index // cols3
            j3 = index - i3 * cols3
        else:
            j3 += 1
            if j3 == cols3:
                j3 = 0
                i3 += 1
        sf = 0.0
        sg = 0.0
        q_below = 0.0
        if 8 * i3 + 8 <= rows and 8 * j3 + 8 <= cols:
            for di in range(2):
                i2 = 2 * i3 + di
                for dj in range(2):
                    j2 = 2 * j3 + dj
                    s = np.int64(s2[i2, j2])
                    sf += phi_int(s) + phi_int(16 - s)
                    q_below += q_patterns[
                        pattern_index(
                            np.int64(s1[2 * i2, 2 * j2]),
                            np.int64(s1[2 * i2, 2 * j2 + 1]),
                            np.int64(s1[2 * i2 + 1, 2 * j2]),
                            np.int64(s1[2 * i2 + 1, 2 * j2 + 1]),
                        )
                    ]
            sg = 4.0 * phi_16
            n = 64
        else:
            n = 0
            for di in range(min(2, rows2 - 2 * i3)):
                i2 = 2 * i3 + di
                for dj in range(min(2, cols2 - 2 * j3)):
                    j2 = 2 * j3 + dj
                    m2 = np.int64(extent(i2, 4, rows)) * extent(j2, 4, cols)
                    s = np.int64(s2[i2, j2])
                    sf += phi_int(s) + phi_int(m2 - s)
                    sg += phi_int(m2)
                    n += m2
                    # This child's own a, b and Q from its children.
                    cf = 0.0
                    cg = 0.0
                    cq = 0.0
                    for ei in range(min(2, rows1 - 2 * i2)):
                        i1 = 2 * i2 + ei
                        for ej in range(min(2, cols1 - 2 * j2)):
                            j1 = 2 * j2 + ej
                            m1 = np.int64(extent(i1, 2, rows)) * extent(j1, 2, cols)
                            c = np.int64(s1[i1, j1])
                            cf += phi_int(c) + phi_int(m1 - c)
                            cg += phi_int(m1)
                            cq += q_cells[m1, c]
                    if m2 == 16:
                        cg = 4.0 * phi_int(4)
                    a, b = finish(
                        cf, cg, phi_int(s) + phi_int(m2 - s), phi_int(m2), m2, 1, unit, neg_log_unit, tolerance
                    )
                    value = a - b * inverse + cq
                    q_below += value if value > 0.0 else 0.0
        s = np.int64(s3[i3, j3])
        a, b = finish(sf, sg, phi_int(s) + phi_int(n - s), phi_int(n), n, 1, unit, neg_log_unit, tolerance)
        value = a - b * inverse + q_below
        if gathering:
            out_q[position] = value if value > 0.0 else 0.0
            continue
        out_q[position - out_offset] = value if value > 0.0 else 0.0
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    if not gathering:
        sums[chunk, 0] = total_a + comp_a
        sums[chunk, 1] = total_b + comp_b


def binary_q3_rows_2d(
    s1,
    s2,
    s3,
    q_cells,
    q_patterns,
    shape,
    beta,
    unit,
    neg_log_unit,
    tolerance,
    out_q,
    out_offset,
    sums,
    chunk,
    start,
    stop,
):
    """:func:`binary_q3_2d` of positions ``start .. stop - 1`` of level ``depth - 3``
    (written at ``out_q[p - out_offset]``, the compensated sums of their ``a`` and ``b`` into
    ``sums[chunk]``), the same values: a run of whole nodes (64 cells) of one row is read
    through row views of the three levels of sums (about 1.6 times faster than indexing
    the 2-D arrays node by node), any other node by :func:`binary_q3_2d` itself."""
    rows, cols = shape[0], shape[1]
    cols3 = s3.shape[1]
    whole_cols = cols // 8
    inverse = 1.0 / beta
    phi_16 = phi_int(16)
    phi_64 = phi_int(64)
    no_flat = np.zeros(0, dtype=np.int64)
    edge = np.zeros((1, 2))
    total_a = comp_a = total_b = comp_b = 0.0
    position = start
    while position < stop:
        i3 = position // cols3
        j3 = position - i3 * cols3
        row_end = min(stop, (i3 + 1) * cols3)
        whole_end = min(row_end, i3 * cols3 + whole_cols) if 8 * i3 + 8 <= rows else position
        if position < whole_end:
            r0 = s1[4 * i3]
            r1 = s1[4 * i3 + 1]
            r2 = s1[4 * i3 + 2]
            r3 = s1[4 * i3 + 3]
            u0 = s2[2 * i3]
            u1 = s2[2 * i3 + 1]
            t3 = s3[i3]
            base = i3 * cols3 - out_offset
            for j in range(j3, whole_end - i3 * cols3):
                j1 = 4 * j
                # The children in C order, as binary_q3_2d sums them.
                s = np.int64(u0[2 * j])
                sf = phi_int(s) + phi_int(16 - s)
                q_below = q_patterns[
                    pattern_index(np.int64(r0[j1]), np.int64(r0[j1 + 1]), np.int64(r1[j1]), np.int64(r1[j1 + 1]))
                ]
                s = np.int64(u0[2 * j + 1])
                sf += phi_int(s) + phi_int(16 - s)
                q_below += q_patterns[
                    pattern_index(
                        np.int64(r0[j1 + 2]), np.int64(r0[j1 + 3]), np.int64(r1[j1 + 2]), np.int64(r1[j1 + 3])
                    )
                ]
                s = np.int64(u1[2 * j])
                sf += phi_int(s) + phi_int(16 - s)
                q_below += q_patterns[
                    pattern_index(np.int64(r2[j1]), np.int64(r2[j1 + 1]), np.int64(r3[j1]), np.int64(r3[j1 + 1]))
                ]
                s = np.int64(u1[2 * j + 1])
                sf += phi_int(s) + phi_int(16 - s)
                q_below += q_patterns[
                    pattern_index(
                        np.int64(r2[j1 + 2]), np.int64(r2[j1 + 3]), np.int64(r3[j1 + 2]), np.int64(r3[j1 + 3])
                    )
                ]
                s = np.int64(t3[j])
                a, b = finish(
                    sf, 4.0 * phi_16, phi_int(s) + phi_int(64 - s), phi_64, 64, 1, unit, neg_log_unit, tolerance
                )
                value = a - b * inverse + q_below
                out_q[base + j] = value if value > 0.0 else 0.0
                total_a, comp_a = neumaier_add(total_a, comp_a, a)
                total_b, comp_b = neumaier_add(total_b, comp_b, b)
            position = whole_end
            continue
        # The nodes at the grid's edge up to the end of the row (or of the range).
        binary_q3_2d(
            s1,
            s2,
            s3,
            q_cells,
            q_patterns,
            shape,
            beta,
            unit,
            neg_log_unit,
            tolerance,
            no_flat,
            out_q,
            out_offset,
            edge,
            0,
            position,
            row_end,
        )
        total_a, comp_a = neumaier_add(total_a, comp_a, edge[0, 0])
        total_b, comp_b = neumaier_add(total_b, comp_b, edge[0, 1])
        position = row_end
    sums[chunk, 0] = total_a + comp_a
    sums[chunk, 1] = total_b + comp_b


def lookup_at_2d(flat, node_s, table, size, shape, out):
    """``table[n, S]`` of the nodes at C-order indices ``flat`` of a level of a 2-D map
    without mask (``n`` cells of side-``size`` nodes, sums ``S`` in ``node_s``) into ``out``.
    The row of a node is divided out only when it leaves the row of the one before (sorted
    indices: once a row)."""
    rows, cols = shape[0], shape[1]
    node_cols = node_s.shape[1]
    i = 0
    row_start = 0
    for p in range(flat.shape[0]):
        index = flat[p]
        if index < row_start or index >= row_start + node_cols:
            i = index // node_cols
            row_start = i * node_cols
        j = index - row_start
        n = extent(i, size, rows) * extent(j, size, cols)
        out[p] = table[n, node_s[i, j]]


def binary_q2_at_2d(flat, s1, s2, shape, q_cells, q_patterns, beta, unit, neg_log_unit, tolerance, out):
    """``Q > 0`` of the nodes at C-order indices ``flat`` of level ``depth - 2`` of a binary
    2-D map without mask: a whole node by its children's pattern (``q_patterns``), any
    other from its children (``Q`` of a child of ``m`` cells and sum ``s``:
    ``q_cells[m, s]``), as :func:`binary_q3_2d` computes its children."""
    rows, cols = shape[0], shape[1]
    rows1, cols1 = s1.shape
    cols2 = s2.shape[1]
    inverse = 1.0 / beta
    i2 = 0
    row_start = 0
    for p in range(flat.shape[0]):
        index = flat[p]
        if index < row_start or index >= row_start + cols2:  # a new row: divided out once
            i2 = index // cols2
            row_start = i2 * cols2
        j2 = index - row_start
        if 4 * i2 + 4 <= rows and 4 * j2 + 4 <= cols:
            value = q_patterns[
                pattern_index(
                    np.int64(s1[2 * i2, 2 * j2]),
                    np.int64(s1[2 * i2, 2 * j2 + 1]),
                    np.int64(s1[2 * i2 + 1, 2 * j2]),
                    np.int64(s1[2 * i2 + 1, 2 * j2 + 1]),
                )
            ]
            out[p] = value > 0.0
            continue
        m2 = np.int64(extent(i2, 4, rows)) * extent(j2, 4, cols)
        s = np.int64(s2[i2, j2])
        cf = 0.0
        cg = 0.0
        cq = 0.0
        for ei in range(min(2, rows1 - 2 * i2)):
            i1 = 2 * i2 + ei
            for ej in range(min(2, cols1 - 2 * j2)):
                j1 = 2 * j2 + ej
                m1 = np.int64(extent(i1, 2, rows)) * extent(j1, 2, cols)
                c = np.int64(s1[i1, j1])
                cf += phi_int(c) + phi_int(m1 - c)
                cg += phi_int(m1)
                cq += q_cells[m1, c]
        if m2 == 16:
            cg = 4.0 * phi_int(4)
        a, b = finish(cf, cg, phi_int(s) + phi_int(m2 - s), phi_int(m2), m2, 1, unit, neg_log_unit, tolerance)
        value = a - b * inverse + cq
        out[p] = value > 0.0


def binary_q_2d(
    child_s,
    node_s,
    below,
    below_row,
    size,
    levels,
    shape,
    beta,
    unit,
    neg_log_unit,
    tolerance,
    out_q,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of rows ``start .. stop - 1`` of a level of a binary (``L``-level) 2-D map
    without mask, above the level over the cells (nodes of side ``size`` cells; ``below``
    the ``Q`` of the level below, or a slab of it whose row 0 is row ``below_row``), as
    :func:`binary_nodes` computes it in Q_VALUES mode (same terms, same order), with 2-D
    indexing. ``sums[chunk]`` gets the compensated sums of the rows' ``a`` and ``b``."""
    rows, cols = shape[0], shape[1]
    rows_c, cols_c = child_s.shape
    half = size // 2
    whole = levels * half * half
    phi_whole = phi_int(whole)
    inverse = 1.0 / beta
    total_a = comp_a = total_b = comp_b = 0.0
    whole_cols = cols // size
    n_whole = 4 * half * half
    t_whole = levels * n_whole
    phi_t_whole = phi_int(t_whole)
    # A whole node's finish() with its constants hoisted, as in grey_q_bottom_2d (the same
    # bits): its b is the same for every whole node, never zeroed when it exceeds the
    # tolerance of the largest scale_b.
    sg_whole = 4.0 * phi_whole
    big_whole = levels * n_whole * neg_log_unit
    b_raw = phi_t_whole - sg_whole
    hoisted = b_raw > tolerance * (3.0 * big_whole - 0.0 - sg_whole - phi_t_whole)
    b_whole = b_raw * unit * BITS_PER_NAT
    for i in range(start, stop):
        whole_row = (i + 1) * size <= rows
        first_edge = 0
        if whole_row:
            # The whole nodes of the row through row views (about 1.6 times faster than
            # indexing the 2-D arrays node by node); the same terms in the same order.
            c0 = child_s[2 * i]
            c1 = child_s[2 * i + 1]
            q0 = below[2 * i - below_row]
            q1 = below[2 * i + 1 - below_row]
            node_row = node_s[i]
            out_row = out_q[i]
            for j in range(whole_cols):
                s = np.int64(c0[2 * j])
                sf = phi_int(s) + phi_int(whole - s)
                q_below = q0[2 * j]
                s = np.int64(c0[2 * j + 1])
                sf += phi_int(s) + phi_int(whole - s)
                q_below += q0[2 * j + 1]
                s = np.int64(c1[2 * j])
                sf += phi_int(s) + phi_int(whole - s)
                q_below += q1[2 * j]
                s = np.int64(c1[2 * j + 1])
                sf += phi_int(s) + phi_int(whole - s)
                q_below += q1[2 * j + 1]
                s = np.int64(node_row[j])
                ft = phi_int(s) + phi_int(t_whole - s)
                if hoisted:
                    a = (sf - sg_whole) - (ft - phi_t_whole)
                    scale_b = 3.0 * big_whole - sf - sg_whole - phi_t_whole
                    a = a * unit * BITS_PER_NAT if a > tolerance * (scale_b + big_whole - ft) else 0.0
                    b = b_whole
                else:
                    a, b = finish(sf, sg_whole, ft, phi_t_whole, n_whole, levels, unit, neg_log_unit, tolerance)
                value = a - b * inverse + q_below
                out_row[j] = value if value > 0.0 else 0.0
                total_a, comp_a = neumaier_add(total_a, comp_a, a)
                total_b, comp_b = neumaier_add(total_b, comp_b, b)
            first_edge = whole_cols
        for j in range(first_edge, node_s.shape[1]):
            sf = 0.0
            sg = 0.0
            q_below = 0.0
            for di in range(min(2, rows_c - 2 * i)):
                ii = 2 * i + di
                for dj in range(min(2, cols_c - 2 * j)):
                    jj = 2 * j + dj
                    s = np.int64(child_s[ii, jj])
                    m = levels * np.int64(extent(ii, half, rows)) * extent(jj, half, cols)
                    sf += phi_int(s) + phi_int(m - s)
                    sg += phi_int(m)
                    q_below += below[ii - below_row, jj]
            n = np.int64(extent(i, size, rows)) * extent(j, size, cols)
            s = np.int64(node_s[i, j])
            t = levels * n
            a, b = finish(sf, sg, phi_int(s) + phi_int(t - s), phi_int(t), n, levels, unit, neg_log_unit, tolerance)
            value = a - b * inverse + q_below
            out_q[i, j] = value if value > 0.0 else 0.0
            total_a, comp_a = neumaier_add(total_a, comp_a, a)
            total_b, comp_b = neumaier_add(total_b, comp_b, b)
    sums[chunk, 0] = total_a + comp_a
    sums[chunk, 1] = total_b + comp_b


# -- grey-level 2-D maps without mask: the two levels above the cells in one pass -------------
def grey_q_bottom_2d(
    values,
    s1,
    s2,
    cell_f,
    levels,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q2,
    out_mask1,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of rows ``start .. stop - 1`` of level ``depth - 2`` of an ``L``-level 2-D map
    without mask, with the ``Q`` of their children (level ``depth - 1``) computed on the way
    from the cells and kept only as ``out_mask1 = Q > 0``.

    ``s1``, ``s2``: the sums of levels ``depth - 1`` and ``depth - 2``; ``cell_f[v]`` the
    ``f`` of a cell of value ``v``. The terms are those of :func:`binary_nodes` in
    Q_VALUES mode, in the same order (the same bits). ``sums[chunk]`` gets the compensated
    sums of ``a`` and ``b`` of level ``depth - 1`` (entries 0, 1) and ``depth - 2`` (2, 3)."""
    rows, cols = values.shape
    rows1, cols1 = s1.shape
    inverse = 1.0 / beta
    phi_l = phi_int(levels)
    full = 4 * levels
    phi_full = phi_int(full)
    # phi(s) + phi(4 L - s) of a whole child of sum s (the same bits as computed inline).
    f_full = np.empty(full + 1)
    for v in range(full + 1):
        f_full[v] = phi_int(v) + phi_int(full - v)
    a1 = c1 = b1 = d1 = 0.0
    a2 = c2 = b2 = d2 = 0.0
    sg_whole = 4.0 * phi_l
    sg2_whole = 4.0 * phi_full
    t2_whole = 16 * levels
    phi_t2_whole = phi_int(t2_whole)
    whole_cols = cols // 4
    # A whole child's finish() with its constants hoisted, the same operations in the same
    # order (the same bits), its a-test a select, not a branch (measured: the bottom pass of
    # an 8192^2 256-level map 15% faster). Its b = g_t - sum g_c is the same for every whole
    # child and never zeroed when it exceeds the tolerance of the largest scale_b (sf >= 0
    # and rounding is monotone, so every child's scale_b is at most that one); else the
    # plain finish().
    big_whole = levels * 4 * neg_log_unit
    b_raw = phi_full - sg_whole
    hoisted = b_raw > tolerance * (3.0 * big_whole - 0.0 - sg_whole - phi_full)
    b_whole = b_raw * unit * BITS_PER_NAT
    for i2 in range(start, stop):
        first = 0
        if 4 * i2 + 4 <= rows:
            # Whole nodes: their children whole too, the same terms without the cut blocks'
            # loops and tests (one straight run of the four children of a node).
            first = whole_cols
            for j2 in range(whole_cols):
                sf2 = 0.0
                q_below = 0.0
                local_a = 0.0
                local_b = 0.0
                for di in range(2):
                    i1 = 2 * i2 + di
                    upper = values[2 * i1]
                    lower = values[2 * i1 + 1]
                    for dj in range(2):
                        j1 = 2 * j2 + dj
                        sf = (
                            cell_f[upper[2 * j1]]
                            + cell_f[upper[2 * j1 + 1]]
                            + cell_f[lower[2 * j1]]
                            + cell_f[lower[2 * j1 + 1]]
                        )
                        fs = f_full[np.int64(s1[i1, j1])]
                        if hoisted:
                            a = (sf - sg_whole) - (fs - phi_full)
                            scale_b = 3.0 * big_whole - sf - sg_whole - phi_full
                            a = a * unit * BITS_PER_NAT if a > tolerance * (scale_b + big_whole - fs) else 0.0
                            b = b_whole
                        else:
                            a, b = finish(sf, sg_whole, fs, phi_full, 4, levels, unit, neg_log_unit, tolerance)
                        value = a - b * inverse
                        q1 = value if value > 0.0 else 0.0
                        out_mask1[i1, j1] = q1 > 0.0
                        local_a += a
                        local_b += b
                        sf2 += fs
                        q_below += q1
                a1, c1 = neumaier_add(a1, c1, local_a)
                b1, d1 = neumaier_add(b1, d1, local_b)
                s = np.int64(s2[i2, j2])
                a, b = finish(
                    sf2,
                    sg2_whole,
                    phi_int(s) + phi_int(t2_whole - s),
                    phi_t2_whole,
                    16,
                    levels,
                    unit,
                    neg_log_unit,
                    tolerance,
                )
                value = a - b * inverse + q_below
                out_q2[i2, j2] = value if value > 0.0 else 0.0
                a2, c2 = neumaier_add(a2, c2, a)
                b2, d2 = neumaier_add(b2, d2, b)
        for j2 in range(first, out_q2.shape[1]):
            sf2 = 0.0
            sg2 = 0.0
            q_below = 0.0
            n2 = 0
            whole2 = 4 * i2 + 4 <= rows and 4 * j2 + 4 <= cols
            local_a = 0.0  # the children's a and b, summed here (four non-negative terms)
            local_b = 0.0
            for di in range(min(2, rows1 - 2 * i2)):
                i1 = 2 * i2 + di
                for dj in range(min(2, cols1 - 2 * j2)):
                    j1 = 2 * j2 + dj
                    if 2 * i1 + 1 < rows and 2 * j1 + 1 < cols:
                        sf = (
                            cell_f[values[2 * i1, 2 * j1]]
                            + cell_f[values[2 * i1, 2 * j1 + 1]]
                            + cell_f[values[2 * i1 + 1, 2 * j1]]
                            + cell_f[values[2 * i1 + 1, 2 * j1 + 1]]
                        )
                        sg = 4.0 * phi_l
                        m = 4
                    else:
                        sf = 0.0
                        sg = 0.0
                        m = 0
                        for ei in range(min(2, rows - 2 * i1)):
                            for ej in range(min(2, cols - 2 * j1)):
                                sf += cell_f[values[2 * i1 + ei, 2 * j1 + ej]]
                                sg += phi_l
                                m += 1
                    s = np.int64(s1[i1, j1])
                    t = levels * m
                    if m == 4:
                        fs = f_full[s]
                        gs = phi_full
                    else:
                        fs = phi_int(s) + phi_int(t - s)
                        gs = phi_int(t)
                    a, b = finish(sf, sg, fs, gs, m, levels, unit, neg_log_unit, tolerance)
                    value = a - b * inverse
                    q1 = value if value > 0.0 else 0.0
                    out_mask1[i1, j1] = q1 > 0.0
                    local_a += a
                    local_b += b
                    sf2 += fs
                    if not whole2:
                        sg2 += gs
                    n2 += m
                    q_below += q1
            a1, c1 = neumaier_add(a1, c1, local_a)
            b1, d1 = neumaier_add(b1, d1, local_b)
            if whole2:
                sg2 = 4.0 * phi_full
            s = np.int64(s2[i2, j2])
            t = levels * n2
            a, b = finish(sf2, sg2, phi_int(s) + phi_int(t - s), phi_int(t), n2, levels, unit, neg_log_unit, tolerance)
            value = a - b * inverse + q_below
            out_q2[i2, j2] = value if value > 0.0 else 0.0
            a2, c2 = neumaier_add(a2, c2, a)
            b2, d2 = neumaier_add(b2, d2, b)
    sums[chunk, 0] = a1 + c1
    sums[chunk, 1] = b1 + d1
    sums[chunk, 2] = a2 + c2
    sums[chunk, 3] = b2 + d2


def grey_q_bottom_2d_parallel(
    values, s1, s2, cell_f, levels, unit, neg_log_unit, tolerance, beta, out_q2, out_mask1, sums
):
    """:func:`grey_q_bottom_2d` over all rows of level ``depth - 2`` in ``sums.shape[0]`` pieces."""
    rows = out_q2.shape[0]
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        grey_q_bottom_2d(
            values,
            s1,
            s2,
            cell_f,
            levels,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q2,
            out_mask1,
            sums,
            np.int64(chunk),  # prange gives uint64: the serial call's int64 specialisation
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


# -- label maps in 2-D without mask ---------------------------------------------------------------
def cell_labels_2d(labels, out_c, out_key, start, stop):
    """Rows ``start .. stop - 1`` of the level above the cells of a 1-D or 2-D label map
    (seen as 2-D) with every cell weighted: ``out_c[y, i, j]`` the cells of class ``y`` of
    every 2 x 2 block, and ``out_key[i, j]`` its partition's index ``17 m + sum_y c_y^2``
    (:func:`label_block_tables`; ``m`` its cells), unless ``out_key`` is empty. Class by
    class over a row of blocks, each count a sum of comparisons (a loop the compiler
    vectorises), not one scattered increment a cell."""
    rows, cols = labels.shape
    n_classes = out_c.shape[0]
    width = out_c.shape[2]
    pairs = cols // 2
    keys = out_key.shape[0] > 0
    key = np.empty(width, dtype=np.int32)
    for i in range(start, stop):
        upper = labels[2 * i]
        two_rows = 2 * i + 1 < rows
        lower = labels[2 * i + 1] if two_rows else labels[2 * i]
        key[:] = 0
        for y in range(n_classes):
            row = out_c[y, i]
            if two_rows:
                for j in range(pairs):
                    row[j] = (
                        np.uint8(upper[2 * j] == y)
                        + np.uint8(upper[2 * j + 1] == y)
                        + np.uint8(lower[2 * j] == y)
                        + np.uint8(lower[2 * j + 1] == y)
                    )
                if width > pairs:
                    row[pairs] = np.uint8(upper[cols - 1] == y) + np.uint8(lower[cols - 1] == y)
            else:
                for j in range(pairs):
                    row[j] = np.uint8(upper[2 * j] == y) + np.uint8(upper[2 * j + 1] == y)
                if width > pairs:
                    row[pairs] = np.uint8(upper[cols - 1] == y)
            if keys:
                for j in range(width):
                    c = np.int32(row[j])
                    key[j] += 17 * c + c * c
        if keys:
            for j in range(width):
                out_key[i, j] = key[j]


#: A node's tree sizes (:func:`label_q_bottom_2d`) as one integer: its interior nodes times
#: this plus its leaves (fewer than ``2**32`` leaves; the sum of two sizes is that of both).
TREE_INTERIOR = 1 << 32
#: Largest number of classes of a label map whose two lowest levels of counts
#: :func:`label_keys_2d` takes in one pass (its class counts are the bytes of one int64).
LANE_CLASSES = 8
#: A cell of class ``y < 8`` as one count in byte ``y`` of an int64: the class counts of up to
#: 255 cells are the bytes of the sum of theirs (a global: compiled in as a constant).
CLASS_LANES = np.array([1 << (8 * y) if y < LANE_CLASSES else 0 for y in range(256)], dtype=np.int64)
CLASS_LANES.flags.writeable = False


def label_keys_2d(labels, out_key, out_c2, start, stop):
    """Rows ``start .. stop - 1`` of level ``depth - 2`` of a 1-D or 2-D label map (seen as
    2-D) of at most :data:`LANE_CLASSES` classes with every cell weighted, from its cells in
    one pass: ``out_c2[y, i, j]`` the cells of class ``y`` of every 4 x 4 block, and
    ``out_key`` the partition index ``17 m + sum_y c_y^2`` (:func:`label_block_tables`) of
    every 2 x 2 block below them (rows ``2 start .. 2 stop - 1`` of level ``depth - 1``).

    The class counts of level ``depth - 1`` are not written: a block's partition index is
    ``17 m + m + 2 e`` with ``e`` its pairs of cells of one class (so ``sum_y c_y^2`` without
    counting classes), and the counts of a 4 x 4 block are the bytes of the sum of its cells'
    :data:`CLASS_LANES` (one add a cell, whatever the number of classes)."""
    rows, cols = labels.shape
    rows1, cols1 = out_key.shape[0], out_key.shape[1]
    n_classes = out_c2.shape[0]
    cols2 = out_c2.shape[2]
    whole_cols = cols // 4
    pairs = cols // 2  # whole 2 x 2 blocks in a row of them
    lanes = np.empty(pairs, dtype=np.int64)  # the class counts of a column of two blocks
    block = np.zeros(4, dtype=np.int64)  # the cells of a cut 2 x 2 block
    for i2 in range(start, stop):
        if 4 * i2 + 4 <= rows:
            # A row of whole blocks at a time, a cell's lane a shift (not a table read:
            # the loop then runs on vector registers).
            for half in range(2):
                upper = labels[4 * i2 + 2 * half]
                lower = labels[4 * i2 + 2 * half + 1]
                keys = out_key[2 * i2 + half]
                for j in range(pairs):
                    a = upper[2 * j]
                    b = upper[2 * j + 1]
                    d = lower[2 * j]
                    e = lower[2 * j + 1]
                    same = (
                        np.uint8(a == b)
                        + np.uint8(a == d)
                        + np.uint8(a == e)
                        + np.uint8(b == d)
                        + np.uint8(b == e)
                        + np.uint8(d == e)
                    )
                    keys[j] = 72 + 2 * same
                    lane = (
                        (np.int64(1) << (np.int64(a) << 3))
                        + (np.int64(1) << (np.int64(b) << 3))
                        + (np.int64(1) << (np.int64(d) << 3))
                        + (np.int64(1) << (np.int64(e) << 3))
                    )
                    if half == 0:
                        lanes[j] = lane
                    else:
                        lanes[j] += lane
            for j2 in range(whole_cols):
                word = lanes[2 * j2] + lanes[2 * j2 + 1]
                for y in range(n_classes):
                    out_c2[y, i2, j2] = (word >> (8 * y)) & 255
            first = whole_cols
        else:
            first = 0
        for j2 in range(first, cols2):  # blocks cut by the grid's last rows or columns
            word = np.int64(0)
            for i1 in range(2 * i2, min(2 * i2 + 2, rows1)):
                for j1 in range(2 * j2, min(2 * j2 + 2, cols1)):
                    m = 0
                    same = 0
                    for ii in range(2 * i1, min(2 * i1 + 2, rows)):
                        for jj in range(2 * j1, min(2 * j1 + 2, cols)):
                            v = np.int64(labels[ii, jj])
                            for p in range(m):
                                same += np.int64(block[p] == v)
                            block[m] = v
                            m += 1
                            word += CLASS_LANES[v]
                    out_key[i1, j1] = 18 * m + 2 * same
            for y in range(n_classes):
                out_c2[y, i2, j2] = (word >> (8 * y)) & 255


def label_keys_2d_parallel(labels, out_key, out_c2, chunks):
    """:func:`label_keys_2d` over all rows of level ``depth - 2`` in ``chunks`` pieces."""
    rows = out_c2.shape[1]
    for chunk in numba_prange(chunks):
        label_keys_2d(labels, out_key, out_c2, chunk * rows // chunks, (chunk + 1) * rows // chunks)


#: The class counts ``c >= 2`` (at most two; 0 for none) of every partition of ``m <= 4``
#: cells into classes, by ``(m, sum_y c_y^2)``, which tells the partitions of one ``m`` apart:
#: a node of the level above the cells has its ``a``, ``b`` and ``Q`` from these alone
#: (``phi(0) = phi(1) = 0``).
PARTITIONS_4 = np.array(
    [
        [0, 0, 0, 0],
        [1, 1, 0, 0],
        [2, 4, 2, 0],
        [2, 2, 0, 0],
        [3, 9, 3, 0],
        [3, 5, 2, 0],
        [3, 3, 0, 0],
        [4, 16, 4, 0],
        [4, 10, 3, 0],
        [4, 8, 2, 2],
        [4, 6, 2, 0],
        [4, 4, 0, 0],
    ],
    dtype=np.int64,
)
PARTITIONS_4.flags.writeable = False


def label_block_tables(unit, neg_log_unit, tolerance, beta, out):
    """Per partition of a node of at most 4 cells of a label map (row ``17 m + sum_y
    c_y^2`` of ``out``, shape ``(85, 6)``; :data:`PARTITIONS_4`): its two ``phi`` terms
    (columns 0, 1: as :func:`label_nodes` adds them to its parent's sum, in class order,
    only they are non-zero), ``a``, ``b``, ``Q`` (children the cells) and ``phi(m)``
    (columns 2 to 5), by the same operations as :func:`label_nodes` (the same bits)."""
    inverse = 1.0 / beta
    for r in range(PARTITIONS_4.shape[0]):
        m = PARTITIONS_4[r, 0]
        index = 17 * m + PARTITIONS_4[r, 1]
        first = PHI_TABLE[PARTITIONS_4[r, 2]]
        second = PHI_TABLE[PARTITIONS_4[r, 3]]
        ft = 0.0 + first  # a node's phi sum: its classes' terms in order, zeros included
        ft += second
        a, b = finish(0.0, 0.0, ft, PHI_TABLE[m], m, 1, unit, neg_log_unit, tolerance)
        value = a - b * inverse + 0.0
        out[index, 0] = first
        out[index, 1] = second
        out[index, 2] = a
        out[index, 3] = b
        out[index, 4] = value if value > 0.0 else 0.0
        out[index, 5] = PHI_TABLE[m]


#: The partition indices ``17 m + sum_y c_y^2`` of a whole 2 x 2 block (``m = 4``: classes
#: 1+1+1+1, 2+1+1, 2+2, 3+1, 4), and each one's digit in a whole node's pattern of four.
WHOLE_BLOCK_KEYS = np.array([72, 74, 76, 78, 84], dtype=np.int64)
WHOLE_BLOCK_KEYS.flags.writeable = False
BLOCK_DIGIT = np.zeros(85, dtype=np.int64)
BLOCK_DIGIT[WHOLE_BLOCK_KEYS] = np.arange(5)
BLOCK_DIGIT.flags.writeable = False


def label_bottom_tables(unit, neg_log_unit, tolerance, beta, tables, patterns, pattern_sizes):
    """The tables of :func:`label_q_bottom_2d`: ``tables`` (shape ``(85, 6)``) of
    :func:`label_block_tables`, and by the pattern ``sum_k 5^(3 - k) d_k`` of the digits
    (:data:`BLOCK_DIGIT`) of the four whole children of a node (in the order (0, 0), (0, 1),
    (1, 0), (1, 1)) the node's sums over them, each taken child by child in that order (the
    same bits as the loop over the children): ``patterns[p]`` their ``phi`` terms ``f``
    (two a child), ``g``, ``Q``, ``a``, ``b``, and ``a``, ``b`` of those that split;
    ``pattern_sizes[p]`` the sizes of their trees (see :func:`label_q_bottom_2d`)."""
    label_block_tables(unit, neg_log_unit, tolerance, beta, tables)
    for p in range(625):
        f = 0.0
        g = 0.0
        q = 0.0
        la = 0.0
        lb = 0.0
        ta = 0.0
        tb = 0.0
        tn = 0
        for child in range(4):
            k = WHOLE_BLOCK_KEYS[(p // 5 ** (3 - child)) % 5]
            f += tables[k, 0]
            f += tables[k, 1]
            g += tables[k, 5]
            q += tables[k, 4]
            la += tables[k, 2]
            lb += tables[k, 3]
            if tables[k, 4] > 0.0:
                ta += tables[k, 2]
                tb += tables[k, 3]
                tn += TREE_INTERIOR + 4
            else:
                tn += 1
        patterns[p, 0] = f
        patterns[p, 1] = g
        patterns[p, 2] = q
        patterns[p, 3] = la
        patterns[p, 4] = lb
        patterns[p, 5] = ta
        patterns[p, 6] = tb
        pattern_sizes[p] = tn


def label_q_bottom_2d(
    key1,
    c2,
    tables,
    patterns,
    pattern_sizes,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q2,
    out_mask1,
    out_tree,
    out_sizes,
    out_fg,
    tree_row,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of rows ``start .. stop - 1`` of level ``depth - 2`` of a 2-D label map without
    mask, with the ``Q`` of their children (level ``depth - 1``, whose children are the
    cells) computed on the way and kept only as ``out_mask1 = Q > 0`` (unless it is empty:
    that ``Q`` is a table entry of ``key1``, which a tree may read for its frontier alone).

    ``key1``: the partition index of every node of level ``depth - 1`` (shape ``(rows,
    cols)``, :func:`cell_labels_2d`); ``c2``: the class counts of level ``depth - 2``, shape
    ``(K, rows, cols)``; ``tables``, ``patterns``, ``pattern_sizes``: of
    :func:`label_bottom_tables`. The terms are those of :func:`label_nodes` in Q_VALUES
    mode, in the same order (the same bits): a node of level ``depth - 1`` by its partition
    (:func:`label_block_tables`), its two ``phi`` terms added to its parent's sum one after
    the other; a node of four whole children by their pattern. ``sums[chunk]`` gets the
    compensated sums of ``a`` and ``b`` of level ``depth - 1`` (entries 0, 1) and ``depth -
    2`` (2, 3).

    Unless ``out_tree`` is empty, the tree of every node of level ``depth - 2`` as the Q
    search would make it were the node reached (:func:`label_q_2d` takes them up): the sums
    of ``a`` and ``b`` of its interior nodes (``out_tree[0]``, ``out_tree[1]``; 0 for a
    leaf) and ``out_sizes`` its interior nodes times :data:`TREE_INTERIOR` plus its leaves
    (1 for a leaf), in row ``i - tree_row`` for row ``i`` of the level. Unless ``out_fg`` is
    empty, the same row of ``out_fg[0]``, ``out_fg[1]`` gets every node's own ``phi`` sums
    ``f`` and ``g`` (which its parent's sums take up: :func:`label_q_bottom3_2d`)."""
    n_classes = c2.shape[0]
    rows1, cols1 = key1.shape[0], key1.shape[1]
    cols2 = out_q2.shape[1]
    inverse = 1.0 / beta
    write_mask = out_mask1.shape[0] > 0
    with_tree = out_tree.shape[1] > 0
    with_fg = out_fg.shape[1] > 0
    whole_rows = rows1 // 2
    whole_cols = cols1 // 2
    a1 = e1 = b1 = d1 = 0.0
    a2 = e2 = b2 = d2 = 0.0
    for i2 in range(start, stop):
        row_c = c2[:, i2]
        whole_row = i2 < whole_rows
        upper = key1[2 * i2]
        lower = key1[min(2 * i2 + 1, rows1 - 1)]
        for j2 in range(cols2):
            if whole_row and j2 < whole_cols:
                k00 = np.int64(upper[2 * j2])
                k01 = np.int64(upper[2 * j2 + 1])
                k10 = np.int64(lower[2 * j2])
                k11 = np.int64(lower[2 * j2 + 1])
            else:
                k00 = k01 = k10 = k11 = 0
            if whole_row and j2 < whole_cols and k00 >= 72 and k01 >= 72 and k10 >= 72 and k11 >= 72:
                # Four whole children: their sums are one row of the pattern tables.
                p = ((BLOCK_DIGIT[k00] * 5 + BLOCK_DIGIT[k01]) * 5 + BLOCK_DIGIT[k10]) * 5 + BLOCK_DIGIT[k11]
                f = patterns[p, 0]
                g = patterns[p, 1]
                q = patterns[p, 2]
                la = patterns[p, 3]
                lb = patterns[p, 4]
                ta = patterns[p, 5]
                tb = patterns[p, 6]
                tn = pattern_sizes[p]
                if write_mask:
                    out_mask1[2 * i2, 2 * j2] = tables[k00, 4] > 0.0
                    out_mask1[2 * i2, 2 * j2 + 1] = tables[k01, 4] > 0.0
                    out_mask1[2 * i2 + 1, 2 * j2] = tables[k10, 4] > 0.0
                    out_mask1[2 * i2 + 1, 2 * j2 + 1] = tables[k11, 4] > 0.0
            else:
                f = 0.0
                g = 0.0
                q = 0.0
                la = 0.0  # the children's a and b, summed per parent (non-negative terms)
                lb = 0.0
                ta = 0.0  # of the children that split
                tb = 0.0
                tn = 0
                for i1 in range(2 * i2, min(2 * i2 + 2, rows1)):
                    key = key1[i1]
                    for j in range(2 * j2, min(2 * j2 + 2, cols1)):
                        k = np.int64(key[j])
                        f += tables[k, 0]
                        f += tables[k, 1]
                        g += tables[k, 5]
                        q1 = tables[k, 4]
                        if write_mask:
                            out_mask1[i1, j] = q1 > 0.0
                        q += q1
                        la += tables[k, 2]
                        lb += tables[k, 3]
                        if q1 > 0.0:  # splits into its cells
                            ta += tables[k, 2]
                            tb += tables[k, 3]
                            tn += TREE_INTERIOR + k // 17
                        else:
                            tn += 1
            ft2 = 0.0
            n2 = 0
            for y in range(n_classes):
                c = np.int64(row_c[y, j2])
                ft2 += PHI_TABLE[c]  # c <= 16
                n2 += c
            a1, e1 = neumaier_add(a1, e1, la)
            b1, d1 = neumaier_add(b1, d1, lb)
            a, b = finish(f, g, ft2, PHI_TABLE[n2], n2, 1, unit, neg_log_unit, tolerance)
            value = a - b * inverse + q
            out_q2[i2, j2] = value if value > 0.0 else 0.0
            if with_fg:
                out_fg[0, i2 - tree_row, j2] = ft2
                out_fg[1, i2 - tree_row, j2] = PHI_TABLE[n2]
            if with_tree:  # selects, not branches: whether a node splits is not predictable
                splits = value > 0.0
                out_tree[0, i2 - tree_row, j2] = a + ta if splits else 0.0
                out_tree[1, i2 - tree_row, j2] = b + tb if splits else 0.0
                out_sizes[i2 - tree_row, j2] = TREE_INTERIOR + tn if splits else 1
            a2, e2 = neumaier_add(a2, e2, a)
            b2, d2 = neumaier_add(b2, d2, b)
    sums[chunk, 0] = a1 + e1
    sums[chunk, 1] = b1 + d1
    sums[chunk, 2] = a2 + e2
    sums[chunk, 3] = b2 + d2


def label_q3_row_2d(
    node_c,
    below,
    below_tree,
    below_sizes,
    below_fg,
    below_row,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q,
    out_tree,
    out_sizes,
    sums,
    i,
):
    """``Q`` of row ``i`` of level ``depth - 3`` of a 2-D label map without mask (class
    counts ``node_c``, shape ``(K, rows, cols)``) from its children's ``Q`` (``below``), trees
    (``below_tree``, ``below_sizes``) and own ``phi`` sums ``f``, ``g`` (``below_fg``, shape
    ``(2, 2, cols)``), the children's rows ``below_row`` and ``below_row + 1`` held as rows 0
    and 1 of those slabs (:func:`label_q_bottom_2d`). The terms of :func:`label_q_2d`, each
    sum in its order, except that of the children's ``f``, which takes each child's ``f`` as
    one term. ``sums[0]`` gets the compensated sums of the row's ``a`` and ``b``; unless
    ``out_tree`` is empty, each node's tree were it reached (as :func:`label_q_2d`)."""
    n_classes = node_c.shape[0]
    rows_c, cols_c = below.shape[0], below.shape[1]
    cols = node_c.shape[2]
    inverse = 1.0 / beta
    with_tree = out_tree.shape[1] > 0
    total_a = comp_a = total_b = comp_b = 0.0
    for j in range(cols):
        sf = 0.0
        sg = 0.0
        q_below = 0.0
        tree_a = 0.0
        tree_b = 0.0
        tree_n = 0
        for ii in range(2 * i, min(2 * i + 2, rows_c)):
            r = ii - below_row
            if 2 * j + 1 < cols_c:  # the two children of a row at once, as label_q_2d
                tree_a += below_tree[0, r, 2 * j] + below_tree[0, r, 2 * j + 1]
                tree_b += below_tree[1, r, 2 * j] + below_tree[1, r, 2 * j + 1]
                tree_n += below_sizes[r, 2 * j] + below_sizes[r, 2 * j + 1]
            else:
                tree_a += below_tree[0, r, 2 * j]
                tree_b += below_tree[1, r, 2 * j]
                tree_n += below_sizes[r, 2 * j]
            for jj in range(2 * j, min(2 * j + 2, cols_c)):
                sf += below_fg[0, r, jj]
                sg += below_fg[1, r, jj]
                q_below += below[ii, jj]
        ft = 0.0
        n = 0
        for y in range(n_classes):
            c = np.int64(node_c[y, i, j])
            ft += phi_int(c)
            n += c
        a, b = finish(sf, sg, ft, phi_int(n), n, 1, unit, neg_log_unit, tolerance)
        value = a - b * inverse + q_below
        out_q[i, j] = value if value > 0.0 else 0.0
        if with_tree:  # selects, not branches: whether a node splits is not predictable
            splits = value > 0.0
            out_tree[0, i, j] = a + tree_a if splits else 0.0
            out_tree[1, i, j] = b + tree_b if splits else 0.0
            out_sizes[i, j] = TREE_INTERIOR + tree_n if splits else 1
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    sums[0, 0] = total_a + comp_a
    sums[0, 1] = total_b + comp_b


def label_q_bottom3_2d(
    key1,
    c2,
    c3,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q2,
    out_q3,
    out_tree,
    out_sizes,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of rows ``start .. stop - 1`` of level ``depth - 3`` of a 2-D label map without
    mask and of their children (level ``depth - 2``, into ``out_q2``), two rows of children
    at a time (:func:`label_q_bottom_2d`, then :func:`label_q3_row_2d`), with the trees of level
    ``depth - 3`` (``out_tree``, ``out_sizes``, as :func:`label_q_2d` writes them) and those
    of its children only in a slab of two rows. ``sums[chunk]``: the compensated sums of
    ``a`` and ``b`` of levels ``depth - 1`` (entries 0, 1), ``depth - 2`` (2, 3) and
    ``depth - 3`` (4, 5)."""
    rows2, cols2 = out_q2.shape[0], out_q2.shape[1]
    tables = np.empty((85, 6))
    patterns = np.empty((625, 7))
    pattern_sizes = np.empty(625, dtype=np.int64)
    label_bottom_tables(unit, neg_log_unit, tolerance, beta, tables, patterns, pattern_sizes)
    slab_tree = np.empty((2, 2, cols2))
    slab_sizes = np.empty((2, cols2), dtype=np.int64)
    slab_fg = np.empty((2, 2, cols2))
    no_mask = np.zeros((0, 0), dtype=np.bool_)
    low = np.zeros((1, 4))
    high = np.zeros((1, 2))
    totals = np.zeros(6)
    compensations = np.zeros(6)
    for i3 in range(start, stop):
        first = 2 * i3
        label_q_bottom_2d(
            key1,
            c2,
            tables,
            patterns,
            pattern_sizes,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q2,
            no_mask,
            slab_tree,
            slab_sizes,
            slab_fg,
            first,
            low,
            0,
            first,
            min(first + 2, rows2),
        )
        # Level depth - 3 from its children's own phi sums f and g as the pass above just
        # computed them (slab_fg), not from their class counts again: each child's f is one
        # term of its parent's sum (the generic kernel, label_q_2d, adds the children's
        # class terms one by one: the same value within an ulp or two of each sum; every
        # other sum in its order, the same bits).
        label_q3_row_2d(
            c3,
            out_q2,
            slab_tree,
            slab_sizes,
            slab_fg,
            first,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q3,
            out_tree,
            out_sizes,
            high,
            i3,
        )
        for e in range(4):
            totals[e], compensations[e] = neumaier_add(totals[e], compensations[e], low[0, e])
        for e in range(2):
            totals[4 + e], compensations[4 + e] = neumaier_add(totals[4 + e], compensations[4 + e], high[0, e])
    for e in range(6):
        sums[chunk, e] = totals[e] + compensations[e]


def label_q_bottom3_2d_parallel(
    key1, c2, c3, unit, neg_log_unit, tolerance, beta, out_q2, out_q3, out_tree, out_sizes, sums
):
    """:func:`label_q_bottom3_2d` over all rows of level ``depth - 3`` in ``sums.shape[0]`` pieces."""
    rows = out_q3.shape[0]
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        label_q_bottom3_2d(
            key1,
            c2,
            c3,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q2,
            out_q3,
            out_tree,
            out_sizes,
            sums,
            np.int64(chunk),
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def label_q_2d(
    child_c,
    node_c,
    below,
    below_tree,
    below_sizes,
    below_row,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q,
    out_tree,
    out_sizes,
    sums,
    chunk,
    start,
    stop,
):
    """``Q`` of rows ``start .. stop - 1`` of a level of a 2-D label map without mask whose
    children are not the cells (class counts ``(K, rows, cols)``; ``below`` the children's
    ``Q``), as :func:`label_nodes` computes it in Q_VALUES mode (same terms, same order),
    with 2-D indexing. A row of nodes at a time, child position by child position and class
    by class over the row (each node's sums take their terms in the order of
    :func:`label_nodes`: the same bits). ``sums[chunk]`` gets the compensated sums of the
    rows' ``a``, ``b``. Unless ``out_tree`` is empty, each node's tree were it reached
    (as :func:`label_q_bottom_2d` writes them) from its children's (``below_tree``,
    ``below_sizes``: row ``ii - below_row`` for row ``ii`` of the children)."""
    n_classes = node_c.shape[0]
    rows_c, cols_c = child_c.shape[1], child_c.shape[2]
    cols = node_c.shape[2]
    inverse = 1.0 / beta
    with_tree = out_tree.shape[1] > 0
    sf = np.empty(cols)
    sg = np.empty(cols)
    q_below = np.empty(cols)
    m = np.empty(cols, dtype=np.int64)
    tree_a = np.zeros(cols)
    tree_b = np.zeros(cols)
    tree_n = np.zeros(cols, dtype=np.int64)
    total_a = comp_a = total_b = comp_b = 0.0
    for i in range(start, stop):
        sf[:] = 0.0
        sg[:] = 0.0
        q_below[:] = 0.0
        if with_tree:
            tree_a[:] = 0.0
            tree_b[:] = 0.0
            tree_n[:] = 0
            for ii in range(2 * i, min(2 * i + 2, rows_c)):
                r = ii - below_row
                pairs = cols_c // 2
                for j in range(pairs):  # the two children of a row at once
                    tree_a[j] += below_tree[0, r, 2 * j] + below_tree[0, r, 2 * j + 1]
                    tree_b[j] += below_tree[1, r, 2 * j] + below_tree[1, r, 2 * j + 1]
                    tree_n[j] += below_sizes[r, 2 * j] + below_sizes[r, 2 * j + 1]
                if cols_c > 2 * pairs:
                    tree_a[pairs] += below_tree[0, r, cols_c - 1]
                    tree_b[pairs] += below_tree[1, r, cols_c - 1]
                    tree_n[pairs] += below_sizes[r, cols_c - 1]
        for ii in range(2 * i, min(2 * i + 2, rows_c)):
            for dj in range(2):
                # The nodes with a child at column 2 j + dj of this row.
                width = (cols_c - dj + 1) // 2
                m[:width] = 0
                for y in range(n_classes):
                    row = child_c[y, ii]
                    for j in range(width):
                        c = np.int64(row[2 * j + dj])
                        sf[j] += phi_int(c)
                        m[j] += c
                for j in range(width):
                    sg[j] += phi_int(m[j])
                    q_below[j] += below[ii, 2 * j + dj]
        for j in range(cols):
            ft = 0.0
            n = 0
            for y in range(n_classes):
                c = np.int64(node_c[y, i, j])
                ft += phi_int(c)
                n += c
            a, b = finish(sf[j], sg[j], ft, phi_int(n), n, 1, unit, neg_log_unit, tolerance)
            value = a - b * inverse + q_below[j]
            out_q[i, j] = value if value > 0.0 else 0.0
            if with_tree:  # selects, not branches: whether a node splits is not predictable
                splits = value > 0.0
                out_tree[0, i, j] = a + tree_a[j] if splits else 0.0
                out_tree[1, i, j] = b + tree_b[j] if splits else 0.0
                out_sizes[i, j] = TREE_INTERIOR + tree_n[j] if splits else 1
            total_a, comp_a = neumaier_add(total_a, comp_a, a)
            total_b, comp_b = neumaier_add(total_b, comp_b, b)
    sums[chunk, 0] = total_a + comp_a
    sums[chunk, 1] = total_b + comp_b


def label_q_2d_parallel(
    child_c,
    node_c,
    below,
    below_tree,
    below_sizes,
    below_row,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q,
    out_tree,
    out_sizes,
    sums,
):
    """:func:`label_q_2d` over all rows in ``sums.shape[0]`` pieces."""
    rows = out_q.shape[0]
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        label_q_2d(
            child_c,
            node_c,
            below,
            below_tree,
            below_sizes,
            below_row,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q,
            out_tree,
            out_sizes,
            sums,
            np.int64(chunk),
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def label_q_bottom_2d_parallel(
    key1,
    c2,
    tables,
    patterns,
    pattern_sizes,
    unit,
    neg_log_unit,
    tolerance,
    beta,
    out_q2,
    out_mask1,
    out_tree,
    out_sizes,
    out_fg,
    tree_row,
    sums,
):
    """:func:`label_q_bottom_2d` over all rows of level ``depth - 2`` in ``sums.shape[0]`` pieces."""
    rows = out_q2.shape[0]
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        label_q_bottom_2d(
            key1,
            c2,
            tables,
            patterns,
            pattern_sizes,
            unit,
            neg_log_unit,
            tolerance,
            beta,
            out_q2,
            out_mask1,
            out_tree,
            out_sizes,
            out_fg,
            tree_row,
            sums,
            np.int64(chunk),
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def cell_labels_2d_parallel(labels, out_c, out_key, chunks):
    """:func:`cell_labels_2d` over all rows in ``chunks`` pieces."""
    rows = out_c.shape[1]
    for chunk in numba_prange(chunks):
        cell_labels_2d(labels, out_c, out_key, chunk * rows // chunks, (chunk + 1) * rows // chunks)


def label_level_sums_2d_parallel(child, out, chunks):
    """:func:`level_sums_2d` of every class plane of a 2-D label level (``child``, ``out``:
    shape ``(K, rows, cols)``), all rows in ``chunks`` pieces a class: one parallel region
    for the level, not one a class."""
    rows = out.shape[1]
    n_classes = out.shape[0]
    for task in numba_prange(chunks * n_classes):
        y = task // chunks
        chunk = task - y * chunks
        level_sums_2d(child[y], out[y], chunk * rows // chunks, (chunk + 1) * rows // chunks)


# -- the tree of a 2-D map: its nodes and leaves from the counts ------------------------------
def children_2d(parent_flat, parent_cols, rows, cols, out):
    """The children that meet the grid, in C order, of the nodes at sorted C-order indices
    ``parent_flat`` of a 2-D level of width ``parent_cols``: their C-order indices in the
    level below (shape ``(rows, cols)``) into ``out``; returns how many.

    The children of the parents of one row ``i`` are, in C order, row ``2 i`` of every
    parent's children, then row ``2 i + 1``: no sort."""
    n = parent_flat.shape[0]
    count = 0
    start = 0
    while start < n:
        i = parent_flat[start] // parent_cols
        end = (i + 1) * parent_cols
        stop = start + 1
        while stop < n and parent_flat[stop] < end:
            stop += 1
        first = i * parent_cols
        for r in range(2 * i, min(2 * i + 2, rows)):
            base = r * cols
            for p in range(start, stop):
                c = 2 * (parent_flat[p] - first)
                out[count] = base + c
                count += 1
                if c + 1 < cols:
                    out[count] = base + c + 1
                    count += 1
        start = stop
    return count


def binary_ab_sums_2d(flat, child_s, node_s, size, shape, unit, neg_log_unit, tolerance, table_a, table_b, sums):
    """The compensated sums of ``a`` and ``b`` (``sums[0]``, ``sums[1]``) of the nodes at
    C-order indices ``flat`` of a level of a binary 2-D map without mask (nodes of side
    ``size`` cells), as :func:`binary_q_2d` computes them (same terms, same order). Of the
    level above the cells (``size == 2``) they are ``table_a[n, s]``, ``table_b[n, s]``."""
    rows, cols = shape[0], shape[1]
    node_cols = node_s.shape[1]
    half = size // 2
    whole = half * half
    phi_whole = phi_int(whole)
    total_a = comp_a = total_b = comp_b = 0.0
    i = 0
    row_start = 0
    for p in range(flat.shape[0]):
        index = flat[p]
        if index < row_start or index >= row_start + node_cols:  # a new row: divided out once
            i = index // node_cols
            row_start = i * node_cols
        j = index - row_start
        s = np.int64(node_s[i, j])
        n = np.int64(extent(i, size, rows)) * extent(j, size, cols)
        if size == 2:
            a = table_a[n, s]
            b = table_b[n, s]
        else:
            rows_c, cols_c = child_s.shape
            sf = 0.0
            sg = 0.0
            if (i + 1) * size <= rows and (j + 1) * size <= cols:
                for di in range(2):
                    for dj in range(2):
                        c = np.int64(child_s[2 * i + di, 2 * j + dj])
                        sf += phi_int(c) + phi_int(whole - c)
                sg = 4.0 * phi_whole
            else:
                for di in range(min(2, rows_c - 2 * i)):
                    ii = 2 * i + di
                    for dj in range(min(2, cols_c - 2 * j)):
                        jj = 2 * j + dj
                        c = np.int64(child_s[ii, jj])
                        m = np.int64(extent(ii, half, rows)) * extent(jj, half, cols)
                        sf += phi_int(c) + phi_int(m - c)
                        sg += phi_int(m)
            a, b = finish(sf, sg, phi_int(s) + phi_int(n - s), phi_int(n), n, 1, unit, neg_log_unit, tolerance)
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    sums[0] = total_a + comp_a
    sums[1] = total_b + comp_b


def label_ab_sums_2d(
    flat, child_c, node_c, key1, from_cells, children_keyed, unit, neg_log_unit, tolerance, sums, chunk, start, stop
):
    """The compensated sums of ``a`` and ``b`` (``sums[chunk, 0]``, ``sums[chunk, 1]``) of
    the nodes at C-order indices ``flat[start:stop]`` of a level of a 2-D label map without
    mask (class counts ``node_c`` and, unless its children are the cells, ``child_c``: shape
    ``(K, rows, cols)``), as :func:`label_nodes` computes them (the same values): a node of
    the level above the cells by its partition (``key1``, :func:`cell_labels_2d`; its
    tables :func:`label_block_tables`); a node of the level above it (``children_keyed``)
    by its children's partitions and its own counts; a node higher up by its children's
    counts, whose sums are its own (exact integers, so not read)."""
    n_classes = node_c.shape[0]
    node_cols = node_c.shape[2]
    rows_c, cols_c = child_c.shape[1], child_c.shape[2]
    tables = np.empty((85, 6))
    if from_cells or children_keyed:
        label_block_tables(unit, neg_log_unit, tolerance, 1.0, tables)
    own = np.zeros(n_classes, dtype=np.int64)
    total_a = comp_a = total_b = comp_b = 0.0
    for p in range(start, stop):
        i = flat[p] // node_cols
        j = flat[p] - i * node_cols
        if from_cells:
            key = np.int64(key1[i, j])
            a = tables[key, 2]
            b = tables[key, 3]
        elif children_keyed:
            # The children's phi terms in the order label_nodes adds them: the same sums.
            sf = 0.0
            sg = 0.0
            for di in range(min(2, rows_c - 2 * i)):
                for dj in range(min(2, cols_c - 2 * j)):
                    key = np.int64(key1[2 * i + di, 2 * j + dj])
                    sf += tables[key, 0]
                    sf += tables[key, 1]
                    sg += tables[key, 5]
            ft = 0.0
            n = 0
            for y in range(n_classes):
                c = np.int64(node_c[y, i, j])
                ft += PHI_TABLE[c]  # c <= 16
                n += c
            a, b = finish(sf, sg, ft, PHI_TABLE[n], n, 1, unit, neg_log_unit, tolerance)
        else:
            sf = 0.0
            sg = 0.0
            own[:] = 0
            for di in range(min(2, rows_c - 2 * i)):
                for dj in range(min(2, cols_c - 2 * j)):
                    m = 0
                    for y in range(n_classes):
                        c = np.int64(child_c[y, 2 * i + di, 2 * j + dj])
                        sf += phi_int(c)
                        m += c
                        own[y] += c
                    sg += phi_int(m)
            ft = 0.0
            n = 0
            for y in range(n_classes):
                ft += phi_int(own[y])
                n += own[y]
            a, b = finish(sf, sg, ft, phi_int(n), n, 1, unit, neg_log_unit, tolerance)
        total_a, comp_a = neumaier_add(total_a, comp_a, a)
        total_b, comp_b = neumaier_add(total_b, comp_b, b)
    sums[chunk, 0] = total_a + comp_a
    sums[chunk, 1] = total_b + comp_b


def label_ab_sums_2d_parallel(
    flat, child_c, node_c, key1, from_cells, children_keyed, unit, neg_log_unit, tolerance, sums
):
    """:func:`label_ab_sums_2d` over all of ``flat`` in ``sums.shape[0]`` pieces."""
    count = flat.shape[0]
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        label_ab_sums_2d(
            flat,
            child_c,
            node_c,
            key1,
            from_cells,
            children_keyed,
            unit,
            neg_log_unit,
            tolerance,
            sums,
            chunk,
            chunk * count // chunks,
            (chunk + 1) * count // chunks,
        )


def split_frontier(flat, flags, interior, leaves):
    """Entries of ``flat`` where ``flags`` is True into ``interior``, the others into
    ``leaves`` (in order); returns how many are interior."""
    n_interior = 0
    n_leaves = 0
    for p in range(flat.shape[0]):
        if flags[p]:
            interior[n_interior] = flat[p]
            n_interior += 1
        else:
            leaves[n_leaves] = flat[p]
            n_leaves += 1
    return n_interior


def node_rows_2d(flat, cols, level, out_rows, offset):
    """Rows ``(level, i, j)`` of the nodes at C-order indices ``flat`` of a 2-D level of width
    ``cols`` into ``out_rows[offset:]``."""
    i = 0
    row_start = 0
    for p in range(flat.shape[0]):
        index = flat[p]
        if index < row_start or index >= row_start + cols:  # a new row: divided out once
            i = index // cols
            row_start = i * cols
        out_rows[offset + p, 0] = level
        out_rows[offset + p, 1] = i
        out_rows[offset + p, 2] = index - row_start


def leaf_values_2d(
    flat,
    cols,
    level,
    counts,
    from_cells,
    from_blocks,
    is_labels,
    levels,
    size,
    shape,
    unit,
    weight,
    out_rows,
    out_p_t,
    out_p_y,
    offset,
):
    """Rows ``(level, i, j)``, ``p(t)`` and ``p(y|t)`` of the leaves at C-order indices
    ``flat`` of a 2-D level into ``out_rows[offset:]``, ``out_p_t[offset:]``,
    ``out_p_y[offset:]``, from the counts of their level (``counts``,
    shape ``(C, rows, cols)``: the sums ``S`` (``C = 1``) or the class counts) or, at the
    cells (``from_cells``), from the cells' values (``counts[0]``); of a label map, the
    level above the cells may be read from its cells too (``from_blocks``: ``counts[0]`` the
    cells).

    The products and sums are those of the float measures of a node's counts
    (``p(t, y)`` in units ``unit``, ``p(t)`` their sum class by class, ``p(y|t)`` the
    quotients); of a cell, ``p(y|x) p(x)`` with ``p(y=1|x) = v / levels`` and ``p(x) = weight``.
    Nodes of side ``size`` cells; ``shape`` the grid's."""
    n_classes = out_p_y.shape[1]
    i = 0
    row_start = 0
    for p in range(flat.shape[0]):
        index = flat[p]
        if index < row_start or index >= row_start + cols:  # a new row: divided out once
            i = index // cols
            row_start = i * cols
        j = index - row_start
        o = offset + p
        out_rows[o, 0] = level
        out_rows[o, 1] = i
        out_rows[o, 2] = j
        if is_labels:
            total = 0.0
            if from_cells:
                # p(t) = weight, p(y|t) one-hot: the quotients weight / weight = 1 and 0 / weight.
                label = counts[0, i, j]
                for y in range(n_classes):
                    out_p_y[o, y] = 1.0 if y == label else 0.0
                out_p_t[o] = weight
                continue
            elif from_blocks:
                # A node of the level above the cells, its class counts from its cells (the
                # products and sums of its counts: the same bits).
                for y in range(n_classes):
                    out_p_y[o, y] = 0.0
                for ii in range(2 * i, min(2 * i + 2, shape[0])):
                    for jj in range(2 * j, min(2 * j + 2, shape[1])):
                        out_p_y[o, np.int64(counts[0, ii, jj])] += 1.0
                for y in range(n_classes):
                    mass = out_p_y[o, y] * unit
                    out_p_y[o, y] = mass
                    total += mass
            else:
                for y in range(n_classes):
                    mass = counts[y, i, j] * unit
                    out_p_y[o, y] = mass
                    total += mass
            out_p_t[o] = total
            for y in range(n_classes):
                out_p_y[o, y] /= total
            continue
        if from_cells:
            occupied = counts[0, i, j] / levels
            if levels == 1:
                # p(t, y) = (1 - v, v) weight with v = 0 or 1: p(t) = weight, and the
                # quotients are weight / weight = 1 and 0 / weight = 0, without dividing.
                out_p_t[o] = weight
                out_p_y[o, 0] = 1.0 - occupied
                out_p_y[o, 1] = occupied
                continue
            m0 = (1.0 - occupied) * weight
            m1 = occupied * weight
        else:
            n = extent(i, size, shape[0]) * extent(j, size, shape[1])
            s = np.int64(counts[0, i, j])
            m0 = (levels * n - s) * unit
            m1 = s * unit
            if s == 0 or s == levels * n:  # one class: the quotients are 1 and 0 exactly
                out_p_t[o] = m0 + m1
                out_p_y[o, 0] = 1.0 if s == 0 else 0.0
                out_p_y[o, 1] = 0.0 if s == 0 else 1.0
                continue
        total = m0 + m1
        out_p_t[o] = total
        out_p_y[o, 0] = m0 / total
        out_p_y[o, 1] = m1 / total


# -- parallel drivers ------------------------------------------------------------------------------
def leaf_values_2d_parallel(
    flat,
    cols,
    level,
    counts,
    from_cells,
    from_blocks,
    is_labels,
    levels,
    size,
    shape,
    unit,
    weight,
    out_rows,
    out_p_t,
    out_p_y,
    offset,
    chunks,
):
    """:func:`leaf_values_2d` over all of ``flat`` in ``chunks`` pieces (each a sorted run of
    it, written at its own offset)."""
    count = flat.shape[0]
    for chunk in numba_prange(chunks):
        first = chunk * count // chunks
        leaf_values_2d(
            flat[first : (chunk + 1) * count // chunks],
            cols,
            level,
            counts,
            from_cells,
            from_blocks,
            is_labels,
            levels,
            size,
            shape,
            unit,
            weight,
            out_rows,
            out_p_t,
            out_p_y,
            offset + first,
        )


def cell_sums_2d_parallel(values, out_s, hists):
    """:func:`cell_sums_2d` over all rows in ``hists.shape[0]`` pieces (one histogram each)."""
    rows = out_s.shape[0]
    chunks = hists.shape[0]
    for chunk in numba_prange(chunks):
        cell_sums_2d(values, out_s, hists[chunk], chunk * rows // chunks, (chunk + 1) * rows // chunks)


def level_sums_2d_parallel(child, out, chunks):
    """:func:`level_sums_2d` over all rows in ``chunks`` pieces."""
    rows = out.shape[0]
    for chunk in numba_prange(chunks):
        level_sums_2d(child, out, chunk * rows // chunks, (chunk + 1) * rows // chunks)


def lookup_level_parallel(node_s, node_n, has_mask, table, size, shape, out, chunks):
    """:func:`lookup_level` over all rows in ``chunks`` pieces."""
    rows = out.shape[0]
    for chunk in numba_prange(chunks):
        lookup_level(
            node_s, node_n, has_mask, table, size, shape, out, chunk * rows // chunks, (chunk + 1) * rows // chunks
        )


def binary_nodes_parallel(
    values,
    mask,
    cell_f,
    child_s,
    child_n,
    node_s,
    node_nn,
    has_mask,
    from_cells,
    levels,
    child_size,
    size,
    shape,
    unit,
    neg_log_unit,
    tolerance,
    mode,
    flat,
    beta,
    below,
    below_row,
    child_q,
    out_a,
    out_b,
    out_offset,
    sums,
    first,
    count,
):
    """:func:`binary_nodes` over positions ``first .. first + count - 1`` in ``sums.shape[0]``
    pieces."""
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        binary_nodes(
            values,
            mask,
            cell_f,
            child_s,
            child_n,
            node_s,
            node_nn,
            has_mask,
            from_cells,
            levels,
            child_size,
            size,
            shape,
            unit,
            neg_log_unit,
            tolerance,
            mode,
            flat,
            beta,
            below,
            below_row,
            child_q,
            out_a,
            out_b,
            out_offset,
            sums,
            np.int64(chunk),
            first + chunk * count // chunks,
            first + (chunk + 1) * count // chunks,
        )


def label_nodes_parallel(
    child_c, node_c, from_cells, unit, neg_log_unit, tolerance, mode, flat, beta, below, out_a, out_b, sums, count
):
    """:func:`label_nodes` over positions ``0 .. count - 1`` in ``sums.shape[0]`` pieces."""
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        label_nodes(
            child_c,
            node_c,
            from_cells,
            unit,
            neg_log_unit,
            tolerance,
            mode,
            flat,
            beta,
            below,
            out_a,
            out_b,
            sums,
            np.int64(chunk),
            chunk * count // chunks,
            (chunk + 1) * count // chunks,
        )


def binary_bottom_2d_parallel(
    values, words, s1, pairs, s2, s3, hists, patterns, part_sums, unit, neg_log_unit, tolerance
):
    """:func:`binary_bottom_2d` over all rows of level ``depth - 3`` in ``hists.shape[0]``
    pieces (one set of histograms each)."""
    rows = s3.shape[0]
    chunks = hists.shape[0]
    for chunk in numba_prange(chunks):
        binary_bottom_2d(
            values,
            words,
            s1,
            pairs,
            s2,
            s3,
            hists[chunk],
            patterns[chunk],
            part_sums,
            unit,
            neg_log_unit,
            tolerance,
            np.int64(chunk),
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def binary_q3_2d_parallel(
    s1,
    s2,
    s3,
    q_cells,
    q_patterns,
    shape,
    beta,
    unit,
    neg_log_unit,
    tolerance,
    flat,
    out_q,
    out_offset,
    sums,
    first,
    count,
):
    """:func:`binary_q3_2d` over positions ``first .. first + count - 1`` in ``sums.shape[0]``
    pieces."""
    chunks = sums.shape[0]
    gathering = flat.size > 0
    for chunk in numba_prange(chunks):
        low = first + chunk * count // chunks
        high = first + (chunk + 1) * count // chunks
        if gathering:
            binary_q3_2d(
                s1,
                s2,
                s3,
                q_cells,
                q_patterns,
                shape,
                beta,
                unit,
                neg_log_unit,
                tolerance,
                flat,
                out_q,
                out_offset,
                sums,
                np.int64(chunk),
                low,
                high,
            )
        else:
            binary_q3_rows_2d(
                s1,
                s2,
                s3,
                q_cells,
                q_patterns,
                shape,
                beta,
                unit,
                neg_log_unit,
                tolerance,
                out_q,
                out_offset,
                sums,
                np.int64(chunk),
                low,
                high,
            )


def binary_q_2d_parallel(
    child_s,
    node_s,
    below,
    below_row,
    size,
    levels,
    shape,
    beta,
    unit,
    neg_log_unit,
    tolerance,
    out_q,
    sums,
    first,
    count,
):
    """:func:`binary_q_2d` over rows ``first .. first + count - 1`` in ``sums.shape[0]`` pieces."""
    chunks = sums.shape[0]
    for chunk in numba_prange(chunks):
        binary_q_2d(
            child_s,
            node_s,
            below,
            below_row,
            size,
            levels,
            shape,
            beta,
            unit,
            neg_log_unit,
            tolerance,
            out_q,
            sums,
            np.int64(chunk),
            first + chunk * count // chunks,
            first + (chunk + 1) * count // chunks,
        )


#: The kernels of this module, compiled on first use (:class:`~ibtree.core.jit.KernelSet`).
KERNELS = KernelSet(
    "ibtree.core.count_kernels",
    serial=(
        "phi_int",
        "extent",
        "finish",
        "neumaier_add",
        "relative_entropy_term",
        "gain_without_cancellation",
        "cell_sums_2d",
        "cell_sums",
        "cell_labels",
        "level_sums_2d",
        "level_sums",
        "lookup_level",
        "binary_nodes",
        "label_nodes",
        "pattern_index",
        "pattern_tables",
        "binary_bottom_2d",
        "binary_q3_2d",
        "binary_q3_rows_2d",
        "binary_q_2d",
        "binary_q2_at_2d",
        "lookup_at_2d",
        "grey_q_bottom_2d",
        "cell_labels_2d",
        "label_keys_2d",
        "label_block_tables",
        "label_bottom_tables",
        "label_q_bottom_2d",
        "label_q_2d",
        "label_q3_row_2d",
        "label_q_bottom3_2d",
        "children_2d",
        "binary_ab_sums_2d",
        "label_ab_sums_2d",
        "split_frontier",
        "node_rows_2d",
        "leaf_values_2d",
    ),
    parallel=(
        "cell_sums_2d_parallel",
        "level_sums_2d_parallel",
        "lookup_level_parallel",
        "binary_nodes_parallel",
        "label_nodes_parallel",
        "binary_bottom_2d_parallel",
        "binary_q3_2d_parallel",
        "binary_q_2d_parallel",
        "grey_q_bottom_2d_parallel",
        "label_q_bottom_2d_parallel",
        "label_q_2d_parallel",
        "label_q_bottom3_2d_parallel",
        "label_ab_sums_2d_parallel",
        "label_level_sums_2d_parallel",
        "cell_labels_2d_parallel",
        "leaf_values_2d_parallel",
        "label_keys_2d_parallel",
    ),
)
