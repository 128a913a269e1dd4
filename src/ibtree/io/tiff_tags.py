"""The one TIFF tag read before GDAL opens a file: how many samples (bands) a pixel has."""

from __future__ import annotations

__all__ = ["tiff_samples_per_pixel"]

_TIFF_SHORT, _TIFF_LONG = 3, 4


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
    import struct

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
        entries = handle.read(count * entry_size)
    for start in range(0, len(entries) - entry_size + 1, entry_size):
        tag, kind, _count, value = struct.unpack(order + entry_format, entries[start : start + entry_size])
        if tag == 277 and kind in (_TIFF_SHORT, _TIFF_LONG):
            return struct.unpack(
                order + ("H" if kind == _TIFF_SHORT else "I"), value[: 2 if kind == _TIFF_SHORT else 4]
            )[0]
    return None
