"""The few TIFF tags read before (or beside) GDAL: how many samples (bands) a pixel has, and
which blocks of the first image are stored at all (a sparse TIFF leaves blocks out)."""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["tiff_block_byte_counts", "tiff_samples_per_pixel"]

_TIFF_SHORT, _TIFF_LONG, _TIFF_LONG8 = 3, 4, 16
_TYPE_SIZES = {_TIFF_SHORT: 2, _TIFF_LONG: 4, _TIFF_LONG8: 8}
_TYPE_CODES = {_TIFF_SHORT: "u2", _TIFF_LONG: "u4", _TIFF_LONG8: "u8"}
_WIDTH, _LENGTH, _SAMPLES, _ROWS_PER_STRIP, _STRIP_COUNTS, _PLANAR = 256, 257, 277, 278, 279, 284
_TILE_WIDTH, _TILE_LENGTH, _TILE_COUNTS = 322, 323, 325


def _first_directory(path):
    """``(order, entries)`` of the first image directory: entries ``{tag: (type, count,
    value field bytes, offset size)}``; None when the file is not a TIFF this walk reads."""
    with open(path, "rb") as handle:
        head = handle.read(16)
        order = {b"II": "<", b"MM": ">"}.get(head[:2])
        if order is None or len(head) < 8:
            return None
        version = struct.unpack(order + "H", head[2:4])[0]
        if version == 42:
            offset, count_format, entry_format = struct.unpack(order + "I", head[4:8])[0], "H", "HHI4s"
        elif version == 43 and len(head) >= 16:
            offset, count_format, entry_format = struct.unpack(order + "Q", head[8:16])[0], "Q", "HHQ8s"
        else:
            return None
        handle.seek(offset)
        raw = handle.read(struct.calcsize(count_format))
        if len(raw) < struct.calcsize(count_format):
            return None
        entry_size = struct.calcsize(order + entry_format)
        count = min(struct.unpack(order + count_format, raw)[0], 4096)  # TIFF tags are far fewer
        data = handle.read(count * entry_size)
    entries = {}
    for start in range(0, len(data) - entry_size + 1, entry_size):
        tag, kind, number, value = struct.unpack(order + entry_format, data[start : start + entry_size])
        entries.setdefault(tag, (kind, number, value))
    return order, entries


def _scalar(order, entries, tag):
    kind, _number, value = entries.get(tag, (None, 0, b""))
    if kind not in _TYPE_SIZES:
        return None
    return int(np.frombuffer(value[: _TYPE_SIZES[kind]], dtype=order + _TYPE_CODES[kind])[0])


def tiff_samples_per_pixel(path) -> int | None:
    """The SamplesPerPixel tag of a TIFF's first directory, read without GDAL; None when the
    file is not a TIFF this simple walk understands (GDAL then decides).

    >>> import tempfile, os, struct
    >>> folder = tempfile.mkdtemp()
    >>> entry = struct.pack("<HHIHH", 277, 3, 1, 65535, 0)   # SamplesPerPixel = 65535
    >>> with open(os.path.join(folder, "m.tif"), "wb") as handle:
    ...     _ = handle.write(b"II*\\x00" + struct.pack("<IH", 8, 1) + entry + struct.pack("<I", 0))
    >>> tiff_samples_per_pixel(os.path.join(folder, "m.tif"))
    65535
    """
    directory = _first_directory(path)
    if directory is None:
        return None
    order, entries = directory
    kind = entries.get(_SAMPLES, (None,))[0]
    return _scalar(order, entries, _SAMPLES) if kind in (_TIFF_SHORT, _TIFF_LONG) else None


def tiff_block_byte_counts(path) -> tuple[tuple[int, int], np.ndarray] | None:
    """The block shape of band 1 of a TIFF's first image and every block's stored byte count.

    Returns
    -------
    ((rows, columns), counts) or None
        ``counts`` of shape (block rows, block columns), int64: 0 for a block the file leaves
        out (GDAL reads it as the nodata value, or 0). None when the file is not a TIFF this
        walk reads, or its tags disagree with its size.

    Examples
    --------
    A 4 x 4 image in two strips of two rows, the first left out (byte count 0):

    >>> import tempfile, os, struct
    >>> tags = [(256, 4), (257, 4), (278, 2)]  # width, length, rows per strip
    >>> entries = b"".join(struct.pack("<HHIHH", tag, 3, 1, value, 0) for tag, value in tags)
    >>> entries += struct.pack("<HHIHH", 279, 3, 2, 0, 8)  # strip byte counts 0 and 8
    >>> path = os.path.join(tempfile.mkdtemp(), "m.tif")
    >>> with open(path, "wb") as handle:
    ...     _ = handle.write(b"II*\\x00" + struct.pack("<IH", 8, 4) + entries + struct.pack("<I", 0))
    >>> shape, counts = tiff_block_byte_counts(path)
    >>> shape, counts.tolist()
    ((2, 4), [[0], [8]])
    """
    directory = _first_directory(path)
    if directory is None:
        return None
    order, entries = directory
    width, height = _scalar(order, entries, _WIDTH), _scalar(order, entries, _LENGTH)
    if not width or not height:
        return None
    if _TILE_COUNTS in entries:
        block = (_scalar(order, entries, _TILE_LENGTH), _scalar(order, entries, _TILE_WIDTH))
        tag = _TILE_COUNTS
    else:
        rows = _scalar(order, entries, _ROWS_PER_STRIP) or height
        block, tag = (min(rows, height), width), _STRIP_COUNTS
    if tag not in entries or not block[0] or not block[1]:
        return None
    grid = (-(-height // block[0]), -(-width // block[1]))
    kind, number, value = entries[tag]
    blocks = grid[0] * grid[1]
    planar = _scalar(order, entries, _PLANAR) or 1
    samples = _scalar(order, entries, _SAMPLES) or 1
    if kind not in _TYPE_SIZES or number not in (blocks, blocks * (samples if planar == 2 else 1)):
        return None
    size = _TYPE_SIZES[kind]
    dtype = np.dtype(order + _TYPE_CODES[kind])
    if number * size <= len(value):  # the counts fit in the entry itself
        counts = np.frombuffer(value[: number * size], dtype=dtype)
    else:
        offset = int(np.frombuffer(value, dtype=order + ("u4" if len(value) == 4 else "u8"))[0])
        with open(path, "rb") as handle:
            handle.seek(0, 2)
            if offset + blocks * size > handle.tell():
                return None
            handle.seek(offset)
            counts = np.frombuffer(handle.read(blocks * size), dtype=dtype)
    return block, counts[:blocks].astype(np.int64).reshape(grid)
