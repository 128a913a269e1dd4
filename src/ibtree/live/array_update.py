"""One update of a live tree by whole-array numpy operations: what
:func:`ibtree.live.kernels.update_tree` computes, a box of nodes at a time instead of node by
node.

A process that streams a few thousand updates pays more for loading Numba (about a second:
its import, and the first dispatch of a cached kernel) than for the updates themselves, and
an update touches boxes of a few thousand nodes at most, where a numpy operation costs about
a microsecond. So :class:`~ibtree.live.LiveAbstraction` with ``engine="numpy"`` updates
through :class:`ArrayUpdate`, which never imports Numba. Its cost is some forty numpy calls
a level; the node values sit in one block (rows ``p(t, y)`` per class, ``F``, ``G``, ``Q``,
``a``, ``b``) so that one call reads or writes every quantity of a box.

The values are the kernel's: the same flat layout (:mod:`ibtree.live.kernels`), children
summed in the same order (pairs along axis 0, then 1, then 2; a missing child adds 0.0,
which leaves a sum's bits unchanged), the same rounding tolerance; and the same change codes
``id * 3 + kind``, in another order (callers sort them).
"""

from __future__ import annotations

import math

import numpy as np

from .kernels import ADDED, REFRESHED, REMOVED, node_gain_cost

__all__ = ["ArrayUpdate", "ROWS"]

#: The rows of the block after the classes' ``p(t, y)``.
ROWS = ("f", "g", "q", "a", "b")

_BITS_PER_NAT = 1.0 / np.log(2.0)
#: Boxes of at most this many nodes are computed node by node in Python floats (about 10 us
#: a node, against some 40 us for a level's numpy calls).
SMALL_BOX = 4
#: Top-down, regions of at most this many nodes are visited node by node.
SMALL_REGION = 16


def _phi(values: np.ndarray) -> np.ndarray:
    """``v log v`` in nats, 0 where ``v <= 0`` (no warning)."""
    return values * np.log(np.where(values > 0.0, values, 1.0))


def _level_boxes(depth: int, lower, upper):
    """:func:`ibtree.live.kernels.level_boxes` as lists of Python ints (per level, cells last)."""
    lo, hi = [[int(v) for v in lower]], [[int(v) for v in upper]]
    for _ in range(depth):
        lo.append([v >> 1 for v in lo[-1]])
        hi.append([((v - 1) >> 1) + 1 for v in hi[-1]])
    return lo[::-1], hi[::-1]


def _phi_scalar(value: float) -> float:
    return value * math.log(value) if value > 0.0 else 0.0


def _pair_sums(block: np.ndarray, pairs) -> np.ndarray:
    """Sums of pairs of ``block`` (lead axis: quantities; its paired axes even) along the grid
    axes ``pairs``, axis 0 first: the kernel's order."""
    for axis in pairs:
        shape = block.shape[: 1 + axis] + (block.shape[1 + axis] // 2, 2) + block.shape[2 + axis :]
        split = block.reshape(shape)
        index = (slice(None),) * (2 + axis)
        block = split[index + (0,)] + split[index + (1,)]
    return block


def _padded(block: np.ndarray, full) -> np.ndarray:
    """``block`` (lead axis kept) padded with zeros at the far end to grid extents ``full``."""
    if block.shape[1:] == tuple(full):
        return block
    out = np.zeros(block.shape[:1] + tuple(full))
    out[(slice(None),) + tuple(slice(0, n) for n in block.shape[1:])] = block
    return out


class ArrayUpdate:
    """:func:`ibtree.live.kernels.update_tree` over one block of node values.

    Parameters
    ----------
    block : ndarray of float64, shape (K + 5, n)
        Rows ``p(t, y)`` of the K classes, then :data:`ROWS`, of the ``n`` nodes above the
        cells (the live tree's arrays are views of it).
    interior : ndarray of bool, shape (n,)
    shapes : (depth + 1, 3) int64
        Level shapes, the cells' last.
    offsets : (depth + 1,) int64

    Examples
    --------
    A live tree with ``engine="numpy"`` updates through one (the example of
    :class:`~ibtree.live.LiveAbstraction`):

    >>> from ibtree import Problem
    >>> from ibtree.live import LiveAbstraction
    >>> live = LiveAbstraction(Problem.from_occupancy(np.zeros((4, 4))), beta=10, engine="numpy")
    >>> live.update((2, 2), np.ones((2, 2))).added.tolist()
    [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]]
    """

    def __init__(self, block: np.ndarray, interior: np.ndarray, shapes: np.ndarray, offsets: np.ndarray):
        self.classes = block.shape[0] - len(ROWS)
        self.block = block
        self.shapes = shapes
        self.offsets = offsets
        self.depth = shapes.shape[0] - 1
        self.levels = [
            block[:, offsets[k] : offsets[k + 1]].reshape((block.shape[0],) + tuple(shapes[k]))
            for k in range(self.depth)
        ]
        self.interior = [interior[offsets[k] : offsets[k + 1]].reshape(tuple(shapes[k])) for k in range(self.depth)]
        # Per level: the grid axes along which its children pair (the children's extent > 1).
        self.pairs = [[x for x in range(3) if shapes[k + 1, x] > 1] for k in range(self.depth)]
        self.dims = [tuple(int(s) for s in shapes[k]) for k in range(self.depth + 1)]

    def rescale(self, ratio: float) -> None:
        """Every stored value at a new reference total: ``p(t, y)``, ``a``, ``b`` and ``Q``
        times ``ratio`` (``a`` and ``b`` are homogeneous of degree 1 in the masses, ``Q`` too,
        and each value takes one rounding), ``F`` and ``G`` afresh from the scaled masses."""
        classes, block = self.classes, self.block
        block[:classes] *= ratio
        block[classes + 2 :] *= ratio
        terms = _phi(block[:classes])
        block[classes] = terms[0]
        p_t = block[0] + block[1]
        for y in range(1, classes):
            block[classes] += terms[y]
        for y in range(2, classes):
            p_t += block[y]
        block[classes + 1] = _phi(p_t)

    def _children(self, level: int, lo, hi):
        """The box of children of nodes ``lo .. hi`` of ``level`` (3-axis), its extents
        padded to whole pairs, and the box's slices."""
        pairs, child = self.pairs[level], self.dims[level + 1]
        start = [2 * lo[x] if x in pairs else lo[x] for x in range(3)]
        stop = [min(2 * hi[x], child[x]) if x in pairs else hi[x] for x in range(3)]
        full = [2 * (hi[x] - lo[x]) if x in pairs else hi[x] - lo[x] for x in range(3)]
        return tuple(slice(int(s), int(e)) for s, e in zip(start, stop, strict=True)), full

    def __call__(self, cells, occupancy, weight, uniform, reference, lower, upper, refresh, beta, tolerance):
        """Recompute the ancestors of the cells ``lower .. upper`` (3-axis, past-last) and the
        interior status; return the change codes (:func:`ibtree.live.kernels.update_tree`,
        whose other parameters these are; ``refresh``: its refresh box, a pair)."""
        lo, hi = _level_boxes(self.depth, lower, upper)
        rlo, rhi = _level_boxes(self.depth, *refresh)
        classes = self.classes
        for level in range(self.depth - 1, -1, -1):
            box, full = self._children(level, lo[level], hi[level])
            if level == self.depth - 1:
                block = self._cell_terms(cells, occupancy, weight, uniform, reference, box)
            else:
                block = self.levels[level + 1][: classes + 3][(slice(None),) + box]
            nodes = (hi[level][0] - lo[level][0]) * (hi[level][1] - lo[level][1]) * (hi[level][2] - lo[level][2])
            if nodes <= SMALL_BOX:
                self._small_level(level, lo[level], hi[level], block, beta, tolerance)
                continue
            sums = _pair_sums(_padded(block, full), self.pairs[level])
            sum_q = 0.0 if level == self.depth - 1 else sums[classes + 2]
            mass = sums[:classes]
            sum_f, sum_g = sums[classes], sums[classes + 1]
            p_t = mass[0] + mass[1]
            for y in range(2, classes):  # in the kernel's order, class after class
                p_t += mass[y]
            terms = _phi(np.concatenate([mass, p_t[None]]))
            node_f = terms[0].copy()
            for y in range(1, classes):
                node_f += terms[y]
            node_g = terms[classes]
            out = np.empty((classes + len(ROWS),) + mass.shape[1:])
            out[:classes] = mass
            out[classes] = node_f
            out[classes + 1] = node_g
            gain = sum_f - sum_g
            gain -= node_f
            gain += node_g
            cost = node_g - sum_g
            # The rounding tolerance relative to the magnitudes of the terms.
            scale = np.abs(sum_f)
            scale += np.abs(sum_g)
            scale += np.abs(node_g)
            cost[cost <= tolerance * scale] = 0.0
            scale += np.abs(node_f)
            gain[gain <= tolerance * scale] = 0.0
            a = np.multiply(gain, _BITS_PER_NAT, out=out[classes + 3])
            b = np.multiply(cost, _BITS_PER_NAT, out=out[classes + 4])
            value = out[classes + 2]
            np.divide(b, beta, out=value)
            np.subtract(a, value, out=value)
            value += sum_q
            np.maximum(value, 0.0, out=value)
            self.levels[level][(slice(None),) + tuple(slice(lo[level][x], hi[level][x]) for x in range(3))] = out
        return self._statuses(lo, hi, rlo, rhi)

    def _small_level(self, level: int, lo, hi, block: np.ndarray, beta: float, tolerance: float) -> None:
        """The nodes ``lo .. hi`` of ``level`` one by one in Python floats, from ``block`` (the
        children's quantities, unpadded): the kernel's loops, for a box of a few nodes (where
        the forty numpy calls of a level cost more than the arithmetic)."""
        classes, pairs = self.classes, self.pairs[level]
        rows = block.tolist()
        extent = block.shape[1:]
        n = [hi[x] - lo[x] for x in range(3)]
        kids = [
            [[c for c in ((2 * i, 2 * i + 1) if x in pairs else (i,)) if c < extent[x]] for i in range(n[x])]
            for x in range(3)
        ]
        out = [[] for _ in range(classes + len(ROWS))]
        for ci in kids[0]:
            for cj in kids[1]:
                for ck in kids[2]:
                    sums = []
                    for row in rows:
                        total = 0.0
                        for kk in ck:
                            t = 0.0
                            for jj in cj:
                                u = 0.0
                                for ii in ci:
                                    u += row[ii][jj][kk]
                                t += u
                            total += t
                        sums.append(total)
                    sum_f, sum_g = sums[classes], sums[classes + 1]
                    sum_q = sums[classes + 2] if len(sums) > classes + 2 else 0.0
                    node_f = _phi_scalar(sums[0])
                    p_t = sums[0]
                    for y in range(1, classes):
                        node_f += _phi_scalar(sums[y])
                        p_t += sums[y]
                    node_g = _phi_scalar(p_t)
                    gain, cost = node_gain_cost(sum_f, sum_g, node_f, node_g, tolerance)
                    a, b = gain * _BITS_PER_NAT, cost * _BITS_PER_NAT
                    value = (a - b / beta) + sum_q
                    for y in range(classes):
                        out[y].append(sums[y])
                    for row, v in zip(out[classes:], (node_f, node_g, value if value > 0.0 else 0.0, a, b)):
                        row.append(v)
        box = (slice(None),) + tuple(slice(lo[x], hi[x]) for x in range(3))
        self.levels[level][box] = np.array(out).reshape((classes + len(ROWS), *n))

    def _cell_terms(self, cells, occupancy, weight, uniform, reference, box) -> np.ndarray:
        """``p(x, y)`` per class, then ``F`` and ``G`` of the cells of ``box`` (3-axis slices),
        stacked: shape (K + 2, *box)."""
        if uniform > 0.0:
            w = np.full(tuple(s.stop - s.start for s in box), uniform)
        else:
            w = weight[box]
            if reference != 1.0:
                w = w / reference
        out = np.empty((self.classes + 2,) + w.shape)
        out[-1] = _phi(w)
        if occupancy:
            q1 = cells[0][box]
            np.multiply(1.0 - q1, w, out=out[0])
            np.multiply(q1, w, out=out[1])
            # One class holding all of p(x): F = G exactly (as the level pass has it).
            terms = _phi(out[:2])
            out[2] = np.where((q1 == 0.0) | (q1 == 1.0), out[-1], terms[0] + terms[1])
            return out
        np.multiply(cells[(slice(None),) + box], w, out=out[:-2])
        terms = _phi(out[:-2])
        out[-2] = terms[0]
        for y in range(1, self.classes):
            out[-2] += terms[y]
        return out

    def _statuses(self, lo, hi, rlo, rhi) -> np.ndarray:
        """Top-down: the interior status in the children of the box above and of the nodes
        above whose status changed (their bounding box with the box); the change codes."""
        depth, codes = self.depth, []
        above_lo = above_hi = region = above_now = above_was = None  # the level above's
        for level in range(depth + 1):
            shape = self.dims[level]
            if level == 0:
                here_lo, here_hi, pairs = [0, 0, 0], [1, 1, 1], []
            else:
                pairs = self.pairs[level - 1]
                here_lo = [2 * above_lo[x] if x in pairs else above_lo[x] for x in range(3)]
                here_hi = [min(2 * above_hi[x], shape[x]) if x in pairs else above_hi[x] for x in range(3)]
            n = [here_hi[x] - here_lo[x] for x in range(3)]
            if n[0] * n[1] * n[2] <= SMALL_REGION:
                parents = (above_now, above_was, region, pairs)
                found, now, was = self._small_statuses(level, here_lo, n, parents, rlo[level], rhi[level])
                codes.extend(found)
                if level == depth:
                    break
                above_lo, above_hi = self._next_box(lo[level], hi[level], was, now, here_lo)
                above_now, above_was, region = now, was, here_lo
                continue
            inside = tuple(slice(above_lo[x] - region[x], above_hi[x] - region[x]) for x in range(3))
            both = np.stack([above_now[inside], above_was[inside]])
            for x in pairs:
                both = both.repeat(2, axis=1 + x)
            both = both[(slice(None),) + tuple(slice(0, n[x]) for x in range(3))]
            parent_now, parent_was = both[0], both[1]
            box = tuple(slice(here_lo[x], here_hi[x]) for x in range(3))
            if level == depth:
                leaf_now, leaf_was = parent_now, parent_was
            else:
                status = self.interior[level]
                was = status[box].copy()
                now = self.levels[level][self.classes + 2][box] > 0.0
                now &= parent_now
                status[box] = now
                leaf_was = parent_was & ~was
                leaf_now = parent_now & ~now
            moved = leaf_was != leaf_now
            inner = tuple(
                slice(max(rlo[level][x] - here_lo[x], 0), max(rhi[level][x] - here_lo[x], 0)) for x in range(3)
            )
            found = [(leaf_now[inner] & leaf_was[inner], REFRESHED, [here_lo[x] + inner[x].start for x in range(3)])]
            if moved.any():  # rarely: most nodes keep their status
                found += [(moved & leaf_was, REMOVED, here_lo), (moved & leaf_now, ADDED, here_lo)]
            for mask, kind, corner in found:
                where = np.nonzero(mask)
                if where[0].size:
                    ids = (where[0] + corner[0]) * shape[1] + where[1] + corner[1]
                    ids = ids * shape[2] + where[2] + corner[2]
                    codes.append((ids + int(self.offsets[level])) * 3 + kind)
            if level == depth:
                break
            above_lo, above_hi = self._next_box(lo[level], hi[level], was, now, here_lo)
            above_now, above_was, region = now, was, here_lo
        if not codes:
            return np.empty(0, dtype=np.int64)
        return np.concatenate(codes).astype(np.int64, copy=False)

    @staticmethod
    def _next_box(lo, hi, was, now, corner):
        """The nodes whose children the next level visits: the box ``lo .. hi`` and the status
        changes (``was``, ``now``: a region at ``corner``), their bounding box."""
        lower, upper = list(lo), list(hi)
        flipped = was != now
        if flipped.any():
            flipped = np.nonzero(flipped)
            for x in range(3):
                lower[x] = min(lower[x], int(flipped[x].min()) + corner[x])
                upper[x] = max(upper[x], int(flipped[x].max()) + 1 + corner[x])
        return lower, upper

    def _small_statuses(self, level: int, corner, n, parents, rlo, rhi):
        """One level of :meth:`_statuses` node by node, over a region of a few nodes at
        ``corner`` of extents ``n``; ``parents``: the level above's status after and before (a
        region at its corner) and the axes along which this level's nodes pair. Returns the
        change codes (a list of arrays) and the status after and before over the region."""
        above_now, above_was, above_corner, pairs = parents
        cells = level == self.depth
        if level:
            above_now, above_was = above_now.tolist(), above_was.tolist()
        box = tuple(slice(corner[x], corner[x] + n[x]) for x in range(3))
        if not cells:
            status = self.interior[level]
            was = status[box]
            was_rows, q_rows = was.tolist(), self.levels[level][self.classes + 2][box].tolist()
        shape, start = self.dims[level], int(self.offsets[level])
        if level:  # each axis: the parent's index in the region above, per index here
            up = [
                [(corner[x] + i >> 1 if x in pairs else corner[x] + i) - above_corner[x] for i in range(n[x])]
                for x in range(3)
            ]
        now_flat, found = [], []
        for i in range(n[0]):
            for j in range(n[1]):
                for k in range(n[2]):
                    if level:
                        pi, pj, pk = up[0][i], up[1][j], up[2][k]
                        parent_now, parent_was = above_now[pi][pj][pk], above_was[pi][pj][pk]
                    else:
                        parent_now = parent_was = True
                    if cells:
                        node_was = node_now = False
                    else:
                        node_was = was_rows[i][j][k]
                        node_now = q_rows[i][j][k] > 0.0 and parent_now
                        now_flat.append(node_now)
                    leaf_was = parent_was and not node_was
                    leaf_now = parent_now and not node_now
                    gi, gj, gk = corner[0] + i, corner[1] + j, corner[2] + k
                    if leaf_was != leaf_now:
                        kind = REMOVED if leaf_was else ADDED
                    elif leaf_now and rlo[0] <= gi < rhi[0] and rlo[1] <= gj < rhi[1] and rlo[2] <= gk < rhi[2]:
                        kind = REFRESHED
                    else:
                        continue
                    found.append((start + (gi * shape[1] + gj) * shape[2] + gk) * 3 + kind)
        codes = [np.array(found, dtype=np.int64)] if found else []
        if cells:
            return codes, None, None
        was = was.copy()
        now = np.array(now_flat, dtype=bool).reshape(n)
        status[box] = now
        return codes, now, was
