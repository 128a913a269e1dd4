"""Checks on loaded ibtree documents (``ibtree.abstraction/1``, ``ibtree.path/1``): numbers of
the right kind and range, arrays that agree in length, leaves that tile the grid. Every
message names the field.

A document is data from outside: JSON numbers may be huge, fractional, booleans or missing,
lists may be nested or of any length. These checks run before anything is allocated from
the document's claims (the grid's cells count against the cell budget).
"""

from __future__ import annotations

import math
import numbers
import reprlib

import numpy as np

from ..core.problem import tree_depth
from ..errors import InputError
from ..io.limits import check_cells, plain

__all__ = [
    "MAX_SIDE",
    "brief",
    "check_depth",
    "check_leaves",
    "check_shape",
    "json_array",
    "json_float",
    "json_int",
    "json_list",
]

#: Largest grid side a document may give (2**31: every cell index fits 32 bits).
MAX_SIDE = 2**31

_BRIEF = reprlib.Repr()
_BRIEF.maxstring = _BRIEF.maxother = 60
_BRIEF.maxlevel = 2
_BRIEF.maxlist = _BRIEF.maxdict = 6


def brief(value) -> str:
    """A bounded repr for messages (a document's values can be huge).

    >>> brief(list(range(100)))
    '[0, 1, 2, 3, 4, 5, ...]'
    """
    return _BRIEF.repr(value)


def json_int(value, field: str, *, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool, not a fraction) within ``[low, high]``.

    >>> json_int(3, "depth", low=0)
    3
    >>> json_int(2.5, "depth")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: depth: expected an integer, got 2.5
    """
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, float)):
        raise InputError(f"{field}: expected an integer, got {brief(value)}")
    if isinstance(value, float):
        if not (math.isfinite(value) and value.is_integer()):
            raise InputError(f"{field}: expected an integer, got {plain(value)}")
    number = int(value)
    if (low is not None and number < low) or (high is not None and number > high):
        span = (
            f"from {low} to {high}"
            if low is not None and high is not None
            else (f">= {low}" if low is not None else f"<= {high}")
        )
        raise InputError(f"{field}: expected an integer {span}, got {brief(number)}")
    return number


def json_float(value, field: str, *, low: float | None = None, high: float | None = None, none=None) -> float:
    """A finite number (not a bool) within ``[low, high]``; ``None`` gives ``none`` when that
    is not None itself.

    >>> json_float(None, "beta", low=0.0, none=math.inf)
    inf
    >>> json_float(-1, "p_t", low=0.0)
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: p_t: expected a number >= 0.0, got -1.0
    """
    if value is None and none is not None:
        return none
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{field}: expected a number, got {brief(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"{field}: expected a finite number, got {brief(value)}")
    if (low is not None and number < low) or (high is not None and number > high):
        span = (
            f"in [{low}, {high}]"
            if low is not None and high is not None
            else (f">= {low}" if low is not None else f"<= {high}")
        )
        raise InputError(f"{field}: expected a number {span}, got {plain(number)}")
    return number


def json_list(value, field: str, *, length: int | None = None, most: int | None = None) -> list:
    """A list (of ``length`` entries, or at most ``most``)."""
    if not isinstance(value, list):
        raise InputError(f"{field}: expected a list, got {brief(value)}")
    if length is not None and len(value) != length:
        raise InputError(f"{field}: expected {length} entries, got {len(value)}")
    if most is not None and len(value) > most:
        raise InputError(f"{field}: expected at most {most} entries, got {len(value)}")
    return value


def json_array(
    value, field: str, shape, *, integer: bool = False, low=None, high=None, most: int | None = None
) -> np.ndarray:
    """A nested list of numbers as an array of ``shape`` (None: any length on that axis),
    int64 for ``integer`` (>= 0) else float64 within ``[low, high]``.

    Whole lists are converted at once; only a list that is not plain numbers of the right
    shape is searched, for the message.

    >>> json_array([[0, 1], [2, 3]], "leaves", (None, 2), integer=True).tolist()
    [[0, 1], [2, 3]]
    >>> json_array([[0, 1], [2]], "leaves", (None, 2), integer=True)
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: leaves[1]: expected 2 entries, got 1
    """
    json_list(value, field, most=most)
    try:
        array = np.array(value)
    except (ValueError, TypeError, OverflowError):
        array = None
    kinds = "iu" if integer else "iuf"
    if (
        array is None
        or array.dtype.kind not in kinds
        or array.ndim != len(shape)
        or any(want is not None and got != want for got, want in zip(array.shape, shape))
    ):
        _search(value, field, shape, integer=integer, low=low, high=high)
        raise InputError(f"{field}: expected numbers of shape {tuple('n' if s is None else s for s in shape)}")
    if integer:
        array = array.astype(np.int64)
        low = 0 if low is None else low
        high = MAX_SIDE if high is None else high
    else:
        array = array.astype(np.float64)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(array) if not integer else np.zeros(array.shape, dtype=bool)
        if low is not None:
            bad |= array < low
        if high is not None:
            bad |= array > high
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        span = f"[{low}, {high}]" if high is not None else f">= {low}"
        raise InputError(f"{field}{list(where)}: expected a number in {span}, got {plain(array[where])}")
    return array


def _search(value, field: str, shape, *, integer: bool, low, high) -> None:
    """Raise the precise error for the first entry of ``value`` that is not as expected."""
    json_list(value, field, length=shape[0])
    if len(shape) > 1:
        for j, row in enumerate(value):
            json_list(row, f"{field}[{j}]", length=shape[1])
            _search(row, f"{field}[{j}]", shape[1:], integer=integer, low=low, high=high)
        return
    for j, entry in enumerate(value):
        if integer:
            json_int(entry, f"{field}[{j}]", low=0 if low is None else low, high=MAX_SIDE if high is None else high)
        else:
            json_float(entry, f"{field}[{j}]", low=low, high=high)


def check_shape(value, field: str, max_cells: int, source) -> tuple[int, ...]:
    """A grid shape: 1 to 3 sides from 1 to :data:`MAX_SIDE`, its cells within the budget."""
    sides = json_list(value, field)
    if not 1 <= len(sides) <= 3:
        raise InputError(f"{field}: a grid has 1 to 3 sides, got {brief(sides)}")
    shape = tuple(json_int(s, field, low=1, high=MAX_SIDE) for s in sides)
    check_cells(source, shape, max_cells, what="the document's grid")
    return shape


def check_depth(value, field: str, shape: tuple[int, ...]) -> int:
    """The tree depth, which must be the one of the grid: the smallest ``l`` with ``2**l``
    at least every side.

    >>> check_depth(60, "depth", (4, 4))
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: depth: 60 does not fit the grid (4, 4), whose tree has depth 2
    """
    depth = json_int(value, field, low=0)
    expected = tree_depth(shape)
    if depth != expected:
        raise InputError(f"{field}: {depth} does not fit the grid {shape}, whose tree has depth {expected}")
    return depth


def _level_shapes(shape, depth: int) -> list[tuple[int, ...]]:
    """Nodes per axis at every level that meet the grid: ``ceil(side / 2**(depth - k))``."""
    return [tuple(-(-s >> (depth - k)) for s in shape) for k in range(depth + 1)]


def check_leaves(leaves: np.ndarray, shape: tuple[int, ...], depth: int, field: str = "leaves") -> np.ndarray:
    """Check that ``leaves`` (rows ``(level, i_0, ...)``) tile the grid; return the interior.

    Every leaf must be a node of the tree that meets the grid, no leaf may repeat or lie
    inside another, and together they must cover every cell (every child of an interior node
    that meets the grid is a leaf or interior).

    Returns
    -------
    ndarray of int64, shape (n_interior, 1 + d)
        The interior nodes (every proper ancestor of a leaf), sorted by level, then
        lexicographically.

    Examples
    --------
    >>> check_leaves(np.array([[1, 0], [2, 2], [2, 3]]), (4,), 2).tolist()
    [[0, 0], [1, 1]]
    >>> check_leaves(np.array([[1, 0], [2, 2]]), (4,), 2)
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: leaves: do not cover the grid (node (1, 1) is split but ...)
    """
    ndim = len(shape)
    leaves = np.asarray(leaves)
    if leaves.ndim != 2 or leaves.shape[1] != 1 + ndim or leaves.shape[0] == 0:
        raise InputError(
            f"{field}: expected rows (level, {', '.join(f'i_{a}' for a in range(ndim))}), got shape {leaves.shape}"
        )
    level = leaves[:, 0]
    if level.min() < 0 or level.max() > depth:
        row = int(np.argmax((level < 0) | (level > depth)))
        raise InputError(f"{field}: row {row} has level {int(level[row])}, outside 0 to {depth}")
    sizes = _level_shapes(shape, depth)
    limits = np.array([sizes[int(k)] for k in range(depth + 1)], dtype=np.int64)[level]
    outside = (leaves[:, 1:] < 0) | (leaves[:, 1:] >= limits)
    if outside.any():
        row = int(np.argmax(outside.any(axis=1)))
        raise InputError(
            f"{field}: row {row} {tuple(int(v) for v in leaves[row])} is not a node that meets the grid {shape}"
        )
    offsets = np.cumsum([0] + [math.prod(s) for s in sizes])

    def keys(rows):
        out = np.empty(rows.shape[0], dtype=np.int64)
        for k in np.unique(rows[:, 0]):
            chosen = rows[:, 0] == k
            out[chosen] = offsets[k] + np.ravel_multi_index(tuple(rows[chosen, 1:].T), sizes[int(k)])
        return out

    leaf_keys = keys(leaves)
    unique_keys, first = np.unique(leaf_keys, return_index=True)
    if unique_keys.size != leaf_keys.size:
        repeated = np.setdiff1d(np.arange(leaf_keys.size), first)[0]
        raise InputError(
            f"{field}: row {int(repeated)} {tuple(int(v) for v in leaves[repeated])} repeats an earlier leaf"
        )
    rows = []
    for k in np.unique(level):
        chosen = leaves[level == k, 1:]
        for up in range(1, int(k) + 1):
            rows.append(np.column_stack([np.full(chosen.shape[0], k - up), chosen >> up]))
    interior = np.unique(np.concatenate(rows), axis=0) if rows else np.empty((0, 1 + ndim), dtype=np.int64)
    interior_keys = keys(interior) if interior.size else np.empty(0, dtype=np.int64)
    inside = np.isin(leaf_keys, interior_keys)
    if inside.any():
        row = int(np.argmax(inside))
        raise InputError(
            f"{field}: row {row} {tuple(int(v) for v in leaves[row])} holds other leaves (it is split too)"
        )
    # Every non-root node has its parent in `interior`; the children each interior node needs
    # (those meeting the grid) are all present iff their total count matches.
    needed = 0
    for k in np.unique(interior[:, 0]) if interior.size else []:
        chosen = interior[interior[:, 0] == k, 1:]
        below = np.array(sizes[int(k) + 1], dtype=np.int64)
        per_axis = np.minimum(2 * chosen + 2, below) - 2 * chosen
        needed += int(np.prod(per_axis, axis=1).sum())
    if needed != leaves.shape[0] + interior.shape[0] - 1:
        missing = _first_missing(interior, leaf_keys, interior_keys, keys, sizes)
        raise InputError(
            f"{field}: do not cover the grid (node {missing} is split but some of its children are "
            "neither leaves nor split)"
        )
    return interior.astype(np.int64)


def _first_missing(interior, leaf_keys, interior_keys, keys, sizes) -> tuple[int, ...]:
    """An interior node with a child (meeting the grid) that is neither leaf nor interior."""
    present = np.union1d(leaf_keys, interior_keys)
    ndim = interior.shape[1] - 1
    for corner in np.ndindex(*(2,) * ndim):
        child = np.column_stack([interior[:, 0] + 1, 2 * interior[:, 1:] + np.array(corner)])
        below = np.array([sizes[int(k)] for k in child[:, 0]], dtype=np.int64)
        meets = (child[:, 1:] < below).all(axis=1)
        absent = meets.copy()
        absent[meets] = ~np.isin(keys(child[meets]), present)
        if absent.any():
            return tuple(int(v) for v in interior[int(np.argmax(absent))])
    return tuple(int(v) for v in interior[0])
