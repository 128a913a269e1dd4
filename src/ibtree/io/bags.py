"""ROS bags in: occupancy grids and their updates, from ROS 1 ``.bag`` files and ROS 2 bags
(sqlite3 or mcap storage), read with the ``rosbags`` library (the ``bags`` extra).

Two message types are read, each on its own topic: ``nav_msgs/OccupancyGrid`` (a whole map)
and ``map_msgs/OccupancyGridUpdate`` (a rectangle of cells of the last map, as nav2 costmaps
publish). Everything else in the bag is skipped and counted. Cell values are kept as the
messages hold them: ``int8`` in ROS order (row 0 is the bottom row of the map, ``y = 0``),
``-1`` unknown and ``0 .. 100`` the occupancy probability in percent; see
:mod:`ibtree.live.grids` for what they mean to a search.

Messages of ROS's own grid types (the digest their connection records is ROS's) are
decoded by rosbags with the small type store of :mod:`ibtree.io.ros_types` (a bundled store
costs about 0.1 s more to import and build). Other definitions of those type names are decoded by
rosbags from the definitions the bag carries. rosbags' bundled type stores lack
``map_msgs/OccupancyGridUpdate``; :func:`typestore` registers it from its message definition
(:data:`UPDATE_MSGDEF`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .ros_types import GRID_TYPE, UPDATE_TYPE, digest, message_store

__all__ = [
    "GRID_TYPE",
    "UPDATE_TYPE",
    "UPDATE_MSGDEF",
    "GridInfo",
    "GridMessage",
    "GridBag",
    "open_grid_bag",
    "typestore",
]

#: The message definition of ``map_msgs/OccupancyGridUpdate`` (the same in ROS 1 and ROS 2).
UPDATE_MSGDEF = """std_msgs/Header header
int32 x
int32 y
uint32 width
uint32 height
int8[] data
"""


def typestore(ros_version: int = 2):
    """rosbags' type store of ROS 1 Noetic or ROS 2 Humble with ``map_msgs/OccupancyGridUpdate``.

    >>> store = typestore(2)
    >>> sorted(store.types[UPDATE_TYPE].__dataclass_fields__)[:3]
    ['__msgtype__', 'data', 'header']
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(UPDATE_MSGDEF, UPDATE_TYPE))
    return store


@dataclass(frozen=True)
class GridInfo:
    """``nav_msgs/MapMetaData``: the geometry of a grid.

    Attributes
    ----------
    resolution : float
        Metres per cell.
    width, height : int
        Cells along x (columns) and y (rows).
    origin : tuple of 7 floats
        The pose of cell (0, 0)'s corner: position ``x, y, z`` and orientation quaternion
        ``qx, qy, qz, qw``.
    map_load_time : tuple of 2 ints
        ``(sec, nanosec)``.
    """

    resolution: float
    width: int
    height: int
    origin: tuple[float, ...]
    map_load_time: tuple[int, int] = (0, 0)

    @property
    def geometry(self) -> tuple:
        """What makes two grids the same grid: size, resolution, origin."""
        return (self.width, self.height, self.resolution, self.origin)


@dataclass(frozen=True, eq=False)
class GridMessage:
    """One grid or update message of a bag.

    Attributes
    ----------
    kind : str
        ``"grid"`` (``nav_msgs/OccupancyGrid``) or ``"update"`` (``map_msgs/OccupancyGridUpdate``).
    topic : str
    timestamp : int
        The bag's receive time, nanoseconds.
    stamp : tuple of 2 ints
        The header stamp ``(sec, nanosec)``.
    frame_id : str
    info : GridInfo or None
        The grid's geometry (grids only).
    x, y : int
        The update's lower-left cell (0, 0 for a grid).
    data : ndarray of int8, shape (height, width)
        Cell values in ROS order: row 0 is the bottom row (``y`` = 0 ... of the update); for
        bags of ROS's own types a read-only view of the message's bytes.
    """

    kind: str
    topic: str
    timestamp: int
    stamp: tuple[int, int]
    frame_id: str
    info: GridInfo | None
    x: int
    y: int
    data: np.ndarray


class GridBag:
    """An open bag, read message by message (use :func:`open_grid_bag`, as a context manager).

    Attributes
    ----------
    path : Path
    ros_version : int
        1 or 2.
    total : int
        Messages that will be read (grids on the grid topic, updates on the updates topic).
    skipped : Counter
        ``(topic, type) -> count`` of the other messages, which are not read.
    """

    def __init__(self, path, topic: str, updates_topic: str | None):
        self.path = Path(path)
        self.ros_version = 1 if self.path.suffix == ".bag" else 2
        try:
            # Only the reader of the bag's format (rosbags.highlevel costs 0.1 s more to import).
            if self.ros_version == 1:
                from rosbags.rosbag1 import Reader
            else:
                from rosbags.rosbag2 import Reader
        except ImportError:  # pragma: no cover - the bags extra
            raise InputError("reading ROS bags needs the rosbags package (pip install 'ibtree[bags]')") from None
        if not self.path.exists():
            raise InputError(f"{self.path}: no such bag")
        self._wanted = {topic: GRID_TYPE}
        if updates_topic:
            self._wanted[updates_topic] = UPDATE_TYPE
        self._reader = None
        try:
            # The bag's own reader, and the grid messages decoded with a store of only their
            # types: rosbags' AnyReader builds a type store, and generates its decoders, on
            # every open (0.1 to 0.3 s), and a bundled store costs about 0.15 s. AnyReader stays
            # the reader of bags whose grid types are defined otherwise than in ROS (their
            # digests differ).
            self._reader = Reader(self.path)
            self._reader.open()
            if all(_standard(connection, self.ros_version) for connection in self._reader.connections):
                store = message_store(self.ros_version, GRID_TYPE, UPDATE_TYPE)
                self._decode = store.deserialize_ros1 if self.ros_version == 1 else store.deserialize_cdr
            else:
                from rosbags.highlevel import AnyReader

                self._reader.close()
                self._reader = AnyReader([self.path], default_typestore=typestore(self.ros_version))
                self._reader.open()
                self._decode = self._reader.deserialize
        except Exception as error:  # noqa: BLE001 - any failure of a foreign file is bad input
            self.close()
            raise InputError(f"{self.path}: not a readable ROS bag ({_first_line(error)})") from None
        self._connections = []
        self.skipped: Counter = Counter()
        for connection in self._reader.connections:
            if self._wanted.get(connection.topic) == connection.msgtype:
                self._connections.append(connection)
            else:
                self.skipped[(connection.topic, connection.msgtype)] += int(connection.msgcount)
        self.total = sum(int(c.msgcount) for c in self._connections)
        if not any(c.topic == topic for c in self._connections):
            # The bag's own names, escaped: a name holding a line break must not break the message.
            topics = (
                ", ".join(sorted(_printable(f"{c.topic} ({c.msgtype})") for c in self._reader.connections)) or "none"
            )
            self.close()
            raise InputError(f"{self.path}: no {GRID_TYPE} messages on {topic} (topics: {topics})")

    def __enter__(self) -> GridBag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._reader is not None:
            try:
                self._reader.close()
            except Exception:  # noqa: BLE001 - closing a broken file: nothing more to say
                pass
            self._reader = None

    def __iter__(self):
        count = 0
        try:
            for connection, timestamp, raw in self._reader.messages(connections=self._connections):
                message = self._decode(raw, connection.msgtype)
                count += 1
                yield _grid_message(message, connection.topic, connection.msgtype, int(timestamp), self.path, count)
        except InputError:
            raise
        except Exception as error:  # noqa: BLE001 - a truncated or corrupt file
            raise InputError(
                f"{self.path}: truncated or corrupt bag after {count} messages ({_first_line(error)})"
            ) from None


def _standard(connection, ros_version: int) -> bool:
    """Whether a grid or update connection's type is ROS's own (its digest, when the bag
    records one, is that of ROS's definition); other types are not decoded."""
    if connection.msgtype not in (GRID_TYPE, UPDATE_TYPE) or not connection.digest:
        return True
    return connection.digest == digest(ros_version, connection.msgtype)


def open_grid_bag(path, *, topic: str = "/map", updates_topic: str | None = "/map_updates") -> GridBag:
    """Open a bag to read its occupancy grids (on ``topic``) and updates (on ``updates_topic``).

    Parameters
    ----------
    path : path-like
        A ROS 1 ``.bag`` file or a ROS 2 bag (its folder, sqlite3 or mcap storage).
    topic, updates_topic : str
        Topics of ``nav_msgs/OccupancyGrid`` and ``map_msgs/OccupancyGridUpdate`` messages.

    Returns
    -------
    GridBag
        Iterate it for :class:`GridMessage` objects in bag order.

    Raises
    ------
    InputError
        The path is missing, not a bag, has no grids on ``topic``, or (while reading) is
        truncated or holds a malformed message.
    """
    return GridBag(path, topic, updates_topic)


def _grid_message(message, topic: str, msgtype: str, timestamp: int, path: Path, index: int) -> GridMessage:
    """The grid or update of a message decoded by rosbags, checked."""
    header = message.header
    data = message.data
    if not (isinstance(data, np.ndarray) and data.dtype == np.int8):
        data = np.asarray(data).astype(np.int8)
    data = data.reshape(-1)
    if msgtype == GRID_TYPE:
        info = message.info
        position, orientation = info.origin.position, info.origin.orientation
        grid_info = GridInfo(
            resolution=float(info.resolution),
            width=int(info.width),
            height=int(info.height),
            origin=(
                float(position.x),
                float(position.y),
                float(position.z),
                float(orientation.x),
                float(orientation.y),
                float(orientation.z),
                float(orientation.w),
            ),
            map_load_time=(int(info.map_load_time.sec), int(info.map_load_time.nanosec)),
        )
        width, height, x, y = grid_info.width, grid_info.height, 0, 0
        if not (width > 0 and height > 0):
            raise InputError(f"{_where(path, index, topic)}: an empty grid ({width} x {height} cells)")
        if not (np.isfinite(grid_info.resolution) and grid_info.resolution > 0):
            raise InputError(f"{_where(path, index, topic)}: resolution {grid_info.resolution!r} is not a length > 0")
        kind = "grid"
    else:
        grid_info = None
        width, height, x, y = int(message.width), int(message.height), int(message.x), int(message.y)
        kind = "update"
    if data.size != width * height:
        raise InputError(f"{_where(path, index, topic)}: {data.size} cell values for {width} x {height} cells")
    # Two reductions tell whether any value is bad (most messages are small: a call counts).
    if data.size and (data.min() < -1 or data.max() > 100):
        bad = (data < -1) | (data > 100)
        first = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{_where(path, index, topic)}: cell value {int(data[first])} at index {first} "
            "is neither -1 (unknown) nor 0..100"
        )
    return GridMessage(
        kind=kind,
        topic=topic,
        timestamp=timestamp,
        stamp=(int(header.stamp.sec), int(header.stamp.nanosec)),
        frame_id=str(header.frame_id),
        info=grid_info,
        x=x,
        y=y,
        data=data.reshape(height, width),
    )


def _where(path: Path, index: int, topic: str) -> str:
    return f"{path}: message {index} on {topic}"


def _printable(text: str) -> str:
    """``text`` with its control characters escaped (``\\n`` for a line break)."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
