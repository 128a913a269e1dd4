"""ROS 2 messages as CDR bytes (little-endian), written directly: the grid, update and
line-list marker messages :class:`~ibtree.export.bags.GridBagWriter` writes.

rosbags serialises a message from objects of its generated types, and generates (compiles)
the serialisers of a type and every type it holds on first use: some 0.1 s a process for
these three types, and a Python object per point of an outline marker. The bytes here are
rosbags' own (the tests compare them byte for byte): CDR aligns each value to its size,
counted from the end of the 4-byte encapsulation header; a string is its length with the
terminating NUL, as a uint32, then its bytes and the NUL; a sequence its count, then its items.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["grid_cdr", "marker_cdr", "update_cdr"]

_HEADER = b"\x00\x01\x00\x00"  # CDR, little-endian


class _Bytes:
    """CDR bytes being written (the encapsulation header first)."""

    def __init__(self):
        self.parts = [_HEADER]
        self.size = 0  # bytes after the header

    def _put(self, data: bytes, align: int) -> None:
        pad = -self.size % align
        if pad:
            self.parts.append(bytes(pad))
        self.parts.append(data)
        self.size += pad + len(data)

    def fmt(self, code: str, *values) -> None:
        """Values of one struct code (``i``, ``I``, ``f``, ``d``, ``?``), each aligned to its size."""
        self._put(struct.pack(f"<{len(values)}{code}", *values), struct.calcsize(code))

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.fmt("I", len(data))
        self._put(data, 1)

    def sequence(self, items: np.ndarray, align: int) -> None:
        """A sequence of ``len(items)`` items (bytes of ``items``, aligned to ``align``)."""
        self.fmt("I", len(items))
        if len(items):
            self._put(items.tobytes(), align)

    def header(self, stamp, frame_id: str) -> None:
        """``std_msgs/Header``."""
        self.fmt("i", int(stamp[0]))
        self.fmt("I", int(stamp[1]))
        self.string(frame_id)

    def value(self) -> bytes:
        return b"".join(self.parts)


def grid_cdr(stamp, frame_id: str, info, data: np.ndarray) -> bytes:
    """``nav_msgs/OccupancyGrid`` of ``data`` (int8, ``info.height`` x ``info.width``)."""
    out = _Bytes()
    out.header(stamp, frame_id)
    out.fmt("i", int(info.map_load_time[0]))
    out.fmt("I", int(info.map_load_time[1]))
    out.fmt("f", float(info.resolution))
    out.fmt("I", int(info.width), int(info.height))
    out.fmt("d", *(float(v) for v in info.origin))
    out.sequence(np.ascontiguousarray(data, dtype=np.int8).reshape(-1), 1)
    return out.value()


def update_cdr(stamp, frame_id: str, x: int, y: int, data: np.ndarray) -> bytes:
    """``map_msgs/OccupancyGridUpdate`` of ``data`` (int8, height x width) at ``(x, y)``.

    Header (4 bytes), stamp (8), frame id (4 + 4), x, y, width, height (16), count (4), cells:

    >>> raw = update_cdr((1, 2), "map", 3, 4, np.array([[0, -1]], np.int8))
    >>> len(raw), raw[16:20], raw[-2:]
    (42, b'map\\x00', b'\\x00\\xff')
    """
    data = np.ascontiguousarray(data, dtype=np.int8)
    height, width = data.shape
    out = _Bytes()
    out.header(stamp, frame_id)
    out.fmt("i", int(x), int(y))
    out.fmt("I", int(width), int(height))
    out.sequence(data.reshape(-1), 1)
    return out.value()


def marker_cdr(stamp, frame_id: str, namespace: str, kind: int, scale, color, points: np.ndarray) -> bytes:
    """``visualization_msgs/MarkerArray`` of one marker (id 0, action ADD, identity pose, no
    lifetime, no texture or mesh) of type ``kind`` with ``scale`` (3), ``color`` (RGBA) and
    ``points`` (n, 3) float64."""
    out = _Bytes()
    out.fmt("I", 1)  # one marker
    out.header(stamp, frame_id)
    out.string(namespace)
    out.fmt("i", 0, int(kind), 0)
    out.fmt("d", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    out.fmt("d", *(float(v) for v in scale))
    out.fmt("f", *(float(v) for v in color))
    out.fmt("i", 0)
    out.fmt("I", 0)
    out.fmt("?", False)
    out.sequence(np.ascontiguousarray(points, dtype="<f8"), 8)
    out.fmt("I", 0)  # colors
    out.string("")  # texture_resource
    out.header(stamp, frame_id)  # texture: a CompressedImage
    out.string("")
    out.fmt("I", 0)
    out.fmt("I", 0)  # uv_coordinates
    out.string("")  # text
    out.string("")  # mesh_resource
    out.string("")  # mesh_file: filename, data
    out.fmt("I", 0)
    out.fmt("?", False)
    return out.value()
