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

#: ``(ros_version, type) -> definition``: the type's ``.msg`` text, then each type it holds
#: (depth first, once) after a rule and ``MSG: name``, as a bag's connection records it.
DEFINITIONS = {
    (1, GRID_TYPE): f"""\
std_msgs/Header header
nav_msgs/MapMetaData info
int8[] data
{_RULE}
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id
{_RULE}
MSG: nav_msgs/MapMetaData
time map_load_time
float32 resolution
uint32 width
uint32 height
geometry_msgs/Pose origin
{_RULE}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_RULE}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_RULE}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
""",
    (1, UPDATE_TYPE): f"""\
std_msgs/Header header
int32 x
int32 y
uint32 width
uint32 height
int8[] data
{_RULE}
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id
""",
    (1, MARKER_ARRAY_TYPE): f"""\
visualization_msgs/Marker[] markers
{_RULE}
MSG: visualization_msgs/Marker
uint8 ARROW=0
uint8 CUBE=1
uint8 SPHERE=2
uint8 CYLINDER=3
uint8 LINE_STRIP=4
uint8 LINE_LIST=5
uint8 CUBE_LIST=6
uint8 SPHERE_LIST=7
uint8 POINTS=8
uint8 TEXT_VIEW_FACING=9
uint8 MESH_RESOURCE=10
uint8 TRIANGLE_LIST=11
uint8 ADD=0
uint8 MODIFY=0
uint8 DELETE=2
uint8 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string text
string mesh_resource
bool mesh_use_embedded_materials
{_RULE}
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id
{_RULE}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_RULE}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_RULE}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
{_RULE}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
{_RULE}
MSG: std_msgs/ColorRGBA
float32 r
float32 g
float32 b
float32 a
""",
    (2, GRID_TYPE): f"""\
std_msgs/Header header
nav_msgs/MapMetaData info
int8[] data
{_RULE}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_RULE}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
{_RULE}
MSG: nav_msgs/MapMetaData
builtin_interfaces/Time map_load_time
float32 resolution
uint32 width
uint32 height
geometry_msgs/Pose origin
{_RULE}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_RULE}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_RULE}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
""",
    (2, UPDATE_TYPE): f"""\
std_msgs/Header header
int32 x
int32 y
uint32 width
uint32 height
int8[] data
{_RULE}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_RULE}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
""",
    (2, MARKER_ARRAY_TYPE): f"""\
visualization_msgs/Marker[] markers
{_RULE}
MSG: visualization_msgs/Marker
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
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
{_RULE}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_RULE}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
{_RULE}
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
{_RULE}
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
{_RULE}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
{_RULE}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
{_RULE}
MSG: std_msgs/ColorRGBA
float32 r
float32 g
float32 b
float32 a
{_RULE}
MSG: builtin_interfaces/Duration
int32 sec
uint32 nanosec
{_RULE}
MSG: sensor_msgs/CompressedImage
std_msgs/Header header
string format
uint8[] data
{_RULE}
MSG: visualization_msgs/UVCoordinate
float32 u
float32 v
{_RULE}
MSG: visualization_msgs/MeshFile
string filename
uint8[] data
""",
}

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
