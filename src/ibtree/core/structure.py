"""The pruned-tree structure that the hard budgets work on: the nodes with a gain below them.

A node of ``T_W`` whose subtree holds no gain (``a = 0`` everywhere in it) is one leaf in every
optimal tree, so the budgets of :mod:`ibtree.core.budget` and the 0/1 program of
:mod:`ibtree.core.milp` only consider the *gain nodes*: nodes with ``a > 0`` in their subtree,
flat (C order) level by level, with their children among the next level's gain nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .abstraction import child_offsets
from .levels import Levels

__all__ = [
    "TreeStructure",
    "children_of",
    "inside_children",
    "inside_grid",
    "level_shapes_of",
    "masks_from_flat",
    "tree_structure",
]


def level_shapes_of(levels: Levels) -> list[tuple[int, ...]]:
    """Shape of every level ``0 .. depth`` (the cells last), as the arrays hold them."""
    return [tuple(levels.a[k].shape) for k in range(levels.depth)] + [tuple(levels.mass[levels.depth].shape[1:])]


def children_of(array: np.ndarray, parent_shape: tuple[int, ...], fill) -> np.ndarray:
    """Values of the ``2**d`` children of every node of a level, shape ``(2**d, *parent_shape)``.

    ``array`` holds the level below, of any shape up to ``2 * parent_shape``: child index
    ``2 i + c`` exists iff it is within that shape on every axis, else it gets ``fill``.
    """
    padded = np.full(tuple(2 * s for s in parent_shape), fill, dtype=array.dtype)
    padded[tuple(slice(0, s) for s in array.shape)] = array
    ndim = len(parent_shape)
    return np.stack([padded[tuple(slice(c, None, 2) for c in offset)] for offset in child_offsets(ndim)])


def inside_grid(shape: tuple[int, ...], level: int, depth: int, grid: tuple[int, ...]) -> np.ndarray:
    """Whether each node of a level meets the original grid (bool, ``shape``)."""
    inside = np.array(True)
    for size, extent in zip(shape, grid):
        inside = np.logical_and.outer(inside, (np.arange(size) << (depth - level)) < extent)
    return inside


@dataclass(frozen=True)
class TreeStructure:
    """Per level ``k < depth``: the nodes with a gain in their subtree, flat (C order)."""

    shapes: list
    nodes: list  # flat indices of the gain nodes of level k
    gain: list  # a(t) of those nodes
    cost: list  # b(t)
    children: list  # (n_k, 2**d): index among the gain nodes of level k+1, or -1
    shift: list  # children meeting the grid with no gain below (one leaf each)
    useful: list  # largest useful leaf count of each gain node (uncapped)


def inside_children(
    shape: tuple[int, ...], level: int, depth: int, grid: tuple[int, ...], below: tuple[int, ...]
) -> np.ndarray:
    """Number of children of each node of a level that exist (index within ``below``, the
    next level's shape) and meet the grid: an outer product of per-axis counts (int64)."""
    count = np.array(1, dtype=np.int64)
    for size, extent, next_size in zip(shape, grid, below):
        index = np.arange(size, dtype=np.int64)
        per_axis = np.zeros(size, dtype=np.int64)
        for c in (0, 1):
            child = 2 * index + c
            per_axis += (child < next_size) & ((child << (depth - level - 1)) < extent)
        count = np.multiply.outer(count, per_axis)
    return count


def tree_structure(levels: Levels) -> TreeStructure:
    """The gain nodes of every level of ``levels`` and how they connect (see :class:`TreeStructure`)."""
    depth = levels.depth
    grid = levels.problem.shape
    shapes = level_shapes_of(levels)
    width = len(child_offsets(levels.ndim))
    has_gain: list = [None] * depth
    useful: list = [None] * depth
    n_inside: list = [None] * depth
    # The cells have no gain and are one leaf each if inside: level depth - 1 needs no
    # gather over the (largest) cell level.
    for k in range(depth - 1, -1, -1):
        n_inside[k] = inside_children(shapes[k], k, depth, grid, shapes[k + 1])
        if k == depth - 1:
            has_gain[k] = np.asarray(levels.a[k]) > 0
            below_useful = n_inside[k]
        else:
            has_gain[k] = (np.asarray(levels.a[k]) > 0) | children_of(has_gain[k + 1], shapes[k], False).any(axis=0)
            below_useful = children_of(useful[k + 1], shapes[k], 0).sum(axis=0)
        inside = inside_grid(shapes[k], k, depth, grid)
        useful[k] = np.where(has_gain[k], below_useful, inside.astype(np.int64))
    nodes, gain, cost, children, shift, useful_out = [], [], [], [], [], []
    for k in range(depth):
        flat = np.flatnonzero(has_gain[k].reshape(-1))
        nodes.append(flat)
        gain.append(np.asarray(levels.a[k]).reshape(-1)[flat])
        cost.append(np.asarray(levels.b[k]).reshape(-1)[flat])
        if k == depth - 1:
            child_rank = np.full((flat.size, width), -1, dtype=np.int64)
        else:
            below_flat = np.flatnonzero(has_gain[k + 1].reshape(-1))
            rank = np.full(shapes[k + 1], -1, dtype=np.int64)
            rank.reshape(-1)[below_flat] = np.arange(below_flat.size)
            child_rank = children_of(rank, shapes[k], -1).reshape(width, -1)[:, flat].T
        children.append(np.ascontiguousarray(child_rank))
        # Children meeting the grid with no gain below them: one leaf each, worth 0.
        shift.append(n_inside[k].reshape(-1)[flat] - (child_rank >= 0).sum(axis=1))
        useful_out.append(useful[k].reshape(-1)[flat])
    return TreeStructure(shapes, nodes, gain, cost, children, shift, useful_out)


def masks_from_flat(structure: TreeStructure, chosen: list[np.ndarray]) -> list[np.ndarray]:
    """Per-level interior masks (level shapes) from per-level bool arrays over gain nodes."""
    masks = []
    for k, picked in enumerate(chosen):
        mask = np.zeros(structure.shapes[k], dtype=bool)
        mask.reshape(-1)[structure.nodes[k][picked]] = True
        masks.append(mask)
    return masks
