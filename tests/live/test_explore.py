"""A simulated exploration (``ibtree/live/explore.py``): the robot reveals the world behind no
wall, and the run is the same for a seed."""

from __future__ import annotations

import numpy as np

from ibtree.live import explore


def test_an_exploration_reveals_the_world_behind_no_wall():
    world = np.zeros((40, 40))
    world[10:30, 10] = world[10:30, 30] = world[10, 10:31] = world[30, 10:31] = 1.0  # a closed room
    world[20, 20] = 0.0
    messages = list(explore(world, messages=60, full_every=10, sensor_range=8, seed=3))
    assert [m.kind for m in messages[:11]] == ["grid"] + ["update"] * 9 + ["grid"]
    assert len(messages) == 60
    grid = None
    for message in messages:
        if message.kind == "grid":
            if grid is not None:
                # The updates since the last grid add up to this one, but for the cells seen
                # at this very step (within the sensor's range of the robot).
                seen_before = grid >= 0
                assert (message.data[seen_before] == grid[seen_before]).all()
                extra = np.argwhere((message.data >= 0) & ~seen_before)
                rows_up = 40 - 1 - extra[:, 0]  # array rows (row 0 the top)
                reach = np.hypot(rows_up + 0.5 - message.robot[0], extra[:, 1] + 0.5 - message.robot[1])
                assert (reach <= 8 + 1).all()
            grid = message.data.copy()
        elif message.data.size:
            h, w = message.data.shape
            grid[message.y : message.y + h, message.x : message.x + w] = message.data
    seen = grid[::-1] >= 0
    assert seen.any()
    rows, cols = np.nonzero(seen)
    start = messages[0].robot
    if 10 < start[0] < 30 and 10 < start[1] < 30:  # started inside: nothing outside is seen
        assert rows.min() >= 10 and rows.max() <= 30 and cols.min() >= 10 and cols.max() <= 30
    else:
        assert not seen[11:30, 11:30].any()
    truth = np.rint(100 * world).astype(np.int8)
    assert (grid[::-1][seen] == truth[seen]).all()


def test_an_exploration_is_deterministic_for_a_seed():
    world = np.zeros((30, 30))
    world[5:25, 15] = 1.0
    first = [m.data for m in explore(world, messages=20, seed=9)]
    second = [m.data for m in explore(world, messages=20, seed=9)]
    assert all((a.shape == b.shape) and (a == b).all() for a, b in zip(first, second, strict=True))
