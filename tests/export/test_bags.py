"""Writing ROS bags of occupancy grids: all or nothing, and what RViz and Foxglove read."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from handmade import BAG_GRID as GRID  # noqa: E402
from handmade import BAG_INFO as INFO  # noqa: E402
from handmade import line_list_marker_array  # noqa: E402
from ibtree import InputError  # noqa: E402
from ibtree.export.bags import GridBagWriter  # noqa: E402


def test_a_writer_leaves_nothing_behind_when_aborted(tmp_path):
    with pytest.raises(RuntimeError):
        with GridBagWriter(tmp_path / "out") as writer:
            writer.write_grid("/map", 1, (0, 0), "map", INFO, GRID)
            raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


def test_a_writer_refuses_an_existing_path(tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match="exists already"):
        GridBagWriter(tmp_path / "out")


def test_outlines_are_a_line_list_marker(tmp_path):
    path = tmp_path / "m"
    with GridBagWriter(path) as writer:
        writer.write_grid("/map", 1, (0, 0), "map", INFO, GRID)
        writer.write_outlines(
            "/map/leaves", 1, (0, 0), "map", np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 1.0, 2.0]]), width=0.05
        )
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/map/leaves"]
        (raw,) = [raw for _, _, raw in reader.messages(connections=[connection])]
        markers = reader.deserialize(raw, connection.msgtype).markers
    (marker,) = markers
    assert marker.type == 5 and marker.scale.x == 0.05
    assert [(p.x, p.y) for p in marker.points] == [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 2.0)]


def test_many_outline_points_are_written_as_rosbags_would_write_them(tmp_path):
    rng = np.random.default_rng(0)
    segments = rng.normal(size=(500, 4)) * 100
    path = tmp_path / "m"
    with GridBagWriter(path) as writer:
        writer.write_outlines("/leaves", 5, (1, 2), "map", segments, width=0.25, z=0.5)
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        (connection,) = reader.connections
        (raw,) = [raw for _, _, raw in reader.messages(connections=[connection])]
        (marker,) = reader.deserialize(raw, connection.msgtype).markers
    points = np.array([(p.x, p.y, p.z) for p in marker.points])
    assert (points[:, :2] == segments.reshape(-1, 2)).all() and (points[:, 2] == 0.5).all()
    assert (marker.header.stamp.sec, marker.header.frame_id, marker.scale.x, marker.color.a) == (1, "map", 0.25, 1.0)
    assert marker.colors == [] and marker.text == ""


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("frame_id, count", [("map", 0), ("odom_x", 1), ("a", 7), ("base", 2)])
def test_outline_bytes_are_rosbags_own_serialisation(tmp_path, ros_version, frame_id, count):
    """The marker's bytes, made from the ends' float64 bytes, equal those rosbags serialises
    from a Point object per end (frame ids of several lengths move the points' alignment)."""
    from ibtree.io.ros_types import MARKER_ARRAY_TYPE, message_store

    segments = np.random.default_rng(count).normal(size=(count, 4))
    name = "m.bag" if ros_version == 1 else "m"
    with GridBagWriter(tmp_path / name, ros_version=ros_version) as writer:
        written = []
        writer._writer.write = lambda connection, timestamp, raw: written.append(bytes(raw))
        writer.write_outlines("/leaves", 5, (3, 4), frame_id, segments, width=0.5, z=0.25)
        store = message_store(ros_version, MARKER_ARRAY_TYPE)
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=3, nanosec=4)
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id, **({"seq": 0} if ros_version == 1 else {}))
    ends = [(x, y, 0.25) for x, y in segments.reshape(-1, 2)]
    message = line_list_marker_array(store, ros_version, header, "ibtree_leaves", 0.5, ends)
    if ros_version == 1:
        expected = store.serialize_ros1(message, MARKER_ARRAY_TYPE)
    else:
        expected = store.serialize_cdr(message, MARKER_ARRAY_TYPE, little_endian=True)
    assert written == [bytes(expected)]


@pytest.mark.parametrize("frame_id, shape", [("map", (0, 0)), ("odom_x", (1, 3)), ("map", (3, 5))])
def test_grid_and_update_bytes_are_rosbags_own_serialisation(tmp_path, frame_id, shape):
    """ROS 2 grids and updates written by the bag writer equal rosbags' serialisation of its
    own message objects (odd sizes and frame ids move the alignment of what follows)."""
    from ibtree.io.bags import GridInfo
    from ibtree.io.ros_types import GRID_TYPE, UPDATE_TYPE, message_store

    data = np.arange(shape[0] * shape[1], dtype=np.int8).reshape(shape) - 1
    info = GridInfo(resolution=0.05, width=shape[1], height=shape[0], origin=(1.5, -2, 0, 0, 0, 0.6, 0.8))
    info = GridInfo(info.resolution, info.width, info.height, info.origin, map_load_time=(7, 8))
    with GridBagWriter(tmp_path / "m", ros_version=2) as writer:
        written = []
        writer._writer.write = lambda connection, timestamp, raw: written.append(bytes(raw))
        writer.write_grid("/map", 5, (3, 4), frame_id, info, data)
        writer.write_update("/updates", 5, (3, 4), frame_id, 2, 1, data)
    store = message_store(2, GRID_TYPE, UPDATE_TYPE)
    types = store.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=3, nanosec=4), frame_id=frame_id
    )
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=1.5, y=-2.0, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.6, w=0.8),
    )
    meta = types["nav_msgs/msg/MapMetaData"](
        map_load_time=types["builtin_interfaces/msg/Time"](sec=7, nanosec=8),
        resolution=0.05,
        width=shape[1],
        height=shape[0],
        origin=pose,
    )
    grid = types[GRID_TYPE](header=header, info=meta, data=data.reshape(-1))
    update = types[UPDATE_TYPE](header=header, x=2, y=1, width=shape[1], height=shape[0], data=data.reshape(-1))
    expected = [store.serialize_cdr(grid, GRID_TYPE), store.serialize_cdr(update, UPDATE_TYPE)]
    assert written == [bytes(raw) for raw in expected]


def test_an_interrupt_deletes_a_bag_being_written(tmp_path):
    from ibtree.export.staging import discard_open_outputs

    writer = GridBagWriter(tmp_path / "out.bag")
    writer.write_grid("/map", 1, (0, 0), "map", INFO, GRID)
    assert len(list(tmp_path.iterdir())) == 1  # the hidden partial bag
    assert discard_open_outputs()
    assert list(tmp_path.iterdir()) == []
    writer.abort()  # closes the file the interrupted process would have left to the OS
    assert list(tmp_path.iterdir()) == []
