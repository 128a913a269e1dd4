"""``ibtree stream``: the abstraction of every map message of a ROS bag, kept up to date as
the map changes, written to a ROS 2 bag (mcap storage) that Foxglove and RViz open."""

from __future__ import annotations

import time

import click

from ..errors import InputError

ABSTRACTION_TOPIC_SUFFIX = "_abstraction"
#: Streams of fewer messages update with the numpy engine of :class:`~ibtree.live.LiveAbstraction`,
#: longer ones with the compiled kernels. Measured on an exploration of a 1024 x 768 map (a
#: patch in 3 of 5 messages, some 3,000 cells each): a numpy update costs about 2 ms more than
#: a compiled one, Numba's start 0.7 to 1 s: they break even at 500 to 800 messages.
NUMPY_BELOW = 500


@click.command("stream")
@click.argument("bag", metavar="IN")
@click.option("--topic", default="/map", show_default=True, help="Topic of nav_msgs/OccupancyGrid messages.")
@click.option(
    "--updates-topic",
    default="/map_updates",
    show_default=True,
    help="Topic of map_msgs/OccupancyGridUpdate messages ('' for none).",
)
@click.option("--beta", type=float, required=True, help="Trade-off beta > 0 (inf allowed).")
@click.option(
    "--unknown",
    type=click.Choice(["ignore", "uncertain"]),
    default="ignore",
    show_default=True,
    help="Unknown cells get p(x) = 0 (ignore) or p(y=1|x) = 0.5 (uncertain); unknown in every output.",
)
@click.option("--out", "out_path", metavar="OUT", required=True, help="New ROS 2 bag (a folder, mcap storage).")
@click.option("--progress/--no-progress", default=None, help="Progress bar (default: on a terminal).")
def stream(bag, topic, updates_topic, beta, unknown, out_path, progress) -> None:
    """Abstract every map of bag IN, updating the tree as the map changes.

    IN is a ROS 1 .bag file or a ROS 2 bag (sqlite3 or mcap). For each nav_msgs/OccupancyGrid
    on --topic, OUT gets a nav_msgs/OccupancyGrid on TOPIC_abstraction (each known cell holds
    100 p(occupied | leaf), unknown cells -1) and the leaf outlines as a
    visualization_msgs/MarkerArray on TOPIC_abstraction/leaves; for each
    map_msgs/OccupancyGridUpdate on --updates-topic, an update on TOPIC_abstraction_updates
    of the cells whose value changed (possibly empty). Every output keeps its input's stamps.
    A grid of a new size, resolution or origin is solved afresh.
    """
    from ..core.search import validate_beta
    from ..export.bags import GridBagWriter
    from ..io.bags import open_grid_bag
    from ..live import LiveGrid

    started = time.perf_counter()
    beta = validate_beta(beta)
    grid_out = topic.rstrip("/") + ABSTRACTION_TOPIC_SUFFIX
    updates_out = grid_out + "_updates"
    leaves_out = grid_out + "/leaves"
    counts = {"grid": 0, "update": 0}
    update_seconds = 0.0
    before_grid = 0
    with open_grid_bag(bag, topic=topic, updates_topic=updates_topic or None) as reader:
        # A short stream updates by numpy: loading Numba (about a second) costs more there.
        engine = "numpy" if reader.total < NUMPY_BELOW else "auto"
        live = LiveGrid(beta, unknown=unknown, engine=engine)
        writer = GridBagWriter(out_path, ros_version=2)
        try:
            with _progress(progress, reader.total) as advance:
                info = None
                for message in reader:
                    if message.kind == "grid":
                        info = message.info
                        out = live.grid(info, message.data)
                        writer.write_grid(grid_out, message.timestamp, message.stamp, message.frame_id, info, out.data)
                        writer.write_outlines(
                            leaves_out,
                            message.timestamp,
                            message.stamp,
                            message.frame_id,
                            live.outlines(info),
                            width=info.resolution / 4,
                        )
                    elif info is None:
                        before_grid += 1
                    else:
                        try:
                            out = live.update(message.x, message.y, message.data)
                        except InputError as error:
                            raise InputError(f"{bag}: {message.topic}: {error}") from None
                        update_seconds += out.seconds
                        writer.write_update(
                            updates_out, message.timestamp, message.stamp, message.frame_id, out.x, out.y, out.data
                        )
                    counts[message.kind] += 1
                    advance()
        except BaseException:
            writer.abort()
            raise
        writer.commit()
        skipped = dict(reader.skipped)
    n_updates = counts["update"] - before_grid
    lines = [
        f"messages  {counts['grid'] + counts['update']} ({counts['grid']} grids on {topic}, "
        f"{counts['update']} updates on {updates_topic or '-'})",
        f"solves    {live.full_solves} afresh (the first grid and {max(live.full_solves - 1, 0)} of a new size, "
        f"resolution or origin); {live.live.rebuilds if live.live else 0} rebuilt at a new prior total",
        f"updates   mean {1000 * update_seconds / max(n_updates, 1):.3f} ms over {n_updates}",
    ]
    if before_grid:
        lines.append(f"skipped   {before_grid} updates before the first grid")
    other = sum(skipped.values())
    if other:
        detail = ", ".join(f"{n} {t} on {p}" for (p, t), n in sorted(skipped.items()))
        lines.append(f"skipped   {other} messages of other topics or types ({detail})")
    lines.append(
        f"wrote     {out_path} (ROS 2, mcap): {grid_out}, {updates_out}, {leaves_out} "
        f"in {time.perf_counter() - started:.1f} s"
    )
    for line in lines:
        click.echo(line)


class _progress:
    """A rich progress bar over ``total`` messages (or nothing), as a context manager that
    gives the function advancing it."""

    def __init__(self, enabled, total: int):
        import sys

        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.total = total
        self._bar = None

    def __enter__(self):
        if not self.enabled:
            return lambda: None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._bar = Progress(
            TextColumn("stream"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), transient=True
        )
        self._bar.start()
        task = self._bar.add_task("messages", total=self.total)
        return lambda: self._bar.advance(task)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()
