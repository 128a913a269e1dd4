"""The small type store against rosbags' bundled Noetic and Humble stores: the same
definitions, field layouts and digests, and the same bytes written and fields read."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from handmade import line_list_marker_array  # noqa: E402
from ibtree.io.bags import typestore  # noqa: E402
from ibtree.io.ros_types import (  # noqa: E402
    DEFINITIONS,
    GRID_TYPE,
    MARKER_ARRAY_TYPE,
    UPDATE_TYPE,
    digest,
    message_store,
)

ORIGIN = (1.5, -2.0, 0.25, 0.0, 0.0, 0.6, 0.8)


@pytest.fixture(scope="module")
def stores():
    """rosbags' bundled stores (with the update type, which they lack)."""
    return {1: typestore(1), 2: typestore(2)}


def test_definitions_and_digests_are_rosbags(stores):
    for (ros_version, msgtype), text in DEFINITIONS.items():
        full = stores[ros_version]
        expected = full.generate_msgdef(msgtype, ros_version=ros_version)
        assert text == expected[0]
        small = message_store(ros_version, msgtype)
        assert small.generate_msgdef(msgtype, ros_version=ros_version) == expected
        assert digest(ros_version, msgtype) == (expected[1] if ros_version == 1 else full.hash_rihs01(msgtype))
        if ros_version == 2:
            assert small.hash_rihs01(msgtype) == full.hash_rihs01(msgtype)
    for ros_version in (1, 2):
        small = message_store(ros_version, *{t for v, t in DEFINITIONS if v == ros_version})
        for name, fielddef in small.fielddefs.items():
            assert fielddef == stores[ros_version].fielddefs[name], name
        # Only the types asked for and those they hold: no bundled store behind it.
        assert len(small.types) < 20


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


@pytest.mark.parametrize("frame_id", ["", "map", "odom_frame"])
@pytest.mark.parametrize("ros_version", [1, 2])
def test_messages_read_and_written_as_the_bundled_store_does(stores, frame_id, ros_version):
    full, small = stores[ros_version], message_store(ros_version, GRID_TYPE, UPDATE_TYPE)
    data = np.random.default_rng(len(frame_id)).integers(-1, 101, (3, 5)).astype(np.int8)
    if ros_version == 1:
        serialize, deserialize = "serialize_ros1", "deserialize_ros1"
    else:
        serialize, deserialize = "serialize_cdr", "deserialize_cdr"
    for expected, written, msgtype in zip(
        messages(full, ros_version, frame_id, data),
        messages(small, ros_version, frame_id, data),
        (GRID_TYPE, UPDATE_TYPE),
    ):
        raw = bytes(getattr(full, serialize)(expected, msgtype))
        assert bytes(getattr(small, serialize)(written, msgtype)) == raw
        read = getattr(small, deserialize)(raw, msgtype)
        assert (read.header.stamp.sec, read.header.stamp.nanosec) == (
            expected.header.stamp.sec,
            expected.header.stamp.nanosec,
        )
        assert read.header.frame_id == frame_id
        # The cells: an int8 array over the message's bytes, not a copy.
        assert isinstance(read.data, np.ndarray) and read.data.dtype == np.int8
        assert not read.data.flags.owndata and read.data.tolist() == data.reshape(-1).tolist()
        if msgtype == GRID_TYPE:
            pose = read.info.origin
            origin = (pose.position.x, pose.position.y, pose.position.z)
            origin += (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w)
            assert origin == ORIGIN and (read.info.width, read.info.height) == (5, 3)
            assert np.float32(read.info.resolution) == np.float32(0.05)
        else:
            assert (read.x, read.y, read.width, read.height) == (2, -1, 5, 3)


def test_big_endian_read_as_little_endian(stores):
    data = np.arange(6, dtype=np.int8).reshape(2, 3)
    _, update = messages(stores[2], 2, "map", data)
    small = message_store(2, UPDATE_TYPE)
    little = small.deserialize_cdr(bytes(stores[2].serialize_cdr(update, UPDATE_TYPE, little_endian=True)), UPDATE_TYPE)
    big = small.deserialize_cdr(bytes(stores[2].serialize_cdr(update, UPDATE_TYPE, little_endian=False)), UPDATE_TYPE)
    assert (big.header, big.x, big.y, big.width, big.height) == (little.header, 2, -1, 3, 2)
    assert big.data.tolist() == little.data.tolist() == data.reshape(-1).tolist()


@pytest.mark.parametrize("ros_version", [1, 2])
def test_line_list_written_as_the_bundled_store_does(stores, ros_version):
    full, small = stores[ros_version], message_store(ros_version, MARKER_ARRAY_TYPE)
    xyz = np.random.default_rng(ros_version).random((3, 3)).tolist()

    def marker_array(store):
        return line_list_marker_array(store, ros_version, header(store, (5, 6), "map", ros_version), "leaves", 0.3, xyz)

    if ros_version == 1:
        expected = full.serialize_ros1(marker_array(full), MARKER_ARRAY_TYPE)
        written = small.serialize_ros1(marker_array(small), MARKER_ARRAY_TYPE)
    else:
        expected = full.serialize_cdr(marker_array(full), MARKER_ARRAY_TYPE)
        written = small.serialize_cdr(marker_array(small), MARKER_ARRAY_TYPE)
    assert bytes(written) == bytes(expected)
