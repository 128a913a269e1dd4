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
from .budget import beta_for_leaves
from .display import Cells, display_at_level
from .nodes import (
    EMPTY,
    LeafChanges,
    changes_between,
    children_flat,
    leaf_rows,
    node_rows,
    region_rows,
    rows_in,
    sorted_rows,
)
from .patches import check_patch
from .sums import cell_phi_sums

__all__ = ["LiveAbstraction"]

_BITS_PER_NAT = 1.0 / math.log(2.0)
#: The stored masses are ``p(x) * total / reference``; once the prior's total drifts beyond
#: this factor of the reference either way, every level is rebuilt at the new total (so the
#: masses stay in (0, 1], where ``phi`` keeps one sign and the rounding tolerance its scale).
_RESCALE_FACTOR = 2.0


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

    Notes
    -----
    Every level's ``p(t, y)``, ``phi`` sums, ``a``, ``b``, ``Q`` and interior status are
    kept. :meth:`update` recomputes, level by level up to the root, only the box of the
    changed cells' ancestors, each from its children, in the level pass's order of
    operations (nothing is accumulated, so nothing drifts); then the interior status
    top-down in the children of the changed nodes. Work: the cells of the patch, ``O(depth)``
    per level above it, and the nodes whose status changed. :attr:`abstraction` is assembled
    on first read (``O(tree)`` plus the whole-map sums ``I(X;Y)`` and ``H(X)``).

    Prior weights are kept as given: ``p(x) = w / sum(w)``. The stored sums use the total at
    the last rebuild; a patch that moves the total beyond a factor of 2 rebuilds every level
    (:attr:`rebuilds` counts them), so that the stored masses stay in (0, 1].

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

    def __init__(self, problem: Problem, *, beta=None, max_leaves=None):
        if not isinstance(problem, Problem):
            raise TypeError(f"expected a Problem, got {type(problem).__name__}")
        weight = problem.weight
        raw = None if not any(weight.strides) else weight
        self._setup(problem, raw, beta, max_leaves)

    @classmethod
    def from_occupancy(cls, occupancy, prior=None, *, known=None, beta=None, max_leaves=None) -> LiveAbstraction:
        """A live abstraction of occupancy probabilities, keeping ``prior`` as given.

        As ``LiveAbstraction(Problem.from_occupancy(occupancy, prior, known=known), beta=beta)``,
        but the weights stay unnormalised: the ``prior`` patches of :meth:`update` are on the
        scale of ``prior`` (with integer weights, such as a known mask, the totals stay
        exact).
        """
        problem = Problem.from_occupancy(occupancy, prior, known=known)
        raw = None if prior is None else np.asarray(prior, dtype=np.float64)
        live = cls.__new__(cls)
        live._setup(problem, raw, beta, max_leaves)
        return live

    @classmethod
    def from_conditional(cls, p_y_given_x, prior=None, *, known=None, beta=None, max_leaves=None) -> LiveAbstraction:
        """As :meth:`from_occupancy`, for class distributions ``p(y|x)`` of shape (*grid, K)."""
        problem = Problem.from_conditional(p_y_given_x, prior, known=known)
        raw = None if prior is None else np.asarray(prior, dtype=np.float64)
        live = cls.__new__(cls)
        live._setup(problem, raw, beta, max_leaves)
        return live

    def _setup(self, problem: Problem, raw, beta, max_leaves) -> None:
        if (beta is None) == (max_leaves is None):
            raise InputError("live abstraction: give exactly one of beta and max_leaves")
        self._beta = 1.0 if beta is None else validate_beta(beta)
        self._shape = problem.shape
        self._depth = problem.depth
        self._ndim = problem.ndim
        self._classes = problem.n_classes
        if problem.occupancy is not None:
            self._occupancy = np.array(problem.occupancy)
            self._conditional = None
        else:
            self._occupancy = None
            self._conditional = np.array(problem.conditional)
        if raw is None:
            self._uniform = float(problem.weight.reshape(-1)[0])  # every cell's, never stored
            self._weight = None
        else:
            self._uniform = None
            self._weight = np.array(raw, dtype=np.float64)
        self._known = np.array(problem.known)
        # ``.problem`` is always the problem of the current arrays (a non-uniform prior
        # renormalised once more), so that a fresh search on it sees this one's weights.
        self._problem = problem if self._weight is None else None
        self._shapes = [level_shape(self._shape, self._depth, k) for k in range(self._depth + 1)]
        self._levels_cache = None
        self._abstraction = None
        self.rebuilds = 0
        self._build()
        if max_leaves is not None:
            self.set_beta(beta_for_leaves(self._current_levels(copy=False), max_leaves))

    # -- state ---------------------------------------------------------------------------
    def _prior_total(self) -> float:
        return 1.0 if self._weight is None else float(self._weight.sum())

    def _build(self) -> None:
        """Every level from scratch (at construction, after a rescale)."""
        self._reference = self._total = self._prior_total()
        levels = compute_levels(self.problem)
        self._mass = [np.array(m) for m in levels.mass[: self._depth]]
        self._a = [np.array(x) for x in levels.a]
        self._b = [np.array(x) for x in levels.b]
        self._f, self._g = [], []
        for mass in self._mass:
            f, g = phi_sums(mass)
            self._f.append(f)
            self._g.append(g)
        self._q = [None] * self._depth
        self._search_all()

    def _search_all(self) -> None:
        """Q of every node bottom-up from the kept sums, then the interior status top-down
        (Q-tree search on the whole tree, no pass over the cells)."""
        below = None
        for level in range(self._depth - 1, -1, -1):
            self._q[level] = self._q_of(level, None, below)
            below = self._q[level]
        self._interior = []
        parent = None
        for level in range(self._depth):
            here = self._q[level] > 0
            if parent is not None:
                here &= upsample(parent, here.shape)
            self._interior.append(here)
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
            prior = None if self._weight is None else self._weight
            if self._occupancy is not None:
                self._problem = Problem.from_occupancy(self._occupancy, prior=prior, known=self._known)
            else:
                self._problem = Problem.from_conditional(
                    np.moveaxis(self._conditional, 0, -1), prior=prior, known=self._known
                )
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
        for level in np.unique(rows[:, 0]):
            chosen = np.flatnonzero(rows[:, 0] == level)
            index = tuple(rows[chosen, 1:].T)
            if level < self._depth:
                out[chosen] = self._mass[int(level)][(slice(None),) + index].T * scale
            else:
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
        rows = np.asarray(leaves, dtype=np.int64).reshape(-1, 1 + self._ndim)
        out = np.full((rows.shape[0], self._classes), np.nan)
        cells = Cells(
            shape=self._shape,
            depth=self._depth,
            classes=self._classes,
            occupancy=self._occupancy,
            conditional=self._conditional,
            weight=self._weight,
            uniform=self._uniform,
            total=self._total,
            known=self._known,
        )
        for level in np.unique(rows[:, 0]):
            chosen = np.flatnonzero(rows[:, 0] == level)
            out[chosen] = display_at_level(cells, int(level), rows[chosen, 1:])
        return out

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

        Raises
        ------
        InputError
            A box that crosses the grid's edge, arrays of the wrong shape, values outside
            [0, 1] or NaN, negative weights, or weights that leave no cell any: nothing is
            changed.
        """
        corner, values, known, prior = check_patch(
            corner,
            occupancy,
            known,
            prior,
            shape=self._shape,
            classes=None if self._occupancy is not None else self._classes,
        )
        size = values.shape[1:] if self._occupancy is None else values.shape
        box = tuple(slice(c, c + s) for c, s in zip(corner, size, strict=True))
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
            self.rebuilds += 1
            before = [x.copy() for x in self._interior]
            self._build()
            return changes_between(before, self._interior, self._shape, self._depth, self._shapes, box)
        return self._propagate(corner, size)

    def set_beta(self, beta) -> LeafChanges:
        """Move to another beta; return the leaves removed and added.

        ``Q`` is recomputed for every node from the kept ``a`` and ``b`` (a whole-level
        array operation per level, no pass over the cells), then the interior status.
        """
        beta = validate_beta(beta)
        before = self._interior
        self._beta = beta
        self._search_all()
        self._abstraction = None
        old = leaf_rows(before, self._shape, self._depth)
        new = leaf_rows(self._interior, self._shape, self._depth)
        empty = np.empty((0, 1 + self._ndim), dtype=np.int64)
        return LeafChanges(removed=old[~rows_in(old, new)], added=new[~rows_in(new, old)], refreshed=empty)

    def set_max_leaves(self, max_leaves) -> LeafChanges:
        """Move to the beta of the largest tree with at most ``max_leaves`` leaves on the
        current map (:func:`beta_for_leaves`: the critical betas of every node, computed
        from the kept levels); return the leaves removed and added."""
        return self.set_beta(beta_for_leaves(self._current_levels(copy=False), max_leaves))

    def _cell_weights(self, box) -> np.ndarray:
        if self._weight is None:
            return np.full(tuple(s.stop - s.start for s in box), self._uniform)
        if self._reference == 1.0:
            return self._weight[box]
        return self._weight[box] / self._reference

    def _propagate(self, corner, size) -> LeafChanges:
        depth, ndim = self._depth, self._ndim
        lower = list(corner)
        upper = [c + s for c, s in zip(corner, size, strict=True)]  # exclusive, at the current level
        # Bottom-up: the boxes of the changed cells' ancestors, level by level.
        boxes = [None] * depth + [tuple(slice(lo, hi) for lo, hi in zip(lower, upper, strict=True))]
        for level in range(depth - 1, -1, -1):
            below_shape = self._shapes[level + 1]
            plo = [x >> 1 for x in lower]
            phi_ = [((x - 1) >> 1) + 1 for x in upper]
            clo = [2 * x for x in plo]
            chi = [min(2 * x, n) for x, n in zip(phi_, below_shape, strict=True)]
            cbox = tuple(slice(lo, hi) for lo, hi in zip(clo, chi, strict=True))
            pbox = tuple(slice(lo, hi) for lo, hi in zip(plo, phi_, strict=True))
            if level == depth - 1:
                weight = self._cell_weights(cbox)
                if self._occupancy is not None:
                    occupied = self._occupancy[cbox]
                    joint = np.empty((2,) + occupied.shape)
                    np.subtract(1.0, occupied, out=joint[0])
                    joint[0] *= weight
                    np.multiply(occupied, weight, out=joint[1])
                    child_f, child_g = cell_phi_sums(joint, occupied, weight)
                else:
                    joint = self._conditional[(slice(None),) + cbox] * weight
                    child_f, child_g = phi_sums(joint, weight)
                child_mass = joint
            else:
                child_mass = self._mass[level + 1][(slice(None),) + cbox]
                child_f, child_g = self._f[level + 1][cbox], self._g[level + 1][cbox]
            mass = sum_children(child_mass, ndim)
            f, g = phi_sums(mass)
            sum_f = sum_children(child_f, ndim)
            sum_g = sum_children(child_g, ndim)
            a = sum_f - sum_g
            a -= f
            a += g
            b = g - sum_g
            # The rounding tolerance relative to the terms' magnitudes (every phi <= 0 here).
            scale = np.abs(sum_f) + np.abs(sum_g)
            scale += np.abs(g)
            b[b <= ZERO_TOLERANCE * scale] = 0.0
            scale += np.abs(f)
            a[a <= ZERO_TOLERANCE * scale] = 0.0
            self._mass[level][(slice(None),) + pbox] = mass
            self._f[level][pbox] = f
            self._g[level][pbox] = g
            self._a[level][pbox] = a * _BITS_PER_NAT
            self._b[level][pbox] = b * _BITS_PER_NAT
            below_q = None if level == depth - 1 else self._q[level + 1][cbox]
            self._q[level][pbox] = self._q_of(level, pbox, below_q)
            boxes[level] = pbox
            lower, upper = plo, phi_
        return self._statuses(boxes, corner, size)

    def _statuses(self, boxes, corner, size) -> LeafChanges:
        """Interior status top-down where ``Q`` or the parent's status may have changed.

        ``boxes[k]`` is the box of level ``k`` whose ``Q`` was recomputed (the changed cells'
        ancestors; ``boxes[depth]`` the cells themselves). At level ``k`` the status can change
        in the children of ``boxes[k - 1]`` (a region, by slices) and in the children of
        the nodes outside it whose status changed (by index arrays: a subtree that opens or
        closes with its root).
        """
        depth, ndim, shapes = self._depth, self._ndim, self._shapes
        removed, added, refreshed = [], [], []
        parent_flipped = None  # bool over boxes[k - 1]: status changes there
        outside = EMPTY  # flat indices, at level k - 1, of status changes outside boxes[k - 1]
        for level in range(depth + 1):
            shape = shapes[level]
            if level == 0:
                region = (slice(0, 1),) * ndim
                parent_after = np.ones((1,) * ndim, dtype=bool)
                parent_before = parent_after
            else:
                above = boxes[level - 1]
                region = tuple(slice(2 * s.start, min(2 * s.stop, n)) for s, n in zip(above, shape, strict=True))
                extent = tuple(r.stop - r.start for r in region)
                parent_after = upsample(self._interior[level - 1][above], extent)
                parent_before = parent_after ^ upsample(parent_flipped, extent)
            if level < depth:
                before = self._interior[level][region].copy()
                after = (self._q[level][region] > 0) & parent_after
                self._interior[level][region] = after
                flipped = before != after
            else:
                before = after = np.zeros(parent_after.shape, dtype=bool)
                flipped = None
            leaf_before = parent_before & ~before
            leaf_after = parent_after & ~after
            start = tuple(r.start for r in region)
            gone = leaf_before & ~leaf_after
            new = leaf_after & ~leaf_before
            if gone.any():
                removed.append(region_rows(level, gone, start))
            if new.any():
                added.append(region_rows(level, new, start))
            # Leaves over changed cells whose place in the tree did not change.
            own = boxes[level]
            inner = tuple(slice(o.start - r.start, o.stop - r.start) for o, r in zip(own, region, strict=True))
            kept = (leaf_after & leaf_before)[inner]
            if kept.any():
                refreshed.append(region_rows(level, kept, tuple(o.start for o in own)))
            # Outside the region: children of status changes outside boxes[level - 1].
            next_outside = EMPTY
            if outside.size:
                children = children_flat(outside, shapes[level - 1], shape)
                parent_now = self._interior[level - 1].reshape(-1)[
                    np.ravel_multi_index(tuple(c >> 1 for c in np.unravel_index(children, shape)), shapes[level - 1])
                ]
                if level < depth:
                    flat = self._interior[level].reshape(-1)
                    was = flat[children]
                    now = (self._q[level].reshape(-1)[children] > 0) & parent_now
                    flat[children] = now
                    next_outside = children[was != now]
                else:
                    was = now = np.zeros(children.size, dtype=bool)
                leaf_was = ~parent_now & ~was
                leaf_now = parent_now & ~now
                for keep, out in ((leaf_was & ~leaf_now, removed), (leaf_now & ~leaf_was, added)):
                    if keep.any():
                        out.append(node_rows(level, children[keep], shape))
            if level < depth:
                # Status changes in the region but outside boxes[level] join the index list.
                mask = flipped.copy()
                mask[inner] = False
                if mask.any():
                    local = np.nonzero(mask)
                    extra = np.ravel_multi_index(tuple(i + s for i, s in zip(local, start, strict=True)), shape)
                    next_outside = np.concatenate([next_outside, extra]) if next_outside.size else extra
                parent_flipped = flipped[inner]
                outside = next_outside
        empty = np.empty((0, 1 + ndim), dtype=np.int64)
        return LeafChanges(
            removed=sorted_rows(np.concatenate(removed)) if removed else empty,
            added=sorted_rows(np.concatenate(added)) if added else empty,
            refreshed=sorted_rows(np.concatenate(refreshed)) if refreshed else empty,
        )
