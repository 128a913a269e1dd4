"""``ibtree synth`` (``ibtree/cli/synth.py``): the bag of a simulated exploration in ROS 2 form
too, and exactly one of ``--shape`` and ``--explore``."""

from __future__ import annotations

import pytest

from cliutil import run  # noqa: E402
from handmade import movingai_world
from ibtree.io.bags import open_grid_bag  # noqa: E402

pytest.importorskip("rosbags")


def test_synth_explore_writes_ros2_bags_too(tmp_path, capsys):
    world = movingai_world(tmp_path / "rooms.map", rows=20, cols=30)
    status, out, err = run(
        ["synth", "--explore", world, "--out", tmp_path / "run2", "--messages", 12, "--full-every", 5], capsys
    )
    assert status == 0, err
    with open_grid_bag(tmp_path / "run2") as bag:
        kinds = [m.kind for m in bag]
    assert kinds == ["grid"] + ["update"] * 4 + ["grid"] + ["update"] * 4 + ["grid", "update"]


def test_synth_needs_exactly_one_of_shape_and_explore(tmp_path, capsys):
    status, _, err = run(["synth", "--out", tmp_path / "x"], capsys)
    assert status == 2 and "--shape" in err and "--explore" in err
