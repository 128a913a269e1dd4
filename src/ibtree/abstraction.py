"""The result of a search: a pruned tree ``T_q`` and everything measured on it.

An abstraction is the set of interior nodes of a pruned quadtree (octree); its leaves
partition the grid and the encoder maps every cell to the leaf holding it. Nodes are rows
``(level, i_0, ..., i_{d-1})``: level 0 is the root, level ``depth`` a single cell, and node
``(k, i)`` covers cells ``[i * 2**(depth-k), (i+1) * 2**(depth-k))`` on every axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .levels import Levels

__all__ = ["Abstraction", "abstraction_from_masks", "child_offsets"]


def child_offsets(ndim: int) -> np.ndarray:
    """The ``2**ndim`` offsets of a node's children, shape ``(2**ndim, ndim)``.

    >>> child_offsets(2).tolist()
    [[0, 0], [0, 1], [1, 0], [1, 1]]
    """
    return np.array(np.meshgrid(*([[0, 1]] * ndim), indexing="ij")).reshape(ndim, -1).T


def _upsample(array: np.ndarray) -> np.ndarray:
    """Repeat every entry of a ``(m,)*d`` array into a ``2**d`` block: shape ``(2m,)*d``."""
    for axis in range(array.ndim):
        array = np.repeat(array, 2, axis=axis)
    return array


@dataclass(frozen=True, eq=False)
class Abstraction:
    """A pruned tree T_q over a grid, with its encoder and information measures in bits.

    Attributes
    ----------
    leaves : ndarray of int64, shape (n_leaves, 1 + d)
        Rows ``(level, i_0, ..., i_{d-1})``, sorted. Leaves lying entirely in the padding
        outside the original grid are not reported.
    interior : ndarray of int64, shape (n_interior, 1 + d)
        The interior (expanded) nodes, sorted the same way.
    depth : int
        Depth of the complete tree T_W.
    shape : tuple of int
        The original grid shape.
    beta : float
        The trade-off parameter (``inf`` allowed).
    algorithm : str
        ``"qtree"`` or ``"greedy"``: the search that chose the tree (directly, or through
        :meth:`ibtree.path.BetaPath.at`, which gives the same trees).
    p_t : ndarray of float64, shape (n_leaves,)
        Prior mass ``p(t)`` of every leaf.
    p_y_given_t : ndarray of float64, shape (n_leaves, K)
        ``p(y | t)``; NaN where ``p(t) = 0`` (no mass: undefined, e.g. unknown space).
    I_TX, I_TY, I_XY, H_X : float
        ``I(T;X) = H(T)``, ``I(T;Y)``, ``I(X;Y)`` and ``H(X)`` in bits.
    lagrangian : float
        ``I(T;Y) - I(T;X) / beta`` in bits (``I(T;Y)`` at ``beta = inf``).
    """

    leaves: np.ndarray
    interior: np.ndarray
    depth: int
    shape: tuple[int, ...]
    beta: float
    algorithm: str
    p_t: np.ndarray
    p_y_given_t: np.ndarray
    I_TX: float
    I_TY: float
    I_XY: float
    H_X: float
    lagrangian: float

    @property
    def n_leaves(self) -> int:
        """Number of leaves ``|Omega_T|`` (inside the original grid)."""
        return int(self.leaves.shape[0])

    @property
    def n_cells(self) -> int:
        """Number of cells ``|Omega_X|`` of the original grid."""
        return int(np.prod(self.shape))

    @property
    def ndim(self) -> int:
        """Grid dimensions d."""
        return len(self.shape)

    @property
    def metrics(self) -> dict[str, float | int]:
        """The measures as a plain dict (bits; counts as ints)."""
        return {
            "I_TX": self.I_TX,
            "I_TY": self.I_TY,
            "I_XY": self.I_XY,
            "H_X": self.H_X,
            "lagrangian": self.lagrangian,
            "n_leaves": self.n_leaves,
            "n_cells": self.n_cells,
        }

    def leaf_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-index boxes of the leaves, cropped to the original grid.

        Returns
        -------
        lower, upper : ndarray of int64, shape (n_leaves, d)
            Leaf ``j`` covers cells ``lower[j] <= index < upper[j]`` on every axis.
        """
        size = (1 << (self.depth - self.leaves[:, 0]))[:, None]
        lower = self.leaves[:, 1:] * size
        upper = np.minimum(lower + size, np.asarray(self.shape))
        return lower, upper

    @cached_property
    def encoder(self) -> np.ndarray:
        """Each cell's leaf number (row of :attr:`leaves`), an int array of shape ``shape``."""
        ndim = self.ndim
        levels = self.leaves[:, 0]
        codes = np.zeros((1,) * ndim, dtype=np.int64)
        for level in range(self.depth + 1):
            if level > 0:
                codes = _upsample(codes)
            here = np.flatnonzero(levels == level)
            if here.size:
                codes[tuple(self.leaves[here, 1:].T)] = here
        codes = codes[tuple(slice(0, s) for s in self.shape)]
        codes.flags.writeable = False
        return codes

    def cell_values(self) -> np.ndarray:
        """``p(y | t)`` of each cell's leaf, shape ``(*shape, K)`` (NaN where p(t) = 0)."""
        return self.p_y_given_t[self.encoder]

    def render_image(self, *, scale: int = 1, borders: bool = True, slice_index: int | None = None) -> np.ndarray:
        """Render as an RGB image: each leaf filled with its ``p(y|t)``, borders drawn.

        Binary maps (K = 2) go from white (``p(y=1|t) = 0``, free) to red (1, occupied),
        in 253 steps; with K > 2 classes the colour is the ``p(y|t)``-weighted mix of a fixed
        palette. Leaves without mass (``p(t) = 0``) are light grey, borders dark grey.

        Parameters
        ----------
        scale : int, optional
            Pixels per cell edge (>= 1).
        borders : bool, optional
            Draw 1-pixel leaf borders.
        slice_index : int, optional
            For 3-D grids, the index along the last axis of the slice to draw (default: the
            middle). Ignored for 1-D and 2-D grids. A 1-D grid is drawn as one row.

        Returns
        -------
        image : ndarray of uint8, shape (rows * scale, columns * scale, 3)
            ``palette[indices]`` of :meth:`render_indexed`.

        Examples
        --------
        >>> import ibtree
        >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 10)
        >>> tree.render_image(scale=2, borders=False)[:, :, 1]
        array([[255, 255,   0,   0],
               [255, 255,   0,   0],
               [255, 255, 255, 255],
               [255, 255, 255, 255]], dtype=uint8)
        """
        indices, palette = self.render_indexed(scale=scale, borders=borders, slice_index=slice_index)
        return palette[indices]

    def render_indexed(
        self, *, scale: int = 1, borders: bool = True, slice_index: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rendering of :meth:`render_image` as palette indices.

        A palette image is a third of the size of the RGB one and several times faster to
        encode as PNG (binary maps always fit 256 colours).

        Parameters
        ----------
        scale, borders, slice_index
            As for :meth:`render_image`.

        Returns
        -------
        indices : ndarray of uint8 (at most 256 colours) or int32, shape (rows * scale, columns * scale)
        palette : ndarray of uint8, shape (n_colours, 3)
            The image is ``palette[indices]``.

        Examples
        --------
        >>> import ibtree
        >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([0.0, 1.0]), 10)
        >>> indices, palette = tree.render_indexed(borders=False)
        >>> palette[indices].tolist()
        [[[255, 255, 255], [200, 0, 0]]]
        """
        if scale < 1:
            raise ValueError(f"scale must be >= 1, got {scale}")
        codes = self.encoder
        if self.ndim == 1:
            codes = codes[None, :]
        elif self.ndim == 3:
            index = self.shape[2] // 2 if slice_index is None else int(slice_index)
            if not 0 <= index < self.shape[2]:
                raise ValueError(f"slice_index {index} outside [0, {self.shape[2]})")
            codes = codes[:, :, index]
        colours = _leaf_colours(self.p_y_given_t)
        # Distinct colours, with the border colour last (one slot more than the leaves need).
        packed = (colours[:, 0].astype(np.int32) << 16) | (colours[:, 1].astype(np.int32) << 8) | colours[:, 2]
        distinct, leaf_colour = np.unique(packed, return_inverse=True)
        palette = np.vstack([_unpack(distinct), _BORDER])
        dtype = np.uint8 if palette.shape[0] <= 256 else np.int32
        leaf_colour = leaf_colour.astype(dtype)
        if scale > 1:
            codes = np.repeat(np.repeat(codes, scale, axis=0), scale, axis=1)
        indices = leaf_colour[codes]
        if borders:
            edge = np.zeros(codes.shape, dtype=bool)
            edge[:-1, :] |= codes[:-1, :] != codes[1:, :]
            edge[:, :-1] |= codes[:, :-1] != codes[:, 1:]
            indices[edge] = palette.shape[0] - 1
        return indices, palette


_BORDER = np.array([[64, 64, 64]], dtype=np.uint8)


def _unpack(packed: np.ndarray) -> np.ndarray:
    """RGB rows of colours packed as ``r << 16 | g << 8 | b``, shape (n, 3) uint8."""
    return np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)


_PALETTE = np.array(
    [
        (255, 255, 255), (214, 39, 40), (31, 119, 180), (44, 160, 44), (255, 127, 14),
        (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34),
        (23, 190, 207),
    ],
    dtype=np.float64,
)


_BINARY_STEPS = 252


def _leaf_colours(p_y_given_t: np.ndarray) -> np.ndarray:
    """RGB uint8 colour of every leaf, shape (n_leaves, 3)."""
    n_classes = p_y_given_t.shape[1]
    missing = np.isnan(p_y_given_t[:, 0])
    weights = np.where(missing[:, None], 0.0, p_y_given_t)
    if n_classes == 2:
        palette = np.array([(255.0, 255.0, 255.0), (200.0, 0.0, 0.0)])
        # p(y=1|t) in 253 steps: with grey and the border colour, 255 colours at most.
        occupied = np.rint(weights[:, 1] * _BINARY_STEPS) / _BINARY_STEPS
        weights = np.column_stack([1.0 - occupied, occupied])
    else:
        palette = _PALETTE[np.arange(n_classes) % len(_PALETTE)]
    mix = weights @ palette
    mix[missing] = (210.0, 210.0, 210.0)
    return np.clip(np.rint(mix), 0, 255).astype(np.uint8)


def abstraction_from_masks(
    levels: Levels, interior_masks: list[np.ndarray], *, beta: float, algorithm: str
) -> Abstraction:
    """Assemble an :class:`Abstraction` from per-level interior masks.

    Parameters
    ----------
    levels : Levels
    interior_masks : list of ndarray of bool
        ``interior_masks[k]`` has shape ``(2**k,) * d`` for ``k = 0 .. depth - 1`` and marks
        the interior nodes; it must describe a tree (every interior node's parent interior).
    beta : float
    algorithm : str

    Returns
    -------
    Abstraction

    Notes
    -----
    Work is proportional to the size of the tree, not of the grid: the leaves at level
    ``k + 1`` are found among the children of the interior nodes at level ``k``.
    """
    problem = levels.problem
    depth, ndim = problem.depth, problem.ndim
    offsets = child_offsets(ndim)
    shape = np.asarray(problem.shape)

    interior_rows: list[np.ndarray] = []
    leaf_rows: list[np.ndarray] = []
    leaf_mass: list[np.ndarray] = []
    i_ty = 0.0
    i_tx = 0.0
    # The root's row; a root that is not interior is the only leaf.
    frontier = np.zeros((1, ndim), dtype=np.int64)
    for level in range(depth + 1):
        if level < depth:
            is_interior = interior_masks[level][tuple(frontier.T)]
        else:
            is_interior = np.zeros(frontier.shape[0], dtype=bool)
        inside = (frontier << (depth - level) < shape).all(axis=1)
        leaves = frontier[~is_interior & inside]
        expanded = frontier[is_interior]
        if leaves.shape[0]:
            leaf_rows.append(np.column_stack([np.full(leaves.shape[0], level), leaves]))
            leaf_mass.append(levels.mass[level][(slice(None),) + tuple(leaves.T)].T)
        if expanded.shape[0]:
            interior_rows.append(np.column_stack([np.full(expanded.shape[0], level), expanded]))
            index = tuple(expanded.T)
            i_ty += float(levels.a[level][index].sum())
            i_tx += float(levels.b[level][index].sum())
        frontier = (2 * expanded[:, None, :] + offsets[None, :, :]).reshape(-1, ndim)
        # Lexicographic order of (i_0, ..., i_{d-1}) within a level.
        frontier = frontier[np.lexsort(frontier.T[::-1])] if frontier.shape[0] else frontier

    width = 1 + ndim
    leaves = np.concatenate(leaf_rows) if leaf_rows else np.empty((0, width), dtype=np.int64)
    interior = (
        np.concatenate(interior_rows) if interior_rows else np.empty((0, width), dtype=np.int64)
    )
    mass = np.concatenate(leaf_mass)
    p_t = mass.sum(axis=1)
    p_y_given_t = np.full_like(mass, np.nan)
    np.divide(mass, p_t[:, None], out=p_y_given_t, where=p_t[:, None] > 0)
    for array in (leaves, interior, p_t, p_y_given_t):
        array.flags.writeable = False
    lagrangian = i_ty if np.isinf(beta) else i_ty - i_tx / beta
    return Abstraction(
        leaves=leaves.astype(np.int64, copy=False),
        interior=interior.astype(np.int64, copy=False),
        depth=depth,
        shape=problem.shape,
        beta=float(beta),
        algorithm=algorithm,
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        I_TX=i_tx,
        I_TY=i_ty,
        I_XY=levels.mutual_information,
        H_X=levels.entropy,
        lagrangian=float(lagrangian),
    )
