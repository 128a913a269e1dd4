"""Discrete maps kept as the integers they came as: binary, grey levels, class labels.

Most maps people hold are discrete: MovingAI grids (free or blocked), ROS trinary maps (plus
a known mask), ROS ``scale``/``raw`` maps and zarr rasters (256 grey levels), land-cover and
semantic rasters (a class label a cell). A :class:`DiscreteMap` keeps such a map at one or
two bytes a cell, with what the counting level pass (:mod:`ibtree.core.counting`) needs to
know about the prior: whether it is uniform over some cells (and which). The float
``p(y|x)`` of the map is built only if someone asks for it.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral

import numpy as np

from ..errors import InputError

__all__ = ["DiscreteMap", "class_labels", "classes_of_labels", "grey_levels", "occupancy_of_levels", "uniform_support"]

#: Largest number of grey levels ``L`` (values ``0 .. L`` in uint16).
MAX_LEVELS = 65535
#: Largest number of classes of a label map (labels in uint16).
MAX_CLASSES = 65536


@dataclass(frozen=True, eq=False)
class DiscreteMap:
    """A map whose cells hold one of finitely many values.

    Attributes
    ----------
    values : ndarray, shape grid
        bool (binary), grey levels ``0 .. levels`` in uint8 / uint16 (a cell's ``p(y=1|x)``
        is ``values / levels``), or class labels ``0 .. n_classes - 1`` in uint8 / uint16.
        Read-only.
    levels : int or None
        ``L`` of a binary (1) or grey-level map; None for class labels.
    n_classes : int
        ``K``: 2 for binary and grey-level maps.
    support : ndarray of bool or None
        When the prior is uniform over some cells and zero elsewhere, those cells (read-only);
        None when it is uniform over all of them or not uniform at all.
    uniform : bool
        Whether the prior is uniform over ``support`` (every cell when ``support`` is None):
        then every node quantity is a function of integer counts.

    Examples
    --------
    >>> grid = grey_levels(np.array([0, 128, 255], dtype=np.uint8), 255)
    >>> grid.levels, grid.n_classes, grid.values.dtype
    (255, 2, dtype('uint8'))
    """

    values: np.ndarray
    levels: int | None
    n_classes: int
    support: np.ndarray | None = None
    uniform: bool = True

    def occupancy(self) -> np.ndarray:
        """``p(y=1|x) = values / levels`` as a new float64 array (binary and grey maps)."""
        occupancy = self.values.astype(np.float64)
        if self.levels != 1:
            occupancy /= self.levels
        return occupancy

    def classes_at(self, flat_cells: np.ndarray) -> np.ndarray:
        """``p(y|x)`` of the cells at C-order indices ``flat_cells``: shape ``(K, n)`` float64.

        >>> grey_levels(np.array([0, 51, 255], dtype=np.uint8), 255).classes_at(np.array([1])).tolist()
        [[0.8], [0.2]]
        """
        values = self.values.reshape(-1)[flat_cells]
        if self.levels is None:
            return (values[None, :] == np.arange(self.n_classes)[:, None]).astype(np.float64)
        occupied = values.astype(np.float64)
        if self.levels != 1:
            occupied /= self.levels
        return np.stack([1.0 - occupied, occupied])

    def one_hot(self) -> np.ndarray:
        """``p(y|x)`` of a label map, class-major: shape ``(K, *grid)`` float64 (new array)."""
        classes = np.zeros((self.n_classes,) + self.values.shape)
        for y in range(self.n_classes):
            classes[y][self.values == y] = 1.0
        return classes


def _kept(array: np.ndarray, dtype) -> np.ndarray:
    """``array`` itself if read-only, C-contiguous and of ``dtype``; else a read-only copy."""
    if array.dtype != dtype or array.flags.writeable or not array.flags.c_contiguous:
        array = np.array(array, dtype=dtype, order="C")
        array.flags.writeable = False
    return array


def _first_bad(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def grey_levels(grid: np.ndarray, levels: int | None, name: str = "occupancy") -> DiscreteMap:
    """A binary (bool ``grid``, ``levels`` None or 1) or grey-level map (unsigned integers
    ``0 .. levels``); raises :class:`~ibtree.InputError` naming what is wrong and where.

    >>> grey_levels(np.array([True, False]), None).levels
    1
    """
    if grid.dtype == bool:
        if levels not in (None, 1):
            raise InputError(f"{name}: a bool grid has levels = 1, got levels = {levels!r}")
        return DiscreteMap(values=_kept(grid, bool), levels=1, n_classes=2)
    if isinstance(levels, bool) or not isinstance(levels, Integral) or not 1 <= levels <= MAX_LEVELS:
        raise InputError(f"{name}: levels must be an integer from 1 to {MAX_LEVELS}, got {levels!r}")
    levels = int(levels)
    if not np.issubdtype(grid.dtype, np.unsignedinteger):
        raise InputError(f"{name}: levels = {levels} needs an unsigned integer grid, got dtype {grid.dtype}")
    if grid.size and grid.max() > levels:
        bad = _first_bad(grid > levels)
        raise InputError(f"{name}: level {int(grid[bad])} at index {bad} above levels = {levels}")
    return DiscreteMap(values=_kept(grid, np.uint8 if levels <= 255 else np.uint16), levels=levels, n_classes=2)


def class_labels(labels, n_classes) -> DiscreteMap:
    """A label map: integer classes ``0 .. n_classes - 1``; raises
    :class:`~ibtree.InputError` naming what is wrong and where.

    >>> class_labels(np.array([[0, 2], [1, 1]]), 3).values.dtype
    dtype('uint8')
    """
    if isinstance(n_classes, bool) or not isinstance(n_classes, Integral) or not 2 <= n_classes <= MAX_CLASSES:
        raise InputError(f"n_classes: expected an integer from 2 to {MAX_CLASSES}, got {n_classes!r}")
    n_classes = int(n_classes)
    array = np.asarray(labels)
    if array.dtype == bool or not np.issubdtype(array.dtype, np.integer):
        raise InputError(f"labels: expected integer class labels, got dtype {array.dtype}")
    # Unsigned labels are never negative: one pass over them, not two.
    negative = array.dtype.kind != "u" and array.size and array.min() < 0
    if array.size and (negative or array.max() >= n_classes):
        bad = _first_bad((array < 0) | (array >= n_classes))
        raise InputError(f"labels: class {int(array[bad])} at index {bad} outside 0 .. {n_classes - 1}")
    return DiscreteMap(
        values=_kept(array, np.uint8 if n_classes <= 256 else np.uint16), levels=None, n_classes=n_classes
    )


def uniform_support(weight: np.ndarray) -> tuple[bool, np.ndarray | None]:
    """Whether a normalised prior is uniform over the cells it weighs, and those cells (None
    when it weighs every cell, or when it is not uniform).

    >>> uniform_support(np.array([0.5, 0.0, 0.5]))
    (True, array([ True, False,  True]))
    >>> uniform_support(np.array([0.25, 0.75]))
    (False, None)
    """
    if weight.size and not any(weight.strides):  # one value broadcast: the uniform prior
        return True, None
    positive = weight > 0
    weights = weight[positive]
    if not weights.size or weights.min() != weights.max():
        return False, None
    if weights.size == weight.size:
        return True, None
    positive.flags.writeable = False
    return True, positive


def occupancy_of_levels(problem) -> np.ndarray:
    """``Problem.occupancy`` of a problem of a binary or grey-level map (read-only, built on
    first read)."""
    occupancy = problem.discrete.occupancy()
    occupancy.flags.writeable = False
    return occupancy


def classes_of_labels(problem) -> np.ndarray:
    """``Problem.conditional`` of a problem of a label map: one-hot (read-only, built on first
    read)."""
    classes = problem.discrete.one_hot()
    classes.flags.writeable = False
    return classes
