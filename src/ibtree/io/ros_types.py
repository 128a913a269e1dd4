"""The ROS message types that ibtree reads and writes, in a small rosbags type store.

rosbags (de)serialises messages with a type store, and its bundled stores of ROS 1 Noetic
and ROS 2 Humble define some 300 classes: importing and building one costs about 0.15 s a
process, this store of a dozen types about 0.05 s (then rosbags generates the serialisers of
each type used, the same with either store). :func:`message_store` gives
instead rosbags' empty store with only the types asked for registered in it --
``nav_msgs/OccupancyGrid``, ``map_msgs/OccupancyGridUpdate`` and
``visualization_msgs/MarkerArray``, with the types they hold -- once per process and ROS
version. They are registered from :data:`DEFINITIONS`, the message definitions that
rosbags' bundled stores give these types (``Typestore.generate_msgdef``; the tests check
the texts, the field definitions and the digests against those stores), so a bag written
with this store records the definitions and hashes of ROS's types, and a message is read
and written by rosbags' own serialisers (``deserialize_cdr``, ``serialize_ros1``, ...).

``map_msgs/OccupancyGridUpdate`` is not in rosbags' bundled stores; its definition is that
of ROS (the same in ROS 1 and ROS 2), with ``std_msgs/Header`` as the store of each version
defines it.
"""

from __future__ import annotations

import functools
import threading

__all__ = ["DEFINITIONS", "GRID_TYPE", "MARKER_ARRAY_TYPE", "UPDATE_TYPE", "digest", "message_store"]

GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
UPDATE_TYPE = "map_msgs/msg/OccupancyGridUpdate"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"

_RULE = "=" * 80

#: The ``.msg`` text of each type the three types hold, the same in ROS 1 and ROS 2 ...
_SHARED = {
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
}

#: ... and those that differ: ROS 1 has the ``time`` and ``duration`` built-ins and a ``seq``
#: in its header; ROS 2 stamps with ``builtin_interfaces`` and gave the marker textures and
#: mesh files.
_MAP_INFO = "float32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n"
_VERSIONED = {
    (1, "std_msgs/Header"): "uint32 seq\ntime stamp\nstring frame_id\n",
    (2, "std_msgs/Header"): "builtin_interfaces/Time stamp\nstring frame_id\n",
    (1, "nav_msgs/MapMetaData"): "time map_load_time\n" + _MAP_INFO,
    (2, "nav_msgs/MapMetaData"): "builtin_interfaces/Time map_load_time\n" + _MAP_INFO,
}

#: The marker's constants, typed ``uint8`` in ROS 1 and ``int32`` in ROS 2.
_MARKER_CONSTANTS = (
    ("ARROW", 0), ("CUBE", 1), ("SPHERE", 2), ("CYLINDER", 3), ("LINE_STRIP", 4), ("LINE_LIST", 5),
    ("CUBE_LIST", 6), ("SPHERE_LIST", 7), ("POINTS", 8), ("TEXT_VIEW_FACING", 9),
    ("MESH_RESOURCE", 10), ("TRIANGLE_LIST", 11), ("ADD", 0), ("MODIFY", 0), ("DELETE", 2),
    ("DELETEALL", 3),
)  # fmt: skip
_MARKER_HEAD = """\
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
"""
_VERSIONED[(1, "visualization_msgs/Marker")] = (
    "".join(f"uint8 {name}={value}\n" for name, value in _MARKER_CONSTANTS)
    + _MARKER_HEAD
    + """\
duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string text
string mesh_resource
bool mesh_use_embedded_materials
"""
)
_VERSIONED[(2, "visualization_msgs/Marker")] = (
    "".join(f"int32 {name}={value}\n" for name, value in _MARKER_CONSTANTS)
    + _MARKER_HEAD
    + """\
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
visualization_msgs/UVCoordinate[] uv_coordinates
string text
string mesh_resource
visualization_msgs/MeshFile mesh_file
bool mesh_use_embedded_materials
"""
)

_POSE = ("geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion")
_STAMP = ("std_msgs/Header", "builtin_interfaces/Time")  # ROS 2's header holds a time type

#: Each type's own fields, and per ROS version the types it holds, depth first and once each.
_LAYOUTS = {
    GRID_TYPE: (
        "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
        {
            1: ("std_msgs/Header", "nav_msgs/MapMetaData", *_POSE),
            2: (*_STAMP, "nav_msgs/MapMetaData", *_POSE),
        },
    ),
    UPDATE_TYPE: (
        "std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\nint8[] data\n",
        {1: ("std_msgs/Header",), 2: _STAMP},
    ),
    MARKER_ARRAY_TYPE: (
        "visualization_msgs/Marker[] markers\n",
        {
            1: ("visualization_msgs/Marker", "std_msgs/Header", *_POSE, "geometry_msgs/Vector3", "std_msgs/ColorRGBA"),
            2: (
                "visualization_msgs/Marker",
                *_STAMP,
                *_POSE,
                "geometry_msgs/Vector3",
                "std_msgs/ColorRGBA",
                "builtin_interfaces/Duration",
                "sensor_msgs/CompressedImage",
                "visualization_msgs/UVCoordinate",
                "visualization_msgs/MeshFile",
            ),
        },
    ),
}


def _definition(ros_version: int, msgtype: str) -> str:
    """A type's definition as a bag records it: its ``.msg`` text, then each held type's
    after a rule and ``MSG: name``."""
    own, held = _LAYOUTS[msgtype]
    return own + "".join(
        f"{_RULE}\nMSG: {name}\n{_VERSIONED.get((ros_version, name)) or _SHARED[name]}" for name in held[ros_version]
    )


#: ``(ros_version, type) -> definition``: the type's ``.msg`` text, then each type it holds
#: (depth first, once) after a rule and ``MSG: name``, as a bag's connection records it. The
#: texts must be byte for byte ROS's: the digests are computed from them.
DEFINITIONS = {(version, msgtype): _definition(version, msgtype) for version in (1, 2) for msgtype in _LAYOUTS}

_LOCK = threading.Lock()
_STORES: dict = {}  # ros_version -> the store


def message_store(ros_version: int, *msgtypes: str):
    """rosbags' empty type store with ``msgtypes`` (names of :data:`DEFINITIONS`) and the
    types they hold registered: one store per ROS version and process, each type registered
    the first time it is asked for (thread-safe).

    Parameters
    ----------
    ros_version : int
        1 (ROS 1 Noetic definitions) or 2 (ROS 2 Humble).
    *msgtypes : str
        Types to have registered.

    Returns
    -------
    rosbags.typesys.store.Typestore

    Examples
    --------
    >>> import numpy as np
    >>> store = message_store(2, UPDATE_TYPE)
    >>> types = store.types
    >>> stamp = types["builtin_interfaces/msg/Time"](sec=5, nanosec=6)
    >>> header = types["std_msgs/msg/Header"](stamp=stamp, frame_id="map")
    >>> update = types[UPDATE_TYPE](header=header, x=1, y=2, width=2, height=1, data=np.array([0, 100], np.int8))
    >>> message = store.deserialize_cdr(store.serialize_cdr(update, UPDATE_TYPE), UPDATE_TYPE)
    >>> message.header.frame_id, (message.x, message.y), message.data.tolist()
    ('map', (1, 2), [0, 100])
    """
    store = _STORES.get(ros_version)
    if store is None or any(msgtype not in store.types for msgtype in msgtypes):
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        with _LOCK:
            store = _STORES.get(ros_version)
            if store is None:
                store = _STORES[ros_version] = get_typestore(Stores.EMPTY)
            for msgtype in msgtypes:
                if msgtype not in store.types:
                    store.register(get_types_from_msg(DEFINITIONS[(ros_version, msgtype)], msgtype))
    return store


@functools.lru_cache(maxsize=16)
def digest(ros_version: int, msgtype: str) -> str:
    """The digest of a type as a bag's connection records it, computed by rosbags: the MD5
    sum (ROS 1) or the RIHS01 type hash (ROS 2).

    >>> digest(2, UPDATE_TYPE)[:7], len(digest(1, UPDATE_TYPE))
    ('RIHS01_', 32)
    """
    store = message_store(ros_version, msgtype)
    if ros_version == 1:
        return store.generate_msgdef(msgtype, ros_version=1)[1]
    return store.hash_rihs01(msgtype)
