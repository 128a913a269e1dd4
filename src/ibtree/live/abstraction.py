"""The optimal abstraction of a map that changes: exact incremental Q-tree search.

A change of some cells alters ``p(t, y)``, ``a(t)``, ``b(t)`` and ``Q(t)`` only on the paths
from those cells to the root (``depth + 1`` nodes per cell), and the interior status of a
node only where its ``Q`` or its parent's status changed. :class:`LiveAbstraction` keeps
every level's masses, ``phi`` sums, ``a``, ``b``, ``Q`` and interior status, and on
:meth:`LiveAbstraction.update` recomputes exactly those: the boxes of the changed cells'
ancestors, level by level, from their children (the same sums in the same order as a fresh
level pass, never a running total that drifts), then the status top-down where it can have
changed.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.abstraction import Abstraction, abstraction_from_masks
from ..core.levels import (
    ZERO_TOLERANCE,
    LevelMasses,
    Levels,
    compute_levels,
    level_shape,
    phi_sums,
    sum_children,
    upsample,
)
from ..core.problem import Problem
from ..core.search import validate_beta
from ..errors import InputError
from .array_update import ROWS, ArrayUpdate
from .budget import beta_for_leaves
from .critical import CriticalBetas, DeferredKernels, kernels_for
from .display import Cells, display_of
from .kernels import KERNELS
from .nodes import LeafChanges, changes_between, changes_of_codes, ids_of_rows, leaf_rows, rows_of_ids
from .patches import box_patches, changed_cells, check_patch

__all__ = ["LiveAbstraction"]

#: The stored masses are ``p(x) * total / reference``; once the prior's total drifts beyond
#: this factor of the reference either way, every level is rebuilt at the new total (so the
#: masses sum to between 1/2 and 2, where the rounding tolerance keeps its scale).
_RESCALE_FACTOR = 2.0
#: The weights a uniform prior passes to the kernels (never read).
_NO_WEIGHTS = np.zeros((1, 1, 1))
#: The ``changed`` mask that tells the update kernel every cell of its box changed.
_ALL_CHANGED = np.zeros((0, 0, 0), dtype=bool)


class LiveAbstraction:
    """The optimal tree of a map under updates of rectangular patches of cells.

    Parameters
    ----------
    problem : Problem
        The map to start from (1-, 2- or 3-D; occupancy or K classes; any prior).
    beta : float, optional
        Trade-off ``> 0`` (``inf`` allowed).
    max_leaves : int, optional
        Instead of ``beta``: the beta of the largest tree with at most this many leaves
        (:func:`beta_for_leaves`), chosen once here; :meth:`set_max_leaves` chooses again.
    engine : {"auto", "numpy"}, optional
        How updates run (see the Notes).

    Notes
    -----
    Every level's ``p(t, y)``, ``phi`` sums, ``a``, ``b``, ``Q`` and interior status are
    kept. :meth:`update` recomputes, level by level up to the root, only the box of the
    changed cells' ancestors, each from its children, in the level pass's order of
    operations (nothing is accumulated, so nothing drifts); then the interior status
    top-down in the children of the changed nodes. Work: the cells of the patch, ``O(depth)``
    per level above it, and the nodes whose status changed. :attr:`abstraction` is assembled
    on first read (``O(tree)`` plus the whole-map sums ``I(X;Y)`` and ``H(X)``).

    The nodes are stored level after level in flat arrays. With ``engine="auto"`` an update
    is one call of :func:`ibtree.live.kernels.update_tree`, compiled by Numba for maps of at
    least :data:`~ibtree.core.jit.COMPILE_FROM` cells (or once Numba is loaded), plain Python
    below; with ``"numpy"``, whole-array operations on the changed boxes
    (:mod:`ibtree.live.array_update`), never loading Numba (about a second a process) until
    :meth:`set_beta` needs it. Compiled or numpy, a tree builds its levels and rescales by
    the update over the whole grid.

    Each node's critical beta ``c(t)`` (the beta at which its ``Q`` turns positive,
    :mod:`ibtree.live.critical_kernels`) is kept too: the boxes of changed cells are
    recorded on each update, and their ancestors' ``c`` recomputed when it is next needed
    (:meth:`set_beta`, :attr:`critical_betas`), each node once, so that a stream of updates
    that never moves beta does not pay for it. :meth:`set_beta` then sets the interior
    status from them, visiting the old and the new tree only.

    Prior weights are kept as given: ``p(x) = w / sum(w)``. The stored sums use the total at
    the last rebuild; a patch that moves the total beyond a factor of 2 rescales (plain Python:
    rebuilds) every level (:attr:`rebuilds` counts them), so that the masses stay in (0, 1].

    Examples
    --------
    The map of :func:`~ibtree.q_tree_search`'s example, filled in from an empty one:

    >>> import numpy as np
    >>> live = LiveAbstraction(Problem.from_occupancy(np.zeros((4, 4))), beta=10)
    >>> live.leaves.tolist()
    [[0, 0, 0]]
    >>> changes = live.update((2, 2), np.ones((2, 2)))
    >>> changes.removed.tolist(), changes.added.tolist()
    ([[0, 0, 0]], [[1, 0, 0], [1, 0, 1], [1, 1, 0], [1, 1, 1]])
    >>> round(live.abstraction.I_TY, 6)
    0.811278
    """

    def __init__(self, problem: Problem, *, beta=None, max_leaves=None, engine: str = "auto"):
        if not isinstance(problem, Problem):
            raise TypeError(f"expected a Problem, got {type(problem).__name__}")
        weight = problem.weight
        raw = None if not any(weight.strides) else weight
        self._setup(problem, raw, beta, max_leaves, engine)

    @classmethod
    def from_occupancy(
        cls, occupancy, prior=None, *, known=None, beta=None, max_leaves=None, engine="auto"
    ) -> LiveAbstraction:
        """A live abstraction of occupancy probabilities, keeping ``prior`` as given.

        As ``LiveAbstraction(Problem.from_occupancy(occupancy, prior, known=known), beta=beta)``,
        but the weights stay unnormalised: :meth:`update`'s ``prior`` patches are on the scale
        of ``prior`` (integer weights, such as a known mask, keep the totals exact).
        """
        problem = Problem.from_occupancy(occupancy, prior, known=known)
        return cls._unnormalised(problem, prior, beta, max_leaves, engine)

    @classmethod
    def from_conditional(
        cls, p_y_given_x, prior=None, *, known=None, beta=None, max_leaves=None, engine="auto"
    ) -> LiveAbstraction:
        """As :meth:`from_occupancy`, for class distributions ``p(y|x)`` of shape (*grid, K)."""
        problem = Problem.from_conditional(p_y_given_x, prior, known=known)
        return cls._unnormalised(problem, prior, beta, max_leaves, engine)

    @classmethod
    def _unnormalised(cls, problem, prior, beta, max_leaves, engine) -> LiveAbstraction:
        live = cls.__new__(cls)
        live._setup(problem, None if prior is None else np.asarray(prior, dtype=np.float64), beta, max_leaves, engine)
        return live

    def _setup(self, problem: Problem, raw, beta, max_leaves, engine) -> None:
        if (beta is None) == (max_leaves is None):
            raise InputError("live abstraction: give exactly one of beta and max_leaves")
        if engine not in ("auto", "numpy"):
            raise InputError(f"live abstraction: engine {engine!r} is neither 'auto' nor 'numpy'")
        self._beta = 1.0 if beta is None else validate_beta(beta)
        self._shape = problem.shape
        self._depth = problem.depth
        self._ndim = problem.ndim
        self._classes = problem.n_classes
        occupancy = problem.occupancy is not None
        self._occupancy = np.array(problem.occupancy) if occupancy else None
        self._conditional = None if occupancy else np.array(problem.conditional)
        self._uniform = float(problem.weight.reshape(-1)[0]) if raw is None else None  # every cell's; not stored
        self._weight = None if raw is None else np.array(raw, dtype=np.float64)
        self._known = np.array(problem.known)
        # ``.problem`` is always the problem of the current arrays (a non-uniform prior
        # renormalised once more), so that a fresh search on it sees this one's weights.
        self._problem = problem if self._weight is None else None
        self._shapes = [level_shape(self._shape, self._depth, k) for k in range(self._depth + 1)]
        self._levels_cache = self._abstraction = None
        self.rebuilds = 0
        # Compiled once the map is large enough for that to pay (or Numba is loaded already).
        size = int(np.prod(self._shape, dtype=np.int64))
        self._kernels = KERNELS.python if engine == "numpy" else KERNELS.for_size(size)
        self._compiled = getattr(self._kernels, "with_numba", False)
        self._critical_kernels = DeferredKernels(size) if engine == "numpy" else kernels_for(size)
        self._numpy = engine == "numpy"
        self._whole_update = self._compiled or self._numpy
        self._q_stale = False  # Q is of an earlier beta (after set_beta), refreshed before an update
        self._build()
        if max_leaves is not None:
            self.set_beta(beta_for_leaves(self._current_levels(copy=False), max_leaves))

    # -- state ---------------------------------------------------------------------------
    def _prior_total(self) -> float:
        return 1.0 if self._weight is None else float(self._weight.sum())

    def _build(self) -> None:
        """Every level from scratch: by the update over the whole grid (compiled or numpy),
        else by the level pass and a Q-tree search."""
        self._reference = self._total = self._prior_total()
        self._allocate()
        if self._whole_update:
            self._propagate((0,) * self._ndim, self._shape)
            return
        levels = compute_levels(self.problem)
        for level in range(self._depth):
            self._mass[level][...] = levels.mass[level]
            self._a[level][...] = levels.a[level]
            self._b[level][...] = levels.b[level]
            self._f[level][...], self._g[level][...] = phi_sums(self._mass[level])
        self._search_all()

    def _allocate(self) -> None:
        """The flat node arrays of :mod:`ibtree.live.kernels` (levels ``0 .. depth - 1`` one
        after another) and, per level, views of them in the level's shape."""
        shapes = [tuple(s) + (1,) * (3 - self._ndim) for s in self._shapes]
        sizes = [int(np.prod(s, dtype=np.int64)) for s in shapes[: self._depth]]
        offsets = np.zeros(self._depth + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        self._offsets = offsets
        self._shapes3 = np.array(shapes, dtype=np.int64)
        n = int(offsets[-1])
        # One block of rows (p(t, y) per class, then ROWS): the numpy engine's box of a level
        # is one array; the compiled kernels see the rows, each contiguous.
        block = np.zeros((self._classes + len(ROWS), n))
        self._flat_mass = block[: self._classes]
        self._flat = dict(zip(ROWS, block[self._classes :], strict=True))
        self._flat_interior, self._marks = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.uint8)  # update_cells's
        self._arrays = ArrayUpdate(block, self._flat_interior, self._shapes3, offsets)
        self._critical = CriticalBetas(n, self._shapes3, self._offsets, self._critical_kernels)

        def views(flat, lead=()):
            return [flat[..., offsets[k] : offsets[k + 1]].reshape(lead + self._shapes[k]) for k in range(self._depth)]

        self._mass = views(self._flat_mass, (self._classes,))
        self._f, self._g, self._a, self._b, self._q = (views(self._flat[name]) for name in ("f", "g", "a", "b", "q"))
        self._interior = views(self._flat_interior)
        # The node arrays as the update kernels take them (:func:`ibtree.live.kernels.update_tree`).
        rows = (self._flat[name] for name in ("f", "g", "a", "b", "q"))
        self._nodes = (self._flat_mass, *rows, self._flat_interior, self._shapes3, offsets)

    def _search_all(self) -> None:
        """Q of every node bottom-up from the kept sums, then the interior status top-down
        (Q-tree search on the whole tree, no pass over the cells)."""
        self._refresh_q()
        parent = None
        for level in range(self._depth):
            here = self._q[level] > 0
            if parent is not None:
                here &= upsample(parent, here.shape)
            self._interior[level][...] = here
            parent = here

    def _q_of(self, level: int, box, below_q):
        """``Q`` of the nodes of ``box`` (a tuple of slices, or None: the whole level)."""
        index = (Ellipsis,) if box is None else box
        a, b = self._a[level][index], self._b[level][index]
        if math.isinf(self._beta):
            q = a.copy()
        else:
            q = np.divide(b, self._beta)
            np.subtract(a, q, out=q)
        if below_q is not None:
            q += sum_children(below_q, self._ndim)
        np.maximum(q, 0.0, out=q)
        return q

    # -- reading ---------------------------------------------------------------------------
    @property
    def beta(self) -> float:
        return self._beta

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid shape."""
        return self._shape

    @property
    def depth(self) -> int:
        """Depth of ``T_W`` (level of the cells)."""
        return self._depth

    def known_at(self, index) -> np.ndarray:
        """The current known mask at ``index`` (any numpy index of a grid-shaped array): a copy.

        >>> live = LiveAbstraction(Problem.from_occupancy([0.0, 1.0], known=np.array([True, False])), beta=5)
        >>> live.known_at(np.array([1, 0])).tolist()
        [False, True]
        """
        return np.array(self._known[index])

    @property
    def problem(self) -> Problem:
        """The current problem (built on first read after an update)."""
        if self._problem is None:
            known, prior = self._known, self._weight
            if self._occupancy is not None:
                self._problem = Problem.from_occupancy(self._occupancy, prior=prior, known=known)
            else:
                classes = np.moveaxis(self._conditional, 0, -1)
                self._problem = Problem.from_conditional(classes, prior=prior, known=known)
        return self._problem

    @property
    def levels(self) -> Levels:
        """The current levels (new arrays, at the current total: as :func:`compute_levels`
        of :attr:`problem` gives them, to rounding)."""
        return self._current_levels(copy=True)

    def _current_levels(self, *, copy: bool) -> Levels:
        """Levels of the current state; without ``copy``, read-only views of the live
        arrays (for :attr:`abstraction`, which keeps none of them), cached until an update."""
        if not copy and self._levels_cache is not None:
            return self._levels_cache
        problem = self.problem
        scale = self._reference / self._total
        arrays = []
        for group in (self._mass, self._a, self._b):
            if scale != 1.0:
                arrays.append([x * scale for x in group])
            elif copy:
                arrays.append([x.copy() for x in group])
            else:
                arrays.append([x.view() for x in group])
        mass, a, b = arrays
        for array in mass + a + b:
            array.flags.writeable = False
        levels = Levels(problem=problem, mass=LevelMasses(problem, mass), a=tuple(a), b=tuple(b))
        if not copy:
            self._levels_cache = levels
        return levels

    @property
    def abstraction(self) -> Abstraction:
        """The current optimal tree (assembled on first read after an update)."""
        if self._abstraction is None:
            levels = self._current_levels(copy=False)
            self._abstraction = abstraction_from_masks(levels, self._interior, beta=self._beta, algorithm="qtree")
        return self._abstraction

    @property
    def leaves(self) -> np.ndarray:
        """The current tree's leaves ``(level, i_0, ...)``, sorted: int64, shape (n, 1 + d)."""
        if self._compiled:
            ids = self._kernels.tree_leaves(self._flat_interior, self._shapes3, self._offsets)
            return rows_of_ids(ids, self._offsets, self._shapes3, self._ndim)
        return leaf_rows(self._interior, self._shape, self._depth)

    @property
    def prior_total(self) -> float:
        """The sum of the prior's weights as given (exact for integer weights)."""
        return self._total if self._weight is not None else 1.0

    def node_mass(self, nodes) -> np.ndarray:
        """``p(t, y)`` of some nodes ``(level, i_0, ...)``, shape (n, K), to rounding (the
        stored sums, rescaled to the current total; exact ones: :meth:`leaf_display`)."""
        rows = np.asarray(nodes, dtype=np.int64).reshape(-1, 1 + self._ndim)
        out = np.empty((rows.shape[0], self._classes))
        scale = self._reference / self._total
        upper = rows[:, 0] < self._depth
        out[upper] = self._flat_mass[:, ids_of_rows(rows[upper], self._offsets, self._shapes3, self._ndim)].T
        if scale != 1.0:
            out *= scale
        if not upper.all():
            chosen = np.flatnonzero(~upper)
            index = tuple(rows[chosen, 1:].T)
            weight = self._uniform if self._weight is None else self._weight[index] / self._total
            if self._occupancy is not None:
                occupied = self._occupancy[index]
                out[chosen] = np.column_stack([(1.0 - occupied) * weight, occupied * weight])
            else:
                out[chosen] = (self._conditional[(slice(None),) + index] * weight).T
        return out

    def leaf_display(self, leaves) -> np.ndarray:
        """:attr:`~ibtree.abstraction.Abstraction.p_y_given_t_display` of some leaves of the
        current tree, as a fresh search on :attr:`problem` computes it.

        Parameters
        ----------
        leaves : array_like of int, shape (n, 1 + d)
            Rows ``(level, i_0, ...)`` of leaves of the current tree (any nodes, in fact:
            the values are those of a leaf at that place).

        Returns
        -------
        ndarray of float64, shape (n, K)
            ``p(y | t)``; for a node without mass the unweighted mean of ``p(y|x)`` over its
            known cells; NaN for a node without mass or known cell.

        Notes
        -----
        The masses are summed afresh from the cells, pair by pair and axis by axis as the
        level pass sums them, with the weights ``p(x)`` of :attr:`problem`; so the values
        are those of ``q_tree_search(live.problem, beta)`` bit for bit when the prior's
        total is exact (a uniform prior, or integer weights such as a known mask), and to
        rounding otherwise. Work: the cells of the nodes (nodes whose stored mass is 0 and
        that hold no known cell cost a look at their known cells only).
        """
        names = ("shape", "depth", "classes", "occupancy", "conditional", "weight", "uniform", "total", "known")
        cells = Cells(*(getattr(self, f"_{name}") for name in names))
        return display_of(cells, np.asarray(leaves, dtype=np.int64).reshape(-1, 1 + self._ndim))

    # -- updating ----------------------------------------------------------------------------
    def update(self, corner, occupancy, *, known=None, prior=None) -> LeafChanges:
        """Change a box of cells; return the leaves removed, added and refreshed.

        Parameters
        ----------
        corner : sequence of int, length d
            The box's first cell.
        occupancy : array_like, shape (*patch,) or (*patch, K)
            The cells' new ``p(y=1|x)`` (a problem of occupancy) or ``p(y|x)`` (K classes).
        known : array_like of bool, shape patch, optional
            The cells' new known mask (default: unchanged).
        prior : array_like, shape patch, optional
            The cells' new prior weights, on the scale of the weights given (default:
            unchanged).

        Returns
        -------
        LeafChanges
            The leaves removed and added (the tree after is the tree before less
            ``removed`` plus ``added``) and the leaves refreshed, as sorted int64 rows
            ``(level, i_0, ..., i_{d-1})``; see :class:`~ibtree.live.LeafChanges`.

        Raises
        ------
        InputError
            A box that crosses the grid's edge, arrays of the wrong shape, values outside
            [0, 1] or NaN, negative weights, or weights that leave no cell any: nothing is
            changed.
        """
        classes = None if self._occupancy is not None else self._classes
        corner, values, known, prior = check_patch(corner, occupancy, known, prior, shape=self._shape, classes=classes)
        size = values.shape[1:] if self._occupancy is None else values.shape
        box = tuple(slice(c, c + s) for c, s in zip(corner, size, strict=True))
        changed = None  # every cell of the box, unless the compiled kernel is told which changed
        if self._compiled and not self._q_stale and (prior is None or self._weight is not None):
            cells = self._occupancy[box] if self._occupancy is not None else self._conditional[(slice(None),) + box]
            weights = None if prior is None else self._weight[box]
            changed = changed_cells(cells, values, weights, prior, classes=self._occupancy is None)
        rebuild = False
        if prior is not None:
            weights = np.full(self._shape, self._uniform) if self._weight is None else self._weight
            total = self._total + float(prior.sum()) - float(weights[box].sum())
            if not prior.any() and not total > 1e-9 * self._reference:
                elsewhere = np.count_nonzero(weights) - np.count_nonzero(weights[box])
                if not elsewhere:
                    raise InputError("update: the prior would put no weight on any cell")
            self._weight = weights
            self._weight[box] = prior
            self._total = total
            if not (self._reference / _RESCALE_FACTOR <= total <= self._reference * _RESCALE_FACTOR):
                rebuild = True
        if self._occupancy is not None:
            self._occupancy[box] = values
        else:
            self._conditional[(slice(None),) + box] = values
        if known is not None:
            self._known[box] = known
        self._problem = None
        self._levels_cache = None
        self._abstraction = None
        if rebuild:
            # Every node at the new total: scaled (compiled or numpy), or by the level pass.
            self.rebuilds += 1
            if self._whole_update:
                self._rescale()
                return self._propagate(corner, size)
            before = [x.copy() for x in self._interior]
            self._build()
            return changes_between(before, self._interior, self._shape, self._depth, self._shapes, box)
        return self._propagate(corner, size, changed=changed)

    def update_changed(self, cells, occupancy, known=None, prior=None):
        """Change some cells of an occupancy map at their cost, not their box's (compiled:
        :func:`ibtree.live.kernels.update_cells`; numpy, after :meth:`set_beta` or at a rebuild:
        :meth:`update` of the box), for a caller that checked them as :meth:`update` does.

        Parameters
        ----------
        cells : ndarray of int64, shape (m,)
            C-order indices of the cells in the grid, sorted, each once.
        occupancy, known, prior : ndarray, shape (m,)
            Their new ``p(y=1|x)``, known flags and prior weights (None: unchanged).

        Returns
        -------
        removed, drawn : ndarray of int64, shape (n, 1 + d)
            Rows of the leaves removed; of those added and (at least) those that stayed
            and hold a changed cell.
        mass : ndarray of float64, shape (n, 2)
            ``p(t, y)`` of the drawn leaves, as :meth:`node_mass` gives it.
        """
        total = self._total
        if prior is not None and self._weight is not None:
            total += float(prior.sum()) - float(self._weight.take(cells).sum())
        band = self._reference / _RESCALE_FACTOR <= total <= self._reference * _RESCALE_FACTOR
        slow = self._numpy or self._q_stale or self._occupancy is None or (prior is not None and self._weight is None)
        if slow or not (band or (self._compiled and total > 1e-9 * self._reference)):
            pairs = ((self._occupancy, occupancy), (self._known, known), (self._weight, prior))
            corner, (patch, known, prior) = box_patches(cells, self._shape, pairs, self._uniform)
            changes = self.update(corner, patch, known=known, prior=prior)
            drawn = np.concatenate([changes.added, changes.refreshed])
            return changes.removed, drawn, self.node_mass(drawn)
        if prior is not None:
            np.put(self._weight, cells, prior)
            self._total = total
        np.put(self._occupancy, cells, occupancy)
        if known is not None:
            np.put(self._known, cells, known)
        self._problem = self._levels_cache = self._abstraction = None
        if not band:
            self.rebuilds += 1
            self._rescale()
        args = (*self._cell_args(), *self._nodes, cells, self._marks, float(self._beta), ZERO_TOLERANCE)
        removed, drawn, mass, lower, upper = self._kernels.update_cells(*args)
        self._critical.changed(lower, upper)
        mass *= self._reference / self._total  # node_mass's scale
        return removed[:, : 1 + self._ndim], drawn[:, : 1 + self._ndim], mass

    def _rescale(self) -> None:
        """Every stored value at a new reference total, one rounding each (compiled or numpy):
        off the band's middle by the square root of its factor, towards where the total came
        from, so that a total that keeps moving (a map being explored) goes sqrt(2) further."""
        total = self._prior_total()
        step = math.sqrt(_RESCALE_FACTOR)
        old, self._reference = self._reference, total * step if total > self._reference else total / step
        self._total = total
        self._arrays.rescale(old / self._reference)
        self._critical.changed(*self._box3((0,) * self._ndim, self._shape))

    def set_beta(self, beta) -> LeafChanges:
        """Move to another beta; return the leaves removed and added.

        The interior status comes from the kept critical betas (:attr:`critical_betas`):
        the kernel visits the nodes of the old and the new tree only, never the rest of
        ``T_W``. ``Q`` at the new beta is recomputed before the next :meth:`update` needs it
        (a whole-level array operation per level, no pass over the cells), so that a run of
        moves costs the trees it passes through.
        """
        self._beta = validate_beta(beta)
        self._abstraction = None
        self._q_stale = True
        self._critical.settle(self._flat["a"], self._flat["b"])
        return changes_of_codes(
            self._critical.move(self._flat_interior, self._beta), self._offsets, self._shapes3, self._ndim
        )

    @property
    def critical_betas(self) -> tuple[np.ndarray, ...]:
        """``beta*`` of every node above the cells, per level (shapes of the levels), as
        :attr:`ibtree.BetaPath.beta_star` has them: a node is interior iff ``beta >
        beta*``. Built from the kept ``c(t)`` (the beta at which a node's ``Q`` turns
        positive, kept on each update along the changed nodes' paths):
        ``beta*(t) = max(c(t), beta*(parent))`` (new arrays)."""
        self._critical.settle(self._flat["a"], self._flat["b"])
        return self._critical.beta_star(self._shapes[: self._depth])

    def _refresh_q(self) -> None:
        """``Q`` of every node at the current beta, bottom-up from the kept ``a`` and ``b``."""
        below = None
        for level in range(self._depth - 1, -1, -1):
            self._q[level][...] = self._q_of(level, None, below)
            below = self._q[level]
        self._q_stale = False

    def set_max_leaves(self, max_leaves) -> LeafChanges:
        """Move to the beta of the largest tree with at most ``max_leaves`` leaves on the
        current map (:func:`beta_for_leaves`: the critical betas of every node, computed
        from the kept levels); return the leaves removed and added."""
        return self.set_beta(beta_for_leaves(self._current_levels(copy=False), max_leaves))

    def _propagate(self, corner, size, refresh=None, changed=None) -> LeafChanges:
        """The ancestors of the cells of a box bottom-up, then the statuses top-down: one
        call of :func:`ibtree.live.kernels.update_tree`. ``refresh``: the box ``(corner,
        size)`` of the cells whose leaves count as refreshed (default: the same);
        ``changed``: which cells of the box changed (3-axis; default: all)."""
        if self._q_stale:
            self._refresh_q()
        lower, upper = self._box3(corner, size)
        refresh_lower, refresh_upper = (lower, upper) if refresh is None else self._box3(*refresh)
        cell_args = self._cell_args()
        if self._numpy:
            args = (*cell_args, lower, upper, (refresh_lower, refresh_upper), float(self._beta), ZERO_TOLERANCE)
            codes = self._arrays(*args)
        else:
            changed = _ALL_CHANGED if changed is None else np.ascontiguousarray(changed)
            refresh = (refresh_lower, refresh_upper)
            args = (*cell_args, *self._nodes, lower, upper, *refresh, changed, float(self._beta), ZERO_TOLERANCE)
            codes = self._kernels.update_tree(*args)
        self._critical.changed(lower, upper)
        return changes_of_codes(codes, self._offsets, self._shapes3, self._ndim)

    def _cell_args(self) -> tuple:
        """The cells as the update kernels take them: ``cells, occupancy, weight, uniform,
        reference`` (:func:`ibtree.live.kernels.update_tree`)."""
        cells3 = tuple(self._shapes3[self._depth])
        if self._occupancy is not None:
            cells = self._occupancy.reshape((1,) + cells3)
        else:
            cells = self._conditional.reshape((self._classes,) + cells3)
        if self._weight is None:
            weight, uniform = _NO_WEIGHTS, float(self._uniform)
        else:
            weight, uniform = self._weight.reshape(cells3), 0.0
        return cells, self._occupancy is not None, weight, uniform, float(self._reference)

    def _box3(self, corner, size):
        """A box of cells as the kernels' 3-axis first and past-last indices."""
        lower = np.array(tuple(corner) + (0,) * (3 - self._ndim), dtype=np.int64)
        return lower, lower + np.array(tuple(size) + (1,) * (3 - self._ndim), dtype=np.int64)
