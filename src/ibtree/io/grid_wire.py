"""The wire formats of grid messages, read and written with numpy and ``struct``.

rosbags decodes a message into objects built from a type store, and building a store of
ROS 1 Noetic or ROS 2 Humble defines some 300 classes: about half a second a process (a
fifth of an ``ibtree stream`` run over a thousand messages). The two message types that
``ibtree stream`` reads, and the three that it writes, have short fixed layouts, so this
module reads and writes their bytes directly:

* :func:`decode_ros1` and :func:`decode_cdr` read ``nav_msgs/OccupancyGrid`` and
  ``map_msgs/OccupancyGridUpdate`` from ROS 1 bytes and from CDR (ROS 2, little endian),
  the cells as a read-only int8 view of the bytes (no copy);
* :func:`encode_grid`, :func:`encode_update` and :func:`encode_line_list` write CDR bytes
  of those two and of a ``visualization_msgs/MarkerArray`` of one line list, equal byte for
  byte to what rosbags' ``serialize_cdr`` writes for the same message;
* :func:`ros2_definition` gives the ROS 2 message definitions and type hashes a bag
  records for them (those of rosbags' Humble store), and :data:`ROS1_MD5` and
  :data:`ROS2_HASHES` the digests of the standard types, by which a reader tells a bag of
  ROS's own types (decoded here) from one whose types are defined otherwise.

Layouts. ROS 1 packs fields with no padding; a string or array is a uint32 count and its
bytes. CDR starts with a 4-byte encapsulation header (``00 01`` for little endian) and
aligns each field to its size (from the end of that header); a string's count includes its
closing NUL.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

__all__ = [
    "GRID_TYPE",
    "MARKER_ARRAY_TYPE",
    "ROS1_MD5",
    "ROS2_HASHES",
    "UPDATE_TYPE",
    "WireMessage",
    "decode_cdr",
    "decode_ros1",
    "encode_grid",
    "encode_line_list",
    "encode_update",
    "ros2_definition",
]

GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
UPDATE_TYPE = "map_msgs/msg/OccupancyGridUpdate"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"

#: ROS 1 MD5 sums of the grid types (as bags record them; the tests check them with rosbags).
ROS1_MD5 = {
    GRID_TYPE: "3381f2d731d4076ec5c71b0759edbe4e",
    UPDATE_TYPE: "b295be292b335c34718bd939deebe1c9",
}
#: ROS 2 type hashes (RIHS01) of the types read and written.
ROS2_HASHES = {
    GRID_TYPE: "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7",
    UPDATE_TYPE: "RIHS01_c4095b0be2e4363f8978a1570e0293ee093436f1e1c61d99b48502ac317025e8",
    MARKER_ARRAY_TYPE: "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
}

#: ROS 2 (Humble) ``.msg`` texts of the written types and every type they hold.
_MSG = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data",
    "nav_msgs/MapMetaData": (
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n"
        "geometry_msgs/Pose origin"
    ),
    "map_msgs/OccupancyGridUpdate": (
        "std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\nint8[] data"
    ),
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data",
    "visualization_msgs/MarkerArray": "visualization_msgs/Marker[] markers",
    "visualization_msgs/Marker": "\n".join(
        [
            f"int32 {name}={value}"
            for name, value in (
                ("ARROW", 0),
                ("CUBE", 1),
                ("SPHERE", 2),
                ("CYLINDER", 3),
                ("LINE_STRIP", 4),
                ("LINE_LIST", 5),
                ("CUBE_LIST", 6),
                ("SPHERE_LIST", 7),
                ("POINTS", 8),
                ("TEXT_VIEW_FACING", 9),
                ("MESH_RESOURCE", 10),
                ("TRIANGLE_LIST", 11),
                ("ADD", 0),
                ("MODIFY", 0),
                ("DELETE", 2),
                ("DELETEALL", 3),
            )
        ]
        + [
            "std_msgs/Header header",
            "string ns",
            "int32 id",
            "int32 type",
            "int32 action",
            "geometry_msgs/Pose pose",
            "geometry_msgs/Vector3 scale",
            "std_msgs/ColorRGBA color",
            "builtin_interfaces/Duration lifetime",
            "bool frame_locked",
            "geometry_msgs/Point[] points",
            "std_msgs/ColorRGBA[] colors",
            "string texture_resource",
            "sensor_msgs/CompressedImage texture",
            "visualization_msgs/UVCoordinate[] uv_coordinates",
            "string text",
            "string mesh_resource",
            "visualization_msgs/MeshFile mesh_file",
            "bool mesh_use_embedded_materials",
        ]
    ),
}
_RULE = "=" * 80


def ros2_definition(msgtype: str) -> tuple[str, str]:
    """The ROS 2 message definition (``ros2msg``: the type's text, then each type it holds,
    depth first, once) and the RIHS01 hash of a written type, as a bag's connection records
    them.

    >>> text, digest = ros2_definition(UPDATE_TYPE)
    >>> text.splitlines()[:2], digest[:7]
    (['std_msgs/Header header', 'int32 x'], 'RIHS01_')
    """
    root = msgtype.replace("/msg/", "/")
    order: list[str] = []

    def visit(name: str) -> None:
        for line in _MSG[name].splitlines():
            kind = line.split(" ", 1)[0].split("[", 1)[0]
            if "/" in kind and kind not in order:
                order.append(kind)
                visit(kind)

    visit(root)
    parts = [_MSG[root]] + [f"{_RULE}\nMSG: {name}\n{_MSG[name]}" for name in order]
    return "\n".join(parts) + "\n", ROS2_HASHES[msgtype]


# -- reading -----------------------------------------------------------------------------------
class WireMessage(NamedTuple):
    """The fields of a grid or update message that a reader uses.

    ``origin`` is ``x, y, z, qx, qy, qz, qw`` and ``map_load_time`` ``(sec, nanosec)`` (a
    grid's; an update's are empty); ``x, y`` the update's corner (0 for a grid); ``data``
    the cells, int8 of shape (width * height,) (a read-only view of the message's bytes).
    """

    stamp: tuple[int, int]
    frame_id: str
    resolution: float
    origin: tuple[float, ...]
    map_load_time: tuple[int, int]
    x: int
    y: int
    width: int
    height: int
    data: np.ndarray


def _string(buffer, at: int, count: int, terminated: bool) -> str:
    if count < int(terminated) or at + count > len(buffer):
        raise ValueError(f"a string of {count} bytes at byte {at} of a {len(buffer)}-byte message")
    return bytes(buffer[at : at + count - int(terminated)]).decode()


def _cells(buffer, at: int) -> np.ndarray:
    (count,) = struct.unpack_from("<I", buffer, at)
    at += 4
    if at + count > len(buffer):
        raise ValueError(f"{count} cell values at byte {at} of a {len(buffer)}-byte message")
    return np.frombuffer(buffer, dtype=np.int8, count=count, offset=at)


def decode_ros1(raw, msgtype: str) -> WireMessage:
    """A grid or update message from its ROS 1 bytes (``struct.error`` or ``ValueError``
    when they are too short or hold a malformed string).

    >>> raw = struct.pack("<IiII", 0, 5, 6, 3) + b"map" + struct.pack("<iiIII", 1, 2, 2, 1, 2) + bytes([0, 100])
    >>> message = decode_ros1(raw, UPDATE_TYPE)
    >>> message.stamp, message.frame_id, (message.x, message.y), message.data.tolist()
    ((5, 6), 'map', (1, 2), [0, 100])
    """
    buffer = memoryview(raw).cast("B")
    _, sec, nanosec, count = struct.unpack_from("<IiII", buffer, 0)
    frame_id = _string(buffer, 16, count, False)
    at = 16 + count
    if msgtype == GRID_TYPE:
        load_sec, load_nanosec, resolution, width, height = struct.unpack_from("<iIfII", buffer, at)
        origin = struct.unpack_from("<7d", buffer, at + 20)
        data = _cells(buffer, at + 76)
        return WireMessage(
            (sec, nanosec), frame_id, resolution, origin, (load_sec, load_nanosec), 0, 0, width, height, data
        )
    x, y, width, height = struct.unpack_from("<iiII", buffer, at)
    return WireMessage((sec, nanosec), frame_id, 0.0, (), (), x, y, width, height, _cells(buffer, at + 16))


def _aligned(at: int, size: int) -> int:
    """``at`` (an offset in a CDR message) moved up to a multiple of ``size`` past the header."""
    return 4 + (at - 4 + size - 1) // size * size


def decode_cdr(raw, msgtype: str) -> WireMessage | None:
    """A grid or update message from its CDR bytes; None for a big-endian message (which the
    reader leaves to rosbags).

    >>> raw = encode_update((5, 6), "map", 1, 2, np.array([[0, 100]], np.int8))
    >>> message = decode_cdr(raw, UPDATE_TYPE)
    >>> message.stamp, message.frame_id, (message.x, message.y, message.width), message.data.tolist()
    ((5, 6), 'map', (1, 2, 2), [0, 100])
    """
    buffer = memoryview(raw).cast("B")
    if len(buffer) < 4 or buffer[0] != 0 or buffer[1] not in (0, 1):
        raise ValueError("not a CDR message (its encapsulation header)")
    if buffer[1] == 0:
        return None
    sec, nanosec, count = struct.unpack_from("<iII", buffer, 4)
    frame_id = _string(buffer, 16, count, True)
    at = _aligned(16 + count, 4)
    if msgtype == GRID_TYPE:
        load_sec, load_nanosec, resolution, width, height = struct.unpack_from("<iIfII", buffer, at)
        at = _aligned(at + 20, 8)
        origin = struct.unpack_from("<7d", buffer, at)
        data = _cells(buffer, at + 56)
        return WireMessage(
            (sec, nanosec), frame_id, resolution, origin, (load_sec, load_nanosec), 0, 0, width, height, data
        )
    x, y, width, height = struct.unpack_from("<iiII", buffer, at)
    return WireMessage((sec, nanosec), frame_id, 0.0, (), (), x, y, width, height, _cells(buffer, at + 16))


# -- writing -----------------------------------------------------------------------------------
class _Cdr:
    """A little-endian CDR message being written."""

    def __init__(self):
        self.out = bytearray(b"\x00\x01\x00\x00")

    def put(self, fmt: str, size: int, *values) -> None:
        """Values packed by ``struct`` format ``fmt`` after aligning to ``size`` bytes."""
        self.out += bytes((-(len(self.out) - 4)) % size)
        self.out += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode()
        self.put("I", 4, len(data) + 1)
        self.out += data + b"\x00"

    def octets(self, data: np.ndarray) -> None:
        """A sequence of int8 or uint8 (``data`` any shape, C order)."""
        self.put("I", 4, data.size)
        self.out += np.ascontiguousarray(data).tobytes()

    def header(self, stamp, frame_id: str) -> None:
        self.put("iI", 4, int(stamp[0]), int(stamp[1]))
        self.string(frame_id)


def encode_grid(stamp, frame_id: str, resolution, origin, map_load_time, data: np.ndarray) -> bytes:
    """CDR bytes of a ``nav_msgs/OccupancyGrid``: ``data`` int8 of shape (height, width), ROS
    order; ``origin`` ``x, y, z, qx, qy, qz, qw``; ``map_load_time`` ``(sec, nanosec)``.

    >>> raw = encode_grid((1, 2), "map", 0.5, (0, 0, 0, 0, 0, 0, 1), (0, 0), np.zeros((2, 3), np.int8))
    >>> message = decode_cdr(raw, GRID_TYPE)
    >>> message.width, message.height, message.resolution, message.origin[-1]
    (3, 2, 0.5, 1.0)
    """
    data = np.asarray(data, dtype=np.int8)
    height, width = data.shape
    cdr = _Cdr()
    cdr.header(stamp, frame_id)
    cdr.put("iIfII", 4, int(map_load_time[0]), int(map_load_time[1]), float(resolution), width, height)
    cdr.put("7d", 8, *(float(v) for v in origin))
    cdr.octets(data)
    return bytes(cdr.out)


def encode_update(stamp, frame_id: str, x: int, y: int, data: np.ndarray) -> bytes:
    """CDR bytes of a ``map_msgs/OccupancyGridUpdate`` of the cells ``data`` (height, width;
    ROS order) at ``(x, y)``."""
    data = np.asarray(data, dtype=np.int8)
    height, width = data.shape
    cdr = _Cdr()
    cdr.header(stamp, frame_id)
    cdr.put("iiII", 4, int(x), int(y), width, height)
    cdr.octets(data)
    return bytes(cdr.out)


def encode_line_list(stamp, frame_id: str, points: np.ndarray, *, width: float, namespace: str) -> bytes:
    """CDR bytes of a ``visualization_msgs/MarkerArray`` (Humble) holding one grey
    ``LINE_LIST`` marker (id 0, action ADD, identity pose) through ``points`` (n, 3) metres.
    The points go in as one float64 array (a CDR sequence of points is its uint32 count,
    padding to 8 bytes, then x, y, z of each)."""
    points = np.ascontiguousarray(points, dtype="<f8").reshape(-1, 3)
    cdr = _Cdr()
    cdr.put("I", 4, 1)
    cdr.header(stamp, frame_id)
    cdr.string(namespace)
    cdr.put("iii", 4, 0, 5, 0)
    cdr.put("7d", 8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    cdr.put("3d", 8, float(width), 0.0, 0.0)
    cdr.put("4f", 4, 0.25, 0.25, 0.25, 1.0)
    cdr.put("iI?", 4, 0, 0, False)
    cdr.put("I", 4, points.shape[0])
    if points.shape[0]:
        cdr.put("", 8)
        cdr.out += points.tobytes()
    cdr.put("I", 4, 0)  # colors
    cdr.string("")  # texture_resource
    cdr.header(stamp, frame_id)  # texture: an empty compressed image
    cdr.string("")
    cdr.put("I", 4, 0)
    cdr.put("I", 4, 0)  # uv_coordinates
    cdr.string("")  # text
    cdr.string("")  # mesh_resource
    cdr.string("")  # mesh_file: no file
    cdr.put("I", 4, 0)
    cdr.put("?", 1, False)  # mesh_use_embedded_materials
    return bytes(cdr.out)
