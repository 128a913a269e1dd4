"""``ibtree stream`` and ``ibtree synth --explore``: bags in, the abstraction of every message out."""

from __future__ import annotations

import numpy as np
import pytest

from cliutil import run  # noqa: E402
from handmade import movingai_world
from ibtree.export.bags import GridBagWriter  # noqa: E402
from ibtree.io.bags import GridInfo, open_grid_bag  # noqa: E402
from ibtree.live import solve_grid  # noqa: E402

pytest.importorskip("rosbags")


@pytest.fixture
def exploration(tmp_path, capsys):
    world = movingai_world(tmp_path / "rooms.map")
    bag = tmp_path / "run.bag"
    status, out, err = run(
        ["synth", "--explore", world, "--out", bag, "--messages", 60, "--full-every", 10, "--seed", 4], capsys
    )
    assert status == 0, err
    assert "60 messages" in out
    return bag


def read_outputs(path):
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


def test_every_output_equals_a_fresh_solve_of_its_message(tmp_path, exploration, capsys):
    out = tmp_path / "abstraction"
    status, text, err = run(["stream", exploration, "--beta", 30, "--out", out, "--no-progress"], capsys)
    assert status == 0, err
    assert "messages  60 (6 grids on /map, 54 updates on /map_updates)" in text
    assert "solves    1 afresh" in text
    outputs = read_outputs(out)
    grids = [o for o in outputs if o[0] == "/map_abstraction"]
    updates = [o for o in outputs if o[0] == "/map_abstraction_updates"]
    markers = [o for o in outputs if o[0] == "/map_abstraction/leaves"]
    assert (len(grids), len(updates), len(markers)) == (6, 54, 6)
    paired = iter(sorted(grids + updates, key=lambda o: o[1]))
    state = current = None
    with open_grid_bag(exploration) as bag:
        for message in bag:
            topic, timestamp, answer = next(paired)
            assert timestamp == message.timestamp
            assert (answer.header.stamp.sec, answer.header.stamp.nanosec) == message.stamp
            if message.kind == "grid":
                current = message.data.copy()
                assert answer.info.width == message.info.width and answer.info.resolution == message.info.resolution
                state = np.asarray(answer.data).reshape(answer.info.height, answer.info.width).copy()
            else:
                if message.data.size:
                    h, w = message.data.shape
                    current[message.y : message.y + h, message.x : message.x + w] = message.data
                if answer.width:
                    state[answer.y : answer.y + answer.height, answer.x : answer.x + answer.width] = np.asarray(
                        answer.data
                    ).reshape(answer.height, answer.width)
            assert (state == solve_grid(current, 30)).all()


def test_other_topics_are_skipped_and_counted(tmp_path, capsys):
    info = GridInfo(1.0, 4, 2, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    bag = tmp_path / "mixed"
    with GridBagWriter(bag) as writer:
        writer.write_grid("/map", 1, (0, 1), "map", info, np.array([[0, 100, 0, -1], [0, 0, 0, 0]], np.int8))
        writer.write_grid("/costmap", 2, (0, 2), "map", info, np.zeros((2, 4), np.int8))
        writer.write_update("/costmap_updates", 3, (0, 3), "map", 0, 0, np.zeros((1, 1), np.int8))
        writer.write_update("/map_updates", 4, (0, 4), "map", 3, 0, np.array([[100]], np.int8))
        big = GridInfo(1.0, 5, 2, info.origin)
        writer.write_grid("/map", 5, (0, 5), "map", big, np.zeros((2, 5), np.int8))
    out = tmp_path / "out"
    status, text, err = run(["stream", bag, "--beta", 10, "--out", out, "--no-progress"], capsys)
    assert status == 0, err
    assert "skipped   2 messages of other topics or types" in text
    assert "solves    2 afresh" in text  # the first grid and the wider one


def test_a_truncated_bag_fails_in_one_line_and_leaves_nothing(tmp_path, exploration, capsys):
    cut = tmp_path / "cut.bag"
    data = exploration.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    before = set(tmp_path.iterdir())
    status, text, err = run(["stream", cut, "--beta", 30, "--out", tmp_path / "out", "--no-progress"], capsys)
    assert status == 2
    assert err.startswith("ibtree: error: ") and err.count("\n") == 1 and "cut.bag" in err
    assert "Traceback" not in err
    assert set(tmp_path.iterdir()) == before


def test_an_existing_output_is_refused(tmp_path, exploration, capsys):
    (tmp_path / "out").mkdir()
    status, _, err = run(["stream", exploration, "--beta", 30, "--out", tmp_path / "out"], capsys)
    assert status == 2 and "exists already" in err
