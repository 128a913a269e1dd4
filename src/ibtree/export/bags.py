"""ROS bags out: occupancy grids, their updates and leaf outlines, written with ``rosbags``.

:class:`GridBagWriter` writes a ROS 2 bag in mcap storage (which Foxglove and RViz open) or
a ROS 1 ``.bag`` file, all or nothing: messages go to a hidden sibling of the target, which
takes the target's name only when :meth:`GridBagWriter.commit` is called; on any error (or
:meth:`GridBagWriter.abort`) nothing is left behind.

Cell values are written as given: ``int8`` arrays in ROS order (row 0 is the bottom row).
Messages are serialised by rosbags with the small type store of :mod:`ibtree.io.ros_types`
(a bundled store costs about 0.1 s more to import and build), which gives the connections the
definitions and digests of ROS's types. An outline marker's points alone are placed as float64
bytes into rosbags' serialisation of the marker (see :meth:`GridBagWriter.write_outlines`).
"""

from __future__ import annotations

import functools
import os
import shutil
import struct
import uuid
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.bags import GridInfo
from ..io.ros_types import GRID_TYPE, MARKER_ARRAY_TYPE, UPDATE_TYPE, message_store
from .staging import committing, forget_partial, track_partial

__all__ = ["GridBagWriter", "MARKER_ARRAY_TYPE"]

_LINE_LIST = 5
_NAMESPACE = "ibtree_leaves"
_COLOR = (0.25, 0.25, 0.25, 1.0)  # RGBA


class GridBagWriter:
    """Write grid messages to a new bag at ``path`` (a context manager; see the module).

    Parameters
    ----------
    path : path-like
        The bag to create: a ``.bag`` file (ROS 1) or a folder (ROS 2, mcap storage). It must
        not exist.
    ros_version : int, optional
        1 or 2; default: 1 for a ``.bag`` suffix, else 2.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from ibtree.io.bags import open_grid_bag
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny"
    >>> info = GridInfo(resolution=0.5, width=2, height=1, origin=(0, 0, 0, 0, 0, 0, 1))
    >>> with GridBagWriter(path) as writer:
    ...     writer.write_grid("/map", 10, (0, 10), "map", info, np.array([[0, -1]], np.int8))
    >>> with open_grid_bag(path) as bag:
    ...     [(m.kind, m.data.tolist()) for m in bag]
    [('grid', [[0, -1]])]
    """

    def __init__(self, path, *, ros_version: int | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"{self.path}: exists already; a bag is written to a new path")
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path}: its folder {str(self.path.parent)!r} does not exist")
        self.ros_version = ros_version or (1 if self.path.suffix == ".bag" else 2)
        self._staging = self.path.parent / f".{self.path.name}.{uuid.uuid4().hex[:8]}.partial"
        track_partial(self._staging)  # an interrupt deletes it (the CLI ends without unwinding)
        # Only the writer of the bag's format is imported (rosbags.rosbag2 costs some 0.05 s).
        if self.ros_version == 1:
            from rosbags.rosbag1 import Writer

            self._writer = Writer(self._staging)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            self._writer = Writer(self._staging, version=9, storage_plugin=StoragePlugin.MCAP)
        self._store = message_store(self.ros_version)
        # rosbags' serialiser of the version, and the message classes, fetched once.
        if self.ros_version == 1:
            self._serialize = self._store.serialize_ros1
        else:
            self._serialize = functools.partial(self._store.serialize_cdr, little_endian=True)
        self._registered: set[str] = set()
        self._types = self._store.types
        self._connections: dict[str, object] = {}
        self._open = True
        self._writer.open()
        self.counts: dict[str, int] = {}

    def __enter__(self) -> GridBagWriter:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.commit()
        else:
            self.abort()

    # -- messages ------------------------------------------------------------------------------
    def _register(self, msgtype: str) -> dict:
        """The store's classes, with ``msgtype``'s types registered (once per writer)."""
        if msgtype not in self._registered:
            message_store(self.ros_version, msgtype)  # its types registered in self._store
            self._registered.add(msgtype)
        return self._types

    def _connection(self, topic: str, msgtype: str):
        connection = self._connections.get(topic)
        if connection is None:
            self._register(msgtype)
            connection = self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self._store)
        return connection

    def _header(self, stamp, frame_id: str):
        types = self._types
        stamp = types["builtin_interfaces/msg/Time"](sec=int(stamp[0]), nanosec=int(stamp[1]))
        if self.ros_version == 1:
            return types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id)
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def _write(self, topic: str, msgtype: str, timestamp: int, message) -> None:
        """Write a rosbags message (of ``self._store``'s types), or its bytes."""
        connection = self._connection(topic, msgtype)
        raw = message if isinstance(message, (bytes, bytearray)) else self._serialize(message, msgtype)
        self._writer.write(connection, int(timestamp), raw)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def write_grid(self, topic: str, timestamp: int, stamp, frame_id: str, info: GridInfo, data: np.ndarray) -> None:
        """A ``nav_msgs/OccupancyGrid``: ``data`` int8 of shape (height, width), ROS order."""
        types = self._register(GRID_TYPE)
        x, y, z, qx, qy, qz, qw = info.origin
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        time = types["builtin_interfaces/msg/Time"](sec=int(info.map_load_time[0]), nanosec=int(info.map_load_time[1]))
        meta = types["nav_msgs/msg/MapMetaData"](
            map_load_time=time,
            resolution=float(info.resolution),
            width=int(info.width),
            height=int(info.height),
            origin=pose,
        )
        message = types[GRID_TYPE](
            header=self._header(stamp, frame_id), info=meta, data=np.ascontiguousarray(data, dtype=np.int8).reshape(-1)
        )
        self._write(topic, GRID_TYPE, timestamp, message)

    def write_update(self, topic: str, timestamp: int, stamp, frame_id: str, x: int, y: int, data: np.ndarray) -> None:
        """A ``map_msgs/OccupancyGridUpdate`` of the cells ``data`` (height, width) at ``(x, y)``."""
        data = np.ascontiguousarray(data, dtype=np.int8)
        height, width = data.shape
        message = self._register(UPDATE_TYPE)[UPDATE_TYPE](
            header=self._header(stamp, frame_id),
            x=int(x),
            y=int(y),
            width=int(width),
            height=int(height),
            data=data.reshape(-1),
        )
        self._write(topic, UPDATE_TYPE, timestamp, message)

    def write_outlines(
        self, topic: str, timestamp: int, stamp, frame_id: str, segments: np.ndarray, *, width: float, z: float = 0.0
    ) -> None:
        """A ``visualization_msgs/MarkerArray`` with one line list: ``segments`` (n, 4) rows
        ``x0, y0, x1, y1`` in the map frame (metres), lines ``width`` metres wide."""
        ends = np.asarray(segments, dtype=np.float64).reshape(-1, 2)
        types = self._register(MARKER_ARRAY_TYPE)
        point = types["geometry_msgs/msg/Point"]
        header = self._header(stamp, frame_id)
        fields = dict(
            header=header,
            ns=_NAMESPACE,
            id=0,
            type=_LINE_LIST,
            action=0,
            pose=types["geometry_msgs/msg/Pose"](
                position=point(x=0.0, y=0.0, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            scale=types["geometry_msgs/msg/Vector3"](x=float(width), y=0.0, z=0.0),
            color=types["std_msgs/msg/ColorRGBA"](*_COLOR),
            lifetime=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            colors=[],
            text="",
            mesh_resource="",
            mesh_use_embedded_materials=False,
        )
        if self.ros_version == 2:  # ROS 2's marker fields (not in ROS 1's): no texture, no mesh file
            fields.update(
                texture_resource="",
                texture=types["sensor_msgs/msg/CompressedImage"](header=header, format="", data=np.zeros(0, np.uint8)),
                uv_coordinates=[],
                mesh_file=types["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            )
        marker_type = types["visualization_msgs/msg/Marker"]
        # rosbags serialises a sequence of messages item by item (a Point object per end, some
        # 0.3 s a message of 100 000 ends): rosbags serialises the marker without points and with
        # one, which places the points' count (the first byte that differs), and the ends go in
        # there as float64 bytes. The fields after the points align to 4 bytes at most (in
        # ROS 2's CDR; ROS 1 aligns nothing), so the same bytes follow whatever the count.
        empty, one = (
            bytes(
                self._serialize(types[MARKER_ARRAY_TYPE](markers=[marker_type(**fields, points=p)]), MARKER_ARRAY_TYPE)
            )
            for p in ([], [point(x=0.0, y=0.0, z=0.0)])
        )
        at = next(i for i, (u, v) in enumerate(zip(empty, one, strict=False)) if u != v)
        # CDR aligns a float64 to 8 bytes of the body, which follows a 4-byte header.
        count = ends.shape[0]
        pad = 0 if self.ros_version == 1 or not count else (-at) % 8
        start = at + 4 + pad
        tail = memoryview(empty)[at + 4 :]
        # The message built in place: the ends written once, as float64 x, y, z.
        raw = bytearray(start + 24 * count + len(tail))
        raw[:at] = memoryview(empty)[:at]
        struct.pack_into("<I", raw, at, count)
        if count:
            points = np.frombuffer(raw, dtype="<f8", count=3 * count, offset=start).reshape(count, 3)
            points[:, :2] = ends
            points[:, 2] = float(z)
            del points  # the view released before the bytes are handed on
        raw[start + 24 * count :] = tail
        self._write(topic, MARKER_ARRAY_TYPE, timestamp, raw)

    # -- all or nothing ------------------------------------------------------------------------------
    def commit(self) -> None:
        """Finish the bag and give it its name."""
        if not self._open:
            return
        self._open = False
        try:
            self._writer.close()
        except BaseException:
            _remove(self._staging)
            forget_partial(self._staging)
            raise
        with committing():
            self._give_name()
            forget_partial(self._staging)

    def _give_name(self) -> None:
        if self.ros_version == 2:
            # The storage file is named after the folder: rename it with the folder.
            for name in os.listdir(self._staging):
                if name.startswith(self._staging.name) and not name.endswith(".yaml"):
                    os.replace(self._staging / name, self._staging / (self.path.name + name[len(self._staging.name) :]))
            metadata = self._staging / "metadata.yaml"
            metadata.write_text(metadata.read_text().replace(self._staging.name, self.path.name))
        os.replace(self._staging, self.path)

    def abort(self) -> None:
        """Drop everything written (nothing is left at ``path`` or beside it)."""
        if not self._open:
            return
        self._open = False
        try:
            self._writer.close()
        except BaseException:  # noqa: BLE001 - dropped anyway
            pass
        _remove(self._staging)
        forget_partial(self._staging)


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists():
        path.unlink()
