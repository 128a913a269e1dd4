"""Checks on the arrays a reader hands out: numeric dtypes only, probabilities in [0, 1],
weights finite and non-negative. Messages name the file, the array and the first bad entry,
with plain numbers (``-1.0``, not ``np.float64(-1.0)``)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .limits import plain

__all__ = ["NUMERIC_KINDS", "check_dtype", "check_probabilities", "check_weights", "first_bad"]

#: dtype kinds a map array may have: bool, signed and unsigned integers, real floats.
NUMERIC_KINDS = "biuf"
_KIND_NAMES = {
    "c": "complex numbers",
    "O": "Python objects",
    "M": "dates",
    "m": "time spans",
    "S": "byte strings",
    "U": "text",
    "V": "records (structured or raw bytes)",
}


def check_dtype(dtype, path, name: str) -> None:
    """Refuse a dtype that is not bool, integer or real float, by its kind.

    >>> check_dtype(np.dtype("f4"), "m.npy", "array")
    >>> check_dtype(np.dtype("c16"), "m.npy", "array")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: m.npy: array holds complex numbers (dtype complex128), not real numbers
    """
    dtype = np.dtype(dtype)
    if dtype.kind not in NUMERIC_KINDS or dtype.hasobject or dtype.subdtype is not None:
        what = _KIND_NAMES.get(dtype.kind, f"dtype kind {dtype.kind!r}")
        raise InputError(f"{path}: {name} holds {what} (dtype {dtype}), not real numbers")


def first_bad(mask: np.ndarray) -> tuple[int, ...]:
    """Index of the first True entry of ``mask`` (C order), as plain ints.

    >>> first_bad(np.array([[False, False], [True, False]]))
    (1, 0)
    """
    flat = int(np.argmax(mask.ravel()))
    return tuple(int(i) for i in np.unravel_index(flat, mask.shape))


def check_probabilities(array: np.ndarray, path, name: str, *, offset: int = 0, shape=None) -> None:
    """Refuse NaN, infinite or other values outside [0, 1], naming the first (any real dtype).

    For a flat piece of a larger array (chunked checks), ``offset`` is the piece's first flat
    index and ``shape`` the whole array's shape (for the index in the message).

    >>> check_probabilities(np.array([0.0, 0.5, 1.0]), "m.npy", "array")
    >>> check_probabilities(np.array([[0.0, np.float64(-1.0)]]), "m.npy", "array")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: m.npy: array has -1.0 at index (0, 1), outside [0, 1]
    """
    if array.size == 0 or array.dtype == bool:
        return
    if array.dtype.kind in "iu":
        low, high = array.min(), array.max()
        if low >= 0 and high <= 1:
            return
        bad = (array < 0) | (array > 1)
    else:
        with np.errstate(invalid="ignore"):
            if array.min() >= 0 and array.max() <= 1:  # NaN fails both
                return
            bad = ~((array >= 0) & (array <= 1))
    where = first_bad(bad)
    raise InputError(
        f"{path}: {name} has {plain(array[where])} at index {_index(where, offset, shape)}, outside [0, 1]"
    )


def check_weights(array: np.ndarray, path, name: str, *, offset: int = 0, shape=None) -> None:
    """Refuse NaN, infinite or negative weights, naming the first (any real dtype).

    >>> check_weights(np.array([0.0, 2.0]), "m.npz", "p_x")
    >>> check_weights(np.array([1.0, np.inf]), "m.npz", "p_x")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: m.npz: p_x has inf at index (1,), not a finite weight >= 0
    """
    if array.size == 0 or array.dtype == bool:
        return
    if array.dtype.kind in "iu":
        if array.min() >= 0:
            return
        bad = array < 0
    else:
        with np.errstate(invalid="ignore", over="ignore"):
            if array.min() >= 0 and np.isfinite(array.max()):
                return
            bad = ~(np.isfinite(array) & (array >= 0))
    where = first_bad(bad)
    raise InputError(
        f"{path}: {name} has {plain(array[where])} at index {_index(where, offset, shape)}, not a finite weight >= 0"
    )


def _index(where: tuple[int, ...], offset: int, shape) -> tuple[int, ...]:
    """The index in the whole array of entry ``where`` of a flat piece starting at ``offset``."""
    if shape is None:
        return where
    return tuple(int(i) for i in np.unravel_index(offset + where[0], tuple(shape)))
