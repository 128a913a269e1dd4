"""The critical betas of a live tree: ``c(t)`` of every node (the beta at which its ``Q``
turns positive, :mod:`ibtree.live.critical_kernels`), brought up to date on the ancestors of
the changed cells when they are needed."""

from __future__ import annotations

import numpy as np

from ..core.levels import upsample
from . import critical_kernels

__all__ = ["CriticalBetas", "DeferredKernels", "kernels_for"]

#: Past this many boxes of changed cells, the critical betas are brought up to date over
#: the whole grid (each node once, as for this many boxes).
MOST_BOXES = 4096


class CriticalBetas:
    """``c(t)`` of the nodes of a live tree (its flat layout, :mod:`ibtree.live.kernels`).

    Parameters
    ----------
    count : int
        Nodes above the cells.
    shapes3 : (depth + 1, 3) int64
    offsets : (depth + 1,) int64
    kernels : namespace
        :data:`ibtree.live.critical_kernels.KERNELS`, plain or compiled.

    Notes
    -----
    :meth:`changed` records a box of changed cells (the live tree calls it on every
    update, after ``a`` and ``b`` of the box's ancestors are recomputed); :meth:`settle`
    recomputes ``c`` of the recorded boxes' ancestors, bottom-up, each node once (every
    node at first). The work follows the changes: per node, its children and the open
    nodes below it near its critical value (see the kernel module).
    """

    def __init__(self, count: int, shapes3: np.ndarray, offsets: np.ndarray, kernels):
        self._count = count
        self.values = None  # (count,) float64 once settled (allocated then: a tree that never
        self._stamp = None  # moves beta keeps no 16 bytes a node for it)
        self._token = 0
        self._shapes3 = shapes3
        self._offsets = offsets
        self._kernels = kernels
        self._boxes: list | None = None  # None: every node is out of date

    def changed(self, lower: np.ndarray, upper: np.ndarray) -> None:
        """The cells of a box (3-axis first and past-last indices) changed."""
        if self._boxes is not None:
            self._boxes.append((lower, upper))
            if len(self._boxes) > MOST_BOXES:
                self._boxes = None

    def settle(self, a: np.ndarray, b: np.ndarray) -> None:
        """Bring ``c`` up to date from the current ``a`` and ``b``."""
        if self.values is None:
            self.values = np.full(self._count, np.inf)
            self._stamp = np.zeros(self._count, dtype=np.int64)
            self._boxes = None
        if self._boxes is None:
            lower = np.zeros((1, 3), dtype=np.int64)
            upper = self._shapes3[-1][None].copy()
        elif not self._boxes:
            return
        else:
            lower, upper = (np.array(x, dtype=np.int64) for x in zip(*self._boxes, strict=True))
        self._token += 1
        self._kernels.critical_values(
            a, b, self.values, self._stamp, self._token, self._shapes3, self._offsets, lower, upper
        )
        self._boxes = []

    def move(self, interior: np.ndarray, beta: float) -> np.ndarray:
        """Set ``interior`` for ``beta`` (settled first); the leaf change codes."""
        return self._kernels.move_beta(interior, self.values, self._shapes3, self._offsets, float(beta))

    def beta_star(self, shapes) -> tuple[np.ndarray, ...]:
        """``beta*(t) = max(c(t), beta*(parent))`` per level (``shapes``: the levels' own)."""
        out = []
        for level, shape in enumerate(shapes):
            here = self.values[self._offsets[level] : self._offsets[level + 1]].reshape(shape)
            out.append(here.copy() if level == 0 else np.maximum(here, upsample(out[-1], here.shape)))
        return tuple(out)


def kernels_for(size: int):
    """The critical kernels for a grid of ``size`` cells (compiled when that pays)."""
    return critical_kernels.KERNELS.for_size(size)


class DeferredKernels:
    """:func:`kernels_for` a grid of ``size`` cells, chosen on the first use of a kernel (a
    live tree that never moves beta never compiles them).

    >>> DeferredKernels(4).critical_values.__name__
    'critical_values'
    """

    def __init__(self, size: int):
        self._size = size
        self._kernels = None

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        if self._kernels is None:
            self._kernels = kernels_for(self._size)
        return getattr(self._kernels, name)
