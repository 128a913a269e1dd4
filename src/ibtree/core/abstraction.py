"""The result of a search: a pruned tree ``T_q`` and everything measured on it.

An abstraction is the set of interior nodes of a pruned quadtree (octree); its leaves
partition the grid and the encoder maps every cell to the leaf holding it. Nodes are rows
``(level, i_0, ..., i_{d-1})``: level 0 is the root, level ``depth`` a single cell, and node
``(k, i)`` covers cells ``[i * 2**(depth-k), (i+1) * 2**(depth-k))`` on every axis.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..io.frame import Frame
from .deferred import Deferred, deferred_field, shape_of, stored
from .graph import leaf_boxes, leaf_graph, leaf_of
from .levels import Levels, level_shape, upsample
from .variables import SINGLE_NAME, VariableSet

__all__ = ["Abstraction", "abstraction_from_masks", "child_offsets", "leaf_encoder"]


def child_offsets(ndim: int) -> np.ndarray:
    """The ``2**ndim`` offsets of a node's children, shape ``(2**ndim, ndim)``.

    >>> child_offsets(2).tolist()
    [[0, 0], [0, 1], [1, 0], [1, 1]]
    """
    return np.array(np.meshgrid(*([[0, 1]] * ndim), indexing="ij")).reshape(ndim, -1).T


@dataclass(frozen=True, eq=False)
class Abstraction:
    """A pruned tree T_q over a grid, with its encoder and information measures in bits.

    Attributes
    ----------
    leaves : ndarray of int64, shape (n_leaves, 1 + d)
        Rows ``(level, i_0, ..., i_{d-1})``, sorted. Every leaf meets the grid (nodes of
        ``T_W`` that hold no cell of the grid do not exist, see :mod:`ibtree.core.levels`).
    interior : ndarray of int64, shape (n_interior, 1 + d)
        The interior (expanded) nodes, sorted the same way.
    depth : int
        Depth of the complete tree T_W.
    shape : tuple of int
        The original grid shape.
    beta : float
        The trade-off parameter (``inf`` allowed).
    algorithm : str
        ``"qtree"`` or ``"greedy"``: the search that chose the tree (directly, or through
        :meth:`ibtree.BetaPath.at`, which gives the same trees); ``"budget"`` for
        :func:`ibtree.best_tree` (the tree knapsack, or HiGHS).
    p_t : ndarray of float64, shape (n_leaves,)
        Prior mass ``p(t)`` of every leaf.
    p_y_given_t : ndarray of float64, shape (n_leaves, K)
        ``p(y | t)``; NaN where ``p(t) = 0`` (no mass: undefined, e.g. unknown space).
    I_TX, I_TY, I_XY, H_X : float
        ``I(T;X) = H(T)``, ``I(T;Y)``, ``I(X;Y)`` and ``H(X)`` in bits.
    lagrangian : float
        ``I(T;Y) - I(T;X) / beta`` in bits (``I(T;Y)`` at ``beta = inf``).
    known : ndarray of bool, shape ``shape``
        The cells' known mask (:attr:`ibtree.core.problem.Problem.known`): False for cells nobody
        observed, which every writer writes as unknown cell by cell. Default (None at
        construction): every cell known. Read-only.
    p_y_given_t_display : ndarray of float64, shape (n_leaves, K)
        What writers show for a leaf's known cells: ``p(y|t)`` where ``p(t) > 0``; for a
        leaf without mass, the unweighted mean of ``p(y|x)`` over its known cells (a known
        cell the prior gives weight 0 is still known and still has a value); NaN for a leaf
        without any known cell. Default (None at construction): :attr:`p_y_given_t`. A
        search computes it on first read when it differs from ``p_y_given_t`` (a leaf
        without mass holding known cells), keeping the problem's cells until then.
    frame : Frame, optional
        The grid's map frame (:mod:`ibtree.io.frame`), when the input had one or one was given
        with :meth:`with_frame`; writers use it by default and :func:`ibtree.save` keeps it.
    hard_budget : bool
        Whether a hard budget (:func:`ibtree.best_tree`: at most K leaves or R bits) chose the
        tree rather than a beta. Then ``beta`` is ``inf`` and ``lagrangian`` is ``I(T;Y)``, but
        the agent is limited: a planner treats the tree as an abstraction, not as the grid.
    variables : VariableSet, optional
        For a problem of several variables (:meth:`ibtree.Problem.from_variables`): their
        names, roles, weights and columns of ``p_y_given_t``, which then stacks every
        variable's ``p(v | t)`` (:meth:`p_v_given_t`). ``I_TY`` and ``I_XY`` are then the
        weighted ``sum_i w_i I(T;Y_i) - sum_j v_j I(T;Z_j)`` (and the same with ``X``), so
        that ``lagrangian = I_TY - I_TX / beta`` still; :attr:`information` has each
        variable's own bits, :meth:`for_variable` the tree seen through one. None for one
        variable.
    variable_information, variable_I_XV : tuple of float, optional
        ``I(T;V)`` and ``I(X;V)`` in bits per variable, in the order of ``variables``.

    Notes
    -----
    ``leaves``, ``interior``, ``p_t``, ``p_y_given_t`` and ``p_y_given_t_display`` may be
    given as :class:`~ibtree.core.deferred.Deferred` values, computed on first read and kept
    (:mod:`ibtree.core.deferred`; thread-safe): a search of a counted map passes them so,
    because a map of millions of leaves has hundreds of megabytes of them (``p(y|t)`` alone
    is ``8 K`` bytes a leaf) that a caller reading only the measures or ``n_leaves`` never
    needs. The values, dtypes and read-only flags are those of eager arrays; pickling and
    :func:`dataclasses.replace` compute them first.
    """

    leaves: np.ndarray = deferred_field()
    interior: np.ndarray = deferred_field()
    depth: int
    shape: tuple[int, ...]
    beta: float
    algorithm: str
    p_t: np.ndarray = deferred_field()
    p_y_given_t: np.ndarray = deferred_field()
    I_TX: float
    I_TY: float
    I_XY: float
    H_X: float
    lagrangian: float
    known: np.ndarray | None = None
    p_y_given_t_display: np.ndarray | None = deferred_field(None)
    frame: Frame | None = None
    hard_budget: bool = False
    variables: VariableSet | None = None
    variable_information: tuple[float, ...] | None = None
    variable_I_XV: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        # Fill the optional fields once, so that every abstraction is complete and immutable.
        if self.known is None:
            # Every cell known: a read-only broadcast view, nothing per cell until asked for.
            object.__setattr__(self, "known", np.broadcast_to(np.True_, self.shape))
        if stored(self, "p_y_given_t_display") is None:
            own = stored(self, "p_y_given_t")
            # Pending p(y|t): the display values are the same array, taken once it exists.
            same = Deferred(_own_p_y_given_t, own.shape) if isinstance(own, Deferred) else own
            object.__setattr__(self, "p_y_given_t_display", same)
        if self.frame is not None:
            object.__setattr__(self, "frame", _frame_for(self.frame, self.shape))

    # -- several variables ----------------------------------------------------------------
    @property
    def information(self) -> dict[str, float]:
        """``I(T;V)`` in bits of every variable, by name (relevant first, as given); a
        one-variable tree has one entry, ``{"Y": I_TY}``.

        >>> import ibtree, numpy as np
        >>> occupancy = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
        >>> people = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
        >>> problem = ibtree.Problem.from_variables({"occupancy": occupancy}, {"people": people},
        ...                                         {"people": 0.5})
        >>> {name: round(bits, 6) for name, bits in ibtree.q_tree_search(problem, 10).information.items()}
        {'occupancy': 0.811278, 'people': 0.811278}
        """
        if self.variables is None:
            return {SINGLE_NAME: self.I_TY}
        return dict(zip(self.variables.names, self.variable_information))

    @property
    def information_xv(self) -> dict[str, float]:
        """``I(X;V)`` in bits of every variable, by name (``{"Y": I_XY}`` for one)."""
        if self.variables is None:
            return {SINGLE_NAME: self.I_XY}
        return dict(zip(self.variables.names, self.variable_I_XV))

    def p_v_given_t(self, name: str, *, display: bool = False) -> np.ndarray:
        """``p(v | t)`` of variable ``name`` for every leaf, shape (n_leaves, K_V) (a view;
        of :attr:`p_y_given_t_display` with ``display``). A one-variable tree's name is "Y"."""
        values = self.p_y_given_t_display if display else self.p_y_given_t
        if self.variables is None:
            if name != SINGLE_NAME:
                raise KeyError(name)
            return values
        return values[:, self.variables.by_name(name).columns]

    def for_variable(self, name: str) -> Abstraction:
        """The same tree seen through one variable, for every writer and rendering.

        The leaves, ``p_t``, ``I_TX``, ``known`` and the frame are this tree's; ``p_y_given_t``
        (and the display values) are variable ``name``'s columns, ``I_TY`` and ``I_XY`` its
        ``I(T;V)`` and ``I(X;V)``, ``lagrangian`` is ``I(T;V) - I(T;X) / beta``. A
        one-variable tree is itself for the name ``"Y"``.

        >>> import ibtree, numpy as np
        >>> occupancy = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
        >>> people = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
        >>> problem = ibtree.Problem.from_variables({"occupancy": occupancy}, {"people": people},
        ...                                         {"people": 0.5})
        >>> view = ibtree.q_tree_search(problem, 10).for_variable("people")
        >>> view.p_y_given_t.tolist(), round(view.I_TY, 6)
        ([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], 0.811278)
        """
        if self.variables is None:
            if name != SINGLE_NAME:
                raise KeyError(name)
            return self
        columns = self.variables.by_name(name).columns
        information = self.information[name]
        lagrangian = information if np.isinf(self.beta) else information - self.I_TX / self.beta
        return replace(
            self,
            p_y_given_t=self.p_y_given_t[:, columns],
            p_y_given_t_display=self.p_y_given_t_display[:, columns],
            I_TY=information,
            I_XY=self.information_xv[name],
            lagrangian=float(lagrangian),
            variables=None,
            variable_information=None,
            variable_I_XV=None,
        )

    def __getstate__(self) -> dict:
        # Pickle values, not a pending computation (which holds the problem's cells).
        for name in _DEFERRED_FIELDS:
            getattr(self, name)  # computes it if pending
        return self.__dict__

    def __repr__(self) -> str:
        unknown = int(self.known.size - np.count_nonzero(self.known))
        return (
            f"Abstraction(shape={self.shape}, depth={self.depth}, algorithm={self.algorithm!r}, "
            f"beta={self.beta:g}, leaves={self.n_leaves}, I_TY={self.I_TY:.6g} bits, "
            f"I_TX={self.I_TX:.6g} bits, unknown_cells={unknown}" + (", framed" if self.frame is not None else "") + ")"
        )

    def with_frame(self, frame: Frame | None) -> Abstraction:
        """The same abstraction placed in a map frame (or without one, for ``None``).

        A frame without a ``shape`` gets this grid's; one made for another shape is refused.
        """
        return replace(self, frame=frame)

    @cached_property
    def leaf_known_cells(self) -> np.ndarray:
        """Number of known cells of every leaf (inside the grid), shape (n_leaves,) int64."""
        codes = self.encoder[self.known]
        counts = np.bincount(codes.reshape(-1), minlength=self.n_leaves)
        counts.flags.writeable = False
        return counts

    @cached_property
    def leaf_cells(self) -> np.ndarray:
        """Number of cells of every leaf inside the grid, shape (n_leaves,) int64."""
        lower, upper = self.leaf_boxes()
        counts = np.prod(upper - lower, axis=1)
        counts.flags.writeable = False
        return counts

    def cell_display_values(self) -> np.ndarray:
        """:attr:`p_y_given_t_display` of each cell's leaf, shape ``(*shape, K)``; NaN on
        the unknown cells (and only there)."""
        values = self.p_y_given_t_display[self.encoder]
        values[~self.known] = np.nan
        return values

    @property
    def n_leaves(self) -> int:
        """Number of leaves ``|Omega_T|`` (inside the original grid)."""
        shape = shape_of(self, "leaves")  # without computing pending leaves
        return int((self.leaves.shape if shape is None else shape)[0])

    @property
    def n_cells(self) -> int:
        """Number of cells ``|Omega_X|`` of the original grid."""
        return int(np.prod(self.shape))

    @property
    def ndim(self) -> int:
        """Grid dimensions d."""
        return len(self.shape)

    @property
    def metrics(self) -> dict[str, float | int]:
        """The measures as a plain dict (bits; counts as ints)."""
        return {
            "I_TX": self.I_TX,
            "I_TY": self.I_TY,
            "I_XY": self.I_XY,
            "H_X": self.H_X,
            "lagrangian": self.lagrangian,
            "n_leaves": self.n_leaves,
            "n_cells": self.n_cells,
        }

    def leaf_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-index boxes of the leaves, cropped to the original grid.

        Returns
        -------
        lower, upper : ndarray of int64, shape (n_leaves, d)
            Leaf ``j`` covers cells ``lower[j] <= index < upper[j]`` on every axis.
        """
        return leaf_boxes(self.leaves, self.depth, self.shape)

    @cached_property
    def encoder(self) -> np.ndarray:
        """Each cell's leaf number (row of :attr:`leaves`), an int array of shape ``shape``."""
        codes = leaf_encoder(self.leaves, self.depth, self.shape)
        codes.flags.writeable = False
        return codes

    # -- planning: the leaf graph (the work is in ibtree.core.graph) ---------------------
    def leaf_of(self, points) -> np.ndarray:
        """Leaf number (row of :attr:`leaves`) of each cell, shape (n,) for points (n, d).

        Points are cell indices in array axis order; one outside the grid raises
        :class:`~ibtree.errors.InputError`. See :func:`ibtree.core.graph.leaf_of`.

        >>> import ibtree
        >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 10)
        >>> tree.leaf_of([[0, 1], [1, 1]]).tolist()
        [1, 3]
        """
        return leaf_of(self.leaves, self.depth, self.shape, points)

    def leaf_graph(self, *, connectivity: int | None = None):
        """Adjacency of the leaves: symmetric CSR, weights = distance between centres in cells.

        Leaves are adjacent when they share a face (4 / 6-connectivity) or also touch at a
        corner or edge (8 / 26-connectivity, the default). See :func:`ibtree.core.graph.leaf_graph`.
        """
        return leaf_graph(self.leaves, self.depth, self.shape, connectivity=connectivity, encoder=self.encoder)

    def cell_values(self) -> np.ndarray:
        """``p(y | t)`` of each cell's leaf, shape ``(*shape, K)`` (NaN where p(t) = 0)."""
        return self.p_y_given_t[self.encoder]


#: The fields that may hold a pending :class:`~ibtree.core.deferred.Deferred` value.
_DEFERRED_FIELDS = ("leaves", "interior", "p_t", "p_y_given_t", "p_y_given_t_display")


def _own_p_y_given_t(tree: Abstraction) -> np.ndarray:
    """The display values of a tree without massless known cells: its ``p(y|t)`` itself."""
    return tree.p_y_given_t


def _frame_for(frame: Frame, shape: tuple[int, ...]) -> Frame:
    """``frame`` checked against a grid of ``shape``, with ``frame.shape`` filled in."""
    if not isinstance(frame, Frame):
        raise TypeError(f"frame: expected a Frame, got {type(frame).__name__}")
    if len(frame.origin) != len(shape):
        raise ValueError(f"frame: {len(frame.origin)}-D frame for a {len(shape)}-D grid")
    if frame.shape is None:
        return replace(frame, shape=tuple(shape))
    if tuple(frame.shape) != tuple(shape):
        raise ValueError(f"frame: made for shape {tuple(frame.shape)}, the grid has {tuple(shape)}")
    return frame


def leaf_encoder(leaves: np.ndarray, depth: int, shape: tuple[int, ...]) -> np.ndarray:
    """Each cell's leaf number for sorted leaf rows ``(level, i_0, ...)``: a new int64 array
    of ``shape``.

    >>> leaf_encoder(np.array([[1, 0], [1, 1]]), 1, (2,)).tolist()
    [0, 1]
    """
    ndim = len(shape)
    levels = leaves[:, 0]
    codes = np.zeros((1,) * ndim, dtype=np.int64)
    for level in range(depth + 1):
        if level > 0:
            codes = upsample(codes, level_shape(shape, depth, level))
        here = np.flatnonzero(levels == level)
        if here.size:
            codes[tuple(leaves[here, 1:].T)] = here
    return codes


def abstraction_from_masks(
    levels: Levels, interior_masks: list[np.ndarray], *, beta: float, algorithm: str, hard_budget: bool = False
) -> Abstraction:
    """Assemble an :class:`Abstraction` from per-level interior masks.

    Parameters
    ----------
    levels : Levels
    interior_masks : list of ndarray
        ``interior_masks[k]`` has the shape of level ``k`` (``levels.a[k].shape``) for
        ``k = 0 .. depth - 1``; bool, or numbers (``> 0`` counts as True). A node is interior
        when its entry is True and its parent is interior (the root: when its entry is), so
        masks of a tree are taken as they are, and per-node values such as ``Q(t)`` or
        ``dL(t)`` give the tree of the nodes reachable from the root through positive ones
        (no mask of the whole level is built).
    beta : float
    algorithm : str
    hard_budget : bool, optional
        See :attr:`Abstraction.hard_budget`.

    Returns
    -------
    Abstraction

    Notes
    -----
    Work is proportional to the size of the tree, not of the grid: the leaves at level
    ``k + 1`` are found among the children of the interior nodes at level ``k`` (only
    their entries of ``interior_masks[k + 1]`` are read).
    """
    problem = levels.problem
    depth, ndim = problem.depth, problem.ndim
    offsets = child_offsets(ndim)

    interior_rows: list[np.ndarray] = []
    leaf_rows: list[np.ndarray] = []
    leaf_mass: list[np.ndarray] = []
    i_ty = 0.0
    i_tx = 0.0
    by_variable = levels.by_variable  # several variables: each one's I(T;V) too
    variable_information = None if by_variable is None else [0.0] * len(by_variable)
    n_classes = problem.n_classes
    # ``flat``: the C-order indices, in its level's array, of the nodes whose parent is
    # interior (the root at level 0), sorted, so that rows come out in lexicographic order
    # and every gather goes through one integer index.
    flat = np.zeros(1, dtype=np.int64)
    for level in range(depth + 1):
        here = level_shape(problem.shape, depth, level)
        if level < depth:
            is_interior = interior_masks[level].reshape(-1)[flat] > 0
        else:
            is_interior = np.zeros(flat.shape[0], dtype=bool)
        leaf_flat = flat[~is_interior]
        if leaf_flat.size:
            rows = _node_rows(level, leaf_flat, here)
            leaf_rows.append(rows)
            if level == depth:  # cells: p(y|x) p(x), without building the whole joint
                leaf_mass.append(problem.joint_of_cells(leaf_flat).T)
            else:
                leaf_mass.append(levels.node_masses(level, leaf_flat).T)
        expanded_flat = flat[is_interior]
        if not expanded_flat.size:
            break
        expanded = _node_rows(level, expanded_flat, here)
        interior_rows.append(expanded)
        gains, costs = levels.node_values(level, expanded_flat)
        i_ty += float(gains.sum())
        i_tx += float(costs.sum())
        for i, own in enumerate(by_variable or ()):
            variable_information[i] += float(own[level].reshape(-1)[expanded_flat].sum())
        below = level_shape(problem.shape, depth, level + 1)
        if (expanded.shape[0] << ndim) * 8 >= np.prod(below, dtype=np.int64):
            # Most of the next level is in the tree: one pass over its mask is cheaper
            # than building and sorting the children (flatnonzero is sorted already).
            expanded_mask = np.zeros(here, dtype=bool)
            expanded_mask.reshape(-1)[expanded_flat] = True
            flat = np.flatnonzero(upsample(expanded_mask, below))
        else:
            flat = _children_flat(expanded[:, 1:], below, offsets)

    width = 1 + ndim
    # Each list goes as soon as it is joined (a map of millions of leaves: 40 bytes a leaf).
    leaves = np.concatenate(leaf_rows) if leaf_rows else np.empty((0, width), dtype=np.int64)
    del leaf_rows
    interior = np.concatenate(interior_rows) if interior_rows else np.empty((0, width), dtype=np.int64)
    del interior_rows
    mass = np.concatenate(leaf_mass)
    del leaf_mass
    # p(t) = sum_y p(t, y), class by class in order (the sum along a short axis costs more).
    p_t = mass[:, 0].copy()
    # Several variables: every variable's classes sum to p(t); the first variable's are used.
    for y in range(1, n_classes if problem.variables is None else problem.variables[0].n_classes):
        p_t += mass[:, y]
    # p(y|t) is NaN where p(t) = 0: then every p(t, y) is 0 too, and 0 / 0 is NaN.
    with np.errstate(invalid="ignore"):
        p_y_given_t = np.divide(mass, p_t[:, None], out=mass)  # in place: mass is not kept
    for array in (leaves, interior, p_t, p_y_given_t):
        array.flags.writeable = False
    # Display values differ from p(y|t) only for a leaf without mass holding a known cell
    # of weight 0; they are computed on first read (writers read them, a search does not).
    display = Deferred(lambda tree: _display_values(problem, tree)) if (p_t == 0).any() else p_y_given_t
    lagrangian = i_ty if np.isinf(beta) else i_ty - i_tx / beta
    return Abstraction(
        leaves=leaves.astype(np.int64, copy=False),
        interior=interior.astype(np.int64, copy=False),
        depth=depth,
        shape=problem.shape,
        beta=float(beta),
        algorithm=algorithm,
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        I_TX=i_tx,
        I_TY=i_ty,
        I_XY=levels.mutual_information,
        H_X=levels.entropy,
        lagrangian=float(lagrangian),
        known=problem.known,
        p_y_given_t_display=display,
        variables=problem.variables,
        variable_information=None if by_variable is None else tuple(variable_information),
        variable_I_XV=None if by_variable is None else levels.information_by_variable,
        hard_budget=hard_budget,
    )


def _node_rows(level: int, flat: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Rows ``(level, i_0, ..., i_{d-1})`` of the nodes at C-order indices ``flat`` of a
    level of ``shape``: int64, shape ``(n, 1 + d)``."""
    ndim = len(shape)
    # Axis by axis into contiguous rows of a (1 + d, n) array: one division an axis (as
    # unravel_index does, at less than half its cost), then its transpose.
    rows = np.empty((1 + ndim, flat.size), dtype=np.int64)
    rows[0] = level
    rest = flat
    for axis in range(ndim - 1, 0, -1):
        np.divmod(rest, shape[axis], out=(rows[axis], rows[axis + 1]))
        rest = rows[axis]
    if ndim == 1:
        rows[1] = flat
    return rows.T


def _children_flat(parents: np.ndarray, below: tuple[int, ...], offsets: np.ndarray) -> np.ndarray:
    """Sorted C-order indices, in the level of shape ``below``, of the children of the nodes
    ``parents`` (index rows, shape ``(n, d)``, sorted) that meet the grid."""
    if len(below) == 2 and parents.shape[0]:
        return _children_flat_2d(parents, below)
    flat = np.zeros((parents.shape[0], offsets.shape[0]), dtype=np.int64)
    inside = np.ones(flat.shape, dtype=bool)
    for axis, size in enumerate(below):
        index = 2 * parents[:, axis, None] + offsets[None, :, axis]
        inside &= index < size
        flat *= size
        flat += index
    flat = flat[inside]
    flat.sort()
    return flat


def _children_flat_2d(parents: np.ndarray, below: tuple[int, int]) -> np.ndarray:
    """:func:`_children_flat` of sorted 2-D parents, in order without a sort: the children
    of the parents of one row ``i`` are, in C order, row ``2 i`` of every parent's children
    then row ``2 i + 1``."""
    rows, cols = below
    n = parents.shape[0]
    first = parents[:, 0]
    new_row = np.empty(n, dtype=bool)
    new_row[0] = True
    np.not_equal(first[1:], first[:-1], out=new_row[1:])
    starts = np.flatnonzero(new_row)
    lengths = np.diff(starts, append=n)
    # The j-th parent of a row starting at parent s, of L parents: its children of row 2 i
    # at pair 2 s + j (pairs of columns 2 p_1, 2 p_1 + 1), those of row 2 i + 1 at 2 s + L + j.
    upper = np.repeat(starts, lengths)
    upper += np.arange(n)
    lower = upper + np.repeat(lengths, lengths)
    base = 2 * first * cols + 2 * parents[:, 1]
    flat = np.empty((2 * n, 2), dtype=np.int64)
    flat[upper, 0] = base
    flat[upper, 1] = base + 1
    base += cols
    flat[lower, 0] = base
    flat[lower, 1] = base + 1
    if not (rows % 2 or cols % 2):
        return flat.reshape(-1)
    inside = np.ones(flat.shape, dtype=bool)
    if cols % 2:  # the last column of a level of odd width has no right-hand children
        right = 2 * parents[:, 1] + 1 < cols
        inside[upper, 1] = right
        inside[lower, 1] = right
    if rows % 2:
        inside[lower] &= (2 * first + 1 < rows)[:, None]
    return flat[inside]


def _display_values(problem, tree: Abstraction) -> np.ndarray:
    """:attr:`Abstraction.p_y_given_t_display` of ``tree``, a search result on ``problem``:
    ``p(y|t)``, and for leaves without mass the unweighted mean of ``p(y|x)`` over their
    known cells (NaN if they have none). Read-only.

    Only known cells of weight 0 can sit in a leaf without mass, so the pass over the cells
    is made only when the problem has such cells; otherwise it is ``p_y_given_t`` itself.
    """
    if not (problem.known & (problem.weight == 0)).any():
        return tree.p_y_given_t
    massless = tree.p_t == 0
    display = np.array(tree.p_y_given_t)
    codes = tree.encoder[problem.known]
    counts = np.bincount(codes, minlength=tree.n_leaves)
    chosen = massless & (counts > 0)
    conditional = problem.conditional_at(problem.known)
    for y in range(display.shape[1]):
        sums = np.bincount(codes, weights=conditional[y], minlength=tree.n_leaves)
        display[chosen, y] = sums[chosen] / counts[chosen]
    display.flags.writeable = False
    return display
