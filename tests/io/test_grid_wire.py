"""The grid messages' wire formats against rosbags: the same bytes written, the same fields
read, the same definitions and digests recorded."""

from __future__ import annotations

import struct

import numpy as np
import pytest

pytest.importorskip("rosbags")

from ibtree.io.bags import typestore  # noqa: E402
from ibtree.io.grid_wire import (  # noqa: E402
    GRID_TYPE,
    MARKER_ARRAY_TYPE,
    ROS1_MD5,
    UPDATE_TYPE,
    decode_cdr,
    decode_ros1,
    encode_grid,
    encode_line_list,
    encode_update,
    ros2_definition,
)

ORIGIN = (1.5, -2.0, 0.25, 0.0, 0.0, 0.6, 0.8)


@pytest.fixture(scope="module")
def stores():
    return {1: typestore(1), 2: typestore(2)}


def header(store, stamp, frame_id, ros_version):
    fields = dict(stamp=store.types["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1]), frame_id=frame_id)
    if ros_version == 1:
        fields["seq"] = 7
    return store.types["std_msgs/msg/Header"](**fields)


def messages(store, ros_version, frame_id, data):
    types = store.types
    point = types["geometry_msgs/msg/Point"](x=ORIGIN[0], y=ORIGIN[1], z=ORIGIN[2])
    quaternion = types["geometry_msgs/msg/Quaternion"](x=ORIGIN[3], y=ORIGIN[4], z=ORIGIN[5], w=ORIGIN[6])
    meta = types["nav_msgs/msg/MapMetaData"](
        map_load_time=types["builtin_interfaces/msg/Time"](sec=3, nanosec=4),
        resolution=0.05,
        width=data.shape[1],
        height=data.shape[0],
        origin=types["geometry_msgs/msg/Pose"](position=point, orientation=quaternion),
    )
    grid = types[GRID_TYPE](header=header(store, (11, 12), frame_id, ros_version), info=meta, data=data.reshape(-1))
    update = types[UPDATE_TYPE](
        header=header(store, (13, 14), frame_id, ros_version),
        x=2,
        y=-1,
        width=data.shape[1],
        height=data.shape[0],
        data=data.reshape(-1),
    )
    return grid, update


@pytest.mark.parametrize("frame_id", ["", "m", "map", "odom_frame"])
@pytest.mark.parametrize("ros_version", [1, 2])
def test_messages_read_and_written_as_rosbags_does(stores, frame_id, ros_version):
    store = stores[ros_version]
    data = np.random.default_rng(len(frame_id)).integers(-1, 101, (3, 5)).astype(np.int8)
    grid, update = messages(store, ros_version, frame_id, data)
    if ros_version == 1:
        read_grid = decode_ros1(store.serialize_ros1(grid, GRID_TYPE), GRID_TYPE)
        read_update = decode_ros1(store.serialize_ros1(update, UPDATE_TYPE), UPDATE_TYPE)
    else:
        raw_grid = bytes(store.serialize_cdr(grid, GRID_TYPE))
        raw_update = bytes(store.serialize_cdr(update, UPDATE_TYPE))
        assert encode_grid((11, 12), frame_id, 0.05, ORIGIN, (3, 4), data) == raw_grid
        assert encode_update((13, 14), frame_id, 2, -1, data) == raw_update
        read_grid, read_update = decode_cdr(raw_grid, GRID_TYPE), decode_cdr(raw_update, UPDATE_TYPE)
    assert (read_grid.stamp, read_grid.frame_id, read_grid.width, read_grid.height) == ((11, 12), frame_id, 5, 3)
    assert read_grid.origin == ORIGIN and read_grid.map_load_time == (3, 4)
    assert np.float32(read_grid.resolution) == np.float32(0.05)
    assert read_grid.data.tolist() == data.reshape(-1).tolist()
    assert (read_update.stamp, read_update.x, read_update.y, read_update.width) == ((13, 14), 2, -1, 5)
    assert read_update.data.tolist() == data.reshape(-1).tolist()


@pytest.mark.parametrize("count", [0, 1, 2, 7])
def test_line_list_written_as_rosbags_does(stores, count):
    store = stores[2]
    types = store.types
    xyz = np.random.default_rng(count).random((count, 3))
    head = header(store, (5, 6), "map", 2)
    point = types["geometry_msgs/msg/Point"]
    marker = types["visualization_msgs/msg/Marker"](
        header=head,
        ns="leaves",
        id=0,
        type=5,
        action=0,
        pose=types["geometry_msgs/msg/Pose"](
            position=point(x=0.0, y=0.0, z=0.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        scale=types["geometry_msgs/msg/Vector3"](x=0.3, y=0.0, z=0.0),
        color=types["std_msgs/msg/ColorRGBA"](r=0.25, g=0.25, b=0.25, a=1.0),
        lifetime=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False,
        points=[point(x=x, y=y, z=z) for x, y, z in xyz.tolist()],
        colors=[],
        texture_resource="",
        texture=types["sensor_msgs/msg/CompressedImage"](header=head, format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=types["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )
    expected = bytes(store.serialize_cdr(types[MARKER_ARRAY_TYPE](markers=[marker]), MARKER_ARRAY_TYPE))
    assert encode_line_list((5, 6), "map", xyz, width=0.3, namespace="leaves") == expected


def test_definitions_and_digests_are_rosbags(stores):
    for msgtype in (GRID_TYPE, UPDATE_TYPE, MARKER_ARRAY_TYPE):
        assert ros2_definition(msgtype) == (
            stores[2].generate_msgdef(msgtype, ros_version=2)[0],
            stores[2].hash_rihs01(msgtype),
        )
    for msgtype, digest in ROS1_MD5.items():
        assert stores[1].generate_msgdef(msgtype)[1] == digest


@pytest.mark.parametrize("keep", [0.1, 0.3, 0.5, 0.7, 0.95])
def test_short_bytes_raise(keep):
    raw = encode_grid((1, 2), "map", 0.5, ORIGIN, (0, 0), np.zeros((2, 3), np.int8))
    with pytest.raises((struct.error, ValueError)):
        decode_cdr(raw[: int(keep * len(raw))], GRID_TYPE)
    ros1 = struct.pack("<IiII", 0, 5, 6, 3) + b"map" + struct.pack("<iiIII", 1, 2, 2, 1, 2) + bytes([0, 100])
    with pytest.raises((struct.error, ValueError)):
        decode_ros1(ros1[: int(keep * len(ros1))], UPDATE_TYPE)


def test_big_endian_is_left_to_rosbags():
    assert decode_cdr(b"\x00\x00\x00\x00" + bytes(40), GRID_TYPE) is None
