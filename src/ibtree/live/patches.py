"""Patches of a live map: checked before anything changes (one :class:`InputError` naming
what is wrong, and the live state untouched), and which of their cells they change."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["box_patches", "changed_cells", "check_patch"]


def check_patch(corner, values, known, prior, *, shape: tuple[int, ...], classes: int | None):
    """Validate an update's corner and arrays; return them as arrays ready to write.

    Parameters
    ----------
    corner : sequence of int
        The patch's first cell, one index per axis.
    values : array_like
        Occupancy ``p(y=1|x)``, shape (*patch,) (``classes`` None), or ``p(y|x)`` of shape
        (*patch, K) with ``K = classes`` (returned class-major, renormalised).
    known : array_like of bool or None
    prior : array_like or None
        Non-negative finite weights.
    shape : tuple of int
        The grid's shape.
    classes : int or None

    Returns
    -------
    corner, values, known, prior

    Examples
    --------
    >>> check_patch((0, 1), [[0.5]], None, None, shape=(2, 2), classes=None)[0]
    (0, 1)
    >>> check_patch((1, 1), [[0.5, 0.5]], None, None, shape=(2, 2), classes=None)
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: update: the patch spans [1, 3) on axis 1, outside the grid [0, 2)
    """
    ndim = len(shape)
    try:
        corner = tuple(int(c) for c in corner)
    except (TypeError, ValueError):
        raise InputError(f"update: corner must be {ndim} integers, got {corner!r}") from None
    if len(corner) != ndim:
        raise InputError(f"update: corner must be {ndim} integers, got {len(corner)}")
    values = np.asarray(values, dtype=np.float64)
    if classes is not None:
        if values.ndim != ndim + 1 or values.shape[-1] != classes:
            raise InputError(
                f"update: a patch of p(y|x) must have shape (*patch, {classes}) with {ndim} grid axes, "
                f"got {values.shape}"
            )
        patch = values.shape[:-1]
    else:
        if values.ndim != ndim:
            raise InputError(f"update: the patch must have {ndim} dimensions, got {values.ndim}")
        patch = values.shape
    if min(patch) == 0:
        raise InputError(f"update: the patch is empty (shape {patch})")
    for axis, (c, s, n) in enumerate(zip(corner, patch, shape, strict=True)):
        if c < 0 or c + s > n:
            raise InputError(f"update: the patch spans [{c}, {c + s}) on axis {axis}, outside the grid [0, {n})")
    if not (values.min() >= 0 and values.max() <= 1):
        bad = tuple(int(i) for i in np.argwhere(~((values >= 0) & (values <= 1)))[0])
        raise InputError(f"update: value {values[bad]!r} at patch index {bad} is not a probability in [0, 1]")
    if classes is not None:
        sums = values.sum(axis=-1)
        off = np.abs(sums - 1.0) > 1e-6
        if off.any():
            bad = tuple(int(i) for i in np.argwhere(off)[0])
            raise InputError(f"update: the distribution at patch index {bad} sums to {sums[bad]:.9g}, not 1")
        values = np.moveaxis(values / sums[..., None], -1, 0)
    if known is not None:
        known = np.asarray(known)
        if known.dtype != bool or known.shape != patch:
            raise InputError(f"update: known must be a bool array of shape {patch}, got {known.dtype} {known.shape}")
    if prior is not None:
        prior = np.asarray(prior, dtype=np.float64)
        if prior.shape != patch:
            raise InputError(f"update: prior must have shape {patch}, got {prior.shape}")
        if not (prior.min() >= 0 and np.isfinite(prior).all()):
            raise InputError("update: prior weights must be finite and >= 0")
    return corner, values, known, prior


def changed_cells(cells, values, weights, prior, *, classes: bool) -> np.ndarray:
    """Which cells a patch changes, as a 3-axis mask (trailing axes of size 1).

    Parameters
    ----------
    cells, values : ndarray of float64
        The cells' ``p(y=1|x)`` now and in the patch, shape (*patch,); with ``classes``,
        their ``p(y|x)``, shape (K, *patch).
    weights, prior : ndarray of float64 or None
        The cells' prior weights now and in the patch (None: the patch leaves them).

    >>> changed_cells(np.array([[0.0, 1.0]]), np.array([[0.0, 0.5]]), None, None, classes=False).shape
    (1, 2, 1)
    """
    changed = cells != values
    if classes:
        changed = changed.any(axis=0)
    if prior is not None:
        changed |= weights != prior
    return changed.reshape(changed.shape + (1,) * (3 - changed.ndim))


def box_patches(cells, shape, pairs, fill):
    """The patches of the box of some cells that set them: for each ``(array, values)`` of
    ``pairs``, the box of ``array`` (``fill`` everywhere if ``array`` is None) with
    ``values`` at the cells (C-order indices ``cells`` in a grid of ``shape``); None where
    ``values`` is None. Returns the box's corner and the patches.

    >>> box_patches(np.array([5]), (3, 3), [(np.zeros((3, 3)), [7.0]), (None, None)], 0.5)
    ((1, 2), [array([[7.]]), None])
    """
    index = np.unravel_index(cells, shape)
    corner = tuple(int(axis.min()) for axis in index)
    size = tuple(int(axis.max()) + 1 - c for axis, c in zip(index, corner, strict=True))
    box = tuple(slice(c, c + s) for c, s in zip(corner, size, strict=True))
    local = tuple(axis - c for axis, c in zip(index, corner, strict=True))
    patches = []
    for array, values in pairs:
        patch = None
        if values is not None:
            patch = np.full(size, fill) if array is None else array[box].copy()
            patch[local] = values
        patches.append(patch)
    return corner, patches
