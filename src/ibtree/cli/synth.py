"""``ibtree synth``: a smooth random occupancy map written as a zarr store, chunk
by chunk, to try the out-of-core solve on; or (``--explore MAP``) a bag of the grid messages
of a simulated robot exploring a map, to try ``ibtree stream`` on."""

from __future__ import annotations

import math
import time

import click

from ..errors import InputError


def parse_shape(text: str) -> tuple[int, ...]:
    """Parse ``--shape``: 1 to 3 comma-separated sides >= 1.

    >>> parse_shape("32768,32768")
    (32768, 32768)
    """
    try:
        shape = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers, e.g. 4096,4096, got {text!r}") from None
    if not 1 <= len(shape) <= 3 or min(shape) < 1:
        raise InputError(f"--shape: expected 1 to 3 comma-separated integers >= 1, got {text!r}")
    return shape


#: Metres per cell of an explored map without a frame of its own (MovingAI maps).
DEFAULT_RESOLUTION = 0.05
#: Bag time of the first exploration message, and between two (5 Hz), in nanoseconds.
START_NS = 1_000_000_000
PERIOD_NS = 200_000_000


@click.command("synth")
@click.option(
    "--shape",
    "shape_text",
    metavar="S0,S1[,S2]",
    default=None,
    help="Map shape, 1 to 3 sides: a smooth random map as a zarr store.",
)
@click.option(
    "--explore",
    "explore_map",
    metavar="MAP",
    default=None,
    help="A map (MovingAI, ROS, ...) for a simulated robot to explore: a bag of /map and /map_updates.",
)
@click.option(
    "--out",
    "out_path",
    metavar="OUT",
    required=True,
    help="New zarr store (--shape), or new bag (--explore: a .bag file is ROS 1, a folder ROS 2 mcap).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same map).")
@click.option(
    "--messages", type=click.IntRange(min=1), default=1000, show_default=True, help="--explore: messages to write."
)
@click.option(
    "--full-every",
    type=click.IntRange(min=1),
    default=50,
    show_default=True,
    help="--explore: a whole grid on /map every N messages, patches on /map_updates between.",
)
@click.option(
    "--range",
    "sensor_range",
    type=click.IntRange(min=1),
    default=None,
    help="--explore: sensor range in cells (default an eighth of the smaller side).",
)
def synth(shape_text, explore_map, out_path, seed, messages, full_every, sensor_range) -> None:
    """Write a synthetic map: a smooth random zarr store (--shape), or the bag of an exploration (--explore).

    --shape: the map (uint8 'occupancy', p = v / 255) is coarse Gaussian noise every 64 cells,
    interpolated and passed through a sigmoid; it is the same for the same shape and seed.

    --explore MAP: a robot starts on a free cell of MAP and drives straight, turning where
    blocked; its range sensor casts rays all around, and each ray makes the cells it crosses
    known up to the first occupied one. The bag holds what a SLAM node publishes: a whole
    nav_msgs/OccupancyGrid on /map every --full-every messages and map_msgs/OccupancyGridUpdate
    patches on /map_updates between (the cells first seen), 5 messages a second.
    """
    if (shape_text is None) == (explore_map is None):
        raise InputError("synth: give exactly one of --shape (a zarr map) and --explore MAP (a bag of an exploration)")
    start = time.perf_counter()
    if explore_map is not None:
        summary = explore_bag(
            explore_map, out_path, messages=messages, full_every=full_every, sensor_range=sensor_range, seed=seed
        )
        click.echo(f"{summary}, seed {seed}, in {time.perf_counter() - start:.1f} s")
        return
    from ..io.synthetic import write_synthetic_zarr

    shape = parse_shape(shape_text)
    write_synthetic_zarr(out_path, shape, seed=seed)
    click.echo(
        f"wrote {out_path}: {'x'.join(map(str, shape))} cells, seed {seed}, in {time.perf_counter() - start:.1f} s"
    )


def explore_bag(map_path, out_path, *, messages: int, full_every: int, sensor_range, seed: int) -> str:
    """Simulate an exploration of the map at ``map_path``; write its messages to a new bag.

    Returns the summary line. The map's frame (a ROS map's resolution, origin and yaw) is the
    grid's; a map without one gets :data:`DEFAULT_RESOLUTION` and the origin at 0.
    """
    from ..export.bags import GridBagWriter
    from ..io import read_map
    from ..io.bags import GridInfo
    from ..live import explore

    world = read_map(map_path)
    if world.occupancy is None or world.occupancy.ndim != 2:
        raise InputError(f"--explore: {map_path}: needs a 2-D occupancy map (such as a MovingAI or ROS map)")
    rows, cols = world.occupancy.shape
    frame = world.frame
    resolution = float(frame.resolution) if frame is not None else DEFAULT_RESOLUTION
    x, y = (float(frame.origin[0]), float(frame.origin[1])) if frame is not None else (0.0, 0.0)
    yaw = float(frame.yaw) if frame is not None else 0.0
    info = GridInfo(
        resolution=resolution,
        width=cols,
        height=rows,
        origin=(x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
    )
    counts = {"grid": 0, "update": 0}
    with GridBagWriter(out_path) as writer:
        steps = explore(
            world.occupancy,
            messages=messages,
            full_every=full_every,
            sensor_range=sensor_range,
            seed=seed,
            known=world.known,
        )
        for index, message in enumerate(steps):
            timestamp = START_NS + index * PERIOD_NS
            stamp = (timestamp // 10**9, timestamp % 10**9)
            if message.kind == "grid":
                writer.write_grid("/map", timestamp, stamp, "map", info, message.data)
            else:
                writer.write_update("/map_updates", timestamp, stamp, "map", message.x, message.y, message.data)
            counts[message.kind] += 1
    return (
        f"wrote {out_path} (ROS {writer.ros_version}): {messages} messages of a {cols} x {rows} map, "
        f"{counts['grid']} on /map and {counts['update']} on /map_updates"
    )
