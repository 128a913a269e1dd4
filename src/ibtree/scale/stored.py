"""A zarr map's stored chunks of bytes read straight from their files, in the calling thread.

zarr's reader hands every read to its event loop and its codec threads, each hand-over a
wait for the GIL; in a chunked solve, whose threads take the GIL in turn, a chunk's read then
waits longer than it decodes (measured on a 32768² map: the reading thread busy for most of
the solve, for 0.6 s of its own CPU time). For the common layout (a zarr v3 array of uint8
in a local folder: a regular chunk grid, the ``bytes`` codec and at most one of ``zstd``,
``blosc`` and ``gzip``), :class:`StoredBytes` reads the chunk files and decodes them here with
numcodecs, the codecs zarr itself calls; a chunk file that is missing reads as the fill
value, as in zarr. Any other array is read through zarr (:func:`stored_bytes` gives None).
"""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np

from ..io.rasters import RasterSource, ZarrSource

__all__ = ["StoredBytes", "stored_bytes"]


class StoredBytes:
    """The occupancy bytes of a zarr v3 array, read chunk file by chunk file.

    Parameters
    ----------
    array : zarr.Array
        Of uint8, in a local folder, with a codec chain :func:`stored_bytes` accepts.
    decode : callable
        ``decode(data, out)``: a chunk file's bytes decoded to the chunk's bytes in C order, into
        ``out`` (uint8, the chunk's size) where it can (numcodecs' ``decode``).
    """

    def __init__(self, array, decode) -> None:
        self._folder = Path(array.store.root) / array.path
        self._metadata = array.metadata
        self._chunks = tuple(int(c) for c in array.metadata.chunk_grid.chunk_shape)
        self._fill = np.uint8(array.metadata.fill_value)
        self._decode = decode
        self._local = threading.local()
        self.shape = tuple(int(s) for s in array.shape)

    def read(self, lower, upper, out: np.ndarray | None = None) -> np.ndarray:
        """The cells ``lower <= x < upper`` (a box inside the array), uint8, C order; into
        ``out`` (uint8, the box's shape, C order) when given."""
        lower, upper = tuple(int(a) for a in lower), tuple(int(b) for b in upper)
        shape = tuple(b - a for a, b in zip(lower, upper))
        if out is None:
            out = np.empty(shape, dtype=np.uint8)
        elif out.shape != shape or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise ValueError(f"out: expected a C-order uint8 array of shape {shape}")
        first = [a // c for a, c in zip(lower, self._chunks)]
        last = [(b - 1) // c for b, c in zip(upper, self._chunks)]
        for position in np.ndindex(*(b - a + 1 for a, b in zip(first, last))):
            coords = tuple(a + p for a, p in zip(first, position))
            start = [k * c for k, c in zip(coords, self._chunks)]
            # The part of the chunk inside the box, in the chunk and in the output.
            inner = tuple(
                slice(max(a, s) - s, min(b, s + c) - s) for a, b, s, c in zip(lower, upper, start, self._chunks)
            )
            outer = tuple(
                slice(max(a, s) - a, min(b, s + c) - a) for a, b, s, c in zip(lower, upper, start, self._chunks)
            )
            path = self._folder / self._metadata.encode_chunk_key(coords)
            try:
                data = path.read_bytes()
            except FileNotFoundError:
                out[outer] = self._fill
                continue
            chunk = np.frombuffer(self._decode(data, self._scratch()), dtype=np.uint8)
            if chunk.size != math.prod(self._chunks):
                raise ValueError(f"chunk {coords}: {chunk.size} bytes decoded, {math.prod(self._chunks)} expected")
            out[outer] = chunk.reshape(self._chunks)[inner]
        return out

    def _scratch(self) -> np.ndarray:
        """This thread's buffer of one decoded chunk: decoding into the same memory every time
        spares a new chunk's worth of pages (and their faults) a chunk."""
        buffer = getattr(self._local, "buffer", None)
        if buffer is None:
            buffer = self._local.buffer = np.empty(math.prod(self._chunks), dtype=np.uint8)
        return buffer


def stored_bytes(source: RasterSource) -> StoredBytes | None:
    """A :class:`StoredBytes` of the source's occupancy when it is a zarr v3 array of uint8 in a
    local folder, on a regular grid, whose codecs are ``bytes`` and at most one of ``zstd``,
    ``blosc`` and ``gzip``; None otherwise (the source is then read through zarr).

    Examples
    --------
    >>> from ibtree.io.rasters import ArraySource
    >>> stored_bytes(ArraySource(np.zeros((4, 4), dtype=np.uint8))) is None
    True
    """
    if not isinstance(source, ZarrSource):
        return None
    try:
        import numcodecs
        import zarr
        from zarr.codecs import BloscCodec, BytesCodec, GzipCodec, ZstdCodec
        from zarr.core.chunk_grids import RegularChunkGrid
        from zarr.storage import LocalStore

        node = zarr.open(store=str(source.path), mode="r")
        array = node if isinstance(node, zarr.Array) else node["occupancy"]
        metadata = array.metadata
        if (
            metadata.zarr_format != 3
            or np.dtype(array.dtype) != np.uint8
            or not isinstance(array.store, LocalStore)
            or not isinstance(metadata.chunk_grid, RegularChunkGrid)
            or getattr(metadata, "storage_transformers", ())
        ):
            return None
        codecs = tuple(metadata.codecs)
        if not codecs or not isinstance(codecs[0], BytesCodec) or len(codecs) > 2:
            return None
        if len(codecs) == 1:
            return StoredBytes(array, lambda data, out: data)
        decoders = {ZstdCodec: numcodecs.Zstd, BloscCodec: numcodecs.Blosc, GzipCodec: numcodecs.GZip}
        codec = decoders.get(type(codecs[1]))
        return None if codec is None else StoredBytes(array, codec().decode)
    except Exception:  # noqa: BLE001 - any surprise in the layout: zarr reads it instead
        return None
