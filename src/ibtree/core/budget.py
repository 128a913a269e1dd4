"""Hard budgets: the best tree within ``K`` leaves or ``R`` bits of ``I(T;X)``.

An agent's limit is usually hard (memory for at most ``K`` leaves, a link that carries at
most ``R`` bits), and the beta-path of :mod:`ibtree.core.path` jumps: between two breakpoints no
beta gives a tree, so a budget that falls between them gets the smaller tree. This module
solves the constrained problems themselves, over all pruned trees of ``T_W``.

* ``max_leaves=K``: maximise ``I(T;Y) = sum_{t interior} a(t)`` over pruned trees with at most
  ``K`` leaves (leaves entirely outside the original grid are not counted). This is the tree
  knapsack with unit weights, solved exactly by a dynamic program over the tree: for every
  node, ``f_t[j]`` is the largest ``I(T;Y)`` of its subtree using exactly ``j`` leaves, with
  ``f_t[1] = 0`` (``t`` a leaf) and, for ``j >= 2``, ``f_t[j] = a(t) + (f_{c_1} (+) ... (+)
  f_{c_m})[j]`` where ``(+)`` is the max-plus convolution over the children that meet the
  grid. Vectors are capped at ``K`` and at the subtree's own largest useful leaf count, so
  the classic size-bounded merge argument makes the whole pass ``O(N K)`` for ``N`` nodes;
  a subtree with ``a = 0`` everywhere in it needs no vector at all (it stays one leaf).
  Two things make it fast. Merges of two concave vectors on one lattice merge their
  increments, in linear time. And entries that cannot be part of a good enough tree are
  dropped: for a multiplier ``lam >= 0``, any tree using entry ``f_t[j]`` is worth at most
  ``f_t[j] - lam j - g_t(lam) + U(lam)``, where ``g_t(lam) = max_j f_t[j] - lam j`` (one
  bottom-up pass) and ``U(lam) = g_root(lam) + lam K`` is the Lagrangian bound; an entry for
  which this falls below the value ``L`` of a known tree within ``K`` leaves is dropped
  (likewise for a prefix of merged children, with the other children at their ``g``). With
  ``lam`` minimising ``U`` (a few cutting-plane steps) and ``L`` the Lagrangian tree grown
  greedily, ``U - L`` is tiny and each vector keeps a short window around its tangent of
  slope ``lam``; the optimum and the trees tying with it are always kept. The pass is one
  compiled call over all levels, on a flat form of the structure built once per Levels.
* ``max_bits=R``: maximise ``I(T;Y)`` subject to ``I(T;X) = sum_{t interior} b(t) <= R``, a
  knapsack with real weights (NP-hard in general). The default gives a feasible tree and a
  certified upper bound from the Lagrangian dual, which the beta-path computes exactly (see
  :func:`best_tree`, Notes); ``exact=True`` solves the 0/1 program with HiGHS (``highspy``).

The kernels are compiled with Numba (``cache=True``) when it is installed (the ``speed``
extra), and otherwise run as plain Python, correct but far slower.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from ..errors import InputError
from .abstraction import Abstraction, abstraction_from_masks
from .budget_arrays import leaf_budget_interior
from .budget_kernels import KERNELS
from .levels import Levels, as_levels
from .milp import MAX_EXACT_NODES, exact_within_bits
from .path import beta_path
from .problem import Problem
from .structure import TreeStructure, masks_from_flat, tree_structure

__all__ = [
    "BUDGET_ALGORITHM",
    "MAX_EXACT_NODES",
    "PLAIN_BUDGET_CELLS",
    "BudgetResult",
    "best_tree",
    "best_within_leaves",
    "leaf_budget_curve",
]

#: The ``algorithm`` of every :class:`~ibtree.core.abstraction.Abstraction` that
#: :func:`best_tree` returns (with ``hard_budget`` True).
BUDGET_ALGORITHM = "budget"

#: Trees whose ``I(T;Y)`` is within this relative distance of the best count as ties (the
#: one with fewest leaves is returned): sums of the same gains in different orders differ by
#: rounding only.
TIE_TOLERANCE = 1e-12
#: Splits of a node's leaves between its children whose sums are within this distance of the
#: best split's, relative to the root's best ``I(T;Y)``, count as ties, and the child split
#: last (the last in slot order) gets the fewest leaves among them: one rule in both leaf
#: budget programs, so that an optimum that is not unique (rooms alike) is one tree. Wider
#: than rounding (sums of the same gains in other orders), narrower than the pruning's margin
#: (``1e-9``), so that every tie is kept by both.
SPLIT_TOLERANCE = 1e-10


@dataclass(frozen=True, eq=False)
class BudgetResult:
    """The tree chosen within a hard budget, and what is known about the optimum.

    Attributes
    ----------
    abstraction : Abstraction
        The tree. Its ``algorithm`` is ``"budget"`` and its ``beta`` is ``inf`` (no beta
        chose it; so its ``lagrangian`` equals ``I_TY``); the JSON writes ``beta`` as null.
    budget : str
        ``"max_leaves"`` or ``"max_bits"``.
    limit : float
        The budget: ``K`` leaves or ``R`` bits.
    upper_bound : float
        An upper bound on the best ``I(T;Y)`` within the budget, in bits. For leaf budgets
        and ``exact=True`` it is the optimum itself (``I_TY`` of the tree).
    gap : float
        ``upper_bound - abstraction.I_TY >= 0``, in bits: how much better any tree within
        the budget could be. 0 means proven optimal.
    method : str
        ``"dp"`` (leaf budget, exact), ``"hull"`` (bit budget: Lagrangian bound and the
        feasible tree of :func:`best_tree`, Notes) or ``"milp"`` (bit budget, HiGHS: exact
        unless it reached its time limit, see ``gap``).
    """

    abstraction: Abstraction
    budget: str
    limit: float
    upper_bound: float
    gap: float
    method: str

    @property
    def optimal(self) -> bool:
        """Whether the tree is proven optimal within the budget (``gap == 0``)."""
        return self.gap == 0.0


#: The gain-node structure of every Levels a budget was asked of: built once per Levels (a
#: Levels never changes; its entry goes with it), so that many budgets on one map share it.
_STRUCTURES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: The same structure as one flat tree (:class:`_FlatTree`), also built once per Levels.
_FLAT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _structure_of(levels: Levels) -> TreeStructure:
    """``tree_structure(levels)``, built on the first call for these levels."""
    structure = _STRUCTURES.get(levels)
    if structure is None:
        structure = tree_structure(levels)
        _STRUCTURES[levels] = structure
    return structure


@dataclass(frozen=True, eq=False)
class _FlatTree:
    """The gain nodes of all levels numbered top-down (level 0 first, C order within a
    level), with their children as one CSR list: what the compiled knapsack walks."""

    starts: np.ndarray  # (depth + 1,) first node of every level
    gain: np.ndarray  # (n,) a(t)
    shift: np.ndarray  # (n,) children meeting the grid with no gain below
    useful: np.ndarray  # (n,) largest useful leaf count
    child_start: np.ndarray  # (n + 1,)
    child_index: np.ndarray  # (child_start[n],) node numbers of the gain children


def _flat_of(levels: Levels) -> _FlatTree:
    """The :class:`_FlatTree` of ``levels``, built on the first call for these levels."""
    flat = _FLAT.get(levels)
    if flat is None:
        structure = _structure_of(levels)
        sizes = [n.size for n in structure.nodes]
        starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        rows, counts = [], []
        for k, kids in enumerate(structure.children):
            valid = kids >= 0
            below = starts[k + 1] if k + 1 < len(sizes) else 0
            rows.append((kids + below)[valid])  # row-major: a node's children in slot order
            counts.append(valid.sum(axis=1))
        counts = np.concatenate(counts) if counts else np.zeros(0, dtype=np.int64)
        flat = _FlatTree(
            starts=starts,
            gain=np.ascontiguousarray(np.concatenate(structure.gain), dtype=np.float64),
            shift=np.concatenate(structure.shift).astype(np.int64),
            useful=np.concatenate(structure.useful).astype(np.int64),
            child_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            child_index=(np.concatenate(rows) if rows else np.zeros(0)).astype(np.int64),
        )
        _FLAT[levels] = flat
    return flat


# -- the leaf budget -------------------------------------------------------------------------
def _leaf_program(flat: _FlatTree, max_leaves: int, prune: bool, concave: bool = True):
    """The bottom-up pass of the tree knapsack over ``flat``: the root's window ``lo`` and
    vector (``values[j - lo]`` = best ``I(T;Y)`` with exactly ``j`` leaves, ``-inf`` if none
    or pruned) and what the reconstruction needs.

    With ``prune``, entries that cannot be part of a tree as good as the best Lagrangian
    tree within the budget are dropped (their Lagrangian value at the multiplier minimising
    the bound falls short of their node's best by more than the duality gap; see
    :func:`best_tree`, Notes): the optimum and every tree tying with it are kept."""
    kernels = KERNELS.compiled()
    count = flat.gain.size
    value = np.zeros(count)
    leaves = np.zeros(count, dtype=np.int64)
    lam, slack = 0.0, math.inf
    if prune:
        args = (flat.gain, flat.shift, flat.child_start, flat.child_index, max_leaves, value, leaves)
        lam, upper, lower, _steps = kernels.lagrange_bounds(*args)
        # Rounding: the same sums in other orders differ by far less than this margin.
        slack = (upper - lower) + 1e-9 * (abs(upper) + lam * max_leaves)
    out = kernels.leaf_knapsack(
        flat.gain, flat.shift, flat.child_start, flat.child_index, flat.useful, max_leaves, lam, value, slack, concave
    )
    lo, hi, offset, pool = out[:4]
    root = pool[offset[0] : offset[0] + hi[0] - lo[0] + 1]
    return int(lo[0]), root, out


#: Cells up to which a process whose budget kernels are not compiled answers its first leaf
#: budget by whole-level array steps (:mod:`ibtree.core.budget_arrays`): loading Numba costs
#: about a second per process even with the machine code cached, while the array program
#: took 0.003-0.46 s on the eight shared maps (up to 656 x 1491) at 1000-16000 leaves, once
#: 1.3 s (wall, one run each at low priority on a loaded machine; its work follows the gain
#: nodes and the windows the duality gap leaves them). Later budgets are compiled: a process
#: asking several pays the load once and gets the faster program.
PLAIN_BUDGET_CELLS = 1 << 20
_PLAIN = {"answered": False}


def _plain_answers(levels: Levels) -> bool:
    """Whether this leaf budget goes to the array program (see :data:`PLAIN_BUDGET_CELLS`)."""
    if KERNELS.is_compiled or _PLAIN["answered"] or levels.problem.n_cells > PLAIN_BUDGET_CELLS:
        return False
    _PLAIN["answered"] = True
    return True


def best_within_leaves(levels: Levels, max_leaves: int, prune: bool = True, concave: bool = True) -> list[np.ndarray]:
    """Interior masks of the best tree with at most ``max_leaves`` leaves (fewest on ties,
    then the splits of :data:`SPLIT_TOLERANCE`). ``prune=False`` computes every node's whole
    vector, ``concave=False`` every merge by the general convolution (the same tree, slower:
    for tests)."""
    structure = _structure_of(levels)
    if levels.depth == 0 or structure.nodes[0].size == 0:
        return masks_from_flat(structure, [np.zeros(n.size, dtype=bool) for n in structure.nodes])
    cap = int(max_leaves)
    if prune and _plain_answers(levels):
        return masks_from_flat(structure, leaf_budget_interior(structure, cap, TIE_TOLERANCE, SPLIT_TOLERANCE))
    flat = _flat_of(levels)
    lo, root, out = _leaf_program(flat, cap, prune, concave)
    if root.size == 0 or not np.isfinite(root).any():  # cannot happen (the optimum is kept); be safe
        lo, root, out = _leaf_program(flat, cap, False, concave)
    best = float(root.max())
    count = lo + int(np.flatnonzero(root >= best - TIE_TOLERANCE * abs(best))[0])
    target = np.zeros(flat.gain.size, dtype=np.int64)
    target[0] = count
    node_lo, node_hi, offset, pool, merge_start, prefix_lo, prefix_count, prefix_offset, prefix_pool = out
    KERNELS.compiled().leaf_split(
        target,
        flat.shift,
        flat.child_start,
        flat.child_index,
        merge_start,
        prefix_lo,
        prefix_count,
        prefix_offset,
        prefix_pool,
        node_lo,
        node_hi,
        offset,
        pool,
        SPLIT_TOLERANCE * abs(best),
    )
    interior = target >= 2
    starts = flat.starts
    return masks_from_flat(structure, [interior[starts[k] : starts[k + 1]] for k in range(levels.depth)])


def leaf_budget_curve(problem: Problem | Levels, max_leaves) -> np.ndarray:
    """The best ``I(T;Y)`` within every leaf budget ``K = 1 .. max_leaves``, from one pass.

    Parameters
    ----------
    problem : Problem or Levels
    max_leaves : int
        Largest budget ``>= 1``.

    Returns
    -------
    ndarray of float64, shape (max_leaves,)
        Entry ``K - 1`` is ``best_tree(problem, max_leaves=K).abstraction.I_TY`` (bits, up to
        rounding), non-decreasing.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> leaf_budget_curve(ibtree.Problem.from_occupancy(occupancy), 8).round(4).tolist()
    [0.0, 0.0, 0.0, 0.1796, 0.1796, 0.1796, 0.3038, 0.3038]
    """
    cap = _validate_leaves(max_leaves)
    levels = as_levels(problem)
    structure = _structure_of(levels)
    curve = np.zeros(cap)
    if levels.depth == 0 or structure.nodes[0].size == 0:
        return curve
    lo, root, _saved = _leaf_program(_flat_of(levels), cap, prune=False)
    curve[lo - 1 : lo - 1 + root.size] = root
    return np.maximum.accumulate(np.maximum(curve, 0.0))


# -- the bit budget --------------------------------------------------------------------------
def _hull(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(I(T;X), I(T;Y))`` of the upper concave hull of all trees: the root alone,
    then the tree just above every breakpoint of the Q-tree beta-path."""
    table = path.breakpoints
    return np.concatenate([[0.0], table.I_TX]), np.concatenate([[0.0], table.I_TY])


def _hull_bound(xs: np.ndarray, ys: np.ndarray, max_bits: float) -> tuple[int, float]:
    """The last hull vertex within ``max_bits`` and the hull's value at ``max_bits``."""
    index = int(np.searchsorted(xs, max_bits, side="right")) - 1
    if index + 1 >= xs.size:
        return index, float(ys[-1])
    slope = (ys[index + 1] - ys[index]) / (xs[index + 1] - xs[index])
    return index, float(ys[index] + (max_bits - xs[index]) * slope)


def _units(path) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Maximal connected sets of nodes with one critical value (the path's groups, joined
    when a parent and child group share a value): per-level unit ids (-1: never expanded),
    and per unit its critical value, parent unit (-1 at the root), summed ``a`` and ``b``."""
    levels = path.levels
    ids: list[np.ndarray] = []
    keys, parents, gains, costs = [], [], [], []
    total = 0
    for k, value in enumerate(path.beta_star):
        finite = np.isfinite(value)
        if k == 0:
            parent_value = np.full(value.shape, np.nan)
            parent_id = np.full(value.shape, -1, dtype=np.int64)
        else:
            parent_value = _upsampled(path.beta_star[k - 1], value.shape)
            parent_id = _upsampled(ids[-1], value.shape)
        root = finite & ~(value == parent_value)
        unit = np.where(finite, parent_id, -1)
        new = int(root.sum())
        unit[root] = np.arange(total, total + new)
        ids.append(unit)
        keys.append(value[root])
        parents.append(parent_id[root])
        total += new
    for k, unit in enumerate(ids):
        finite = unit >= 0
        gains.append(np.bincount(unit[finite], np.asarray(levels.a[k])[finite], minlength=total))
        costs.append(np.bincount(unit[finite], np.asarray(levels.b[k])[finite], minlength=total))
    return ids, np.concatenate(keys), np.concatenate(parents), sum(gains), sum(costs)


def _upsampled(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Each node's parent's entry of ``array`` (the level above), for a level of ``shape``."""
    for axis in range(array.ndim):
        array = np.repeat(array, 2, axis=axis)
    return array[tuple(slice(0, s) for s in shape)]


def _feasible_within_bits(path, max_bits: float) -> tuple[list[np.ndarray], float]:
    """A tree with ``I(T;X) <= max_bits`` and the Lagrangian upper bound at ``max_bits``."""
    xs, ys = _hull(path)
    index, bound = _hull_bound(xs, ys, max_bits)
    table = path.breakpoints
    beta = float(table.beta[index]) if index < len(table) else math.inf
    ids, keys, parents, _gains, costs = _units(path)
    in_tree = keys < beta
    # Spend what the hull tree leaves of the budget on further units, cheapest ratio first
    # (increasing critical value: a parent unit always comes before its children).
    spent = float(costs[in_tree].sum())
    order = np.argsort(keys, kind="stable")
    order = order[~in_tree[order]]
    in_tree = KERNELS.compiled().greedy_fill(order, parents, costs, in_tree.copy(), max_bits - spent)
    if keys.size == 0:  # nothing is ever expanded
        return [np.zeros(unit.shape, dtype=bool) for unit in ids], bound
    masks = [np.where(unit >= 0, in_tree[np.maximum(unit, 0)], False) for unit in ids]
    return masks, bound


def _best_first_within_bits(levels: Levels, max_bits: float) -> list[np.ndarray]:
    """Interior masks of the best-first expansion by ``a / b`` within ``max_bits``."""
    structure = _structure_of(levels)
    sizes = [n.size for n in structure.nodes]
    if not sizes or sizes[0] == 0:
        return masks_from_flat(structure, [np.zeros(n, dtype=bool) for n in sizes])
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    rows = []
    for k in range(levels.depth):
        kids = structure.children[k]
        rows.append(np.where(kids >= 0, kids + (starts[k + 1] if k + 1 < levels.depth else 0), -1))
    kids = np.concatenate(rows)
    valid = kids >= 0
    child_start = np.concatenate([[0], np.cumsum(valid.sum(axis=1))]).astype(np.int64)
    expanded = KERNELS.compiled().best_first(
        np.concatenate(structure.gain), np.concatenate(structure.cost), child_start, kids[valid], max_bits
    )
    return masks_from_flat(structure, [expanded[starts[k] : starts[k + 1]] for k in range(levels.depth)])


def _validate_leaves(value) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise InputError(f"max leaves: expected an integer >= 1, got {value!r}")
    if value < 1:
        raise InputError(f"max leaves: expected an integer >= 1, got {int(value)}")
    return int(value)


def _validate_bits(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputError(f"max bits: expected a number >= 0, got {value!r}")
    result = float(value)
    if math.isnan(result) or result < 0:
        raise InputError(f"max bits: expected a number >= 0 (inf allowed), got {result!r}")
    return result


def best_tree(
    problem: Problem | Levels, *, max_leaves=None, max_bits=None, exact: bool = False, time_limit: float = 600.0
) -> BudgetResult:
    """The pruned tree with the most relevant information ``I(T;Y)`` within a hard budget.

    Parameters
    ----------
    problem : Problem or Levels
        The map (or its precomputed :func:`~ibtree.core.levels.compute_levels`).
    max_leaves : int, optional
        Budget ``K >= 1`` on the number of leaves (those with a cell in the original grid).
    max_bits : float, optional
        Budget ``R >= 0`` on ``I(T;X) = H(T)``, in bits (``inf`` allowed). Give exactly one
        of ``max_leaves`` and ``max_bits``.
    exact : bool, optional
        Bit budgets only: solve the 0/1 program exactly with HiGHS (``highspy``); refused
        with :class:`InputError` beyond :data:`MAX_EXACT_NODES` candidate nodes. Leaf
        budgets are always solved exactly.
    time_limit : float, optional
        Seconds HiGHS may take with ``exact=True`` (``inf``: no limit). When it stops at the
        limit, the result holds the best tree it found and its proven bound (``gap > 0``).

    Returns
    -------
    BudgetResult
        The tree, an upper bound on the optimum and the gap (bits).

    Raises
    ------
    InputError
        For a bad or missing budget, both budgets, or an exact bit budget too large.

    Notes
    -----
    *Leaf budget.* Among the trees with at most ``K`` leaves, one with the largest
    ``I(T;Y)``; among those (within a relative :data:`TIE_TOLERANCE`), one with the fewest
    leaves. Exact (tree knapsack dynamic program, see the module docstring). That optimum is
    often not unique on real maps (rooms alike, obstacles alike give equal gains): among the
    trees tying with it, the one whose splits give each node's later children the fewest
    leaves (:data:`SPLIT_TOLERANCE`), whichever program answers (whole-level array steps for
    a process's first leaf budget on a small map, :data:`PLAIN_BUDGET_CELLS`, or the
    compiled one).

    *Bit budget, default.* The Q-tree beta-path gives the vertices ``(x_j, y_j)`` of the upper
    concave hull of the points ``(I(T;X), I(T;Y))`` of all pruned trees (the tree for each
    beta maximises ``L(T; beta) = I(T;Y) - I(T;X) / beta``). For any tree ``T`` with
    ``I(T;X) <= R`` and any ``beta > 0``,

        ``I(T;Y) = L(T; beta) + I(T;X) / beta <= L*(beta) + R / beta``,

    where ``L*(beta)`` is the optimum of the Lagrangian. Minimising over beta gives the hull's
    value at ``R``: the linear interpolation between the last vertex with ``x_j <= R`` and the
    next (with ``1 / beta`` their slope), or ``y`` of the last vertex beyond it. That is the
    ``upper_bound``. The tree is the better of two feasible trees: the hull vertex within
    ``R``, greedily extended, in order of critical beta, by the path's groups (connected sets
    of nodes sharing a critical beta) whose parent is already in the tree and whose cost still
    fits; and a best-first expansion from the root, by ``a(t) / b(t)``, of every node whose
    parent is interior and whose cost still fits.

    *Bit budget, exact.* ``max sum a(t) x_t`` over ``x_t in {0, 1}`` for the nodes with some
    gain in their subtree, ``x_child <= x_parent``, ``sum b(t) x_t <= R``, solved by HiGHS
    with zero gap tolerance (feasibility tolerance ``1e-10`` bits), warm-started with the
    default tree.

    Examples
    --------
    >>> import ibtree
    >>> occupancy = [[0.9, 0.1, 0, 0], [0.1, 0, 0, 0], [0, 0, 0.2, 0.2], [0, 0, 0.2, 0.8]]
    >>> problem = ibtree.Problem.from_occupancy(occupancy)
    >>> result = ibtree.best_tree(problem, max_leaves=5)
    >>> result.abstraction.n_leaves, round(result.abstraction.I_TY, 4), result.gap
    (4, 0.1796, 0.0)

    The beta-path has no tree between 1 and 7 leaves, so its answer to the same budget is the
    root alone, with no relevant information:

    >>> ibtree.beta_path(problem).with_max_leaves(5).n_leaves
    1

    Within 2 bits: splitting the root costs exactly 2 bits. The hull runs from the root
    ``(0, 0)`` to the path's first tree ``(2.5, 0.3038)``, so the bound at 2 bits is
    ``0.3038 * 2 / 2.5``:

    >>> bits = ibtree.best_tree(problem, max_bits=2)
    >>> bits.abstraction.I_TX, round(bits.abstraction.I_TY, 4), round(bits.upper_bound, 4)
    (2.0, 0.1796, 0.243)
    >>> round(ibtree.best_tree(problem, max_bits=2, exact=True).abstraction.I_TY, 4)
    0.1796
    """
    if (max_leaves is None) == (max_bits is None):
        raise InputError("budget: give exactly one of max_leaves and max_bits")
    if isinstance(time_limit, bool) or not isinstance(time_limit, Real) or not time_limit > 0:
        raise InputError(f"time limit: expected a number of seconds > 0, got {time_limit!r}")
    levels = as_levels(problem)
    if max_leaves is not None:
        limit = _validate_leaves(max_leaves)
        masks = best_within_leaves(levels, limit)
        tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM, hard_budget=True)
        return BudgetResult(tree, "max_leaves", float(limit), tree.I_TY, 0.0, "dp")
    limit = _validate_bits(max_bits)
    path = beta_path(levels)
    masks, bound = _feasible_within_bits(path, limit)
    tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM, hard_budget=True)
    other_masks = _best_first_within_bits(levels, limit)
    other = abstraction_from_masks(levels, other_masks, beta=math.inf, algorithm=BUDGET_ALGORITHM, hard_budget=True)
    if other.I_TY > tree.I_TY:
        tree, masks = other, other_masks
    method = "hull"
    if exact:
        masks, milp_bound = exact_within_bits(levels, limit, masks, float(time_limit))
        bound = min(bound, milp_bound)
        tree = abstraction_from_masks(levels, masks, beta=math.inf, algorithm=BUDGET_ALGORITHM, hard_budget=True)
        method = "milp"
    bound = max(bound, tree.I_TY)
    if method == "milp":
        bound = tree.I_TY if bound - tree.I_TY <= 1e-9 * max(1.0, tree.I_TY) else bound
    return BudgetResult(tree, "max_bits", limit, bound, bound - tree.I_TY, method)
