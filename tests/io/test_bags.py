"""Reading ROS bags of occupancy grids (rosbags: ROS 1, ROS 2 sqlite3 and mcap); the bags
are written by :mod:`ibtree.export.bags` or by rosbags itself."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rosbags")

from handmade import BAG_GRID as GRID  # noqa: E402
from handmade import BAG_INFO as INFO  # noqa: E402
from ibtree import InputError  # noqa: E402
from ibtree.export.bags import GridBagWriter  # noqa: E402
from ibtree.io.bags import GRID_TYPE, UPDATE_TYPE, open_grid_bag, typestore  # noqa: E402


def write_sample(path, *, ros_version=None):
    with GridBagWriter(path, ros_version=ros_version) as writer:
        writer.write_grid("/map", 1_000, (1, 5), "map", INFO, GRID)
        writer.write_update("/map_updates", 2_000, (2, 6), "map", 1, 2, np.array([[7, -1]], dtype=np.int8))
        writer.write_update("/elsewhere", 2_500, (2, 7), "map", 0, 0, np.zeros((1, 1), dtype=np.int8))
        writer.write_grid("/map", 3_000, (3, 0), "odom", INFO, GRID[::-1])
    return path


@pytest.mark.parametrize("name", ["run.bag", "run"])
def test_grids_and_updates_round_trip(tmp_path, name):
    path = write_sample(tmp_path / name)
    with open_grid_bag(path) as bag:
        assert bag.ros_version == (1 if name.endswith(".bag") else 2)
        assert bag.total == 3
        assert dict(bag.skipped) == {("/elsewhere", UPDATE_TYPE): 1}
        messages = list(bag)
    assert [m.kind for m in messages] == ["grid", "update", "grid"]
    first, update, last = messages
    assert first.info == INFO and first.stamp == (1, 5) and first.timestamp == 1_000 and first.frame_id == "map"
    assert first.data.dtype == np.int8 and (first.data == GRID).all()
    assert (update.x, update.y, update.stamp, update.data.tolist()) == (1, 2, (2, 6), [[7, -1]])
    assert (last.data == GRID[::-1]).all() and last.frame_id == "odom"


def test_a_ros2_sqlite3_bag_is_read(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore(2)
    types = store.types
    with Writer(tmp_path / "sq", version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection("/costmap", GRID_TYPE, typestore=store)
        point = types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0)
        pose = types["geometry_msgs/msg/Pose"](
            position=point, orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        )
        time = types["builtin_interfaces/msg/Time"](sec=4, nanosec=2)
        info = types["nav_msgs/msg/MapMetaData"](map_load_time=time, resolution=1.0, width=2, height=1, origin=pose)
        header = types["std_msgs/msg/Header"](stamp=time, frame_id="map")
        message = types[GRID_TYPE](header=header, info=info, data=np.array([3, -1], dtype=np.int8))
        writer.write(connection, 99, store.serialize_cdr(message, GRID_TYPE))
    with open_grid_bag(tmp_path / "sq", topic="/costmap") as bag:
        (only,) = list(bag)
    assert only.data.tolist() == [[3, -1]] and only.stamp == (4, 2) and only.timestamp == 99


def test_a_ros2_bag_without_message_definitions_is_read_with_the_bundled_types(tmp_path):
    import sqlite3

    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore(2)
    types = store.types
    time = types["builtin_interfaces/msg/Time"](sec=1, nanosec=3)
    header = types["std_msgs/msg/Header"](stamp=time, frame_id="m")
    origin = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    info = types["nav_msgs/msg/MapMetaData"](map_load_time=time, resolution=1.0, width=1, height=3, origin=origin)
    grid = types[GRID_TYPE](header=header, info=info, data=np.array([0, 0, 0], dtype=np.int8))
    update = types[UPDATE_TYPE](header=header, x=0, y=1, width=1, height=2, data=np.array([5, -1], dtype=np.int8))
    with Writer(tmp_path / "old", version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        for topic, msgtype, message in (("/map", GRID_TYPE, grid), ("/map_updates", UPDATE_TYPE, update)):
            connection = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(connection, 7, store.serialize_cdr(message, msgtype))
    (database,) = (tmp_path / "old").glob("*.db3")
    with sqlite3.connect(database) as db:  # as bags of older ROS 2 releases: no definitions
        db.execute("DELETE FROM message_definitions")
    with open_grid_bag(tmp_path / "old") as bag:
        first, second = list(bag)
    assert (first.kind, first.data.tolist(), first.stamp) == ("grid", [[0], [0], [0]], (1, 3))
    assert (second.kind, second.x, second.y, second.data.tolist()) == ("update", 0, 1, [[5], [-1]])


def test_a_truncated_bag_is_one_input_error(tmp_path):
    path = write_sample(tmp_path / "run.bag")
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="cut.bag") as error:
        with open_grid_bag(cut) as bag:
            list(bag)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("content", [b"", b"not a bag at all", b"#ROSBAG V2.0\n" + bytes(64)])
def test_garbage_is_not_a_bag(tmp_path, content):
    path = tmp_path / "junk.bag"
    path.write_bytes(content)
    with pytest.raises(InputError, match="junk.bag"):
        open_grid_bag(path)


def test_a_missing_bag_or_topic_is_named(tmp_path):
    with pytest.raises(InputError, match="no such bag"):
        open_grid_bag(tmp_path / "none.bag")
    path = write_sample(tmp_path / "run")
    with pytest.raises(InputError, match=r"no nav_msgs/msg/OccupancyGrid messages on /scan \(topics: /elsewhere"):
        open_grid_bag(path, topic="/scan")


@pytest.mark.parametrize(
    "width, data, message",
    [
        (3, np.array([0, 1], dtype=np.int8), "2 cell values for 3 x 1 cells"),
        (2, np.array([0, 101], dtype=np.int8), "cell value 101 at index 1"),
        (2, np.array([-2, 0], dtype=np.int8), "cell value -2 at index 0"),
    ],
)
def test_a_malformed_message_is_named(tmp_path, width, data, message):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore(2)
    types = store.types
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="m")
    point = types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0)
    pose = types["geometry_msgs/msg/Pose"](
        position=point, orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    )
    info = types["nav_msgs/msg/MapMetaData"](map_load_time=header.stamp, resolution=1.0, width=2, height=1, origin=pose)
    grid = types[GRID_TYPE](header=header, info=info, data=np.zeros(2, dtype=np.int8))
    update = types[UPDATE_TYPE](header=header, x=0, y=0, width=width, height=1, data=data)
    with Writer(tmp_path / "bad", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        maps = writer.add_connection("/map", GRID_TYPE, typestore=store)
        updates = writer.add_connection("/map_updates", UPDATE_TYPE, typestore=store)
        writer.write(maps, 1, store.serialize_cdr(grid, GRID_TYPE))
        writer.write(updates, 2, store.serialize_cdr(update, UPDATE_TYPE))
    with pytest.raises(InputError, match=f"message 2 on /map_updates: {message}"):
        with open_grid_bag(tmp_path / "bad") as bag:
            list(bag)


@pytest.mark.parametrize("name", ["m.bag", "m"])
def test_messages_are_decoded_as_rosbags_anyreader_decodes_them(tmp_path, name):
    # The bag is read with rosbags' own reader and a type store shared by every open; the
    # reference is rosbags' AnyReader, which builds its types from the bag's definitions.
    from rosbags.highlevel import AnyReader

    path = tmp_path / name
    write_sample(path)
    with AnyReader([path], default_typestore=typestore(1 if name.endswith(".bag") else 2)) as reader:
        wanted = [c for c in reader.connections if c.topic in ("/map", "/map_updates")]
        expected = [
            (c.topic, int(t), np.asarray(reader.deserialize(raw, c.msgtype).data).tolist())
            for c, t, raw in reader.messages(connections=wanted)
        ]
    with open_grid_bag(path) as bag:
        got = [(m.topic, m.timestamp, m.data.ravel().tolist()) for m in bag]
    assert got == expected and len(got) == 3
