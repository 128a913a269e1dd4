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
  its kernels (:mod:`ibtree.core.kernels`) are compiled with Numba, once per machine (cached on
  disk), when Numba is installed (the ``speed`` extra) and the tree is large enough for it to
  pay; otherwise they run as plain Python, with the same results, some fifty times slower.
* Greedy: ``beta*(t) = max(b(t) / a(t), beta*(parent))`` top-down (``b / a = inf`` when
  ``a = 0``).

From the ``beta*`` arrays, the tree for any beta is a comparison per node, and the
*breakpoints* (the distinct finite ``beta*``) give the exact cardinality curve and
information plane as step functions, and resource budgets by binary search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from ..errors import InputError
from .abstraction import Abstraction, abstraction_from_masks, child_offsets
from .kernels import KERNELS, LARGEST, SMALLEST
from .levels import Levels, as_levels, level_shape, upsample
from .problem import Problem
from .search import ALGORITHMS, validate_beta
from .variables import SINGLE_NAME

__all__ = ["BetaPath", "Breakpoints", "beta_path", "critical_groups"]

#: The algorithms a path can follow, named as in :class:`~ibtree.core.abstraction.Abstraction`.

#: Critical values within this relative distance above the smallest of a run are one
#: breakpoint, at that smallest value. Exact ties (mirror-symmetric blocks, repeated
#: patterns) come out of floating point a few 1e-16 to 1e-14 apart, because ``a`` and ``b``
#: are rounded differently at different positions; this joins them again. The tree at a
#: beta inside such a run (a band of relative width 1e-12) is the one above the whole run.
TIE_TOLERANCE = 1e-12


# -- helpers ---------------------------------------------------------------------------------
def _leaf_gains(problem: Problem, level: int) -> np.ndarray:
    """Change in the number of leaves when each node of ``level`` is expanded.

    Expanding ``t`` removes ``t`` and adds its children; a node of an odd-sized level's last
    row (column, ...) has one child on that axis. Shape: the level's, int64.
    """
    below = level_shape(problem.shape, problem.depth, level + 1)
    children = np.array(1, dtype=np.int64)  # outer products over the axes, from a scalar
    for size, child_size in zip(level_shape(problem.shape, problem.depth, level), below):
        index = np.arange(size, dtype=np.int64)
        children = np.multiply.outer(children, 1 + (2 * index + 1 < child_size))
    return children - 1


def _z_order(shape: tuple[int, ...], depth: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Level-by-level Z-order numbering of the interior nodes that meet the grid.

    Returns
    -------
    flat : list of ndarray of int64
        ``flat[k][m]`` is the C-order flat index, in level ``k``'s array, of the ``m``-th
        node of level ``k`` in Z order (Morton order of the nodes that exist).
    first_child : ndarray of int64, shape (N + 1,)
        The children of node ``n`` (numbered level by level, root 0) are nodes
        ``first_child[n] .. first_child[n + 1] - 1``; none for the level above the cells.

    Notes
    -----
    Built top-down without sorting: the Z order of level ``k + 1`` is, for each node of
    level ``k`` in Z order, its existing children in the order of :func:`child_offsets`.
    """
    ndim = len(shape)
    offsets = child_offsets(ndim).astype(np.int32)
    coordinates = np.zeros((1, ndim), dtype=np.int32)
    flat: list[np.ndarray] = []
    counts: list[np.ndarray] = []
    for level in range(depth):
        here = level_shape(shape, depth, level)
        flat.append(np.ravel_multi_index(tuple(coordinates.T), here))
        if level + 1 < depth:
            children = 2 * coordinates[:, None, :] + offsets[None, :, :]
            exists = (children < np.asarray(level_shape(shape, depth, level + 1), dtype=np.int32)).all(axis=2)
            counts.append(exists.sum(axis=1))
            coordinates = children[exists]
        else:
            counts.append(np.zeros(coordinates.shape[0], dtype=np.int64))
    total = sum(level.size for level in flat)
    first_child = np.empty(total + 1, dtype=np.int64)
    first_child[0] = flat[0].size  # the root's children start level 1
    np.cumsum(np.concatenate(counts), out=first_child[1:])
    first_child[1:] += flat[0].size
    return flat, first_child


def _to_z_order(arrays, flat: list[np.ndarray], dtype=np.float64) -> np.ndarray:
    """Concatenate per-level arrays into one vector of ``dtype``, each level in Z order."""
    out = np.empty(sum(index.size for index in flat), dtype=dtype)
    start = 0
    for array, index in zip(arrays, flat):
        out[start : start + index.size] = array.reshape(-1)[index]
        start += index.size
    return out


def _qtree_beta_star(levels: Levels) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``beta*`` per level for Q-tree search, and the groups (critical value, A, B, leaves)."""
    problem = levels.problem
    depth = problem.depth
    flat, first_child = _z_order(problem.shape, depth)
    count = first_child.size - 1
    gain = _to_z_order(levels.a, flat)
    cost = _to_z_order(levels.b, flat)
    # Between -1 and 2**d - 1: int8 keeps this input a byte per node.
    leaf_gain = _to_z_order((_leaf_gains(problem, level) for level in range(depth)), flat, np.int8)
    index_type = np.int32 if count < 2**31 else np.int64
    child = np.full(count, -1, dtype=index_type)
    sibling = np.full(count, -1, dtype=index_type)
    owner = np.full(count, -1, dtype=index_type)
    heap = np.full(count, -1, dtype=index_type)
    beta_star, *groups = KERNELS.for_size(count).qtree_critical_values(
        gain, cost, leaf_gain, first_child.astype(index_type), child, sibling, owner, heap
    )
    per_level = []
    start = 0
    for level, index in enumerate(flat):
        values = np.empty(index.size)
        values[index] = beta_star[start : start + index.size]
        per_level.append(values.reshape(levels.level_shape(level)))
        start += index.size
    return tuple(per_level), tuple(groups)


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
        ratio[(gain > 0) & np.isinf(ratio)] = LARGEST
        ratio[(ratio == 0) & (cost > 0)] = SMALLEST
        if level > 0:
            np.maximum(ratio, upsample(per_level[-1], ratio.shape), out=ratio)
        per_level.append(ratio)
        finite = np.isfinite(ratio)
        keys.append(ratio[finite])
        gains.append(gain[finite])
        costs.append(cost[finite])
        leaves.append(_leaf_gains(problem, level)[finite])
    groups = tuple(np.concatenate(part) for part in (keys, gains, costs, leaves))
    return tuple(per_level), groups


def _breakpoint_table(keys, gains, costs, leaves) -> tuple[Breakpoints, np.ndarray, np.ndarray]:
    """Sort groups by critical value and accumulate the measures of the tree above each.

    Returns the table and the critical values that join a tie (``moved_from``, sorted) with
    the breakpoint each joins (``moved_to``).
    """
    order = np.argsort(keys)
    *columns, moved_from, moved_to = KERNELS.for_size(keys.size).accumulate_breakpoints(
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
            [float(b), int(n), float(x), float(y)] for b, n, x, y in zip(self.beta, self.n_leaves, self.I_TX, self.I_TY)
        ]

    def __repr__(self) -> str:
        if not len(self):
            return "Breakpoints(0: the root alone for every beta)"
        return (
            f"Breakpoints({len(self)}, beta {self.beta[0]:.6g} to {self.beta[-1]:.6g}, "
            f"leaves {int(self.n_leaves[0])} to {int(self.n_leaves[-1])})"
        )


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
        ``beta_star[k]`` has the shape of level ``k`` (``levels.a[k].shape``, the nodes that
        meet the grid) for ``k = 0 .. depth - 1``: node ``t`` is
        interior in the tree for ``beta`` iff ``beta > beta_star[k][t]``; ``inf`` means never
        expanded (no gain below it), ``0`` expanded for every ``beta > 0``. Non-decreasing
        from parent to child. Read-only.
    breakpoints : Breakpoints
        The distinct finite ``beta*`` with the measures of the tree just above each.

    Notes
    -----
    *Exact* means: the decision ``beta > beta*(t)`` is the one exact arithmetic makes on the
    node quantities ``a``, ``b`` of :mod:`ibtree.core.levels`, up to the rounding of one division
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

    def information_plane(self) -> dict[str, np.ndarray]:
        """``I(T;V)`` in bits of the tree just above every breakpoint, for every variable.

        Returns
        -------
        dict of str to ndarray of float64, shape (len(breakpoints),)
            By variable name (relevant first); non-decreasing, since every ``a_V >= 0``. For
            one variable ``{"Y": breakpoints.I_TY}``; for several, :attr:`Breakpoints.I_TY`
            is their weighted sum.

        Notes
        -----
        Every finite ``beta*(t)`` is one of the breakpoints (ties are joined to the value of
        their run), so the tree above breakpoint ``j`` holds exactly the nodes with
        ``beta* <= beta[j]``: each curve is a cumulative sum of ``a_V`` in that order.

        Examples
        --------
        >>> import ibtree, numpy as np
        >>> occupancy = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
        >>> people = np.array([[0.5, 0.5], [0.5, 0.5], [1.0, 0.0], [0.0, 1.0]])
        >>> path = ibtree.beta_path(ibtree.Problem.from_variables({"occupancy": occupancy}, {"people": people}))
        >>> {name: bits.round(3).tolist() for name, bits in path.information_plane().items()}
        {'occupancy': [0.811], 'people': [0.0]}
        """
        table, levels = self.breakpoints, self.levels
        if levels.by_variable is None:
            return {SINGLE_NAME: np.array(table.I_TY)}
        stars = np.concatenate([level.reshape(-1) for level in self.beta_star] or [np.empty(0)])
        finite = np.isfinite(stars)
        position = np.searchsorted(table.beta, stars[finite], side="left")
        plane = {}
        for variable, gains in zip(levels.problem.variables, levels.by_variable):
            values = np.concatenate([level.reshape(-1) for level in gains] or [np.empty(0)])[finite]
            plane[variable.name] = np.cumsum(np.bincount(position, weights=values, minlength=len(table)))
        return plane

    def node_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Every node of ``T_W`` above the cells with its critical value, level by level.

        Only the nodes that meet the grid exist (``levels.a[k].shape`` at level ``k``).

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
        values = np.concatenate([level.reshape(-1) for level in self.beta_star]) if self.beta_star else np.empty(0)
        return nodes, values

    def __repr__(self) -> str:
        nodes = sum(int(level.size) for level in self.beta_star)
        return (
            f"BetaPath(shape={self.shape}, depth={self.depth}, algorithm={self.algorithm!r}, "
            f"nodes={nodes}, {self.breakpoints!r})"
        )


def beta_path(problem: Problem | Levels, *, algorithm: str = "qtree") -> BetaPath:
    """Compute the critical beta of every node of ``T_W`` in one bottom-up pass.

    Parameters
    ----------
    problem : Problem or Levels
        The map (or its precomputed :func:`~ibtree.core.levels.compute_levels`).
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
    levels = as_levels(problem)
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


def critical_groups(problem: Problem | Levels, *, algorithm: str = "qtree"):
    """Every node's critical value before ties are joined, and the final groups.

    What :func:`beta_path` computes before it sorts the groups into breakpoints: a map cut
    into pieces (:mod:`ibtree.scale`) merges the groups of its pieces instead.

    Parameters
    ----------
    problem : Problem or Levels
    algorithm : {"qtree", "greedy"}, optional

    Returns
    -------
    beta_star : tuple of ndarray of float64
        Per level, the shapes of :attr:`BetaPath.beta_star`; exact ties not yet joined.
    groups : tuple of 4 ndarray, each of shape (n_groups,)
        For every group with a finite critical value (Greedy: every node): that value
        (float64), its summed ``a`` and ``b`` in bits (float64) and its change in the
        number of leaves (int64), in no particular order.

    Examples
    --------
    >>> import ibtree
    >>> beta_star, (keys, gains, costs, leaves) = critical_groups(ibtree.Problem.from_occupancy([0.0, 1.0]))
    >>> beta_star[0].tolist(), keys.tolist(), gains.tolist(), costs.tolist(), leaves.tolist()
    ([1.0], [1.0], [1.0], [1.0], [1])
    """
    if algorithm not in ALGORITHMS:
        raise InputError(f"algorithm: expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    levels = as_levels(problem)
    if levels.depth == 0:
        return (), (np.empty(0), np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))
    per_level, groups = (_qtree_beta_star if algorithm == "qtree" else _greedy_beta_star)(levels)
    keys, gains, costs, leaves = groups
    return per_level, (keys, gains.astype(np.float64), costs.astype(np.float64), leaves.astype(np.int64))
