"""A raster source's known mask as run lengths, slab by slab, reading only what the file stores.

Rows of axis 0 whose mask is known to be one value (:meth:`RasterSource.constant_rows
<ibtree.io.rasters.RasterSource.constant_rows>`) are one run each, never read; in the other
rows of a 2-D map, the columns that meet no stored chunk (:meth:`RasterSource.stored_columns
<ibtree.io.rasters.RasterSource.stored_columns>`) are one weighted cell per row, so a slab
holds as many rows as its stored columns allow (each stored chunk is then read a few times,
not once per row).
"""

from __future__ import annotations

import numpy as np

from .zarr_chunks import row_segments, uncovered_ranges

__all__ = ["source_known_runs"]


def source_known_runs(source, slab_cells: int) -> dict | None:
    """The run lengths of :meth:`RasterSource.known_runs <ibtree.io.rasters.RasterSource.known_runs>`."""
    if not source.has_known:
        return None
    shape = tuple(source.shape)
    row_cells = int(np.prod(shape[1:], dtype=np.int64))
    parts: list[np.ndarray] = []
    first = last = None
    for flat, lengths in _slabs(source, shape, row_cells, int(slab_cells)):
        if first is None:
            first = bool(flat[0])
        elif bool(flat[0]) == last:
            # The slab goes on with the value the previous one ended with: one run.
            parts[-1][-1] += lengths[0]
            lengths = lengths[1:]
        if lengths.size:
            parts.append(lengths)
        last = bool(flat[-1])
    runs = np.concatenate(parts)
    if first and runs.size == 1:
        return None
    return {"encoding": "runs", "order": "C", "first": first, "runs": runs.tolist()}


def _slabs(source, shape, row_cells: int, slab_cells: int):
    """``(values, run lengths)`` of consecutive slabs in C order: ``values`` the value of every
    run (only its first and last are used across slabs)."""
    step = max(1, slab_cells // max(1, row_cells))
    for begin, end, value in row_segments(shape[0], max(shape[0], 1), source.constant_rows()):
        if value is not None:  # rows known to hold one value: one run, not read
            yield np.array([value]), np.array([(end - begin) * row_cells], dtype=np.int64)
            continue
        columns = source.stored_columns(begin, end) if len(shape) == 2 else None
        if columns is None:
            for start in range(begin, end, step):
                lower = (start,) + (0,) * (len(shape) - 1)
                flat = source.read_known(lower, (min(start + step, end),) + shape[1:]).reshape(-1)
                yield _runs(flat, None)
            continue
        covered = list(zip(*columns))
        gaps = list(zip(*uncovered_ranges(columns[0], columns[1], shape[1])))
        pieces = sorted([(a, b, True) for a, b in covered] + [(a, b, False) for a, b in gaps])
        width = sum(b - a for a, b, read in pieces if read) + sum(1 for *_, read in pieces if not read)
        fill = source.constant_rows()[2] if source.constant_rows() is not None else True
        rows = max(1, slab_cells // max(1, width))
        weights = np.concatenate([np.ones(b - a, np.int64) if read else np.array([b - a]) for a, b, read in pieces])
        for start in range(begin, end, rows):
            stop = min(start + rows, end)
            blocks = [
                source.read_known((start, a), (stop, b)) if read else np.full((stop - start, 1), fill)
                for a, b, read in pieces
            ]
            yield _runs(np.hstack(blocks).reshape(-1), np.tile(weights, stop - start))


def _runs(flat: np.ndarray, weights):
    """Values and lengths of the runs of ``flat`` (each entry weighing ``weights``, or 1)."""
    starts = np.flatnonzero(np.concatenate([[True], flat[1:] != flat[:-1]]))
    if weights is None:
        lengths = np.diff(np.concatenate([starts, [flat.size]])).astype(np.int64)
    else:
        lengths = np.add.reduceat(weights, starts).astype(np.int64)
    return flat[starts], lengths
