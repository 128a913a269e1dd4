"""Node quantities a(t), b(t) for every interior node of the tree T_W that meets the grid.

This is the only pass over the full-resolution data. With ``phi(v) = v log v`` (``phi(0) =
0``) and, for a node ``t`` with children ``C(t)``,

* ``F(t) = sum_y phi(p(t, y))`` and ``G(t) = phi(p(t))``, so that ``E(t) = F(t) - G(t) =
  -p(t) H(Y | T = t)``,
* ``a(t) = sum_c E(c) - E(t) = p(t) JS_Pi(p(y|c), c in C(t))`` (relevant information gained
  by splitting ``t``),
* ``b(t) = G(t) - sum_c G(c) = p(t) H(Pi)`` (bits of I(T;X) it costs),

the paper's merge cost is ``dL(t; beta) = a(t) - b(t) / beta`` (eq. delta_L_agglomerative_IB),
and every measure of a pruned tree is a sum of ``a`` and ``b`` over its interior nodes
(eq. lagrangianNodeDeltaL). See ``DESIGN.md`` section 2.

Only the nodes that meet the grid exist: level ``k`` has ``ceil(s_i / 2**(depth - k))``
nodes on axis ``i`` (:func:`level_shape`), so cost follows the cells, not the cube of side
``2**depth`` around them. Node ``i`` of level ``k`` has children ``2 i + c`` (``c`` in
``{0, 1}`` per axis) of level ``k + 1``, those below the shape of level ``k + 1``; a node at the
far edge of an odd-sized level has only one child on that axis (the other would hold no cell).

Each level is obtained from the one below by summing the children of every node, one axis
at a time (strided adds over whole arrays, no per-node Python objects; :func:`sum_children`). Every level is
processed in slabs of whole rows along axis 0, so that the temporaries stay small (in cache,
and reused by the allocator) however large the map; the cells' own ``F`` and ``G`` are never
stored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .count_kernels import KERNELS as COUNT_KERNELS
from .counting import LevelCounts
from .kernels import KERNELS
from .lazy_levels import LazyLevels
from .problem import Problem
from .tree_arrays import as_3d, level_shape, phi, phi_sums, sum_children, upsample
from .variable_kernels import MAX_INPUTS
from .variable_levels import ParentMasses, fused_variable_levels
from .variables import use_kernels

__all__ = [
    "phi",
    "Levels",
    "LevelMasses",
    "compute_levels",
    "as_levels",
    "as_3d",
    "level_shape",
    "sum_children",
    "upsample",
    "ZERO_TOLERANCE",
    "FUSED_FROM",
    "FUSED_LOADS_NUMBA_FROM",
]

#: ``a(t)`` and ``b(t)`` are differences of sums of ``phi`` terms that cancel exactly in a
#: homogeneous block (``a``) or a block whose mass sits in one child (``b``), but floating
#: point leaves residues of order ``1e-16`` times the terms' magnitude. A value is set to
#: exactly 0 when it is at most ``ZERO_TOLERANCE`` times the sum of the absolute values of
#: the terms it was computed from. Genuine information below this relative level (about
#: 1e-12 of the node's own entropy terms) is treated as none.
ZERO_TOLERANCE = 1e-12

_BITS_PER_NAT = 1.0 / np.log(2.0)
#: Cells per slab of the cell-level pass (about 1 MiB of float64 per class).
_SLAB_CELLS = 1 << 17
#: Maps with K = 2 and at least this many cells take the fused Numba pass once Numba is
#: loaded in the process (:func:`compute_levels`).
FUSED_FROM = 1 << 18
#: From this many cells the fused pass is taken even if that means loading Numba: its start
#: costs 1-1.5 s per process even with the machine code cached (measured on a loaded 2-core
#: machine), about what the fused pass saves on 4096^2 cells.
FUSED_LOADS_NUMBA_FROM = 1 << 24


def _zero_small(values: np.ndarray, negative_scale: np.ndarray) -> None:
    """Clamp ``values`` at 0 in place, zeroing those within the rounding tolerance.

    ``negative_scale`` is minus the sum of the absolute values of the ``phi`` terms the
    values were computed from (every ``phi`` of a probability is <= 0).
    """
    np.copyto(values, 0.0, where=values <= -ZERO_TOLERANCE * negative_scale)


class LevelMasses(Sequence):
    """``p(t, y)`` of every level, ``0 .. depth``: a read-only sequence of arrays.

    Entry ``k < depth`` is stored; entry ``depth`` (the cells) is the problem's own
    :attr:`~ibtree.core.problem.Problem.joint_by_class`, computed only if someone asks for it
    (the fused pass never builds it). An entry ``k < depth`` may also be an object with
    ``whole()`` (the level's array, built on first read and kept) and ``at(flat)`` (the
    ``(K, n)`` masses of the nodes at C-order indices ``flat``, without building the level):
    the several-variable pass leaves the cells' parents so (:mod:`ibtree.core.variable_levels`).
    """

    def __init__(self, problem: Problem, upper: Sequence[np.ndarray]):
        self._problem = problem
        self._upper = list(upper)

    def masses_at(self, level: int, flat: np.ndarray) -> np.ndarray:
        """``p(t, y)`` of the nodes at C-order indices ``flat`` of ``level < depth``: shape
        ``(K, n)`` (a level not built yet stays so)."""
        entry = self._upper[level]
        if not isinstance(entry, np.ndarray):
            return entry.at(flat)
        return entry.reshape(entry.shape[0], -1)[:, flat]

    def __len__(self) -> int:
        return len(self._upper) + 1

    def __getitem__(self, level):
        if isinstance(level, slice):
            return tuple(self[k] for k in range(len(self))[level])
        level = range(len(self))[level]  # negative indices, IndexError
        if level == len(self._upper):
            return self._problem.joint_by_class
        entry = self._upper[level]
        if not isinstance(entry, np.ndarray):
            entry = self._upper[level] = entry.whole()
        return entry


@dataclass(frozen=True, eq=False)
class Levels:
    """Per-level masses and node quantities of the tree T_W, cropped to the grid.

    Level ``k`` holds the nodes that meet the grid: its shape is
    ``level_shape(problem.shape, depth, k)`` (``ceil(s_i / 2**(depth - k))`` per axis), not
    ``(2**k,) * d``. Node ``i`` of level ``k`` has the children ``2 i + c`` of level ``k + 1``
    that lie below that level's shape.

    Attributes
    ----------
    problem : Problem
        The problem these were computed from.
    mass : LevelMasses
        A sequence: ``mass[k]`` has shape ``(K, *level_shape(k))``, ``p(t, y)`` of every node
        at level ``k`` for ``k = 0 .. depth`` (``mass[depth]`` is the problem's own joint,
        built on first use).
    a : sequence of ndarray
        ``a[k]`` has shape ``level_shape(k)`` for ``k = 0 .. depth - 1``: relevant
        information ``a(t) >= 0`` gained by splitting node ``t``, in bits.
    b : sequence of ndarray
        Same shapes: ``b(t) >= 0``, the bits of ``I(T;X)`` that splitting ``t`` costs.
    variable_levels : tuple of Levels, or None
        For a problem of several variables (:attr:`Problem.variables`): each variable's own
        levels, in order. Then ``a`` holds the combined gain ``A(t) = sum_V s_V a_V(t)``
        (``s_V = +w`` relevant, ``-v`` private), which may be negative (see
        :mod:`ibtree.core.variables`); ``b`` is the first variable's (it depends on the prior
        alone); ``mass[k]`` stacks the variables' masses, built on each read (:meth:`node_masses`
        gathers nodes without building it). None for one variable.
    counts : LevelCounts or None
        For a discrete map counted (:mod:`ibtree.core.counting`): the integer counts every
        level is computed from, each level's ``a``, ``b`` and ``p(t, y)`` on first read.

    Notes
    -----
    ``I(X;Y) = sum_k a[k].sum()`` and ``H(X) = sum_k b[k].sum()`` (all interior nodes of
    T_W); for a pruned tree the same sums over its interior nodes give ``I(T;Y)`` and
    ``I(T;X) = H(T)``.
    """

    problem: Problem
    mass: Sequence[np.ndarray]
    a: Sequence[np.ndarray]
    b: Sequence[np.ndarray]
    counts: LevelCounts | None = None
    variable_levels: tuple[Levels, ...] | None = None

    @property
    def depth(self) -> int:
        """Depth of T_W (level of the cells)."""
        return self.problem.depth

    @property
    def ndim(self) -> int:
        """Grid dimensions d."""
        return self.problem.ndim

    def level_shape(self, level: int) -> tuple[int, ...]:
        """Shape of level ``level`` (``0 .. depth``): see :func:`level_shape`."""
        return level_shape(self.problem.shape, self.depth, level)

    @cached_property
    def mutual_information(self) -> float:
        """``I(X;Y)`` in bits: the relevant information of the full-resolution map
        (computed once: every search on these levels reports it)."""
        if self.counts is not None:
            return self.counts.sums()[0]
        return float(sum(level.sum() for level in self.a))

    @cached_property
    def entropy(self) -> float:
        """``H(X)`` in bits: the entropy of the prior over the cells (computed once)."""
        if self.counts is not None:
            return self.counts.sums()[1]
        return float(sum(level.sum() for level in self.b))

    # -- several variables ------------------------------------------------------------------
    @property
    def by_variable(self) -> tuple[tuple[np.ndarray, ...], ...] | None:
        """``by_variable[i][k]``: ``a_V(t) >= 0`` of variable ``i`` at level ``k``, in bits
        (None for one variable)."""
        if self.variable_levels is None:
            return None
        return tuple(own.a for own in self.variable_levels)

    @cached_property
    def information_by_variable(self) -> tuple[float, ...]:
        """``I(X;V)`` in bits of every variable, in the order of :attr:`Problem.variables`
        (``(mutual_information,)`` for one variable)."""
        if self.variable_levels is None:
            return (self.mutual_information,)
        return tuple(own.mutual_information for own in self.variable_levels)

    def node_values(self, level: int, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``a`` and ``b`` of the nodes at C-order indices ``flat`` of a level: shape (n,)
        each (for counted levels, computed for these nodes only)."""
        if self.counts is not None:
            return self.counts.a_b_at(level, flat)
        return self.a[level].reshape(-1)[flat], self.b[level].reshape(-1)[flat]

    def node_masses(self, level: int, flat: np.ndarray) -> np.ndarray:
        """``p(t, y)`` of the nodes at C-order indices ``flat`` of a level ``0 .. depth``:
        shape ``(K, n)``: every variable's classes, stacked, for several variables (the
        whole level is not built)."""
        if level == self.depth:
            return self.problem.joint_of_cells(flat)
        if self.variable_levels is not None:
            return np.concatenate([own.node_masses(level, flat) for own in self.variable_levels])
        if self.counts is not None:
            return self.counts.masses_at(level, flat)
        return self.mass.masses_at(level, flat)

    def __repr__(self) -> str:
        nodes = sum(int(np.prod(self.level_shape(k), dtype=np.int64)) for k in range(self.depth))
        return (
            f"Levels(shape={self.problem.shape}, depth={self.depth}, K={self.problem.n_classes}, "
            f"interior_nodes={nodes}, I_XY={self.mutual_information:.6g} bits, "
            f"H_X={self.entropy:.6g} bits)"
        )


def as_levels(problem: Problem | Levels) -> Levels:
    """``problem``'s levels: computed by :func:`compute_levels`, or ``problem`` itself if it
    already is a :class:`Levels` (so that many searches share one pass over the cells).

    >>> as_levels(Problem.from_occupancy([0.0, 1.0])).depth
    1
    """
    if isinstance(problem, Levels):
        return problem
    if isinstance(problem, Problem):
        return compute_levels(problem)
    raise TypeError(f"expected a Problem or Levels, got {type(problem).__name__}")


def compute_levels(problem: Problem, *, fused: bool | None = None, counting: bool | None = None) -> Levels:
    """Compute ``p(t, y)``, ``a(t)`` and ``b(t)`` for every node of T_W in one bottom-up pass.

    Parameters
    ----------
    problem : Problem
    fused : bool, optional
        Use the fused Numba pass (K = 2 only: reads ``p(y|x)`` and ``p(x)`` of every cell
        once, never builds ``p(x, y)``, parallel over rows) or the numpy pass (any K, slabs
        of whole rows). Default: fused for K = 2 maps of at least :data:`FUSED_FROM` cells
        when Numba is already loaded, or of at least :data:`FUSED_LOADS_NUMBA_FROM` cells
        when it is installed. The two agree to rounding (about 1e-16 of each node's
        terms). A map of depth 1 (at most two cells a side) always takes the numpy pass.
    counting : bool, optional
        Use the counting pass (:mod:`ibtree.core.counting`: integer counts of a discrete
        map under a prior uniform over its weighted cells, one byte a cell read once).
        Default: for such maps when the kernels are compiled or Numba is loaded, or from
        :data:`FUSED_LOADS_NUMBA_FROM` cells when it is installed; the float passes otherwise.
        It gives the float pass's values within rounding and the same zeros.

    Returns
    -------
    Levels

    Examples
    --------
    Two cells, one free and one occupied, under a uniform prior: splitting the root gains
    ``I(X;Y) = 1`` bit and costs ``H(X) = 1`` bit.

    >>> levels = compute_levels(Problem.from_occupancy([0.0, 1.0]))
    >>> levels.a[0], levels.b[0]
    (array([1.]), array([1.]))

    Level shapes follow the grid, not the cube of side ``2**depth``:

    >>> levels = compute_levels(Problem.from_occupancy([[0.0, 1.0, 0.5]]))
    >>> [a.shape for a in levels.a], [m.shape for m in levels.mass]
    ([(1, 1), (1, 2)], [(2, 1, 1), (2, 1, 2), (2, 1, 3)])
    """
    if problem.variables is not None:
        return _several_variables(problem, fused)
    countable = problem.discrete is not None and problem.discrete.uniform
    if counting is None:
        counting = countable and (
            COUNT_KERNELS.is_compiled
            or KERNELS.is_compiled
            or (problem.n_cells >= FUSED_LOADS_NUMBA_FROM and _have_numba())
        )
    if counting:
        if not countable:
            raise ValueError(
                "the counting level pass needs a discrete map under a prior uniform over its weighted cells"
            )
        return _counted(problem)
    if fused is None:
        fused = problem.n_classes == 2 and (
            (KERNELS.is_compiled and problem.n_cells >= FUSED_FROM)
            or (problem.n_cells >= FUSED_LOADS_NUMBA_FROM and _have_numba())
        )
    if fused and problem.depth < 2:
        fused = False  # two cells a side at most: the fused kernels start two levels up
    if fused:
        if problem.n_classes != 2:
            raise ValueError(f"the fused level pass needs K = 2 classes, got K = {problem.n_classes}")
        upper, a_levels, b_levels = _fused_pass(problem)
    else:
        upper, a_levels, b_levels = _numpy_pass(problem)
    for array in upper + a_levels + b_levels:
        array.flags.writeable = False
    return Levels(
        problem=problem,
        mass=LevelMasses(problem, reversed(upper)),
        a=tuple(reversed(a_levels)),
        b=tuple(reversed(b_levels)),
    )


def _counted(problem: Problem) -> Levels:
    """The levels of a discrete map from its integer counts; every level's ``a``, ``b``
    and ``p(t, y)`` is computed on first read."""
    discrete = problem.discrete
    labels = discrete.levels is None
    counts = LevelCounts(
        discrete.values,
        levels=None if labels else discrete.levels,
        n_classes=discrete.n_classes if labels else None,
        support=discrete.support,
        tolerance=ZERO_TOLERANCE,
    )
    depth = problem.depth

    def masses(level: int) -> np.ndarray:
        return counts.masses(level) if level < depth else problem.joint_by_class

    return Levels(
        problem=problem,
        mass=LazyLevels(depth + 1, masses),
        a=LazyLevels(depth, lambda level: counts.level_values(level)[0]),
        b=LazyLevels(depth, lambda level: counts.level_values(level)[1]),
        counts=counts,
    )


#: Levels with fewer nodes run serially: waking the threads of a parallel region costs more
#: (about 15 ms a call measured on a loaded 2-core machine) than summing them.
PARALLEL_FROM = 1 << 18


def _threads() -> int:
    import numba

    return numba.get_num_threads()


def _have_numba() -> bool:
    """Whether the kernels compile (imports Numba: only asked for maps where it pays)."""
    return KERNELS.compiled().with_numba


def _fused_pass(problem: Problem):
    """Levels ``depth - 1 .. 0`` (bottom first) by the fused kernels of :mod:`ibtree.core.kernels`:
    the two levels above the cells in one pass over the cells, then a level at a time."""
    compiled = KERNELS.compiled()
    if not compiled.with_numba:
        raise ValueError("the fused level pass needs Numba (the speed extra)")
    depth = problem.depth
    threads = _threads()
    masses: list[np.ndarray] = []
    a_levels: list[np.ndarray] = []
    b_levels: list[np.ndarray] = []

    def new_level(level: int):
        shape = level_shape(problem.shape, depth, level)
        masses.append(np.empty((2,) + shape))
        a_levels.append(np.empty(shape))
        b_levels.append(np.empty(shape))
        return masses[-1], a_levels[-1], b_levels[-1]

    # The cells' parents keep p(t, y), a and b; their F and G live only inside the kernel.
    parent_mass, parent_a, parent_b = new_level(depth - 1)
    weight = problem.weight
    uniform = float(weight.reshape(-1)[0]) if not any(weight.strides) else 0.0
    if uniform > 0.0:
        # Not read then: a contiguous read-only stand-in for the broadcast view, so that the
        # kernels compile one specialisation, that of a prior given cell by cell.
        weight = np.ones((1,) * weight.ndim)
        weight.flags.writeable = False
    if problem.occupancy is not None:  # p(y=0|x) = 1 - occupancy, in the kernel
        occupied = as_3d(problem.occupancy)
        cells = (occupied, occupied, as_3d(weight), uniform, 1.0, -1.0)
    else:
        conditional = problem.conditional
        cells = (as_3d(conditional[0]), as_3d(conditional[1]), as_3d(weight), uniform, 0.0, 1.0)
    inputs = cells + tuple(as_3d(x) for x in (parent_mass[0], parent_mass[1], parent_a, parent_b))
    serial, parallel = compiled.fused_cells, compiled.fused_cells_parallel
    for level in range(depth - 2, -1, -1):
        mass, a, b = new_level(level)
        f, g = np.empty(a.shape), np.empty(a.shape)
        out = tuple(as_3d(x) for x in (mass[0], mass[1], f, g, a, b))
        # The call over the cells counts as a pass over the cells' parents.
        size = parent_a.size if level == depth - 2 else a.size
        if threads > 1 and size >= PARALLEL_FROM:
            parallel(*inputs, *out, ZERO_TOLERANCE, min(a.shape[0], 4 * threads))
        else:
            serial(*inputs, *out, ZERO_TOLERANCE, 0, a.shape[0])
        inputs = tuple(as_3d(x) for x in (mass[0], mass[1], f, g))
        serial, parallel = compiled.fused_level, compiled.fused_level_parallel
    return masses, a_levels, b_levels


def _numpy_pass(problem: Problem):
    """Levels ``depth - 1 .. 0`` (bottom first) with numpy, in slabs of whole rows."""
    ndim = problem.ndim
    depth = problem.depth
    masses = []
    a_levels: list[np.ndarray] = []
    b_levels: list[np.ndarray] = []
    # phi sums of the level below: None at the cells, whose F and G are computed per slab
    # (only their sums over each parent's children are ever needed).
    child_f = child_g = None
    for level in range(depth - 1, -1, -1):
        # At the cells, p(x, y) = p(y|x) p(x) slab by slab (the products joint_by_class holds;
        # the whole joint is never built here).
        child_shape = masses[-1].shape[1:] if masses else problem.shape
        parent_shape = level_shape(problem.shape, depth, level)
        mass = np.empty((problem.n_classes,) + parent_shape)
        f, g, a, b = (np.empty(parent_shape) for _ in range(4))
        # Whole rows of children along axis 0, a slab at a time: every temporary stays
        # slab-sized (in cache, and reused by the allocator) however large the map. A slab
        # has an even number of rows (whole parents); only the last may be odd.
        child_rows = child_shape[0]
        row_cells = int(np.prod(child_shape[1:], dtype=np.int64))
        rows = max(2, (_SLAB_CELLS // row_cells) // 2 * 2)
        for start in range(0, child_rows, rows):
            below = slice(start, start + rows)
            here = slice(start // 2, (start + rows) // 2)
            if masses:
                slab = masses[-1][:, below]
            else:
                slab = problem.joint_at(below)
            if child_f is None:
                # A cell's G = phi(p(x)): its weight, not the rounded sum of its classes.
                slab_f, slab_g = phi_sums(slab, problem.weight[below])
            else:
                slab_f, slab_g = child_f[below], child_g[below]
            parents = sum_children(slab, ndim)
            mass[:, here] = parents
            f[here], g[here] = phi_sums(parents)  # on the contiguous sums, not the strided view
            sum_f = sum_children(slab_f, ndim)
            sum_g = sum_children(slab_g, ndim)
            # a = sum_c E(c) - E(t) and b = G(t) - sum_c G(c). phi(v) <= 0 for v <= 1, so
            # -(sum_f + sum_g + g [+ f]) is the sum of the absolute values of the terms of
            # b [a]: the magnitude their rounding error is relative to.
            a_slab = sum_f - sum_g
            a_slab -= f[here]
            a_slab += g[here]
            b_slab = g[here] - sum_g
            scale = sum_f + sum_g
            scale += g[here]
            _zero_small(b_slab, scale)
            scale += f[here]
            _zero_small(a_slab, scale)
            np.multiply(a_slab, _BITS_PER_NAT, out=a[here])
            np.multiply(b_slab, _BITS_PER_NAT, out=b[here])
        masses.append(mass)
        a_levels.append(a)
        b_levels.append(b)
        child_f, child_g = f, g

    return masses, a_levels, b_levels


# -- several variables (relevant and private; see ibtree.core.variables) ----------------------
def _several_variables(problem: Problem, fused: bool | None) -> Levels:
    """Levels of a several-variable problem.

    Fused (default from :func:`~ibtree.core.variables.use_kernels`'s size): one compiled pass
    over the cells for every variable at once (:func:`_fused_variables`). Otherwise each
    variable's own numpy pass (:attr:`Problem.variable_problems`: one-variable problems over
    the same prior), then the combined gain; ``b`` (a function of the prior alone) is that of
    the first variable. The two agree within 1e-12 (tested).
    """
    if fused is None:
        fused = use_kernels(problem.n_cells)
    if fused and problem.depth >= 2 and len(problem.variables) <= MAX_INPUTS:  # kernels start two levels up
        return _fused_variables(problem)
    own = tuple(compute_levels(part, fused=fused and part.n_classes == 2) for part in problem.variable_problems)
    combined = tuple(problem.variables.combine([levels.a[k] for levels in own]) for k in range(problem.depth))
    for array in combined:
        array.flags.writeable = False
    return Levels(problem=problem, mass=_StackedMasses(problem, own), a=combined, b=own[0].b, variable_levels=own)


def _fused_variables(problem: Problem) -> Levels:
    """Levels of a several-variable problem by the fused pass of every variable at once
    (:func:`~ibtree.core.variable_levels.fused_variable_levels`); each variable's own levels
    are views of the stacked arrays (the cells' parents: of the same unstored level)."""
    parts = problem.variable_problems
    spec = problem.variables
    grid, depth = problem.shape, problem.depth
    shapes = [level_shape(grid, depth, level) for level in range(depth + 1)]
    bottom_first = fused_variable_levels(spec, problem.variable_inputs, problem.weight, shapes, ZERO_TOLERANCE)
    masses, gains, combined, b = (tuple(reversed(column)) for column in zip(*bottom_first))
    own = tuple(
        Levels(
            problem=part,
            mass=LevelMasses(
                part,
                [
                    mass.columns(variable.columns) if isinstance(mass, ParentMasses) else mass[variable.columns]
                    for mass in masses
                ],
            ),
            a=tuple(gain[index] for gain in gains),
            b=b,
        )
        for index, (part, variable) in enumerate(zip(parts, spec))
    )
    return Levels(problem=problem, mass=LevelMasses(problem, masses), a=combined, b=b, variable_levels=own)


class _StackedMasses(LevelMasses):
    """``mass[k]`` of a several-variable problem: the variables' masses stacked, on each read."""

    def __init__(self, problem: Problem, own: Sequence[Levels]):
        super().__init__(problem, ())
        self._own = tuple(own)

    def __len__(self) -> int:
        return self._problem.depth + 1

    def __getitem__(self, level):
        if isinstance(level, slice):
            return tuple(self[k] for k in range(len(self))[level])
        level = range(len(self))[level]
        return np.concatenate([levels.mass[level] for levels in self._own])
