"""Chunks that hold one value throughout, summarised in closed form, all at once.

A zarr map's chunks that are not stored read as the fill values, so a map may claim far more
cells than it stores. A chunk whose cells all have the same ``p(y|x)`` and the same weight
needs no read and no solve: every node ``t`` below its root has children with the conditional
of ``t`` itself, so ``a(t) = I`` gained by splitting ``= 0``, and ``b(t) >= 0``. Q-tree search's
``Q(t) = max(a(t) - b(t) / beta + sum Q(children), 0)`` is then 0 at every node from the cells
up, and Greedy's ``dL = -b(t) / beta <= 0``: the chunk's root is a leaf at every ``beta > 0``
(``beta = inf`` too: its gain is ``a = 0``, and a node is expanded only for a positive gain).
Its summary (:class:`~ibtree.scale.chunks.ChunkSummary`) is, with ``n`` cells of weight ``w``
and occupancy ``p``: ``W_c = n w``, ``sum p w = n p w``, ``Q = I(T;Y) = I(T;X) = I(X;Y) = 0``
and ``H(X) = log2 n`` (a uniform prior within the chunk), which :func:`constant_chunks` gives
for every such chunk of the grid at once, as arrays over the chunks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.rasters import RasterSource
from .path_groups import GROUP_COLUMNS, ChunkGroups

__all__ = ["MAX_CHUNKS", "ConstantChunks", "check_chunk_grid", "constant_chunk_groups", "constant_chunks"]

#: Chunks a chunked solve or path may cut a map into: the nodes above them are held in memory
#: and the path merges them in Python (about a second per 10**5 chunks, so that any map's path
#: ends within seconds); 2**19 chunks of the default side are a map of 2**41 cells (2-D) or
#: 2**40 (3-D).
MAX_CHUNKS = 2**19


def check_chunk_grid(shape, side: int) -> tuple[int, ...]:
    """The grid of chunks ``ceil(shape / side)``, refused past :data:`MAX_CHUNKS` chunks.

    >>> check_chunk_grid((10, 3), 4)
    (3, 1)
    >>> check_chunk_grid((2**24, 2**24), 2048)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ibtree.errors.InputError: the map of 16777216 x 16777216 cells is cut into ... chunks of side 2048; ...
    """
    grid = tuple(-(-int(n) // int(side)) for n in shape)
    count = math.prod(grid)
    if count > MAX_CHUNKS:
        cells = " x ".join(str(int(n)) for n in shape)
        raise InputError(
            f"the map of {cells} cells is cut into {' x '.join(map(str, grid))} = {count} chunks of side {side}; "
            f"at most {MAX_CHUNKS} (use a larger --chunk)"
        )
    return grid


@dataclass(frozen=True)
class ConstantChunks:
    """The chunks of a grid known to hold one value throughout, as arrays over the chunk grid.

    Attributes
    ----------
    mask : ndarray of bool, shape grid
        True for a constant chunk (the others are read and solved).
    weight, occupied, known_occupied : ndarray of float64, shape grid
        ``W_c``, ``sum p(y=1|x) w(x)`` and the unweighted ``sum p(y=1|x)`` over known cells of
        each constant chunk (0 elsewhere), as :class:`~ibtree.scale.chunks.ChunkSummary` has them.
    known_cells : ndarray of int64, shape grid
    total_weight : float
        Sum of ``weight``.
    entropy_weight : float
        ``sum_c W_c H_X(c)`` (bits): each chunk's ``H(X)`` on the global scale is this over ``W``.
    unknown_samples : ndarray of int64, shape (n, 2), or None
        Preview pixels whose sample cell lies in a constant chunk that is unknown.
    """

    mask: np.ndarray
    weight: np.ndarray
    occupied: np.ndarray
    known_cells: np.ndarray
    known_occupied: np.ndarray
    total_weight: float
    entropy_weight: float
    unknown_samples: object = None

    @property
    def count(self) -> int:
        """Number of constant chunks."""
        return int(np.count_nonzero(self.mask))


def constant_chunks(source: RasterSource, side: int, samples=None) -> ConstantChunks | None:
    """The chunks of side ``side`` that ``source`` knows to be constant, summarised at once.

    Parameters
    ----------
    source : RasterSource
        Its :meth:`~ibtree.io.rasters.RasterSource.constant_boxes` says which chunks are
        constant; their one value is read from one cell (validated as every read is).
    side : int
        Chunk side ``2**m``.
    samples : tuple (factor, slice_index), optional
        A preview's sample cells, as :func:`~ibtree.scale.chunks.solve_chunk` takes them.

    Returns
    -------
    ConstantChunks or None
        None when the source cannot tell or no chunk is constant.

    Examples
    --------
    >>> import tempfile, zarr
    >>> path = tempfile.mkdtemp() + "/m.zarr"
    >>> array = zarr.create_array(store=path, shape=(6, 8), chunks=(4, 4), dtype="uint8", fill_value=51)
    >>> array[0, 0] = 0
    >>> from ibtree.io.rasters import open_raster
    >>> chunks = constant_chunks(open_raster(path), 4)
    >>> chunks.mask.tolist(), chunks.weight.tolist(), chunks.total_weight, float(chunks.occupied.sum())
    ([[False, True], [True, True]], [[0.0, 16.0], [8.0, 8.0]], 32.0, 6.4)
    """
    check_chunk_grid(source.shape, side)
    mask = source.constant_boxes(side)
    if mask is None or not mask.any():
        return None
    shape = tuple(int(n) for n in source.shape)
    first = np.argwhere(mask)[0] * side
    occupancy, weight, known = source.read(tuple(first), tuple(first + 1))
    p = float(occupancy.reshape(-1)[0])
    w = 1.0 if weight is None else float(weight.reshape(-1)[0])
    is_known = True if known is None else bool(known.reshape(-1)[0])
    # Cells of every chunk: side along each axis but the last chunk's remainder.
    cells = np.ones(mask.shape, dtype=np.int64)
    for axis, n in enumerate(shape):
        extent = np.minimum(side, n - np.arange(mask.shape[axis], dtype=np.int64) * side)
        cells = cells * extent.reshape((-1,) + (1,) * (len(shape) - 1 - axis))
    cells = np.where(mask, cells, 0)
    chunk_weight = cells * w
    entropy_weight = float((chunk_weight * np.log2(np.maximum(cells, 1))).sum())
    n_cells = int(cells.sum())
    return ConstantChunks(
        mask=mask,
        weight=chunk_weight,
        occupied=chunk_weight * p,
        known_cells=cells if is_known else np.zeros_like(cells),
        known_occupied=cells * p if is_known else np.zeros(mask.shape),
        total_weight=n_cells * w,
        entropy_weight=entropy_weight,
        unknown_samples=None if is_known else _unknown_samples(mask, side, shape, samples),
    )


def constant_chunk_groups(constant: ConstantChunks, side: int, shape) -> list[ChunkGroups]:
    """The path of every constant chunk (:func:`~ibtree.scale.path_groups.path_chunk`'s result
    without reading it): its weights and no group (no node has a finite critical value: its
    gain ``a`` is 0)."""
    empty = tuple(np.empty(0, dtype=np.int64 if name == "leaves" else np.float64) for name in GROUP_COLUMNS)
    index = np.argwhere(constant.mask)
    # A chunk cut by the grid's edge has a smaller own grid: chain = m - its tree depth.
    extent = np.minimum(side, np.asarray(shape, dtype=np.int64) - index * side)
    largest = extent.max(axis=1) - 1
    depth = np.zeros(largest.shape, dtype=np.int64)
    while (largest >> depth).any():
        depth += (largest >> depth) > 0
    chains = ((side.bit_length() - 1) - depth).tolist()
    chosen = tuple(index.T)
    weights, occupied = constant.weight[chosen].tolist(), constant.occupied[chosen].tolist()
    return [
        ChunkGroups(position, weight, mass, chain, 0, empty)
        for position, weight, mass, chain in zip(map(tuple, index.tolist()), weights, occupied, chains)
    ]


def _unknown_samples(mask, side, shape, samples):
    """Preview pixels ``(r, c)`` whose sample cell lies in a constant (unknown) chunk, (n, 2)."""
    if samples is None:
        return None
    factor, slice_index = samples
    picked = []
    for axis in (0, 1):
        cells = np.minimum(np.arange(math.ceil(shape[axis] / factor)) * factor + factor // 2, shape[axis] - 1)
        picked.append(cells // side)
    plane = mask if slice_index is None else mask[:, :, slice_index // side]
    pixels = np.argwhere(plane[np.ix_(picked[0], picked[1])])
    return pixels.astype(np.int64) if pixels.size else None
