"""Display values of nodes as a fresh search computes them: ``p(y|t)`` from masses summed
afresh from the cells, pair by pair and axis by axis as the level pass sums them, so that
the bits are the search's (and with them the rounding of every value a writer shows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .nodes import c_order

__all__ = ["Cells", "display_at_level", "display_of"]


@dataclass(frozen=True, eq=False)
class Cells:
    """The cells of a live map (views of its arrays, not copies).

    Attributes
    ----------
    shape : tuple of int
    depth : int
    classes : int
        K.
    occupancy : ndarray or None
        ``p(y=1|x)`` (K = 2), or None.
    conditional : ndarray or None
        ``p(y|x)``, shape (K, *shape), when ``occupancy`` is None.
    weight : ndarray or None
        The prior's weights as given (None: uniform).
    uniform : float or None
        Every cell's ``p(x)`` when ``weight`` is None.
    total : float
        The weights' sum (``p(x) = weight / total``).
    known : ndarray of bool
    """

    shape: tuple
    depth: int
    classes: int
    occupancy: np.ndarray | None
    conditional: np.ndarray | None
    weight: np.ndarray | None
    uniform: float | None
    total: float
    known: np.ndarray


def display_at_level(cells: Cells, level: int, index: np.ndarray) -> np.ndarray:
    """Display values of nodes of one level, shape (n, K), as :meth:`LiveAbstraction.leaf_display`
    documents; ``index`` is (n, d) node indices of ``level``."""
    ndim, depth, classes = len(cells.shape), cells.depth, cells.classes
    side = 1 << (depth - level)
    # Cell indices of every node's block, padded to whole blocks (padding: no mass).
    axes = []
    valid = np.ones((index.shape[0],) + (side,) * ndim, dtype=bool)
    for axis in range(ndim):
        along = index[:, axis, None] * side + np.arange(side)[None, :]
        inside = along < cells.shape[axis]
        shape = [index.shape[0]] + [1] * ndim
        shape[1 + axis] = side
        valid &= inside.reshape(shape)
        axes.append(np.minimum(along, cells.shape[axis] - 1).reshape(shape))
    where = tuple(axes)
    if cells.weight is None:
        weight = np.where(valid, cells.uniform, 0.0)
    else:
        weight = np.where(valid, cells.weight[where] / cells.total, 0.0)
    if cells.occupancy is not None:
        occupied = cells.occupancy[where]
        joint = [(1.0 - occupied) * weight, occupied * weight]
    else:
        joint = [cells.conditional[y][where] * weight for y in range(classes)]
    mass = []
    for y in range(classes):
        values = joint[y]
        for _ in range(depth - level):
            for axis in range(1, ndim + 1):
                even = values[(slice(None),) * axis + (slice(0, None, 2),)]
                odd = values[(slice(None),) * axis + (slice(1, None, 2),)]
                values = even + odd
        mass.append(values.reshape(-1))
    mass = np.stack(mass, axis=1)
    p_t = mass[:, 0].copy()
    for y in range(1, classes):
        p_t += mass[:, y]
    with np.errstate(invalid="ignore", divide="ignore"):
        display = mass / p_t[:, None]
    massless = np.flatnonzero(p_t == 0)
    if massless.size:
        # No mass: the mean of p(y|x) over the known cells, summed in C order of the cells
        # (as the search's display values are).
        known = cells.known[tuple(a[massless] for a in where)] & valid[massless]
        counts = known.reshape(massless.size, -1).sum(axis=1)
        have = counts > 0
        if have.any():
            ids = np.broadcast_to(np.arange(massless.size).reshape((-1,) + (1,) * ndim), known.shape)
            order = c_order(tuple(a[massless] for a in where), known, cells.shape)
            for y in range(classes):
                if cells.occupancy is not None:
                    values = cells.occupancy[tuple(a[massless] for a in where)]
                    values = 1.0 - values if y == 0 else values
                else:
                    values = cells.conditional[y][tuple(a[massless] for a in where)]
                sums = np.bincount(ids[known][order], weights=values[known][order], minlength=massless.size)
                display[massless[have], y] = sums[have] / counts[have]
    return display


def display_of(cells: Cells, rows: np.ndarray) -> np.ndarray:
    """Display values of nodes of any levels, shape (n, K): rows ``(level, i_0, ...)``
    (:meth:`LiveAbstraction.leaf_display`)."""
    out = np.full((rows.shape[0], cells.classes), np.nan)
    for level in np.unique(rows[:, 0]):
        chosen = np.flatnonzero(rows[:, 0] == level)
        out[chosen] = display_at_level(cells, int(level), rows[chosen, 1:])
    return out
