"""The problem: a validated joint distribution p(x, y) on a grid of any shape.

The grid world of the paper (section 2) has cells ``x`` on a 1-, 2- or 3-D grid of any
shape. The tree ``T_W`` is the quadtree (octree) over the cube of side ``2**depth`` that
holds the grid; cells of that cube outside the grid would carry prior mass ``p(x) = 0``,
which contributes exactly nothing to any information measure (Proposition limitDeltaL of
the paper). They are therefore never stored: every array here has the grid's own shape, and
:mod:`ibtree.core.levels` keeps only the nodes that meet the grid.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from ..io.mapdata import MapData
from .checks import as_float_array, check_finite, check_grid_shape, check_probabilities
from .deferred import Deferred, deferred_field
from .discrete import DiscreteMap, class_labels, classes_of_labels, grey_levels, occupancy_of_levels, uniform_support
from .priors import gaussian_prior, uniform_prior
from .variables import Renormalised, VariableSet, stacked_conditional, validated_variables

__all__ = ["Problem", "gaussian_prior", "uniform_prior", "tree_depth"]

#: Rows of p(y|x) must sum to 1 within this absolute tolerance.
ROW_SUM_ATOL = 1e-6


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated joint distribution p(x, y) = p(y | x) p(x) on a grid of any shape.

    Build it with :meth:`from_occupancy` or :meth:`from_conditional`; the constructor is not
    meant to be called directly. Nothing is padded: the tree ``T_W`` is the quadtree (octree)
    of side ``2**depth`` over the grid, and only its nodes that meet the grid exist (see
    :func:`ibtree.core.levels.level_shape`); the cells outside carry no mass and so contribute
    exactly nothing to any measure (Proposition limitDeltaL of the paper).

    Attributes
    ----------
    shape : tuple of int
        The grid shape (1 to 3 dimensions).
    depth : int
        Depth of ``T_W``: the smallest ``l`` with ``2**l >= `` every side. Level 0 is the
        root, level ``depth`` the cells.
    conditional : ndarray of float64, shape ``(K, *shape)``
        ``p(y | x)`` of every cell, class-major, each cell's distribution renormalised to sum
        to 1 (also for cells with ``p(x) = 0``). Read-only. For a problem built
        :meth:`from_occupancy` it is ``(1 - occupancy, occupancy)``, built on first read
        (the level pass and the searches read :attr:`occupancy` alone).
    weight : ndarray of float64, shape ``shape``
        The normalised prior ``p(x)`` (sums to 1). Read-only; a broadcast view of one value
        for the uniform prior (no memory per cell).
    known : ndarray of bool, shape ``shape``
        False where nobody observed the cell (unknown in every output). Independent of
        ``weight``. Read-only; a broadcast view when every cell is known.
    occupancy : ndarray of float64, shape ``shape``, or None
        ``p(y = 1 | x)`` for a problem built :meth:`from_occupancy` (K = 2; a read-only copy
        of the input), else None. Half the size of :attr:`conditional`, which it defines.
        Of a discrete map, built on first read.
    discrete : DiscreteMap or None
        The map as the integers it came as (bool, grey levels, labels), and whether the prior
        is uniform over its weighted cells (then :mod:`ibtree.core.counting` applies).
    variables : VariableSet or None
        For a problem of several variables (:meth:`from_variables`): their names, roles,
        weights and rows of :attr:`conditional` (which then stacks every variable's classes,
        built on first read); None for one variable.
    variable_problems : tuple of Problem or None
        For several variables: each variable as a one-variable problem over the same
        ``weight`` and ``known`` (arrays shared, not copied), in the order of ``variables``.
    variable_inputs : tuple of ndarray or None
        For several variables: each variable's ``p(v|x)`` as given, ``(*shape, K_V)``,
        read-only (copies of the caller's writable arrays, views of read-only C-contiguous
        float64 ones: see :func:`~ibtree.core.variables.validated_variables`); the compiled
        level pass reads them, the one-variable problems' forms are computed from them on
        first read.
    """

    shape: tuple[int, ...]
    depth: int
    conditional: np.ndarray = deferred_field()
    weight: np.ndarray
    known: np.ndarray
    occupancy: np.ndarray | None = deferred_field(None)
    variables: VariableSet | None = None
    variable_problems: tuple[Problem, ...] | None = None
    discrete: DiscreteMap | None = None
    variable_inputs: tuple[np.ndarray, ...] | None = None

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_occupancy(cls, occupancy, prior=None, *, known=None, levels=None) -> Problem:
        """Build a problem from occupancy probabilities p(y=1 | x) (K = 2).

        Parameters
        ----------
        occupancy : array_like, shape (M,), (M, N) or (M, N, P)
            Probability that each cell is occupied, in [0, 1]. Copied, unless it is a
            read-only C-contiguous float64 array (such as ``np.load(path, mmap_mode="r")``),
            which is kept as it is: read-only says nobody changes it. A bool grid is a
            binary map, kept as it is (one byte a cell; see :attr:`discrete`).
        prior : array_like, same shape as ``occupancy``, optional
            Non-negative weights p(x) (normalised here); uniform when omitted. Zeros are
            allowed anywhere (cells the agent does not care about, or unknown space).
        known : array_like of bool, same shape, optional
            False where nobody observed the cell (see :attr:`known`); default all True.
        levels : int, optional
            With an unsigned integer grid ``0 .. levels``: ``p(y=1|x) = values / levels``
            (``levels=255`` for a grey image), kept as integers.

        Returns
        -------
        Problem

        Examples
        --------
        >>> problem = Problem.from_occupancy([[0.0, 1.0], [0.5, 0.5]])
        >>> problem.shape, problem.depth, problem.n_classes
        ((2, 2), 1, 2)
        >>> problem.joint[0, 1]
        array([0.  , 0.25])
        >>> Problem.from_occupancy(np.array([0, 51, 255], dtype=np.uint8), levels=255).occupancy
        array([0. , 0.2, 1. ])
        """
        grid = np.asarray(occupancy)
        if grid.dtype == bool or levels is not None:
            check_grid_shape(grid.shape, "occupancy")
            return cls._from_discrete(grey_levels(grid, levels), prior, known)
        occupancy = as_float_array(occupancy, "occupancy")
        check_grid_shape(occupancy.shape, "occupancy")
        check_probabilities(occupancy, "occupancy")
        # Only p(y=1|x) is kept; p(y=0|x) = 1 - p(y=1|x) is computed where it is read, with
        # the same rounding everywhere. A copy, since the caller may change their array,
        # unless it is read-only already (a memory map opened read-only, a reader's block).
        if occupancy.flags.writeable or not occupancy.flags.c_contiguous:
            occupancy = np.array(occupancy, dtype=np.float64, order="C")
            occupancy.flags.writeable = False
        return cls._finish(
            Deferred(_classes_of_occupancy),
            cls._weights(prior, occupancy.shape),
            known,
            shape=occupancy.shape,
            occupancy=occupancy,
        )

    @classmethod
    def from_labels(cls, labels, n_classes, prior=None, *, known=None) -> Problem:
        """Build a problem from class labels ``0 .. n_classes - 1``, one a cell (``p(y|x)``
        one-hot), kept as uint8 (uint16 beyond 256 classes; see :attr:`discrete`). ``prior``
        and ``known`` as for :meth:`from_occupancy`.

        >>> problem = Problem.from_labels([[0, 2], [1, 2]], 3)
        >>> problem.n_classes, problem.conditional[:, 0, 1].tolist()
        (3, [0.0, 0.0, 1.0])
        """
        discrete = class_labels(labels, n_classes)
        check_grid_shape(discrete.values.shape, "labels")
        return cls._from_discrete(discrete, prior, known)

    @classmethod
    def _from_discrete(cls, discrete: DiscreteMap, prior, known) -> Problem:
        """The problem of a validated discrete map; the float ``p(y|x)`` is deferred."""
        shape = discrete.values.shape
        weight = cls._weights(prior, shape)
        uniform, support = uniform_support(weight)
        discrete = dataclasses.replace(discrete, uniform=uniform, support=support)
        if discrete.levels is None:
            return cls._finish(Deferred(classes_of_labels), weight, known, shape=shape, discrete=discrete)
        return cls._finish(
            Deferred(_classes_of_occupancy),
            weight,
            known,
            shape=shape,
            occupancy=Deferred(occupancy_of_levels),
            discrete=discrete,
        )

    @classmethod
    def from_conditional(cls, p_y_given_x, prior=None, *, known=None) -> Problem:
        """Build a problem from class distributions p(y | x), K >= 2 classes.

        Parameters
        ----------
        p_y_given_x : array_like, shape (*grid, K)
            For each cell a distribution over K >= 2 outcomes (non-negative, rows sum to 1
            within 1e-6; they are renormalised exactly). ``grid`` has 1 to 3 dimensions.
        prior : array_like, shape ``grid``, optional
            Non-negative weights p(x); uniform when omitted.
        known : array_like of bool, shape ``grid``, optional
            False where nobody observed the cell (see :attr:`known`); default all True.

        Returns
        -------
        Problem

        Examples
        --------
        >>> problem = Problem.from_conditional([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5]])
        >>> problem.shape, problem.depth, problem.n_classes
        ((2,), 1, 3)
        """
        conditional = as_float_array(p_y_given_x, "p(y|x)")
        if conditional.ndim < 2:
            raise InputError(
                f"p(y|x): expected shape (*grid, K) with 1 to 3 grid dimensions, got shape {conditional.shape}"
            )
        grid_shape = conditional.shape[:-1]
        n_classes = conditional.shape[-1]
        check_grid_shape(grid_shape, "p(y|x)")
        if n_classes < 2:
            raise InputError(f"p(y|x): need K >= 2 outcomes on the last axis, got K = {n_classes}")
        check_probabilities(conditional, "p(y|x)")
        row_sums = conditional.sum(axis=-1)
        off = np.abs(row_sums - 1.0) > ROW_SUM_ATOL
        if off.any():
            bad = tuple(int(i) for i in np.argwhere(off)[0])
            raise InputError(f"p(y|x): the distribution at cell {bad} sums to {row_sums[bad]:.9g}, not 1")
        by_class = np.empty((n_classes,) + grid_shape)
        for y in range(n_classes):
            np.divide(conditional[..., y], row_sums, out=by_class[y])
        return cls._finish(by_class, cls._weights(prior, grid_shape), known)

    @staticmethod
    def _weights(prior, shape: tuple[int, ...]) -> np.ndarray:
        """p(x): the normalised prior, or a broadcast ``1 / cells`` when omitted.

        Raises :class:`InputError` for an invalid prior.
        """
        if prior is None:
            return np.broadcast_to(1.0 / np.prod(shape, dtype=np.float64), shape)
        prior = as_float_array(prior, "prior")
        if prior.shape != tuple(shape):
            raise InputError(f"prior: shape {prior.shape} does not match the grid shape {tuple(shape)}")
        # Two reductions in the common case: a NaN fails ``low >= 0`` and an infinity makes
        # the sum infinite; only then are the entries searched.
        with np.errstate(over="ignore"):
            low, total = prior.min(), prior.sum()
        if not (low >= 0 and np.isfinite(total)):
            check_finite(prior, "prior")
            if low < 0:
                bad = tuple(int(i) for i in np.argwhere(prior < 0)[0])
                raise InputError(f"prior: negative weight {float(prior[bad])!r} at index {bad}")
            # Finite weights whose sum overflows: scale by the largest first.
            prior = prior / prior.max()
            total = prior.sum()
        if not total > 0:
            raise InputError("prior: all weights are zero; p(x) needs some positive mass")
        return prior / total

    @classmethod
    def from_map(cls, map_data: MapData, prior=None) -> Problem:
        """The problem of a map read from a file (:func:`ibtree.io.read_map`).

        Parameters
        ----------
        map_data : MapData
        prior : array_like, shape grid, optional
            A user prior; it multiplies the map's own weights ``p_x`` when both exist. It
            changes weights only: a known cell stays known where the prior is 0 (or
            underflows), and an unknown cell stays unknown.

        Returns
        -------
        Problem
            With ``known`` the map's own mask.

        Examples
        --------
        >>> from ibtree.io import MapData
        >>> Problem.from_map(MapData(occupancy=np.array([0.0, 1.0]))).n_cells
        2
        """
        weights = map_data.p_x
        if prior is not None:
            prior = np.asarray(prior, dtype=np.float64)
            if prior.shape != map_data.shape:
                raise InputError(
                    f"prior: shape {prior.shape} does not match the map {map_data.source!r} of shape {map_data.shape}"
                )
            weights = prior if weights is None else weights * prior
            if weights.sum() <= 0 and prior.sum() > 0 and prior.min() >= 0:
                raise InputError(
                    f"prior: puts no mass on the cells that {map_data.source!r} weights (product is all zero)"
                )
        if map_data.occupancy is not None:
            return cls.from_occupancy(map_data.occupancy, prior=weights, known=map_data.known)
        return cls.from_conditional(map_data.p_y_given_x, prior=weights, known=map_data.known)

    @classmethod
    def _finish(cls, conditional, weight: np.ndarray, known, *, shape=None, occupancy=None, discrete=None) -> Problem:
        """The problem of validated arrays (``conditional`` may be :class:`Deferred`)."""
        shape = tuple(int(s) for s in (conditional.shape[1:] if shape is None else shape))
        known = np.broadcast_to(np.True_, shape) if known is None else _known_mask(known, shape)
        for array in (conditional, weight, known):
            if isinstance(array, np.ndarray) and array.flags.writeable:
                array.flags.writeable = False
        return cls(
            shape=shape,
            depth=tree_depth(shape),
            conditional=conditional,
            weight=weight,
            known=known,
            occupancy=occupancy,
            discrete=discrete,
        )

    # -- several variables (relevant and private: see ibtree.core.variables) -----------------
    @classmethod
    def from_variables(cls, relevant, private=None, weights=None, prior=None, known=None) -> Problem:
        """Build a problem of several variables: relevant ones to keep, private ones to hide.

        The objective is ``sum_i w_i I(T;Y_i) - sum_j v_j I(T;Z_j) - I(T;X) / beta`` (see
        :mod:`ibtree.core.variables`: its node decomposition, and why every search carries
        over). ``relevant``, ``private``: name -> ``p(v | x)`` of shape ``(*grid, K_V)``;
        ``weights``: name -> ``w_i > 0`` / ``v_j >= 0`` (default 1.0); ``prior``, ``known``
        as for :meth:`from_conditional`, shared (checks: :func:`validated_variables`).
        Writable arrays are copied once (the problem does not change when the caller's array
        does); read-only C-contiguous float64 arrays are kept as views, which saves that copy.

        >>> occupancy = np.array([[[1.0, 0.0], [0.0, 1.0]]])
        >>> people = np.array([[[0.5, 0.5], [0.0, 1.0]]])
        >>> problem = Problem.from_variables({"occupancy": occupancy}, {"people": people}, {"people": 0.5})
        >>> problem.shape, problem.n_classes, problem.variables.names
        ((1, 2), 4, ('occupancy', 'people'))
        """
        spec, grid, arrays = validated_variables(relevant, private, weights)
        weight = cls._weights(prior, grid)
        known = np.broadcast_to(np.True_, grid) if known is None else _known_mask(known, grid)
        for array in (weight, known):
            array.flags.writeable = False
        depth = tree_depth(grid)
        parts = tuple(
            cls(
                shape=grid,
                depth=depth,
                weight=weight,
                known=known,
                **(
                    {"conditional": Deferred(_classes_of_occupancy), "occupancy": Deferred(Renormalised(array))}
                    if array.shape[-1] == 2
                    else {"conditional": Deferred(Renormalised(array))}
                ),
            )
            for array in arrays
        )  # K = 2: p(v=1|x) alone
        return cls(
            shape=grid,
            depth=depth,
            conditional=Deferred(stacked_conditional),
            weight=weight,
            known=known,
            variables=spec,
            variable_problems=parts,
            variable_inputs=arrays,
        )

    # -- reading p(y|x) without building it ---------------------------------------------------
    def joint_of_cells(self, flat_cells: np.ndarray) -> np.ndarray:
        """``p(x, y)`` of the cells at C-order indices ``flat_cells``: shape ``(K, n)``.

        The products ``p(y|x) p(x)`` that :attr:`joint_by_class` holds, for these cells only.

        >>> problem = Problem.from_occupancy([[0.25, 1.0], [0.5, 0.0]])
        >>> problem.joint_of_cells(np.array([1, 2])).tolist()
        [[0.0, 0.125], [0.25, 0.125]]
        """
        if self.variable_problems is not None:
            return np.concatenate([part.joint_of_cells(flat_cells) for part in self.variable_problems])
        weight = _take_flat(self.weight, flat_cells)
        if self.discrete is not None:  # from the integers: the float p(y|x) is not built
            return self.discrete.classes_at(flat_cells) * weight
        if self.occupancy is None:
            return self.conditional.reshape(self.n_classes, -1)[:, flat_cells] * weight
        occupied = _take_flat(self.occupancy, flat_cells)
        return np.stack([1.0 - occupied, occupied]) * weight

    def joint_at(self, index) -> np.ndarray:
        """``p(x, y)`` of the cells that ``index`` selects, class-major: shape ``(K, *selected)``.

        ``conditional_at(index) * weight[index]``, the products :attr:`joint_by_class` holds,
        with no temporary of the classes for a problem built from occupancy.

        >>> Problem.from_occupancy([[0.25, 1.0], [0.5, 0.0]]).joint_at(slice(0, 1)).tolist()
        [[[0.1875, 0.0]], [[0.0625, 0.25]]]
        """
        if self.variable_problems is not None:
            return np.concatenate([part.joint_at(index) for part in self.variable_problems])
        weight = self.weight[index]
        if self.occupancy is None:
            return self.conditional_at(index) * weight
        occupied = self.occupancy[index]
        joint = np.empty((2,) + occupied.shape)
        np.subtract(1.0, occupied, out=joint[0])
        joint[0] *= weight
        np.multiply(occupied, weight, out=joint[1])
        return joint

    def conditional_at(self, index) -> np.ndarray:
        """``p(y | x)`` of the cells that ``index`` selects, class-major: shape ``(K, *selected)``.

        ``index`` is any numpy index of an array of the grid's shape (a slice of rows, a tuple
        of index arrays, ...). For a problem built from occupancy only the selected cells
        are computed; :attr:`conditional` is not built.

        >>> problem = Problem.from_occupancy([[0.25, 1.0], [0.5, 0.0]])
        >>> problem.conditional_at(([0, 1], [1, 0])).tolist()
        [[0.0, 0.5], [1.0, 0.5]]
        >>> problem.conditional_at(slice(1, 2)).shape
        (2, 1, 2)
        """
        if self.variable_problems is not None:
            return np.concatenate([part.conditional_at(index) for part in self.variable_problems])
        if self.occupancy is None:
            return self.conditional[(slice(None),) + (index if isinstance(index, tuple) else (index,))]
        occupied = self.occupancy[index]
        return np.stack([1.0 - occupied, occupied])

    # -- views ----------------------------------------------------------------------------
    @cached_property
    def joint_by_class(self) -> np.ndarray:
        """``p(x, y) = p(y | x) p(x)``, class-major, shape ``(K, *shape)`` (computed on first
        use, then kept; read-only)."""
        joint = self.conditional * self.weight
        joint.flags.writeable = False
        return joint

    @property
    def ndim(self) -> int:
        """Number of grid dimensions d (1, 2 or 3); each node has 2**d children."""
        return len(self.shape)

    @property
    def n_classes(self) -> int:
        """Number K of outcomes of the relevant variable Y (all variables' for several)."""
        if self.variables is not None:
            return self.variables.n_columns
        if self.discrete is not None:
            return self.discrete.n_classes
        return 2 if self.occupancy is not None else self.conditional.shape[0]

    @property
    def side(self) -> int:
        """Side ``2**depth`` of the cube that the root of ``T_W`` covers."""
        return 1 << self.depth

    @property
    def padded_shape(self) -> tuple[int, ...]:
        """Shape ``(side,) * ndim`` of the cube the root covers (nothing of that size is
        stored: the cells outside ``shape`` have no mass)."""
        return (self.side,) * self.ndim

    @property
    def joint(self) -> np.ndarray:
        """p(x, y), shape ``(*shape, K)`` (a read-only view of :attr:`joint_by_class`)."""
        return np.moveaxis(self.joint_by_class, 0, -1)

    @property
    def p_x(self) -> np.ndarray:
        """The prior p(x), shape ``shape`` (the same array as :attr:`weight`)."""
        return self.weight

    @property
    def n_cells(self) -> int:
        """Number of cells of the grid."""
        return int(np.prod(self.shape))

    def __repr__(self) -> str:
        known = int(np.count_nonzero(self.known))
        massless = int(np.count_nonzero(self.weight == 0))
        return (
            f"Problem(shape={self.shape}, depth={self.depth}, K={self.n_classes}, "
            f"cells={self.n_cells}, known={known}, zero_weight={massless})"
        )


def _known_mask(known, shape: tuple[int, ...]) -> np.ndarray:
    """The known mask as a new bool array of ``shape`` (all True when ``known`` is None)."""
    if known is None:
        return np.ones(shape, dtype=bool)
    array = np.asarray(known)
    if array.dtype != bool:
        raise InputError(f"known: expected a bool array, got dtype {array.dtype}")
    if array.shape != shape:
        raise InputError(f"known: shape {array.shape} does not match the grid shape {shape}")
    return np.array(array, dtype=bool)


def _classes_of_occupancy(problem: Problem) -> np.ndarray:
    """:attr:`Problem.conditional` of a problem built from occupancy: ``(1 - p, p)``."""
    conditional = np.empty((2,) + problem.shape)
    np.subtract(1.0, problem.occupancy, out=conditional[0])
    conditional[1] = problem.occupancy
    conditional.flags.writeable = False
    return conditional


def _take_flat(array: np.ndarray, flat_cells: np.ndarray) -> np.ndarray:
    """Values of a grid-shaped ``array`` at C-order cell indices ``flat_cells``, shape (n,);
    a broadcast view of one value (the uniform prior) is not expanded first."""
    if not any(array.strides):
        return np.full(len(flat_cells), array.flat[0])
    return array.reshape(-1)[flat_cells]


def tree_depth(shape: tuple[int, ...]) -> int:
    """Smallest depth l with 2**l >= every side: the depth of the tree T_W over a grid.

    >>> tree_depth((3, 5))
    3
    """
    return int(max(int(s) - 1 for s in shape)).bit_length()
