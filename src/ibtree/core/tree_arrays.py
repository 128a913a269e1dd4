"""Arrays over the nodes of T_W, level by level: level shapes, sums over children, upsampling,
and ``phi(v) = v log v`` (``phi(0) = 0``), which every node quantity is made of.

Level ``k`` holds only the nodes that meet the grid: ``ceil(s_i / 2**(depth - k))`` nodes on
axis ``i`` (:func:`level_shape`); nothing is padded.
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_3d", "level_shape", "phi", "phi_sums", "sum_children", "upsample"]


_SMALLEST_POSITIVE = float(np.nextafter(0.0, 1.0))


def phi(values: np.ndarray) -> np.ndarray:
    """``v log v`` in nats with ``0 log 0 = 0`` exactly and no warnings (new array).

    Equal to ``scipy.special.xlogy(v, v)`` within a few units in the last place (the tests
    check it), but numpy's vectorised ``log`` runs several times faster. Raising ``v`` to at
    least the smallest positive float leaves every positive value unchanged and makes
    ``0 log 0`` a finite ``0 * log(5e-324) = 0`` (one pass, where ``v + (v == 0)`` takes two).
    """
    result = np.maximum(values, _SMALLEST_POSITIVE)
    np.log(result, out=result)
    result *= values
    return result


def phi_sums(mass: np.ndarray, total: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``F = sum_y phi(p(., y))`` and ``G = phi(p(.))`` of a class-major mass array
    (``p(.)`` is ``total`` if given, else the sum over the classes)."""
    f = phi(mass[0])
    for y in range(1, mass.shape[0]):
        f += phi(mass[y])
    if total is None:
        total = mass.sum(axis=0)
    total = np.broadcast_to(total, mass.shape[1:])
    if total.size and not any(total.strides):  # one value everywhere (a uniform prior)
        return f, np.full(total.shape, phi(np.array([total.flat[0]]))[0])
    return f, phi(total)


def level_shape(shape, depth: int, level: int) -> tuple[int, ...]:
    """Shape of level ``level`` of ``T_W`` over a grid: the nodes that meet the grid.

    Parameters
    ----------
    shape : tuple of int
        Grid shape.
    depth : int
        Depth of ``T_W`` (smallest ``l`` with ``2**l >=`` every side).
    level : int
        ``0 .. depth``.

    Returns
    -------
    tuple of int
        ``ceil(s_i / 2**(depth - level))`` per axis.

    Examples
    --------
    >>> [level_shape((3, 2049), 12, k) for k in (0, 1, 11, 12)]
    [(1, 1), (1, 2), (2, 1025), (3, 2049)]
    """
    size = 1 << (depth - level)
    return tuple(-(-int(s) // size) for s in shape)


def sum_children(array: np.ndarray, ndim: int) -> np.ndarray:
    """Sum the children of every node of a level into their parent (new array).

    ``array`` has shape ``(*lead, n_0, ..., n_{d-1})`` with ``ndim`` trailing grid axes; the
    result has shape ``(*lead, ceil(n_0 / 2), ...)``. Entry ``i`` sums entries ``2 i + c``
    that exist: along an axis of odd size the last parent has one child. Summing one axis at
    a time with strided slices is several times faster than a reshape and a multi-axis sum.

    Examples
    --------
    >>> sum_children(np.arange(5.0), 1)
    array([1., 5., 4.])
    >>> sum_children(np.ones((3, 2)), 2)
    array([[4.],
           [2.]])
    """
    lead = array.ndim - ndim
    for axis in range(lead, array.ndim):
        size = array.shape[axis]
        pairs = size // 2
        before = (slice(None),) * axis
        even = array[before + (slice(0, 2 * pairs, 2),)]
        odd = array[before + (slice(1, 2 * pairs, 2),)]
        if size % 2 == 0:
            array = even + odd
        else:
            out_shape = array.shape[:axis] + (pairs + 1,) + array.shape[axis + 1 :]
            out = np.empty(out_shape, dtype=array.dtype)
            np.add(even, odd, out=out[before + (slice(0, pairs),)])
            out[before + (slice(pairs, pairs + 1),)] = array[before + (slice(size - 1, size),)]
            array = out
    return array


def upsample(array: np.ndarray, shape) -> np.ndarray:
    """Give every child the value of its parent: level ``k`` to level ``k + 1`` (new array).

    ``array`` has a level's shape ``(n_0, ..., n_{d-1})``; ``shape`` is the shape of the
    level below (``ceil(m_i / 2) == n_i``). Entry ``j`` of the result is ``array[j // 2]``.

    Examples
    --------
    >>> upsample(np.array([1, 2]), (3,))
    array([1, 1, 2])
    """
    for axis, size in enumerate(shape):
        array = np.repeat(array, 2, axis=axis)
        if array.shape[axis] != size:
            array = array[(slice(None),) * axis + (slice(0, size),)]
    return np.ascontiguousarray(array)


def as_3d(array: np.ndarray) -> np.ndarray:
    """A view of a 1-, 2- or 3-D grid array with trailing axes of size 1 to make 3.

    The kernels of :mod:`ibtree.core.kernels` take levels as 3-axis arrays; summing children of
    the size-1 axes finds none, so the sums are those of the grid's own axes, in the same
    order (the kernels run parallel over axis 0, which stays the grid's first).

    >>> as_3d(np.zeros((4, 5))).shape
    (4, 5, 1)
    """
    return array[(Ellipsis,) + (None,) * (3 - array.ndim)]
