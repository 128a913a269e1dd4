"""The cell budget: how many cells a reader may inflate into memory, checked before allocating,
and header claims checked against the file's size (memory follows the file, not its header)."""

from __future__ import annotations

import math
import numbers

from ..errors import InputError

__all__ = ["DEFAULT_MAX_CELLS", "resolve_max_cells", "check_cells", "check_claim", "plain"]

#: Default cell budget (2**29): a 20000 x 20000 map fits; a reader refuses more before allocating.
DEFAULT_MAX_CELLS = 2**29


def resolve_max_cells(max_cells) -> int:
    """The budget to apply: ``max_cells``, or :data:`DEFAULT_MAX_CELLS` for None.

    >>> resolve_max_cells(None) == 2**29, resolve_max_cells(16)
    (True, 16)
    """
    if max_cells is None:
        return DEFAULT_MAX_CELLS
    if isinstance(max_cells, bool) or not isinstance(max_cells, numbers.Integral) or max_cells < 1:
        raise InputError(f"max_cells: expected a positive integer, got {plain(max_cells)}")
    return int(max_cells)


def check_cells(path, shape, max_cells: int, *, what: str = "the map") -> None:
    """Refuse a grid of ``shape`` (a tuple, or a cell count) with more than ``max_cells`` cells.

    >>> check_cells("m.npy", (4, 4), 16)
    >>> check_cells("m.npy", (100000, 100000), 2**29)
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: m.npy: the map has 100000 x 100000 = 10000000000 cells, over the cell budget ...
    """
    if isinstance(shape, numbers.Integral):
        count, described = int(shape), f"{int(shape)}"
    else:
        dims = [int(s) for s in shape]
        count = math.prod(dims)
        described = " x ".join(str(s) for s in dims) + f" = {count}"
    if count > max_cells:
        raise InputError(
            f"{path}: {what} has {described} cells, over the cell budget of {max_cells} "
            f"(raise it with max_cells= or --max-cells)"
        )


def check_claim(path, claimed: int, available: int, what: str) -> None:
    """Refuse a header that claims ``claimed`` bytes of ``what`` when only ``available`` remain.

    >>> check_claim("m.pgm", 10, 12, "pixel data")
    >>> check_claim("m.pgm", 10**10, 12, "pixel data")
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: m.pgm: the header claims 10000000000 bytes of pixel data but the file holds 12
    """
    if claimed > available:
        raise InputError(f"{path}: the header claims {claimed} bytes of {what} but the file holds {available}")


def plain(value) -> str:
    """A number as a user reads it: ``-1.0``, not ``np.float64(-1.0)``; other values by repr.

    >>> import numpy as np
    >>> plain(np.float64(-1.0)), plain(np.int64(3)), plain(True), plain("x")
    ('-1.0', '3', 'True', "'x'")
    """
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    return repr(value)
