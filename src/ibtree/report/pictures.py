"""Raster pictures: a map's cells, a point marked on a rendering, a plan drawn on its tree.

Pictures are uint8 arrays (RGB, or palette indices and a palette), written by
:class:`~ibtree.export.staging.StagedOutputs`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..core.abstraction import Abstraction
from ..core.graph import leaf_centres
from ..export.image import leaf_colours, render_image
from ..planning.planner import PlanResult

__all__ = [
    "MARK_RGB",
    "PLAN_RGB",
    "image_plane",
    "image_scale",
    "map_image",
    "mark_point",
    "plan_image",
    "plane_point",
    "png_scale",
]


def image_plane(array: np.ndarray) -> np.ndarray:
    """The 2-D plane of a grid array that :meth:`Abstraction.render_image` draws: a 1-D grid
    as one row, a 3-D grid's middle slice along the last axis."""
    array = np.asarray(array)
    if array.ndim == 1:
        return array[None, :]
    if array.ndim == 3:
        return array[:, :, array.shape[2] // 2]
    return array


def plane_point(point: Sequence[float]) -> tuple[float, float]:
    """(row, column) of a grid point in :func:`image_plane`'s picture."""
    return (0.0, float(point[0])) if len(point) == 1 else (float(point[0]), float(point[1]))


def png_scale(shape: tuple[int, ...]) -> int:
    """Pixels per cell so that small maps render at least ~512 px wide.

    >>> png_scale((100, 40)), png_scale((2000,))
    (5, 1)
    """
    longest = max(shape[:2]) if len(shape) > 1 else shape[0]
    return max(1, 512 // longest)


def image_scale(shape: tuple[int, ...], minimum: int = 1024) -> int:
    """Pixels per cell so that a rendering's long side is at least ``minimum`` pixels.

    The default of ``ibtree solve --png``: leaf borders are a pixel wide, so at one pixel per
    cell they would hide leaves of one or two cells. A 1-D grid is drawn as one row.

    >>> image_scale((257, 256)), image_scale((2000, 10)), image_scale((12, 10))
    (4, 1, 86)
    """
    longest = max(shape[:2]) if len(shape) > 1 else shape[0]
    return max(1, math.ceil(minimum / longest))


def map_image(p_y_given_x: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
    """The map's cell colours for :func:`map_figure`, as the renderings colour leaves.

    Each cell is coloured directly from its own ``p(y|x)`` (no search: the full-resolution
    tree of a map has the same colours), so drawing the map costs one pass over the cells.

    Parameters
    ----------
    p_y_given_x : ndarray, shape (*grid, K)
        The map's class distributions (``MapData.conditional``).
    known : ndarray of bool, shape grid, optional
        The map's known mask (``MapData.known``): unknown cells get
        :data:`~ibtree.export.image.UNKNOWN_RGB`, as in the renderings. Default: all known.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows, columns, 3)
        The plane :meth:`~ibtree.core.abstraction.Abstraction.render_image` draws (a 1-D grid as
        one row, a 3-D grid's middle slice), at scale 1 without borders.

    Examples
    --------
    >>> map_image(np.array([[1.0, 0.0], [0.0, 1.0]]), known=np.array([True, False])).tolist()
    [[[255, 255, 255], [120, 144, 176]]]
    """
    conditional = np.asarray(p_y_given_x, dtype=np.float64)
    grid = conditional.shape[:-1]
    cells = conditional.reshape(-1, conditional.shape[-1])
    if known is not None:
        cells = np.where(np.asarray(known, dtype=bool).reshape(-1)[:, None], cells, np.nan)
    plane = image_plane(np.arange(cells.shape[0]).reshape(grid))
    return leaf_colours(cells[plane.reshape(-1)]).reshape(plane.shape + (3,))


#: Colour of the prior's mean marked on renderings (the cross of :func:`map_figure`).
MARK_RGB = (0, 180, 255)


def mark_point(indices: np.ndarray, palette: np.ndarray, point, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Draw a cross at a grid point on a rendering of :meth:`Abstraction.render_indexed`.

    Parameters
    ----------
    indices, palette
        The rendering (not modified).
    point : (row, column)
        Cell coordinates in the drawn plane; the cross is centred on that cell's centre.
    scale : int
        Pixels per cell of the rendering.

    Returns
    -------
    indices, palette
        New arrays: :data:`MARK_RGB` appended to the palette, the cross (arms of
        ``max(3, 2 * scale)`` pixels, 1 pixel wide, clipped to the image) in it. Indices
        become int32 if the palette outgrows 256 colours.

    Examples
    --------
    >>> indices, palette = mark_point(np.zeros((5, 5), np.uint8), np.zeros((1, 3), np.uint8), (2, 2), 1)
    >>> indices.tolist()[2], int((indices == 1).sum())
    ([1, 1, 1, 1, 1], 9)
    """
    palette = np.vstack([palette, np.array([MARK_RGB], dtype=np.uint8)])
    dtype = indices.dtype if palette.shape[0] <= 256 else np.int32
    indices = np.array(indices, dtype=dtype)
    colour = palette.shape[0] - 1
    rows, columns = indices.shape
    centre_row = int(math.floor((float(point[0]) + 0.5) * scale))
    centre_column = int(math.floor((float(point[1]) + 0.5) * scale))
    arm = max(3, 2 * scale)
    if 0 <= centre_row < rows:
        indices[centre_row, max(0, centre_column - arm) : max(0, centre_column + arm + 1)] = colour
    if 0 <= centre_column < columns:
        indices[max(0, centre_row - arm) : max(0, centre_row + arm + 1), centre_column] = colour
    return indices, palette


#: Colours of :func:`plan_image`: abstract path, refined path, start, goal.
PLAN_RGB = {"abstract": (255, 140, 0), "cells": (31, 90, 220), "start": (0, 170, 0), "goal": (200, 0, 200)}


def plan_image(abstraction: Abstraction, result: PlanResult) -> np.ndarray:
    """A plan drawn on the rendering of the abstraction it was planned on (``ibtree plan --png``).

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction, shape ``(rows, columns)``.
    result : PlanResult
        A plan on it.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows * scale, columns * scale, 3)
        :meth:`~ibtree.core.abstraction.Abstraction.render_image` at ``scale = max(2,``
        :func:`png_scale` ``)`` pixels per cell, with the abstract path through the leaf
        centres (orange, ``max(1, scale // 2)`` pixels wide), the refined path through the
        cell centres (blue, one pixel wider) and discs of radius ``max(2, scale)`` on the
        start (green) and the goal (magenta); colours in :data:`PLAN_RGB`.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((4, 4))), 1.0)
    >>> rgb = plan_image(tree, ibtree.plan(tree, (0, 0), (3, 3), traversable=np.ones((4, 4), bool)))
    >>> rgb.shape, rgb[0, 0].tolist(), rgb[-1, -1].tolist()
    ((512, 512, 3), [0, 170, 0], [200, 0, 200])
    """
    from PIL import Image, ImageDraw

    scale = max(2, png_scale(abstraction.shape))  # at least 2 pixels per cell, so the paths show
    image = Image.fromarray(render_image(abstraction, scale=scale))
    draw = ImageDraw.Draw(image)
    width = max(1, scale // 2)
    if result.abstract_leaves.size:
        centres = leaf_centres(abstraction.leaves[result.abstract_leaves], abstraction.depth, abstraction.shape) * scale
        points = [(float(c), float(r)) for r, c in centres]
        if len(points) > 1:
            draw.line(points, fill=PLAN_RGB["abstract"], width=width)
    if result.cells.shape[0] > 1:
        points = [((c + 0.5) * scale, (r + 0.5) * scale) for r, c in result.cells.tolist()]
        draw.line(points, fill=PLAN_RGB["cells"], width=width + 1)
    for cell, colour in ((result.start, PLAN_RGB["start"]), (result.goal, PLAN_RGB["goal"])):
        r, c = (cell[0] + 0.5) * scale, (cell[1] + 0.5) * scale
        radius = max(2, scale)
        draw.ellipse([c - radius, r - radius, c + radius, r + radius], fill=colour)
    return np.asarray(image)
