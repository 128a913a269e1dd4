"""Where a chunked solve's leaves go as they are emitted: memory, a zarr leaf table, a preview.

A sink is opened with the number of leaves and the document's attributes, takes the leaves
in blocks, and is closed once; :class:`Sinks` feeds several at once.
"""

from __future__ import annotations

import math
import secrets
import shutil
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..export.image import UNKNOWN_RGB, leaf_colours

__all__ = ["LeafCollector", "PreviewImage", "Sinks", "ZarrLeafWriter"]


# -- sinks ---------------------------------------------------------------------------------------
class LeafCollector:
    """Sink that keeps the leaves in memory; :meth:`arrays` sorts them as Abstraction does.

    The columns are allocated whole when the sink is opened (it is told the number of
    leaves) and the blocks copied in: many small blocks, once freed, would stay in the heap
    beside the gathered columns (measured: 0.36 GB more peak RSS for 4 M leaves).
    """

    def __init__(self) -> None:
        self._columns: list[np.ndarray] | None = None
        self._filled = 0

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        self.attrs = attrs
        self._columns = [
            np.empty((n_leaves, 1 + ndim), np.int64),
            np.empty(n_leaves),
            np.empty((n_leaves, n_classes)),
            np.empty((n_leaves, n_classes)),
            np.empty(n_leaves, np.int64),
        ]
        self._filled = 0

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        block = (rows, p_t, p_y_given_t, p_y_given_t_display, known_cells)
        count = rows.shape[0]
        end = self._filled + count
        if end > self._columns[0].shape[0]:  # more leaves than announced: grow (not expected)
            self._columns = [np.concatenate([c[: self._filled], v]) for c, v in zip(self._columns, block)]
        else:
            for column, values in zip(self._columns, block):
                column[self._filled : end] = values
        self._filled = end

    def arrays(self, ndim: int) -> tuple[np.ndarray, ...]:
        """``(leaves, p_t, p_y_given_t, p_y_given_t_display, known_cells)`` sorted by level,
        then lexicographically."""
        if self._columns is None:
            return (
                np.empty((0, 1 + ndim), np.int64),
                np.empty(0),
                np.empty((0, 2)),
                np.empty((0, 2)),
                np.empty(0, np.int64),
            )
        # Column by column, each dropped once sorted: memory is the columns plus one twice.
        columns = [column[: self._filled] for column in self._columns]
        self._columns = None
        order = np.lexsort(columns[0].T[::-1])
        result = []
        for i in range(len(columns)):
            result.append(columns[i][order])
            columns[i] = None
        return tuple(result)

    def close(self) -> None:
        pass


class ZarrLeafWriter:
    """Sink that writes the leaf table to a new zarr group, chunk by chunk.

    The group (built under a temporary name beside ``path``, renamed by :meth:`close`)
    holds ``leaves`` (int64, ``(n_leaves, 1 + d)`` rows ``(level, i_0, ...)``), ``p_t``
    (float64, ``(n_leaves,)``), ``p_y_given_t`` (float64, ``(n_leaves, K)``, NaN where
    ``p_t = 0``), ``p_y_given_t_display`` (float64, ``(n_leaves, K)``: what a writer shows for
    the leaf's known cells, as :attr:`Abstraction.p_y_given_t_display
    <ibtree.core.abstraction.Abstraction.p_y_given_t_display>`; NaN only for a leaf without any
    known cell) and ``known_cells`` (int64, ``(n_leaves,)``: how many of the leaf's cells
    were observed; the leaf's known fraction is that over its cell count inside the grid),
    in the order the leaves were emitted (not sorted), and the attribute ``ibtree`` with the
    format, the solve's parameters and its measures in bits. Which cells of a leaf are
    unknown is the input's own ``known`` mask; the leaf table holds counts.

    The table may be started (:meth:`start`) before the number of leaves is known: a chunked
    solve then writes every chunk's leaves as the chunk is solved, its arrays grown as they
    fill, and rows written before the top of the tree was solved that turn out not to be
    leaves (a chunk whose root is not interior after all) are removed by :meth:`drop`.
    """

    ROWS_PER_CHUNK = 1 << 18
    #: The sink takes a chunk's leaves during the chunk pass (see :meth:`start`).
    streams_chunks = True

    def __init__(self, path) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".zarr":
            raise InputError(f"{self.path}: the leaf table must be a .zarr store")
        if self.path.exists():
            raise InputError(f"{self.path}: exists already; remove it or choose another path")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{self.path}: cannot write: folder {str(folder)!r} does not exist")
        self._temporary = None
        self._group = None

    def start(self, ndim: int, n_classes: int, n_leaves: int | None = None) -> None:
        """Create the table's arrays, empty (``n_leaves`` None: grown as rows are written)."""
        self._temporary = self.path.parent / f".{self.path.name}.{secrets.token_hex(4)}.part"
        self._group, self._arrays, self._rows = _leaf_table(self._temporary, ndim, n_classes, n_leaves)
        self._growing = n_leaves is None
        self._written = 0
        # One zarr chunk of every column, filled block by block and written when full.
        self._buffers = [np.empty((self._rows,) + array.shape[1:], dtype=array.dtype) for array in self._arrays]
        self._filled = 0
        self._display_same = True  # the display column of the chunk being filled is p(y|t)
        self._dropped: list[tuple[int, int]] = []

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        if self._group is None:
            self.start(ndim, n_classes, n_leaves)
        self._attrs = attrs
        self._n_leaves = n_leaves

    @property
    def rows_written(self) -> int:
        """Rows taken so far (written or buffered), the dropped ones included."""
        return self._written + self._filled

    def write(self, *columns) -> None:
        # Whole zarr chunks only: a write into part of a chunk reads, decompresses and
        # rewrites all of it, so a chunk written piece by piece costs its size each time.
        count = columns[0].shape[0]
        # Display values given as p(y|t) itself (no leaf without mass): copied and compressed
        # once for the zarr chunks they fill alone (what is stored is the same).
        same = columns[3] is columns[2]
        start = 0
        while start < count:
            take = min(count - start, self._rows - self._filled)
            if not same and self._display_same:
                self._buffers[3][: self._filled] = self._buffers[2][: self._filled]
                self._display_same = False
            for k, (buffer, values) in enumerate(zip(self._buffers, columns)):
                if k != 3 or not self._display_same:
                    buffer[self._filled : self._filled + take] = values[start : start + take]
            self._filled += take
            start += take
            if self._filled == self._rows:
                self._flush()

    def drop(self, start: int, count: int) -> None:
        """Remove rows ``start .. start + count`` (taken already) from the table at :meth:`close`."""
        if count:
            self._dropped.append((int(start), int(count)))

    def _flush(self) -> None:
        if not self._filled:
            return
        end = self._written + self._filled
        chunk = self._written // self._rows
        if self._filled < self._rows:  # the last chunk: stored whole, padded with the fill value
            for buffer, array in zip(self._buffers, self._arrays):
                buffer[self._filled :] = array.fill_value
        folder = self._temporary

        def target(array, buffer) -> Path:
            key = array.metadata.encode_chunk_key((chunk,) + (0,) * (buffer.ndim - 1))
            path = folder / array.path / key
            path.parent.mkdir(parents=True, exist_ok=True)
            return path

        def store(pair):
            # Each column's chunk compressed and stored as the zarr format lays it out (the
            # codec zarr's own BloscCodec calls, the array's chunk key): zarr's own write
            # path copies the chunk three times over, which costs more than compressing it.
            array, buffer = pair
            encoded = _blosc(buffer.dtype.itemsize).encode(buffer)
            target(array, buffer).write_bytes(encoded)
            if array is self._arrays[2] and self._display_same:
                target(self._arrays[3], buffer).write_bytes(encoded)

        # The columns at once: compressing releases the GIL.
        from concurrent.futures import ThreadPoolExecutor

        columns = list(zip(self._arrays, self._buffers))
        if self._display_same:
            del columns[3]
        with ThreadPoolExecutor(max_workers=len(columns)) as pool:
            list(pool.map(store, columns))
        self._written = end
        self._filled = 0
        self._display_same = True

    def close(self) -> None:
        self._flush()
        if self._growing:
            for array in self._arrays:
                array.resize((self._written,) + array.shape[1:])
        if self._dropped:
            self._compact()
        if self._written != self._n_leaves:
            raise RuntimeError(f"leaf table: {self._written} rows written, {self._n_leaves} announced")
        self._group.attrs["ibtree"] = self._attrs
        self._temporary.rename(self.path)
        self._temporary = None

    def _compact(self) -> None:
        """Copy the rows not dropped, in order, to a new table that replaces this one (block
        by block: memory is one block)."""
        kept, position = [], 0
        for start, count in sorted(self._dropped):
            kept.append((position, start))
            position = start + count
        kept.append((position, self._written))
        old, old_arrays = self._temporary, self._arrays
        ndim, n_classes = old_arrays[0].shape[1] - 1, old_arrays[2].shape[1]
        self.start(ndim, n_classes, sum(stop - start for start, stop in kept))
        for first, stop in kept:
            for block in range(first, stop, self._rows):
                end = min(block + self._rows, stop)
                self.write(*(array[block:end] for array in old_arrays))
        self._flush()
        shutil.rmtree(old, ignore_errors=True)

    def abort(self) -> None:
        if self._temporary is not None:
            shutil.rmtree(self._temporary, ignore_errors=True)
            self._temporary = None


def _blosc(typesize: int):
    """The compressor of the leaf table's chunks (see :func:`_leaf_table`)."""
    from numcodecs import Blosc

    return Blosc(cname="lz4", clevel=1, shuffle=Blosc.SHUFFLE, blocksize=0, typesize=typesize)


def _leaf_table(folder: Path, ndim: int, n_classes: int, n_leaves: int | None):
    """A new zarr group of the leaf table's arrays (``n_leaves`` None: 0 rows, to grow),
    and the rows of its chunks."""
    import zarr
    from zarr.codecs import BloscCodec

    group = zarr.open_group(str(folder), mode="w-")
    # LZ4 with byte shuffling: half the time of zarr's default zstd on leaf tables
    # (measured: 0.6 s against 1.2 s for 2 M leaves) and a smaller store.
    codec = {"compressors": BloscCodec(cname="lz4", clevel=1, shuffle="shuffle")}
    rows = ZarrLeafWriter.ROWS_PER_CHUNK if n_leaves is None else max(1, min(ZarrLeafWriter.ROWS_PER_CHUNK, n_leaves))
    length = 0 if n_leaves is None else n_leaves
    columns = (
        ("leaves", (1 + ndim,), "int64", 0),
        ("p_t", (), "float64", 0.0),
        ("p_y_given_t", (n_classes,), "float64", np.nan),
        ("p_y_given_t_display", (n_classes,), "float64", np.nan),
        ("known_cells", (), "int64", 0),
    )
    arrays = tuple(
        group.create_array(name, shape=(length,) + tail, chunks=(rows,) + tail, dtype=dtype, fill_value=fill, **codec)
        for name, tail, dtype, fill in columns
    )
    return group, arrays, rows


class PreviewImage:
    """Sink that paints a picture of the abstraction, at most ``max_side`` pixels a side.

    Each pixel shows one sample cell: with ``f`` the smallest power of two such that
    ``ceil(side / f) <= max_side`` on both axes, pixel ``(r, c)`` samples cell
    ``(min(r f + f // 2, rows - 1), min(c f + f // 2, columns - 1))``, and has the colour
    :meth:`~ibtree.core.abstraction.Abstraction.render_image` gives that cell (without borders):
    its leaf's :func:`~ibtree.core.abstraction.leaf_colours` of ``p_y_given_t_display``, or
    :data:`~ibtree.core.abstraction.UNKNOWN_RGB` when the sample cell itself is unknown (its own
    known bit, which the chunk pass reads and :meth:`mark_unknown` paints). So at ``f = 1``
    the preview is the in-memory rendering itself. 3-D maps show the middle slice along the
    last axis, as ``render_image`` does. Memory: the picture only.
    """

    def __init__(self, max_side: int = 2048) -> None:
        self.max_side = int(max_side)

    def geometry(self, shape) -> tuple[int, int | None]:
        """``(f, slice_index)`` for a map of ``shape``: the sampling factor and, for 3-D maps,
        the index of the slice drawn (None otherwise).

        >>> PreviewImage(100).geometry((300, 90, 7))
        (4, 3)
        """
        shape = tuple(shape)
        factor = 1
        while max(math.ceil(s / factor) for s in shape[:2]) > self.max_side:
            factor *= 2
        return factor, (shape[2] // 2 if len(shape) == 3 else None)

    def open(self, n_leaves: int, ndim: int, n_classes: int, attrs: dict) -> None:
        shape = tuple(attrs["shape"])
        if ndim not in (2, 3):
            raise InputError(f"--png: a preview needs a 2-D or 3-D map, got {ndim} dimensions")
        self.depth = attrs["depth"]
        self.grid = shape[:2]
        self.factor, self.slice_index = self.geometry(shape)
        # Palette slot 0: the unknown colour; the leaves' colours are added as they come.
        self._packed = _pack(UNKNOWN_RGB)
        self.indices = np.zeros(tuple(math.ceil(s / self.factor) for s in self.grid), dtype=np.uint8)

    def _colour_indices(self, p_y_given_t_display: np.ndarray) -> np.ndarray:
        """Palette slot of every leaf's colour, adding new colours to the palette."""
        packed = _pack(leaf_colours(p_y_given_t_display))
        new = np.setdiff1d(packed, self._packed)
        if self._packed.size + new.size > 256:
            raise InputError("--png: the preview needs more than 256 colours (a binary map never does)")
        self._packed = np.concatenate([self._packed, new])
        order = np.argsort(self._packed)
        return order[np.searchsorted(self._packed, packed, sorter=order)].astype(np.uint8)

    def write(self, rows, p_t, p_y_given_t, p_y_given_t_display, known_cells) -> None:
        size = np.int64(1) << (self.depth - rows[:, 0])
        if self.slice_index is not None:
            inside = (rows[:, 3] * size <= self.slice_index) & (self.slice_index < (rows[:, 3] + 1) * size)
            rows, size, p_y_given_t_display = rows[inside], size[inside], p_y_given_t_display[inside]
        colour = self._colour_indices(p_y_given_t_display)
        f = self.factor
        big = size >= f
        # Leaves at least f cells wide cover whole aligned blocks of (size / f) pixels.
        for width in np.unique(size[big] // f):
            pick = np.flatnonzero(big & (size // f == width))
            offsets = np.arange(width)
            r = (rows[pick, 1, None] * width + offsets)[:, :, None]
            c = (rows[pick, 2, None] * width + offsets)[:, None, :]
            r, c = np.broadcast_arrays(r, c)
            keep = (r < self.indices.shape[0]) & (c < self.indices.shape[1])
            self.indices[r[keep], c[keep]] = np.broadcast_to(colour[pick, None, None], r.shape)[keep]
        # Smaller leaves hold at most one sample cell: the one of the f-block they lie in.
        small = np.flatnonzero(~big)
        if small.size:
            lower = rows[small, 1:3] * size[small, None]
            pixel = lower // f
            sample = np.minimum(pixel * f + f // 2, np.asarray(self.grid) - 1)
            hit = ((lower <= sample) & (sample < lower + size[small, None])).all(axis=1)
            self.indices[pixel[hit, 0], pixel[hit, 1]] = colour[small[hit]]

    def mark_unknown(self, pixels: np.ndarray) -> None:
        """Paint the pixels ``(r, c)`` (shape (n, 2)) whose sample cell is unknown."""
        self.indices[pixels[:, 0], pixels[:, 1]] = 0

    def close(self) -> None:
        pass

    def image(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indices, palette)``: the picture is ``palette[indices]`` (uint8 RGB)."""
        packed = self._packed
        palette = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1).astype(np.uint8)
        return self.indices, palette


def _pack(colours: np.ndarray) -> np.ndarray:
    """RGB rows (n, 3) uint8 as ints ``r << 16 | g << 8 | b``."""
    colours = colours.astype(np.int64)
    return (colours[:, 0] << 16) | (colours[:, 1] << 8) | colours[:, 2]


class Sinks:
    """Several sinks fed the same leaves."""

    def __init__(self, sinks) -> None:
        self.sinks = list(sinks)

    def open(self, *args) -> None:
        for sink in self.sinks:
            sink.open(*args)

    def write(self, *args) -> None:
        for sink in self.sinks:
            sink.write(*args)

    def drop(self, start: int, count: int) -> None:
        for sink in self.sinks:
            sink.drop(start, count)

    def mark_unknown(self, pixels) -> None:
        for sink in self.sinks:
            if hasattr(sink, "mark_unknown"):
                sink.mark_unknown(pixels)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()

    def abort(self) -> None:
        for sink in self.sinks:
            if hasattr(sink, "abort"):
                sink.abort()
