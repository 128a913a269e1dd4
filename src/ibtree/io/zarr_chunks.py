"""Which chunks of a zarr array are stored, read from the store's listing, never from the chunks.

A chunk that is not stored reads as the array's fill value throughout. A map whose header
claims a huge shape but whose store holds few chunks (or none) is mostly fill value: the
chunked solve summarises those boxes in closed form instead of reading and solving them one
by one (:meth:`ibtree.io.rasters.RasterSource.constant_boxes`), so its time follows the
stored chunks, not the claimed shape.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np

__all__ = ["boxes_meeting", "row_segments", "stored_chunk_boxes", "uncovered_ranges"]

# Files of a store that are metadata, not chunks.
_METADATA = frozenset({"zarr.json", ".zarray", ".zattrs", ".zgroup", ".zmetadata"})


def stored_chunk_boxes(array, root) -> tuple[np.ndarray, np.ndarray]:
    """The cell boxes ``lower <= index < upper`` of every stored chunk (or shard) of ``array``.

    Parameters
    ----------
    array : zarr.Array
        An array of the local store at ``root`` (a directory).
    root : str or Path

    Returns
    -------
    lower, upper : (n, d) ndarray of int64
        One row per stored object of the array's storage grid (its shards, else its chunks),
        cropped to the array's shape; keys that do not decode to a chunk inside the grid are
        not chunks and are skipped.

    Examples
    --------
    >>> import tempfile, zarr
    >>> root = tempfile.mkdtemp() + "/m.zarr"
    >>> array = zarr.create_array(store=root, shape=(10, 6), chunks=(4, 4), dtype="uint8")
    >>> array[5, 5] = 1
    >>> lower, upper = stored_chunk_boxes(array, root)
    >>> lower.tolist(), upper.tolist()
    ([[4, 4]], [[8, 6]])
    """
    shape = tuple(int(n) for n in array.shape)
    grid_chunks = tuple(int(c) for c in (getattr(array, "shards", None) or array.chunks))
    decode = _key_decoder(array.metadata)
    folder = Path(root) / array.store_path.path if array.store_path.path else Path(root)
    counts = np.array([-(-n // max(c, 1)) for n, c in zip(shape, grid_chunks)], dtype=np.int64)
    found = []
    for directory, subdirectories, files in os.walk(folder):
        relative = os.path.relpath(directory, folder)
        prefix = "" if relative == "." else relative.replace(os.sep, "/") + "/"
        if not prefix:
            # A group's other members are folders with their own metadata, not chunks.
            subdirectories[:] = [d for d in subdirectories if not (Path(directory) / d / "zarr.json").exists()]
        for name in files:
            if name in _METADATA:
                continue
            try:
                coords = tuple(int(c) for c in decode(prefix + name))
            except (ValueError, TypeError):
                continue
            if len(coords) == len(shape) and all(0 <= c < n for c, n in zip(coords, counts)):
                found.append(coords)
    chunk = np.asarray(grid_chunks, dtype=np.int64)
    coords = np.asarray(found, dtype=np.int64).reshape(-1, len(shape))
    lower = coords * chunk
    upper = np.minimum(lower + chunk, np.asarray(shape, dtype=np.int64))
    return lower, upper


def _key_decoder(metadata):
    """A function from a chunk key to its coordinates (ValueError for a key of no chunk)."""
    encoding = getattr(metadata, "chunk_key_encoding", None)
    if encoding is None:  # zarr v2: the coordinates joined by the dimension separator
        separator, prefix = getattr(metadata, "dimension_separator", None) or ".", ""
    else:  # zarr v3: "default" keys are c<sep>i<sep>j..., "v2" keys i<sep>j...
        separator = getattr(encoding, "separator", "/")
        prefix = "c" + separator if getattr(encoding, "name", "default") == "default" else ""

    def decode(key: str) -> tuple[int, ...]:
        if not key.startswith(prefix):
            raise ValueError(key)
        return tuple(int(part) for part in key[len(prefix) :].split(separator))

    return decode


def boxes_meeting(lower: np.ndarray, upper: np.ndarray, shape, side: int) -> np.ndarray:
    """Which boxes of side ``side`` (the grid ``ceil(shape / side)``) meet any of the cell boxes.

    Vectorised over the cell boxes: each adds +-1 at the corners of its range of grid boxes
    in a difference array, whose running sums along every axis count the boxes meeting it.

    Parameters
    ----------
    lower, upper : (n, d) ndarray of int
        Non-empty cell boxes inside ``shape``.
    shape : tuple of int, length d
    side : int

    Returns
    -------
    ndarray of bool, shape ``ceil(shape / side)``

    Examples
    --------
    >>> boxes_meeting(np.array([[3, 0]]), np.array([[5, 1]]), (8, 8), 4).astype(int).tolist()
    [[1, 0], [1, 0]]
    """
    grid = tuple(-(-int(n) // side) for n in shape)
    ndim = len(grid)
    first = np.asarray(lower, dtype=np.int64).reshape(-1, ndim) // side
    after = (np.asarray(upper, dtype=np.int64).reshape(-1, ndim) - 1) // side + 1
    difference = np.zeros(tuple(g + 1 for g in grid), dtype=np.int64)
    for corner in itertools.product((0, 1), repeat=ndim):
        index = tuple(np.where(bit, after[:, axis], first[:, axis]) for axis, bit in enumerate(corner))
        np.add.at(difference, index, -1 if sum(corner) % 2 else 1)
    for axis in range(ndim):
        np.cumsum(difference, axis=axis, out=difference)
    return difference[tuple(slice(0, g) for g in grid)] > 0


def uncovered_ranges(lower: np.ndarray, upper: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The ranges of ``[0, n)`` that no interval ``lower[i] <= x < upper[i]`` covers.

    >>> starts, stops = uncovered_ranges(np.array([2, 3, 8]), np.array([5, 4, 9]), 10)
    >>> starts.tolist(), stops.tolist()
    ([0, 5, 9], [2, 8, 10])
    """
    order = np.argsort(lower, kind="stable")
    lower = np.asarray(lower, dtype=np.int64)[order]
    reach = np.maximum.accumulate(np.asarray(upper, dtype=np.int64)[order]) if order.size else np.zeros(0, np.int64)
    # A gap opens after interval i when the next one starts past everything up to i.
    gap = np.flatnonzero(lower[1:] > reach[:-1])
    starts = np.concatenate([[0], reach[gap], reach[-1:]]).astype(np.int64)
    stops = np.concatenate([lower[:1], lower[gap + 1], [n]]).astype(np.int64)
    if not order.size:
        starts, stops = np.zeros(1, np.int64), np.array([n], dtype=np.int64)
    keep = stops > starts
    return starts[keep], stops[keep]


def row_segments(n_rows: int, step: int, constant):
    """``(start, stop, value)`` covering rows ``[0, n_rows)`` in order: slabs of at most ``step``
    rows to read (``value`` None), and the ``constant`` ranges whole (their value)."""
    starts, stops, value = (np.zeros(0, np.int64), np.zeros(0, np.int64), None) if constant is None else constant
    position = 0
    for begin, end in zip(starts.tolist() + [n_rows], stops.tolist() + [n_rows]):
        for start in range(position, begin, step):
            yield start, min(start + step, begin), None
        if end > begin:
            yield begin, end, value
        position = max(position, end)
