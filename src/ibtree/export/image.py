"""Pictures of an abstraction: each leaf filled with its p(y|t), unknown cells marked.

The colours every output shares (PNG renderings, the chunked solve's preview, the viewer):
binary maps run from white (free) to red (occupied) in 253 steps; K > 2 classes mix a fixed
palette; unknown cells are :data:`UNKNOWN_RGB`, a blue-grey no leaf colour takes.
"""

from __future__ import annotations

import numpy as np

from ..core.abstraction import Abstraction

__all__ = ["UNKNOWN_RGB", "leaf_colours", "render_image", "render_indexed"]


_BORDER = np.array([[64, 64, 64]], dtype=np.uint8)
#: Colour of unknown cells in every rendering: a blue-grey. Binary shades run from white to
#: (200, 0, 0) with green = blue, so none of them is this; for K > 2 mixes
#: :func:`leaf_colours` moves a leaf colour that would equal it by one step.
UNKNOWN_RGB = np.array([[120, 144, 176]], dtype=np.uint8)


def _unpack(packed: np.ndarray) -> np.ndarray:
    """RGB rows of colours packed as ``r << 16 | g << 8 | b``, shape (n, 3) uint8."""
    return np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)


_PALETTE = np.array(
    [
        (255, 255, 255),
        (214, 39, 40),
        (31, 119, 180),
        (44, 160, 44),
        (255, 127, 14),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ],
    dtype=np.float64,
)


_BINARY_STEPS = 252


def leaf_colours(p_y_given_t: np.ndarray) -> np.ndarray:
    """RGB uint8 colour of every leaf (or cell), shape (n, 3), from rows of ``p(y|t)``.

    Rows of NaN (no value: nothing known) get :data:`UNKNOWN_RGB`; no other row does.
    """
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
    mix = np.clip(np.rint(weights @ palette), 0, 255)
    # A mix that lands on the unknown colour moves one step in red (binary shades never do).
    collides = (mix == UNKNOWN_RGB[0]).all(axis=1) & ~missing
    mix[collides, 0] += 1.0
    mix[missing] = UNKNOWN_RGB[0]
    return mix.astype(np.uint8)


def render_image(
    tree: Abstraction, *, scale: int = 1, borders: bool = True, slice_index: int | None = None
) -> np.ndarray:
    """Render as an RGB image: each leaf filled with its ``p(y|t)``, borders drawn.

    Binary maps (K = 2) go from white (``p(y=1|t) = 0``, free) to red (1, occupied),
    in 253 steps; with K > 2 classes the colour is the ``p(y|t)``-weighted mix of a fixed
    palette. Leaves are filled with :attr:`Abstraction.p_y_given_t_display` (a known leaf without
    mass shows the mean of its known cells); unknown cells (:attr:`Abstraction.known` False) are drawn
    cell by cell in :data:`UNKNOWN_RGB`, a blue-grey that no occupancy shade (and no
    leaf colour of this image) has; borders dark grey.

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
        ``palette[indices]`` of :func:`render_indexed`.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0, 1], [0, 0]]), 10)
    >>> render_image(tree, scale=2, borders=False)[:, :, 1]
    array([[255, 255,   0,   0],
           [255, 255,   0,   0],
           [255, 255, 255, 255],
           [255, 255, 255, 255]], dtype=uint8)
    """
    indices, palette = render_indexed(tree, scale=scale, borders=borders, slice_index=slice_index)
    return palette[indices]


def render_indexed(
    tree: Abstraction, *, scale: int = 1, borders: bool = True, slice_index: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The rendering of :func:`render_image` as palette indices.

    A palette image is a third of the size of the RGB one and several times faster to
    encode as PNG (binary maps always fit 256 colours).

    Parameters
    ----------
    scale, borders, slice_index
        As for :func:`render_image`.

    Returns
    -------
    indices : ndarray of uint8 (at most 256 colours) or int32, shape (rows * scale, columns * scale)
    palette : ndarray of uint8, shape (n_colours, 3)
        The image is ``palette[indices]``.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([0.0, 1.0]), 10)
    >>> indices, palette = render_indexed(tree, borders=False)
    >>> palette[indices].tolist()
    [[[255, 255, 255], [200, 0, 0]]]
    """
    if scale < 1:
        raise ValueError(f"scale must be >= 1, got {scale}")
    codes = tree.encoder
    if tree.ndim == 1:
        codes = codes[None, :]
    elif tree.ndim == 3:
        index = tree.shape[2] // 2 if slice_index is None else int(slice_index)
        if not 0 <= index < tree.shape[2]:
            raise ValueError(f"slice_index {index} outside [0, {tree.shape[2]})")
        codes = codes[:, :, index]
    known = tree.known
    if tree.ndim == 1:
        known = known[None, :]
    elif tree.ndim == 3:
        known = known[:, :, index]
    colours = leaf_colours(tree.p_y_given_t_display)
    # Distinct colours, then the unknown colour and the border colour (two slots more
    # than the leaves need; leaf_colours never returns the unknown colour for a leaf).
    packed = (colours[:, 0].astype(np.int32) << 16) | (colours[:, 1].astype(np.int32) << 8) | colours[:, 2]
    distinct, leaf_colour = np.unique(packed, return_inverse=True)
    palette = np.vstack([_unpack(distinct), UNKNOWN_RGB, _BORDER])
    dtype = np.uint8 if palette.shape[0] <= 256 else np.int32
    leaf_colour = leaf_colour.astype(dtype)
    if scale > 1:
        codes = np.repeat(np.repeat(codes, scale, axis=0), scale, axis=1)
        known = np.repeat(np.repeat(known, scale, axis=0), scale, axis=1)
    indices = leaf_colour[codes]
    if not known.all():
        indices[~known] = palette.shape[0] - 2
    if borders:
        edge = np.zeros(codes.shape, dtype=bool)
        edge[:-1, :] |= codes[:-1, :] != codes[1:, :]
        edge[:, :-1] |= codes[:, :-1] != codes[:, 1:]
        indices[edge] = palette.shape[0] - 1
    return indices, palette
