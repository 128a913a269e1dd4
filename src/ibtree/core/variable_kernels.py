"""Loop kernels of the several-variable level pass and of the checks of ``p(v | x)``.

Plain Python, compiled by Numba through :data:`KERNELS` (:class:`~ibtree.core.jit.KernelSet`).
Over 600 lines would be allowed here (a kernel module); the nested loops are written out by
hand because Numba compiles loops, not whole-array expressions, and one pass over the cells
computing every variable's sums is the point: a pass per variable reads the prior and
computes ``phi(p(x))`` once per variable, and writes every level once per variable.

Layout of the inputs (:mod:`ibtree.core.variable_levels` builds it):

* ``inputs`` is a tuple of arrays of shape ``(rows, cols, deep, K_V)``: every variable's
  ``p(v | x)`` as the problem holds it (cell-major), the grid as 3 axes (trailing axes of size 1
  for 1-D and 2-D grids); the kernels renormalise each cell's row by its sum where they read
  it (:func:`joint_rows`), and take ``p(v=0|x) = 1 - p(v=1|x)`` for K = 2, as
  :meth:`ibtree.Problem.from_occupancy` does. The tuple always has :data:`MAX_INPUTS` entries
  (unused ones any array of the type) so that one compiled specialisation serves any number
  of variables;
* ``layout`` has shape ``(V, 3)``, int64: per variable its entry of ``inputs``, its ``K`` and
  its first column among the stacked class columns (``C = sum_V K_V`` of them);
* ``signed`` has shape ``(V,)``: the signed weight ``s_V`` (``+w`` relevant, ``-v`` private).

Outputs of a level of shape ``(n0, n1, n2)``: ``mass`` ``(C, n0, n1, n2)`` (every variable's
``p(t, v)``), ``f`` ``(V, n0, n1, n2)`` (each variable's ``F(t) = sum_v phi(p(t, v))``), ``g``
(``G(t) = phi(p(t))``, one for all: ``p(t)`` is the first variable's class sum), ``a``
``(V, n0, n1, n2)`` (each ``a_V``, bits), ``combined`` (``A = sum_V s_V a_V``) and ``b`` (bits).
"""

from __future__ import annotations

import numpy as np

from .jit import KernelSet

__all__ = ["KERNELS"]

#: Bits per nat.
BITS_PER_NAT = 1.0 / np.log(2.0)
#: Entries of the kernels' ``inputs`` tuple: the most variables the compiled pass takes.
MAX_INPUTS = 8


def phi(value):
    """``v log v`` in nats with ``0 log 0 = 0``."""
    if value > 0.0:
        return value * np.log(value)
    return 0.0


#: Constants of the logarithm of :func:`phi_many` (fdlibm's ``e_log.c``: ``log(1 + f) =
#: f - hfsq + s (hfsq + R(z))``, ``s = f / (2 + f)``, |error| < 1 ulp of the reduction).
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
LG1 = 6.666666666666735130e-01
LG2 = 3.999999999940941908e-01
LG3 = 2.857142874366239149e-01
LG4 = 2.222219843214978396e-01
LG5 = 1.818357216161805012e-01
LG6 = 1.531383769920937332e-01
LG7 = 1.479819860511658591e-01
SQRT2 = 1.4142135623730951
#: The smallest normal float64: below it ``phi`` is taken as 0 (|v log v| < 1.7e-305).
TINY = 2.2250738585072014e-308
#: ``2**52 + 1023``: the biased exponent ``e`` in the mantissa of ``2**52`` reads ``e - 1023``.
EXPONENT_MAGIC = 4503599627371519.0


def phi_many(x, bits, out, n):
    """``out[j] = x[j] log x[j]`` (nats; 0 for ``x[j] < TINY``) for ``j < n``: contiguous
    ``x`` and ``out``, ``bits`` an int64 scratch of ``2 n``.

    The logarithm is fdlibm's (within 2 ulp of ``np.log``, tested), written as two loops of
    plain arithmetic on the bits so that LLVM turns them into vector instructions: this
    build of Numba has no vector ``log`` (no SVML), and a scalar ``log`` is most of the
    cost of a pass over several variables' cells. The exponent is read from the bits as a
    float (``2**52 + e`` by its mantissa) because AVX2 has no int64-to-float conversion.
    """
    xi = x.view(np.int64)
    for j in range(n):
        word = xi[j]
        bits[j] = (word & 0x000FFFFFFFFFFFFF) | 0x3FF0000000000000
        bits[n + j] = 0x4330000000000000 | ((word >> 52) & 0x7FF)
    floats = bits.view(np.float64)
    for j in range(n):
        value = x[j]
        f = floats[j]
        k = floats[n + j] - EXPONENT_MAGIC
        big = f > SQRT2
        f = f * 0.5 if big else f
        k = k + 1.0 if big else k
        f = f - 1.0
        s = f / (2.0 + f)
        z = s * s
        w = z * z
        t1 = w * (LG2 + w * (LG4 + w * LG6))
        t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)))
        r = t2 + t1
        hfsq = 0.5 * f * f
        logarithm = k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)
        out[j] = value * logarithm if value >= TINY else 0.0


def finish_row(
    acc_m,
    acc_f,
    acc_g,
    layout,
    signed,
    i,
    mass,
    a,
    combined,
    b,
    tolerance,
    node_phi,
    total,
    bits,
    f_row,
    g_row,
    store,
    a_sums,
):
    """Store row ``i`` of a level from its nodes' masses ``acc_m`` (C, n) and children's sums
    ``acc_f`` (V, n) and ``acc_g`` (n,) (``n = n1 * n2`` nodes, C order): each node's
    masses, ``a_V``, ``A`` and ``b`` in the level's arrays, its ``F`` and ``G`` in ``f_row``
    (V, n) and ``g_row`` (n,), with the arithmetic of the one-variable ``finish_node`` of
    :mod:`ibtree.core.kernels` per variable; ``p(t)`` is the first variable's class sum.
    Without ``store`` the masses and the ``a_V`` are not stored (``mass`` and ``a`` are not
    read: any arrays of 4 axes); ``a_sums`` (V,) gets the row's sum of every ``a_V`` added
    either way. ``node_phi`` (C, n), ``total`` (2, n) and ``bits`` (2 n) are scratch."""
    n1, n2 = combined.shape[1], combined.shape[2]
    n = n1 * n2
    first, first_k = layout[0, 2], layout[0, 1]
    for node in range(n):
        value = 0.0
        for y in range(first_k):
            value += acc_m[first + y, node]
        total[0, node] = value
    phi_many(total[0], bits, total[1], n)
    for c in range(acc_m.shape[0]):
        phi_many(acc_m[c], bits, node_phi[c], n)
    for node in range(n):
        j = node // n2
        k = node - j * n2
        sum_g = acc_g[node]
        node_g = total[1, node]
        # b is the first variable's, with finish_node's scale (sum_f + sum_g + g).
        node_b = node_g - sum_g
        scale_b = acc_f[0, node] + sum_g
        scale_b += node_g
        if node_b <= -tolerance * scale_b:
            node_b = 0.0
        gain = 0.0
        for v in range(layout.shape[0]):
            column = layout[v, 2]
            node_f = 0.0
            for y in range(layout[v, 1]):
                if store:
                    mass[column + y, i, j, k] = acc_m[column + y, node]
                node_f += node_phi[column + y, node]
            sum_f = acc_f[v, node]
            node_a = sum_f - sum_g
            node_a -= node_f
            node_a += node_g
            scale = sum_f + sum_g
            scale += node_g
            scale += node_f
            if node_a <= -tolerance * scale:
                node_a = 0.0
            node_a *= BITS_PER_NAT
            f_row[v, node] = node_f
            if store:
                a[v, i, j, k] = node_a
            a_sums[v] += node_a
            if v == 0:
                gain = signed[0] * node_a
            else:
                gain += signed[v] * node_a
        g_row[node] = node_g
        combined[i, j, k] = gain
        b[i, j, k] = node_b * BITS_PER_NAT


def several_cells(
    inputs,
    layout,
    signed,
    weight,
    uniform,
    pmass,
    pa,
    pcombined,
    pb,
    psums,
    store,
    mass,
    f,
    g,
    a,
    combined,
    b,
    tolerance,
    start,
    stop,
):
    """The two levels above the cells, every variable at once, reading every cell once (rows
    ``start .. stop - 1`` of the upper level along axis 0; serial, see
    :func:`several_cells_parallel`).

    ``weight`` (``p(x)``, the grid as 3 axes, any strides) is not read when ``uniform > 0``
    (the weight of every cell under a uniform prior). The cells' parents get their masses
    ``pmass``, ``pa`` (``a_V``), ``pcombined`` and ``pb``; their ``phi`` sums go straight into
    the upper level and are never stored (as in the one-variable ``fused_cells``). The upper
    level gets ``mass``, ``f``, ``g`` (what the level above needs), ``a``, ``combined``, ``b``.
    Without ``store`` the parents' masses and ``a_V`` are not stored (:func:`parent_nodes`
    computes them for the nodes asked for); ``psums`` (parent rows, V) gets each parent row's
    sums of the ``a_V`` either way.
    A cell's ``G = phi(p(x))`` (its weight, not the rounded sum of its classes), as in the
    one-variable pass. A row of cells at a time: ``p(x, v)`` of the row, its ``phi`` by
    :func:`phi_many`, then the sums into the parents.
    """
    rows, cols, deep = inputs[0].shape[0], inputs[0].shape[1], inputs[0].shape[2]
    n_columns, n_variables = mass.shape[0], layout.shape[0]
    prows, p1, p2 = pcombined.shape[0], pcombined.shape[1], pcombined.shape[2]
    n1, n2 = mass.shape[2], mass.shape[3]
    width, parents, uppers = cols * deep, p1 * p2, n1 * n2
    max_classes = 2
    for v in range(n_variables):
        max_classes = max(max_classes, layout[v, 1])
    joints = np.empty((max_classes, width))
    phis = np.empty(width)
    w = np.empty(width)
    cell_g = np.empty(width)
    bits = np.empty(2 * max(width, parents), dtype=np.int64)
    acc_m = np.empty((n_columns, parents))
    acc_f = np.empty((n_variables, parents))
    acc_g = np.empty(parents)
    node_phi = np.empty((n_columns, parents))
    total = np.empty((2, parents))
    f_row = np.empty((n_variables, parents))
    g_row = np.empty(parents)
    up_m = np.empty((n_columns, uppers))
    up_f = np.empty((n_variables, uppers))
    up_g = np.empty(uppers)
    up_f_row = np.empty((n_variables, uppers))
    up_g_row = np.empty(uppers)
    parent_of = np.empty(width, dtype=np.int64)
    for jj in range(cols):
        for kk in range(deep):
            parent_of[jj * deep + kk] = (jj // 2) * p2 + kk // 2
    no_sums = np.zeros(n_variables)
    upper_of = np.empty(parents, dtype=np.int64)
    for jp in range(p1):
        for kp in range(p2):
            upper_of[jp * p2 + kp] = (jp // 2) * n2 + kp // 2
    if uniform > 0.0:
        w[:] = uniform
        phi_many(w, bits, cell_g, width)
    for upper in range(start, stop):
        up_m[:] = 0.0
        up_f[:] = 0.0
        up_g[:] = 0.0
        for dp in range(2):
            i = 2 * upper + dp
            if i >= prows:
                break
            acc_m[:] = 0.0
            acc_f[:] = 0.0
            acc_g[:] = 0.0
            for di in range(2):
                ii = 2 * i + di
                if ii >= rows:
                    break
                if uniform <= 0.0:
                    for jj in range(cols):
                        for kk in range(deep):
                            w[jj * deep + kk] = weight[ii, jj, kk]
                    phi_many(w, bits, cell_g, width)
                add_one(cell_g, acc_g, parent_of, deep)
                for v in range(n_variables):
                    n_classes, column = layout[v, 1], layout[v, 2]
                    joint_rows(inputs[layout[v, 0]][ii], w, joints)
                    for y in range(n_classes):
                        phi_many(joints[y], bits, phis, width)
                        add_children(joints[y], phis, acc_m[column + y], acc_f[v], parent_of, deep, p2)
            finish_row(
                acc_m,
                acc_f,
                acc_g,
                layout,
                signed,
                i,
                pmass,
                pa,
                pcombined,
                pb,
                tolerance,
                node_phi,
                total,
                bits,
                f_row,
                g_row,
                store,
                psums[i],
            )
            for node in range(parents):
                target = upper_of[node]
                for c in range(n_columns):
                    up_m[c, target] += acc_m[c, node]
                for v in range(n_variables):
                    up_f[v, target] += f_row[v, node]
                up_g[target] += g_row[node]
        finish_row(
            up_m,
            up_f,
            up_g,
            layout,
            signed,
            upper,
            mass,
            a,
            combined,
            b,
            tolerance,
            node_phi,
            total,
            bits,
            up_f_row,
            up_g_row,
            True,
            no_sums,
        )
        store_row(up_f_row, up_g_row, upper, f, g)


def joint_rows(source, w, joints):
    """``joints[y, x] = p(x, v = y) = p(v = y | x) p(x)`` for the cells ``x`` of a row of one
    variable's input ``source`` (cols, deep, K) (cells in C order, ``w`` their ``p(x)``), in
    one pass over the row (the K values of a cell are adjacent): ``p(v|x)`` is the cell's
    row divided by its sum (added class by class in order, as the checks and
    :func:`~ibtree.core.variables.renormalised` add it); for K = 2, ``p(v=0|x) = 1 -
    p(v=1|x)``, as for occupancy."""
    cols, deep, n_classes = source.shape
    for jj in range(cols):
        for kk in range(deep):
            x = jj * deep + kk
            total = source[jj, kk, 0] + source[jj, kk, 1]
            for y in range(2, n_classes):
                total += source[jj, kk, y]
            if n_classes == 2:
                second = source[jj, kk, 1] / total
                joints[0, x] = (1.0 - second) * w[x]
                joints[1, x] = second * w[x]
            else:
                for y in range(n_classes):
                    joints[y, x] = source[jj, kk, y] / total * w[x]


def add_children(values, phis, mass_sums, phi_sums, parent_of, deep, p2):
    """Add a row of cells' ``values`` and ``phis`` into their parents' sums (C order of the
    parent row; ``parent_of`` maps a cell of the row to its parent). A 2-D grid (``deep ==
    1``) adds the two children of a parent in one step, without the index table."""
    width = values.shape[0]
    if deep == 1:
        pairs = width // 2
        for parent in range(pairs):
            mass_sums[parent] += values[2 * parent] + values[2 * parent + 1]
            phi_sums[parent] += phis[2 * parent] + phis[2 * parent + 1]
        if width % 2 == 1:
            mass_sums[pairs] += values[width - 1]
            phi_sums[pairs] += phis[width - 1]
        return
    for x in range(width):
        parent = parent_of[x]
        mass_sums[parent] += values[x]
        phi_sums[parent] += phis[x]


def add_one(values, sums, parent_of, deep):
    """:func:`add_children` of one row of values (the cells' ``G``)."""
    width = values.shape[0]
    if deep == 1:
        pairs = width // 2
        for parent in range(pairs):
            sums[parent] += values[2 * parent] + values[2 * parent + 1]
        if width % 2 == 1:
            sums[pairs] += values[width - 1]
        return
    for x in range(width):
        sums[parent_of[x]] += values[x]


def store_row(f_row, g_row, i, f, g):
    """Copy a row's ``F`` (V, n) and ``G`` (n,) into row ``i`` of the level's ``f``, ``g``."""
    n2 = g.shape[2]
    for node in range(g_row.shape[0]):
        j = node // n2
        k = node - j * n2
        for v in range(f_row.shape[0]):
            f[v, i, j, k] = f_row[v, node]
        g[i, j, k] = g_row[node]


def parent_nodes(inputs, layout, signed, weight, uniform, nodes, tolerance, mass, a, combined, b):
    """The cells' parents ``nodes`` (n, 3) (their indices, the grid as 3 axes) as
    :func:`several_cells` computes them, bit for bit: the children in the order it adds
    them, the same :func:`phi_many` and :func:`finish_row`. Outputs ``mass`` (C, 1, n, 1),
    ``a`` (V, 1, n, 1), ``combined`` and ``b`` (1, n, 1): the nodes as one row of a level.
    For the few parents a tree reads, when the pass did not store them (a node at a time:
    not the way to build a whole level)."""
    rows, cols, deep = inputs[0].shape[0], inputs[0].shape[1], inputs[0].shape[2]
    n_columns, n_variables = mass.shape[0], layout.shape[0]
    n = nodes.shape[0]
    acc_m = np.zeros((n_columns, n))
    acc_f = np.zeros((n_variables, n))
    acc_g = np.zeros(n)
    node_phi = np.empty((n_columns, n))
    total = np.empty((2, n))
    f_row = np.empty((n_variables, n))
    g_row = np.empty(n)
    bits = np.empty(2 * max(4, n), dtype=np.int64)
    w = np.empty(4)
    cell_g = np.empty(4)
    p = np.empty(4)
    sums = np.empty(4)
    phis = np.empty(4)
    at_j = np.empty(4, dtype=np.int64)
    at_k = np.empty(4, dtype=np.int64)
    a_sums = np.zeros(n_variables)
    for node in range(n):
        ip, jp, kp = nodes[node, 0], nodes[node, 1], nodes[node, 2]
        for di in range(2):
            ii = 2 * ip + di
            if ii >= rows:
                break
            count = 0  # this row's children of the node, in the order of several_cells
            for dj in range(2):
                jj = 2 * jp + dj
                if jj >= cols:
                    break
                for dk in range(2):
                    kk = 2 * kp + dk
                    if kk >= deep:
                        break
                    at_j[count], at_k[count] = jj, kk
                    w[count] = uniform if uniform > 0.0 else weight[ii, jj, kk]
                    count += 1
            phi_many(w, bits, cell_g, count)
            acc_g[node] = group_add(acc_g[node], cell_g, count, deep)
            for v in range(n_variables):
                n_classes, column = layout[v, 1], layout[v, 2]
                source = inputs[layout[v, 0]][ii]
                for x in range(count):  # as joint_rows
                    row_sum = source[at_j[x], at_k[x], 0] + source[at_j[x], at_k[x], 1]
                    for y in range(2, n_classes):
                        row_sum += source[at_j[x], at_k[x], y]
                    sums[x] = row_sum
                for y in range(n_classes):
                    for x in range(count):  # as joint_rows
                        if n_classes == 2 and y == 0:
                            p[x] = (1.0 - source[at_j[x], at_k[x], 1] / sums[x]) * w[x]
                        else:
                            p[x] = source[at_j[x], at_k[x], y] / sums[x] * w[x]
                    phi_many(p, bits, phis, count)
                    acc_m[column + y, node] = group_add(acc_m[column + y, node], p, count, deep)
                    acc_f[v, node] = group_add(acc_f[v, node], phis, count, deep)
    finish_row(
        acc_m,
        acc_f,
        acc_g,
        layout,
        signed,
        0,
        mass,
        a,
        combined,
        b,
        tolerance,
        node_phi,
        total,
        bits,
        f_row,
        g_row,
        True,
        a_sums,
    )


def group_add(total, values, count, deep):
    """``total`` plus a node's ``count`` children of one row, added as :func:`add_children`
    adds them: a pair in one step for a 2-D grid (``deep == 1``), one by one otherwise."""
    if deep == 1:
        return total + (values[0] + values[1]) if count == 2 else total + values[0]
    for x in range(count):
        total += values[x]
    return total


def several_level(child_mass, child_f, child_g, layout, signed, mass, f, g, a, combined, b, tolerance, start, stop):
    """One level above another, every variable at once: as :func:`several_cells`, from the
    children's masses ``child_mass`` (C, ...), ``phi`` sums ``child_f`` (V, ...) and
    ``child_g`` (3-axis views of that level)."""
    rows, cols, deep = child_g.shape
    n_columns, n_variables = mass.shape[0], layout.shape[0]
    n1, n2 = mass.shape[2], mass.shape[3]
    parents = n1 * n2
    bits = np.empty(2 * parents, dtype=np.int64)
    acc_m = np.empty((n_columns, parents))
    acc_f = np.empty((n_variables, parents))
    acc_g = np.empty(parents)
    node_phi = np.empty((n_columns, parents))
    total = np.empty((2, parents))
    f_row = np.empty((n_variables, parents))
    g_row = np.empty(parents)
    no_sums = np.zeros(n_variables)
    for i in range(start, stop):
        acc_m[:] = 0.0
        acc_f[:] = 0.0
        acc_g[:] = 0.0
        for di in range(2):
            ii = 2 * i + di
            if ii >= rows:
                break
            for jj in range(cols):
                for kk in range(deep):
                    parent = (jj // 2) * n2 + kk // 2
                    for c in range(n_columns):
                        acc_m[c, parent] += child_mass[c, ii, jj, kk]
                    for v in range(n_variables):
                        acc_f[v, parent] += child_f[v, ii, jj, kk]
                    acc_g[parent] += child_g[ii, jj, kk]
        finish_row(
            acc_m,
            acc_f,
            acc_g,
            layout,
            signed,
            i,
            mass,
            a,
            combined,
            b,
            tolerance,
            node_phi,
            total,
            bits,
            f_row,
            g_row,
            True,
            no_sums,
        )
        store_row(f_row, g_row, i, f, g)


def several_cells_parallel(
    inputs,
    layout,
    signed,
    weight,
    uniform,
    pmass,
    pa,
    pcombined,
    pb,
    psums,
    store,
    mass,
    f,
    g,
    a,
    combined,
    b,
    tolerance,
    chunks,
):
    """:func:`several_cells` over all upper rows in ``chunks`` pieces, in parallel once compiled."""
    rows = mass.shape[1]
    for chunk in numba_prange(chunks):
        several_cells(
            inputs,
            layout,
            signed,
            weight,
            uniform,
            pmass,
            pa,
            pcombined,
            pb,
            psums,
            store,
            mass,
            f,
            g,
            a,
            combined,
            b,
            tolerance,
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


def several_level_parallel(child_mass, child_f, child_g, layout, signed, mass, f, g, a, combined, b, tolerance, chunks):
    """:func:`several_level` over all rows in ``chunks`` pieces, in parallel once compiled."""
    rows = mass.shape[1]
    for chunk in numba_prange(chunks):
        several_level(
            child_mass,
            child_f,
            child_g,
            layout,
            signed,
            mass,
            f,
            g,
            a,
            combined,
            b,
            tolerance,
            chunk * rows // chunks,
            (chunk + 1) * rows // chunks,
        )


# -- checks of p(v | x) --------------------------------------------------------------------------
def check_rows(values, atol, start, stop):
    """Check the rows ``start .. stop - 1`` of ``values`` (``(n, K)``: ``n`` cells'
    ``p(v | x)``), returning the first bad row (``stop`` if none).

    A row is bad if an entry is NaN or outside [0, 1] or the row does not sum to 1 within
    ``atol``. Nothing is stored (the level pass renormalises the rows where it reads them).
    K >= 3 goes through :func:`check_block` (three times faster than a cell at a time,
    measured at K = 3).
    """
    n_classes = values.shape[1]
    if n_classes > 2:
        for block in range(start, stop, CHECK_BLOCK):
            end = min(block + CHECK_BLOCK, stop)
            if not check_block(values, atol, block, end):
                return first_bad_row(values, atol, block, end)
        return stop
    for cell in range(start, stop):
        first, second = values[cell, 0], values[cell, 1]
        if not (first >= 0.0 and first <= 1.0 and second >= 0.0 and second <= 1.0):  # NaN fails
            return cell
        total = first + second
        if not (total >= 1.0 - atol and total <= 1.0 + atol):
            return cell
    return stop


#: Rows a block of :func:`check_block` checks at a time.
CHECK_BLOCK = 512


def check_block(values, atol, start, stop):
    """Whether rows ``start .. stop - 1`` pass :func:`check_rows` (K >= 3): the bad entries
    and sums counted without a branch, a loop that vectorises."""
    n_classes = values.shape[1]
    bad = 0
    for cell in range(start, stop):
        total = 0.0
        for y in range(n_classes):
            value = values[cell, y]
            bad += 0 if (value >= 0.0) & (value <= 1.0) else 1
            total += value
        bad += 0 if (total >= 1.0 - atol) & (total <= 1.0 + atol) else 1
    return bad == 0


def first_bad_row(values, atol, start, stop):
    """The first row among ``start .. stop - 1`` that :func:`check_rows` refuses (``stop`` if
    none)."""
    n_classes = values.shape[1]
    for cell in range(start, stop):
        total = 0.0
        for y in range(n_classes):
            value = values[cell, y]
            if not (value >= 0.0 and value <= 1.0):
                return cell
            total += value
        if not (total >= 1.0 - atol and total <= 1.0 + atol):
            return cell
    return stop


def check_rows_parallel(values, atol, chunks):
    """:func:`check_rows` over all rows in ``chunks`` pieces, in parallel once compiled; the
    first bad row overall (``n`` if none)."""
    n = values.shape[0]
    first = np.full(chunks, n)
    for chunk in numba_prange(chunks):
        stop = (chunk + 1) * n // chunks
        found = check_rows(values, atol, chunk * n // chunks, stop)
        if found < stop:
            first[chunk] = found
    return first.min()


#: ``range`` in plain Python; ``numba.prange`` once compiled.
numba_prange = range

#: The kernels of this module, compiled on first use.
KERNELS = KernelSet(
    __name__,
    serial=(
        "phi",
        "phi_many",
        "finish_row",
        "joint_rows",
        "add_children",
        "add_one",
        "store_row",
        "several_cells",
        "several_level",
        "parent_nodes",
        "group_add",
        "check_rows",
        "check_block",
        "first_bad_row",
    ),
    parallel=("several_cells_parallel", "several_level_parallel", "check_rows_parallel"),
    options={"error_model": "numpy"},
)
