"""The whole hierarchy at once: the critical beta of every node, exactly (DESIGN.md section 4).

The optimal trees are nested in beta: ``beta1 < beta2`` implies that ``T_q*(beta1)`` is a
subtree of ``T_q*(beta2)``. Every node ``t`` of ``T_W`` therefore has a critical value
``beta*(t)`` and

    t is interior in the tree for beta  <=>  beta > beta*(t),   beta*(child) >= beta*(parent).

:func:`beta_path` computes every ``beta*`` in one bottom-up pass:

* Q-tree search: with ``gamma = 1 / beta`` the node-wise value ``Q(t; gamma)`` is a convex,
  piecewise-linear, non-increasing function of ``gamma``. Its pieces are *groups*: connected
  sets of nodes rooted at a node, with summed ``A = sum a``, ``B = sum b``, which are expanded
  together once ``beta > B / A``. Each node starts a group ``(a(t), b(t))``, takes the union
  of its children's heaps of groups (keyed by ``B / A``) and, while the smallest key of the
  heap is below its own ``B / A``, pops that group and absorbs it (a group that would open
  earlier, but only through ``t``). The final ``B / A`` of a group is ``beta*`` of every node in
  it. The heaps are pairing heaps (meld in ``O(1)``, pop in amortised ``O(log n)``), so the
  pass is ``O(N log N)`` for ``N`` nodes, over arrays in Z order (no per-node Python objects);
  it is compiled with Numba when Numba is installed (the ``speed`` extra) and otherwise runs
  as plain Python, correct but some fifty times slower.
* Greedy: ``beta*(t) = max(b(t) / a(t), beta*(parent))`` top-down (``b / a = inf`` when
  ``a = 0``).

From the ``beta*`` arrays, the tree for any beta is a comparison per node, and the
*breakpoints* (the distinct finite ``beta*``) give the exact cardinality curve and
information plane as step functions, and resource budgets by binary search.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from numbers import Integral, Real
from types import SimpleNamespace

import numpy as np

from .abstraction import Abstraction, _upsample, abstraction_from_masks
from .errors import InputError
from .levels import Levels
from .search import _levels_of, validate_beta
from .problem import Problem

__all__ = ["BetaPath", "Breakpoints", "beta_path", "ALGORITHMS"]

#: The algorithms a path can follow, named as in :class:`~ibtree.abstraction.Abstraction`.
ALGORITHMS = ("qtree", "greedy")

#: Largest finite float64. A group with ``A > 0`` whose ratio ``B / A`` overflows gets this
#: critical value, so that it is still expanded at ``beta = inf`` (as the direct searches do).
_LARGEST = float(np.finfo(np.float64).max)
#: Smallest positive float64 (subnormal): the critical value of a positive cost over a gain
#: so large that the ratio underflows.
_SMALLEST = float(np.nextafter(0.0, 1.0))
#: Critical values within this relative distance above the smallest of a run are one
#: breakpoint, at that smallest value. Exact ties (mirror-symmetric blocks, repeated
#: patterns) come out of floating point a few 1e-16 to 1e-14 apart, because ``a`` and ``b``
#: are rounded differently at different positions; this joins them again. The tree at a
#: beta inside such a run (a band of relative width 1e-12) is the one above the whole run.
TIE_TOLERANCE = 1e-12


# -- kernels -------------------------------------------------------------------------------
def _build_kernels(jit):
    """Define the loop kernels, compiled with ``jit`` (``numba.njit``, or identity)."""

    @jit
    def _morton_codes(level, ndim):
        """Z-order code of every node of ``level``, in C order of its ``(2**level,)*ndim`` grid."""
        count = 1 << (level * ndim)
        mask = (1 << level) - 1
        codes = np.empty(count, dtype=np.int64)
        for flat in range(count):
            code = 0
            rest = flat
            for axis in range(ndim - 1, -1, -1):
                coordinate = rest & mask
                rest >>= level
                shift = ndim - 1 - axis
                for bit in range(level):
                    code |= ((coordinate >> bit) & 1) << (bit * ndim + shift)
            codes[flat] = code
        return codes


    @jit
    def _ratio(gain, cost):
        """``cost / gain`` as a critical beta: inf for no gain; 0 only for no cost.

        Overflow is clamped to the largest finite float (still expanded at ``beta = inf``) and
        underflow to the smallest positive one (``beta* = 0`` exactly when the cost is 0).
        """
        if gain > 0.0:
            value = cost / gain
            if value > _LARGEST:
                value = _LARGEST
            elif value == 0.0 and cost > 0.0:
                value = _SMALLEST
            return value
        return np.inf


    @jit
    def _precedes(first, second, key):
        """Heap order: smaller critical value first; ties to the lower node id (an ancestor)."""
        return key[first] < key[second] or (key[first] == key[second] and first < second)


    @jit
    def _meld(first, second, key, child, sibling):
        """Meld two pairing-heap roots (either may be -1: empty); return the new root."""
        if first < 0:
            return second
        if second < 0:
            return first
        if _precedes(second, first, key):
            first, second = second, first
        sibling[second] = child[first]
        child[first] = second
        return first


    @jit
    def _pop(root, key, child, sibling):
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
            merged = _meld(current, second, key, child, sibling)
            sibling[merged] = pending
            pending = merged
            current = following
        if pending < 0:
            return -1
        result = pending
        pending = sibling[result]
        while pending >= 0:
            following = sibling[pending]
            result = _meld(result, pending, key, child, sibling)
            pending = following
        return result


    @jit
    def _two_sum_add(hi, lo, value_hi, value_lo):
        """``(hi + lo) + (value_hi + value_lo)`` as a new unevaluated pair (TwoSum)."""
        total = hi + value_hi
        virtual = total - hi
        lo = lo + (hi - (total - virtual)) + (value_hi - virtual) + value_lo
        return total, lo


    @jit
    def _qtree_critical_values(gain, cost, leaf_gain, offsets, ndim, child, sibling, owner, heap):
        """Group merging over all interior nodes of ``T_W``, bottom-up.

        Nodes are numbered level by level (root 0), each level in Z order, so that the children
        of node ``m`` of level ``k`` are ``offsets[k+1] + m * 2**d + c``; ``gain``, ``cost`` and
        ``leaf_gain`` are ``a``, ``b`` and the change in the number of inside leaves on
        expanding the node (:func:`_leaf_gains`) in that numbering. ``child``, ``sibling``
        (``-1``), ``owner`` and ``heap`` are work arrays of the node count. Returns ``beta*`` of
        every node, and for every final group with a finite critical value: that value, its
        summed ``a``, ``b`` and its change in the number of inside leaves.
        """
        count = gain.size
        depth = offsets.size - 1
        n_children = 1 << ndim
        key = np.empty(count)
        gain_hi = np.empty(count)
        gain_lo = np.empty(count)
        cost_hi = np.empty(count)
        cost_lo = np.empty(count)
        leaves = np.empty(count, dtype=np.int64)
        for level in range(depth - 1, -1, -1):
            start = offsets[level]
            below = offsets[level + 1]
            for index in range(below - start):
                node = start + index
                root = -1
                if level < depth - 1:
                    first_child = below + index * n_children
                    for offset in range(n_children):
                        root = _meld(root, heap[first_child + offset], key, child, sibling)
                # Group sums as unevaluated pairs hi + lo, so that neither B / A nor the
                # information plane accumulates rounding over millions of nodes.
                a_hi, a_lo = gain[node], 0.0
                b_hi, b_lo = cost[node], 0.0
                n_leaf = int(leaf_gain[node])
                value = _ratio(a_hi, b_hi)
                while root >= 0 and key[root] < value:
                    absorbed = root
                    owner[absorbed] = node
                    a_hi, a_lo = _two_sum_add(a_hi, a_lo, gain_hi[absorbed], gain_lo[absorbed])
                    b_hi, b_lo = _two_sum_add(b_hi, b_lo, cost_hi[absorbed], cost_lo[absorbed])
                    n_leaf += leaves[absorbed]
                    root = _pop(absorbed, key, child, sibling)
                    value = _ratio(a_hi + a_lo, b_hi + b_lo)
                key[node] = value
                gain_hi[node] = a_hi
                gain_lo[node] = a_lo
                cost_hi[node] = b_hi
                cost_lo[node] = b_lo
                leaves[node] = n_leaf
                child[node] = -1
                heap[node] = _meld(root, node, key, child, sibling)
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


    @jit
    def _neumaier_add(total, compensation, value):
        """Add ``value`` to the compensated sum ``total + compensation`` (Neumaier)."""
        s = total + value
        if abs(total) >= abs(value):
            compensation += (total - s) + value
        else:
            compensation += (value - s) + total
        return s, compensation


    @jit
    def _accumulate_breakpoints(order, keys, gains, costs, leaves, tolerance):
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
            y_sum, y_comp = _neumaier_add(y_sum, y_comp, gains[group])
            x_sum, x_comp = _neumaier_add(x_sum, x_comp, costs[group])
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

    return SimpleNamespace(
        morton_codes=_morton_codes,
        ratio=_ratio,
        precedes=_precedes,
        meld=_meld,
        pop=_pop,
        two_sum_add=_two_sum_add,
        neumaier_add=_neumaier_add,
        qtree_critical_values=_qtree_critical_values,
        accumulate_breakpoints=_accumulate_breakpoints,
    )


@functools.cache
def _kernels() -> SimpleNamespace:
    """The kernels, compiled with Numba if it is installed (imported here, on first use, so
    that ``import ibtree`` stays light); otherwise the same code as plain Python."""
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - exercised in a subprocess by the tests
        return _build_kernels(lambda function: function)
    return _build_kernels(njit)


# -- helpers ---------------------------------------------------------------------------------
def _leaf_gains(problem: Problem, level: int) -> np.ndarray:
    """Change in the number of leaves when each node of ``level`` is expanded.

    Only leaves with at least one cell in the original grid are counted (as
    :class:`~ibtree.abstraction.Abstraction` does): expanding ``t`` removes ``t`` (if it is
    inside) and adds its children that are inside. Shape ``(2**level,) * d``, int64.
    """
    depth = problem.depth
    children_per_axis = []
    inside_per_axis = []
    for size in problem.shape:
        index = np.arange(1 << level, dtype=np.int64)
        inside_per_axis.append((index << (depth - level)) < size)
        first = (2 * index) << (depth - level - 1)
        second = (2 * index + 1) << (depth - level - 1)
        children_per_axis.append((first < size).astype(np.int64) + (second < size))
    children = np.array(1, dtype=np.int64)  # outer products over the axes, from a scalar
    inside = np.array(True)
    for count, is_inside in zip(children_per_axis, inside_per_axis):
        children = np.multiply.outer(children, count)
        inside = np.logical_and.outer(inside, is_inside)
    return children - inside


def _to_z_order(arrays, codes: list[np.ndarray], dtype=np.float64) -> np.ndarray:
    """Concatenate per-level arrays into one vector of ``dtype``, each level in Z order."""
    out = np.empty(sum(code.size for code in codes), dtype=dtype)
    start = 0
    for array, code in zip(arrays, codes):
        out[start + code] = array.reshape(-1)
        start += code.size
    return out


def _qtree_beta_star(levels: Levels) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``beta*`` per level for Q-tree search, and the groups (critical value, A, B, leaves)."""
    problem = levels.problem
    depth, ndim = problem.depth, problem.ndim
    kernels = _kernels()
    codes = [kernels.morton_codes(level, ndim) for level in range(depth)]
    offsets = np.zeros(depth + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([code.size for code in codes])
    count = int(offsets[-1])
    gain = _to_z_order(levels.a, codes)
    cost = _to_z_order(levels.b, codes)
    # Between -1 and 2**d - 1: int8 keeps this input a byte per node.
    leaf_gain = _to_z_order((_leaf_gains(problem, level) for level in range(depth)), codes, np.int8)
    index_type = np.int32 if count < 2**31 else np.int64
    child = np.full(count, -1, dtype=index_type)
    sibling = np.full(count, -1, dtype=index_type)
    owner = np.full(count, -1, dtype=index_type)
    heap = np.full(count, -1, dtype=index_type)
    beta_star, *groups = kernels.qtree_critical_values(
        gain, cost, leaf_gain, offsets, ndim, child, sibling, owner, heap
    )
    per_level = tuple(
        beta_star[offsets[level] + codes[level]].reshape((1 << level,) * ndim)
        for level in range(depth)
    )
    return per_level, tuple(groups)


def _greedy_beta_star(levels: Levels) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``beta*`` per level for Greedy, and the nodes with finite ``beta*`` as groups."""
    problem = levels.problem
    per_level: list[np.ndarray] = []
    keys, gains, costs, leaves = [], [], [], []
    for level in range(levels.depth):
        gain, cost = levels.a[level], levels.b[level]
        ratio = np.full(gain.shape, np.inf)
        with np.errstate(over="ignore", under="ignore"):
            np.divide(cost, gain, out=ratio, where=gain > 0)
        ratio[(gain > 0) & np.isinf(ratio)] = _LARGEST
        ratio[(ratio == 0) & (cost > 0)] = _SMALLEST
        if level > 0:
            np.maximum(ratio, _upsample(per_level[-1]), out=ratio)
        per_level.append(ratio)
        finite = np.isfinite(ratio)
        keys.append(ratio[finite])
        gains.append(gain[finite])
        costs.append(cost[finite])
        leaves.append(_leaf_gains(problem, level)[finite])
    groups = tuple(np.concatenate(part) for part in (keys, gains, costs, leaves))
    return tuple(per_level), groups


def _breakpoint_table(keys, gains, costs, leaves) -> tuple["Breakpoints", np.ndarray, np.ndarray]:
    """Sort groups by critical value and accumulate the measures of the tree above each.

    Returns the table and the critical values that join a tie (``moved_from``, sorted) with
    the breakpoint each joins (``moved_to``).
    """
    order = np.argsort(keys)
    *columns, moved_from, moved_to = _kernels().accumulate_breakpoints(
        order,
        keys,
        gains.astype(np.float64),
        costs.astype(np.float64),
        leaves.astype(np.int64),
        TIE_TOLERANCE,
    )
    for array in columns:
        array.flags.writeable = False
    return Breakpoints(*columns), moved_from, moved_to


def _join_ties(values: np.ndarray, moved_from: np.ndarray, moved_to: np.ndarray) -> np.ndarray:
    """``values`` with every entry of ``moved_from`` replaced by its ``moved_to`` (new array)."""
    values = np.array(values, dtype=np.float64)
    if moved_from.size:
        flat = values.reshape(-1)
        where = np.minimum(np.searchsorted(moved_from, flat), moved_from.size - 1)
        hit = moved_from[where] == flat
        flat[hit] = moved_to[where[hit]]
    return values


# -- public API ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Breakpoints:
    """The distinct finite critical values of a path and the tree just above each.

    The tree is constant on ``(beta[j], beta[j+1]]`` (and on ``(beta[-1], inf]``); below
    ``beta[0]`` it is the root alone (1 leaf, 0 bits). Together the arrays are the exact
    step functions ``beta -> n_leaves``, ``I(T;X)``, ``I(T;Y)``: the cardinality curve and
    the information plane, every step, nothing sampled.

    Attributes
    ----------
    beta : ndarray of float64, shape (m,)
        Sorted distinct finite ``beta*``, each more than a relative :data:`TIE_TOLERANCE`
        above the previous (``0`` can occur: a split with gain and no cost).
    n_leaves : ndarray of int64, shape (m,)
        Leaves (inside the original grid) of the tree for ``beta`` just above ``beta[j]``.
    I_TX, I_TY : ndarray of float64, shape (m,)
        ``I(T;X)`` and ``I(T;Y)`` of that tree, in bits.

    All three are non-decreasing in ``j``.

    Examples
    --------
    >>> import ibtree
    >>> path = ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 0.0, 0.2, 1.0]))
    >>> [[round(value, 4) for value in row] for row in path.breakpoints.rows()]
    [[2.1404, 3, 1.5, 0.7008]]
    """

    beta: np.ndarray
    n_leaves: np.ndarray
    I_TX: np.ndarray
    I_TY: np.ndarray

    def __len__(self) -> int:
        return int(self.beta.shape[0])

    def rows(self) -> list[list[float | int]]:
        """``[[beta, n_leaves, I_TX, I_TY], ...]`` as Python numbers (for JSON)."""
        return [
            [float(b), int(n), float(x), float(y)]
            for b, n, x, y in zip(self.beta, self.n_leaves, self.I_TX, self.I_TY)
        ]


@dataclass(frozen=True, eq=False)
class BetaPath:
    """Every optimal tree of a map at once: the critical ``beta*`` of every node of ``T_W``.

    Build it with :func:`beta_path`.

    Attributes
    ----------
    levels : Levels
        The node quantities the path was computed from.
    algorithm : str
        ``"qtree"`` (Q-tree search) or ``"greedy"``.
    beta_star : tuple of ndarray of float64
        ``beta_star[k]`` has shape ``(2**k,) * d`` for ``k = 0 .. depth - 1``: node ``t`` is
        interior in the tree for ``beta`` iff ``beta > beta_star[k][t]``; ``inf`` means never
        expanded (no gain below it), ``0`` expanded for every ``beta > 0``. Non-decreasing
        from parent to child. Read-only.
    breakpoints : Breakpoints
        The distinct finite ``beta*`` with the measures of the tree just above each.

    Notes
    -----
    *Exact* means: the decision ``beta > beta*(t)`` is the one exact arithmetic makes on the
    node quantities ``a``, ``b`` of :mod:`ibtree.levels`, up to the rounding of one division
    of compensated group sums (relative error about ``1e-16``). Exact ties that rounding
    splits (mirror-symmetric blocks give critical values a few ``1e-16`` to ``1e-14`` apart)
    are joined again: values within a relative :data:`TIE_TOLERANCE` (``1e-12``) above the
    smallest of a run are set to it. The direct searches decide ``a - b / beta > 0`` (Greedy)
    and ``Q > 0`` (Q-tree) in floating point, so :meth:`at` can differ from them only for a
    ``beta`` within a relative ``1e-12`` of a breakpoint; the tests check that they agree at
    ``beta*(1 +- 1e-9)`` around every breakpoint and at hundreds of random betas. At a
    breakpoint itself the path's tree is the one below it (a node is not expanded at
    ``beta = beta*``, as a tie ``Q = 0`` is not); the direct search at exactly that value may
    resolve the tie either way.
    """

    levels: Levels
    algorithm: str
    beta_star: tuple[np.ndarray, ...]
    breakpoints: Breakpoints

    @property
    def shape(self) -> tuple[int, ...]:
        """The original grid shape."""
        return self.levels.problem.shape

    @property
    def depth(self) -> int:
        """Depth of ``T_W``."""
        return self.levels.depth

    @property
    def ndim(self) -> int:
        """Grid dimensions d."""
        return self.levels.ndim

    def at(self, beta) -> Abstraction:
        """The tree for ``beta``: the same as the direct search at that beta.

        Parameters
        ----------
        beta : float
            Trade-off ``> 0``; ``inf`` allowed.

        Returns
        -------
        Abstraction
            Interior nodes ``{t : beta > beta*(t)}``; ``algorithm`` is ``"qtree"`` or
            ``"greedy"`` as for :func:`~ibtree.q_tree_search` / :func:`~ibtree.greedy_search`.

        Examples
        --------
        >>> import ibtree
        >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
        >>> path = ibtree.beta_path(ibtree.Problem.from_occupancy(occupancy))
        >>> path.at(9).n_leaves, ibtree.q_tree_search(path.levels, 9).n_leaves
        (7, 7)
        """
        beta = validate_beta(beta)
        masks = [beta > level for level in self.beta_star]
        return abstraction_from_masks(self.levels, masks, beta=beta, algorithm=self.algorithm)

    def with_max_leaves(self, max_leaves) -> Abstraction:
        """The tree of the largest beta with at most ``max_leaves`` leaves.

        Parameters
        ----------
        max_leaves : int
            Budget ``K >= 1`` on the number of leaves (inside the original grid). The root
            alone has one leaf, so every ``K >= 1`` can be met.

        Returns
        -------
        Abstraction
            Its ``beta`` is the largest beta giving this tree: the next breakpoint (the tree
            holds on ``(beta[j], beta[j+1]]``), or ``inf`` for the last tree.

        Raises
        ------
        InputError
            If ``max_leaves`` is not an integer ``>= 1``, or (only with splits of zero cost,
            ``beta* = 0``) if no beta ``> 0`` gives so few leaves.

        Examples
        --------
        >>> import ibtree
        >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
        >>> path = ibtree.beta_path(ibtree.Problem.from_occupancy(occupancy))
        >>> tree = path.with_max_leaves(8)
        >>> tree.n_leaves, round(tree.beta, 3)
        (7, 9.428)
        """
        if isinstance(max_leaves, bool) or not isinstance(max_leaves, Integral):
            raise InputError(f"max leaves: expected an integer >= 1, got {max_leaves!r}")
        if max_leaves < 1:
            raise InputError(f"max leaves: expected an integer >= 1, got {int(max_leaves)}")
        table = self.breakpoints
        index = int(np.searchsorted(table.n_leaves, int(max_leaves), side="right")) - 1
        if index < 0 and len(table) and table.beta[0] == 0:
            raise InputError(
                f"max leaves: no beta > 0 gives at most {int(max_leaves)} leaves; the smallest "
                f"tree has {int(table.n_leaves[0])}"
            )
        return self._tree_above(index)

    def with_max_bits(self, max_bits) -> Abstraction:
        """The tree of the largest beta with ``I(T;X) <= max_bits``.

        Parameters
        ----------
        max_bits : float
            Budget ``R >= 0`` on ``I(T;X) = H(T)``, in bits (``inf`` allowed). The root
            alone costs 0 bits, so every ``R >= 0`` can be met.

        Returns
        -------
        Abstraction
            Its ``beta`` is the largest beta giving this tree (the next breakpoint, or
            ``inf``). The comparison uses :attr:`Breakpoints.I_TX`, which agrees with the
            tree's own ``I_TX`` to about ``1e-15`` relative.

        Raises
        ------
        InputError
            If ``max_bits`` is not a number ``>= 0``.

        Examples
        --------
        >>> import ibtree
        >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
        >>> path = ibtree.beta_path(ibtree.Problem.from_occupancy(occupancy))
        >>> tree = path.with_max_bits(2.9)
        >>> round(tree.I_TX, 6), tree.n_leaves, round(tree.beta, 3)
        (2.5, 7, 9.428)
        """
        if isinstance(max_bits, bool) or not isinstance(max_bits, (Real, np.floating, np.integer)):
            raise InputError(f"max bits: expected a number >= 0, got {max_bits!r}")
        value = float(max_bits)
        if math.isnan(value) or value < 0:
            raise InputError(f"max bits: expected a number >= 0 (inf allowed), got {value!r}")
        index = int(np.searchsorted(self.breakpoints.I_TX, value, side="right")) - 1
        return self._tree_above(index)

    def _tree_above(self, index: int) -> Abstraction:
        """The tree just above breakpoint ``index`` (``-1``: below the first), at the
        largest beta that gives it."""
        table = self.breakpoints
        beta = float(table.beta[index + 1]) if index + 1 < len(table) else math.inf
        return self.at(beta)

    def node_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Every interior node of ``T_W`` with its critical value, level by level.

        Returns
        -------
        nodes : ndarray of int64, shape (N, 1 + d)
            Rows ``(level, i_0, ..., i_{d-1})`` for ``level = 0 .. depth - 1``, each level in
            C order of its indices.
        beta_star : ndarray of float64, shape (N,)
            ``beta*`` of each row (``inf``: never expanded).

        Examples
        --------
        >>> import ibtree
        >>> path = ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 1.0]))
        >>> nodes, beta_star = path.node_table()
        >>> nodes.tolist(), beta_star.tolist()
        ([[0, 0]], [1.0])
        """
        rows = []
        for level, values in enumerate(self.beta_star):
            index = np.indices(values.shape).reshape(values.ndim, -1).T
            rows.append(np.column_stack([np.full(index.shape[0], level), index]))
        width = 1 + self.ndim
        nodes = np.concatenate(rows).astype(np.int64) if rows else np.empty((0, width), np.int64)
        values = (
            np.concatenate([level.reshape(-1) for level in self.beta_star])
            if self.beta_star
            else np.empty(0)
        )
        return nodes, values


def beta_path(problem: Problem | Levels, *, algorithm: str = "qtree") -> BetaPath:
    """Compute the critical beta of every node of ``T_W`` in one bottom-up pass.

    Parameters
    ----------
    problem : Problem or Levels
        The map (or its precomputed :func:`~ibtree.levels.compute_levels`).
    algorithm : {"qtree", "greedy"}, optional
        Follow Q-tree search (the optimal trees; default) or Greedy.

    Returns
    -------
    BetaPath
        ``path.at(beta)`` equals ``q_tree_search(problem, beta)`` (or ``greedy_search``) for
        every beta; ``path.breakpoints`` lists every change; ``path.with_max_leaves(K)`` and
        ``path.with_max_bits(R)`` answer budgets.

    Notes
    -----
    Q-tree search: ``O(N log N)`` for the ``N`` interior nodes (group merging over pairing
    heaps, see the module docstring); Greedy: whole-level array operations. Both then sort the
    finite critical values once for the breakpoints.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> problem = ibtree.Problem.from_occupancy(occupancy)
    >>> path = ibtree.beta_path(problem)
    >>> [level.round(3).tolist() for level in path.beta_star]
    [[[8.229]], [[8.229, inf], [inf, 9.428]]]
    >>> path.breakpoints.beta.round(3).tolist(), path.breakpoints.n_leaves.tolist()
    ([8.229, 9.428], [7, 10])
    >>> path.at(9).leaves.tolist() == ibtree.q_tree_search(problem, 9).leaves.tolist()
    True

    Greedy splits the root only once the root's own split pays (``beta > b / a``), and then
    everything the Q-tree had opened below it:

    >>> greedy = ibtree.beta_path(problem, algorithm="greedy").breakpoints
    >>> greedy.beta.round(3).tolist(), greedy.n_leaves.tolist()
    ([11.135], [10])
    """
    if algorithm not in ALGORITHMS:
        raise InputError(f"algorithm: expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    levels = _levels_of(problem)
    if levels.depth == 0:
        per_level: tuple[np.ndarray, ...] = ()
        groups = (np.empty(0), np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))
    elif algorithm == "qtree":
        per_level, groups = _qtree_beta_star(levels)
    else:
        per_level, groups = _greedy_beta_star(levels)
    table, moved_from, moved_to = _breakpoint_table(*groups)
    per_level = tuple(_join_ties(level, moved_from, moved_to) for level in per_level)
    for array in per_level:
        array.flags.writeable = False
    return BetaPath(levels=levels, algorithm=algorithm, beta_star=per_level, breakpoints=table)
