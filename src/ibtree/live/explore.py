"""A simulated exploration: a robot with a range sensor drives through a map it does not
know, and its occupancy grid fills in as it goes.

The world is a map (any occupancy grid, such as a MovingAI or ROS map). The robot starts on
a free cell and drives straight ahead in steps, turning to a random heading whenever the way
ahead is blocked. At every step its sensor casts rays all around: each ray makes the cells
it crosses known, up to and including the first occupied one (or the range). The robot's
grid starts all unknown; :func:`explore` yields what a SLAM node would publish: a whole grid
every ``full_every`` messages and in between an update of the bounding box of the cells
seen for the first time. Deterministic for a seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["ExplorationMessage", "explore"]

#: A cell with ``p(y=1|x)`` at least this blocks rays and the robot.
BLOCKING = 0.5


@dataclass(frozen=True, eq=False)
class ExplorationMessage:
    """One message of an exploration.

    Attributes
    ----------
    kind : str
        ``"grid"`` (the whole grid) or ``"update"`` (the cells first seen since the last
        message, their bounding box).
    x, y : int
        Lower-left cell of ``data`` in ROS order (0, 0 for a grid).
    data : ndarray of int8, shape (height, width)
        ROS order (row 0 the bottom row): ``-1`` unknown, else ``rint(100 p(y=1|x))`` of the
        world.
    robot : tuple of 2 floats
        The robot's cell position ``(row, column)`` in array order (row 0 the top row).
    """

    kind: str
    x: int
    y: int
    data: np.ndarray
    robot: tuple[float, float]


def explore(
    world,
    *,
    messages: int = 1000,
    full_every: int = 50,
    sensor_range: int | None = None,
    rays: int | None = None,
    seed: int = 0,
    known=None,
):
    """Simulate a robot exploring ``world``; yield the grid messages it publishes.

    Parameters
    ----------
    world : array_like of float, shape (rows, columns)
        ``p(y=1|x)`` of the world in array order (row 0 the top row, as maps are read).
    messages : int, optional
        How many messages to yield.
    full_every : int, optional
        Message ``m`` is a whole grid when ``m % full_every == 0`` (the first one always),
        else an update.
    sensor_range : int, optional
        Ray length in cells; default an eighth of the smaller side (at least 4).
    rays : int, optional
        Rays per scan; default about one per cell of the range's circumference.
    seed : int, optional
    known : array_like of bool, optional
        Cells of the world that can be seen at all (the rest, unknown in the world map,
        block rays and stay unknown); default all.

    Yields
    ------
    ExplorationMessage

    Examples
    --------
    >>> world = np.zeros((16, 16)); world[:, 8] = 1.0
    >>> first = next(explore(world, messages=1, sensor_range=4, seed=1))
    >>> first.kind, first.data.shape, int((first.data >= 0).sum()) > 0
    ('grid', (16, 16), True)
    """
    world = np.asarray(world, dtype=np.float64)
    if world.ndim != 2 or min(world.shape) < 1:
        raise InputError(f"explore: the world must be a 2-D grid, got shape {world.shape}")
    rows, cols = world.shape
    visible = np.ones(world.shape, dtype=bool) if known is None else np.asarray(known, dtype=bool)
    blocked = (world >= BLOCKING) | ~visible
    free = np.argwhere(~blocked)
    if not free.size:
        raise InputError("explore: the world has no free cell to start on")
    if messages < 1 or full_every < 1:
        raise InputError("explore: messages and full_every must be >= 1")
    rng = np.random.default_rng(seed)
    reach = int(sensor_range) if sensor_range else max(4, min(rows, cols) // 8)
    count = int(rays) if rays else max(16, int(2 * math.pi * reach))
    percent = np.where(visible, np.rint(100.0 * world), -1).astype(np.int8)
    grid = np.full(world.shape, -1, dtype=np.int8)  # the robot's map, array order
    position = free[rng.integers(free.shape[0])].astype(np.float64) + 0.5
    heading = rng.uniform(0.0, 2.0 * math.pi)
    steps = np.arange(0.0, reach + 0.5, 0.5)
    for index in range(messages):
        # Sense: every ray up to and including its first blocking cell.
        angles = rng.uniform(0.0, 2.0 * math.pi / count) + np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
        r = position[0] + np.outer(np.sin(angles), steps)
        c = position[1] + np.outer(np.cos(angles), steps)
        ri, ci = np.floor(r).astype(np.int64), np.floor(c).astype(np.int64)
        inside = (ri >= 0) & (ri < rows) & (ci >= 0) & (ci < cols)
        stop = ~inside | blocked[np.clip(ri, 0, rows - 1), np.clip(ci, 0, cols - 1)]
        first = np.where(stop.any(axis=1), stop.argmax(axis=1), steps.size)
        seen = (np.arange(steps.size)[None, :] <= first[:, None]) & inside
        seen_r, seen_c = ri[seen], ci[seen]
        new = grid[seen_r, seen_c] < 0
        new_r, new_c = seen_r[new], seen_c[new]
        grid[seen_r, seen_c] = percent[seen_r, seen_c]
        robot = (float(position[0]), float(position[1]))
        if index % full_every == 0:
            yield ExplorationMessage("grid", 0, 0, grid[::-1].copy(), robot)
        elif new_r.size:
            r0, r1 = int(new_r.min()), int(new_r.max()) + 1
            c0, c1 = int(new_c.min()), int(new_c.max()) + 1
            yield ExplorationMessage("update", c0, rows - r1, grid[r0:r1, c0:c1][::-1].copy(), robot)
        else:
            yield ExplorationMessage("update", 0, 0, np.zeros((0, 0), dtype=np.int8), robot)
        # Move: straight ahead a third of the range, or turn until the way is clear.
        for _ in range(16):
            length = max(1.0, reach / 3.0)
            path = np.arange(0.5, length + 0.5, 0.5)
            pr = position[0] + math.sin(heading) * path
            pc = position[1] + math.cos(heading) * path
            pri, pci = np.floor(pr).astype(np.int64), np.floor(pc).astype(np.int64)
            ok = (pri >= 0).all() and (pri < rows).all() and (pci >= 0).all() and (pci < cols).all()
            if ok and not blocked[pri, pci].any():
                position = np.array([pr[-1], pc[-1]])
                break
            heading = rng.uniform(0.0, 2.0 * math.pi)
