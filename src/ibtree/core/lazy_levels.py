"""Arrays of a level computed only when read: a sequence of per-level arrays built on first
access, and an interior mask that computes just the entries a tree reads (its frontier).

The counting pass (:mod:`ibtree.core.counting`) hands these out so that nothing per cell is
materialised unless someone asks for it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["LazyLevels", "LazyMask"]


class LazyLevels(Sequence):
    """A read-only sequence of per-level arrays, each computed on first read and kept.

    Parameters
    ----------
    length : int
        Number of levels.
    compute : callable
        ``compute(level)`` gives the array of ``level``.
    """

    def __init__(self, length: int, compute):
        self._length = length
        self._compute = compute
        self._kept: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, level):
        if isinstance(level, slice):
            return tuple(self[k] for k in range(self._length)[level])
        level = range(self._length)[level]  # negative indices, IndexError
        if level not in self._kept:
            array = self._compute(level)
            array.flags.writeable = False
            self._kept[level] = array
        return self._kept[level]


class LazyMask:
    """An interior mask of a level that reads only the nodes asked for.

    ``mask.reshape(-1)[flat]`` gives the entries at C-order indices ``flat`` (as a level's
    array would: a tree reads its frontier only); ``np.asarray(mask)`` builds the whole level.

    Parameters
    ----------
    shape : tuple of int
        The level's shape.
    at : callable
        ``at(flat)``: the entries at C-order indices ``flat`` (bool, shape ``(n,)``).
    whole : callable
        ``whole()``: the whole level (bool, ``shape``).
    """

    def __init__(self, shape, at, whole):
        self.shape = tuple(shape)
        self.size = int(np.prod(self.shape, dtype=np.int64))
        self.dtype = np.dtype(bool)
        self._at = at
        self._whole = whole

    def reshape(self, *shape):
        """Itself for ``reshape(-1)`` (indexing takes C-order indices), else the whole level."""
        if shape in ((-1,), ((-1,),), (self.size,)):
            return self
        return np.asarray(self).reshape(*shape)

    def __getitem__(self, flat):
        return self._at(np.asarray(flat, dtype=np.int64))

    def __array__(self, dtype=None, copy=None):
        whole = self._whole()
        return whole if dtype is None else whole.astype(dtype)
