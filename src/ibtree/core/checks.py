"""The checks every input array of a problem passes: numbers, finite, probabilities, a grid
of 1 to 3 axes; each failure is one :class:`~ibtree.InputError` line naming the array."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["MAX_DIMENSIONS", "as_float_array", "check_finite", "check_grid_shape", "check_probabilities"]


#: Largest number of grid dimensions (an octree).
MAX_DIMENSIONS = 3


def as_float_array(values, name: str) -> np.ndarray:
    """Convert to a float64 array or raise :class:`InputError` naming ``name``."""
    array = np.asarray(values)
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise InputError(f"{name}: expected a numeric array, got dtype {array.dtype}")
    if np.issubdtype(array.dtype, np.complexfloating):
        raise InputError(f"{name}: complex values are not probabilities")
    return np.asarray(array, dtype=np.float64)


def check_grid_shape(shape: tuple[int, ...], name: str) -> None:
    if len(shape) == 0:
        raise InputError(f"{name}: a grid needs 1 to 3 dimensions, got a scalar (0 dimensions)")
    if len(shape) > MAX_DIMENSIONS:
        raise InputError(f"{name}: a grid needs 1 to 3 dimensions, got {len(shape)}")
    if min(shape) == 0:
        raise InputError(f"{name}: the grid is empty (shape {shape})")


def check_finite(array: np.ndarray, name: str) -> None:
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        raise InputError(f"{name}: NaN or infinite value at index {tuple(int(i) for i in bad)}")


def check_probabilities(array: np.ndarray, name: str) -> None:
    """Raise :class:`InputError` naming the first NaN, infinite or other entry outside [0, 1].

    Two reductions in the common case: NaN propagates through ``min`` and fails both
    comparisons, and an infinity is outside [0, 1]; only then are the entries searched.
    """
    if array.min() >= 0 and array.max() <= 1:
        return
    check_finite(array, name)
    if array.min() < 0 or array.max() > 1:
        bad = np.argwhere((array < 0) | (array > 1))[0]
        raise InputError(
            f"{name}: probability {float(array[tuple(bad)])!r} outside [0, 1] at index {tuple(int(i) for i in bad)}"
        )
