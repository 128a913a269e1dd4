"""``ibtree stream`` over an exploration bag against solving every message afresh.

The bag: ``ibtree synth --explore`` of the MovingAI map Aurora (768 x 1024 cells, from
``../shared/data``), 1,000 messages: a full ``/map`` every 50, patches on ``/map_updates``
in between. Measured in the same run:

* the wall time of ``ibtree stream BAG --beta B --out OUT`` as a subprocess (process start,
  imports, reading, solving and writing the output bag included), the median of
  ``--repeats`` runs after one untimed run. The subprocess runs as an installed ibtree
  does, with its modules' bytecode compiled (pip compiles it at install; here the untimed
  run writes it under a temporary ``PYTHONPYCACHEPREFIX``, also where the environment sets
  ``PYTHONDONTWRITEBYTECODE``) and Numba's cache filled;
* the time to solve every message's map afresh in one process (Numba loaded, the map
  rebuilt from the messages outside the timing): ``q_tree_search`` of
  ``Problem.from_occupancy(occupancy, prior, known=known)`` from the float64 arrays of
  :func:`ibtree.live.grid_problem_arrays`, the median of ``--repeats`` passes, one beside
  each timed stream run (the first just before it, with the output's check; the others just
  after), so that a machine whose speed drifts slows both sides alike.

Target: stream / fresh <= 1/10, with every output message equal to the fresh solve's grid
(updates: exactly the bounding box of the changed cells). Prints both medians, the ratio and
the count of unequal messages; and, as a figure less moved by other processes on the
machine, the same ratio of CPU times (the stream process's user + system time; the fresh
solves' process time, all their threads: with the parallel kernels on an idle machine the
fresh wall time is below it, so this ratio is a lower bound of the wall-time one there).

Usage: ``python benchmarks/stream.py [--messages N] [--beta B] [--map PATH] [--repeats R]``
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_MAP = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "movingai" / "Aurora.map"


def fresh_solves(bag: Path, beta: float) -> tuple[float, float]:
    """Seconds (wall, CPU) to solve every message's map afresh (maps rebuilt outside the timing)."""
    import ibtree
    from ibtree.io.bags import open_grid_bag
    from ibtree.live import grid_problem_arrays

    solving, cpu, current = 0.0, 0.0, None
    with open_grid_bag(bag) as reader:
        for message in reader:
            if message.kind == "grid":
                current = message.data.copy()
            elif message.data.size:
                h, w = message.data.shape
                current[message.y : message.y + h, message.x : message.x + w] = message.data
            occupancy, known, prior = grid_problem_arrays(current)
            start, start_cpu = time.perf_counter(), time.process_time()
            ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior, known=known), beta)
            solving += time.perf_counter() - start
            cpu += time.process_time() - start_cpu
    return solving, cpu


def fresh_and_compare(bag: Path, out: Path, beta: float) -> tuple[float, float, int, int]:
    import numpy as np
    from rosbags.highlevel import AnyReader

    import ibtree
    from ibtree.core.kernels import KERNELS
    from ibtree.io.bags import open_grid_bag
    from ibtree.live import abstraction_values, grid_problem_arrays

    KERNELS.compiled()
    solving, cpu, unequal, count, previous = 0.0, 0.0, 0, 0, None
    with open_grid_bag(bag) as reader, AnyReader([out]) as written:
        topics = {c.topic: c for c in written.connections}
        answers = written.messages(connections=[topics["/map_abstraction"], topics["/map_abstraction_updates"]])
        current = state = None
        for message in reader:
            if message.kind == "grid":
                current = message.data.copy()
            elif message.data.size:
                h, w = message.data.shape
                current[message.y : message.y + h, message.x : message.x + w] = message.data
            occupancy, known, prior = grid_problem_arrays(current)
            start, start_cpu = time.perf_counter(), time.process_time()
            tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior, known=known), beta)
            solving += time.perf_counter() - start
            cpu += time.process_time() - start_cpu
            expected = abstraction_values(tree)
            connection, _, raw = next(answers)
            answer = written.deserialize(raw, connection.msgtype)
            good = (answer.header.stamp.sec, answer.header.stamp.nanosec) == message.stamp
            if message.kind == "grid":
                state = np.asarray(answer.data).reshape(answer.info.height, answer.info.width).copy()
            else:
                changed = np.nonzero(previous != expected)
                if changed[0].size:
                    box = (
                        int(changed[1].min()),
                        int(changed[0].min()),
                        int(changed[1].max() - changed[1].min() + 1),
                        int(changed[0].max() - changed[0].min() + 1),
                    )
                else:
                    box = (0, 0, 0, 0)
                good &= (answer.x, answer.y, answer.width, answer.height) == box
                if answer.width:
                    state[answer.y : answer.y + answer.height, answer.x : answer.x + answer.width] = np.asarray(
                        answer.data
                    ).reshape(answer.height, answer.width)
            good &= bool((state == expected).all())
            unequal += not good
            count += 1
            previous = expected
    return solving, cpu, unequal, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=1000)
    parser.add_argument("--beta", type=float, default=50.0)
    parser.add_argument("--map", type=Path, default=DEFAULT_MAP)
    parser.add_argument("--repeats", type=int, default=3, help="timed stream runs and fresh passes (medians)")
    args = parser.parse_args()
    if not args.map.exists():
        sys.exit(f"benchmark map {args.map} not found (it is in the project's shared data)")
    ibtree_cli = [sys.executable, "-m", "ibtree"]
    folder = Path(tempfile.mkdtemp(prefix="ibtree-stream-"))
    try:
        bag = folder / "run.bag"
        subprocess.run(
            ibtree_cli
            + [
                "synth",
                "--explore",
                str(args.map),
                "--out",
                str(bag),
                "--messages",
                str(args.messages),
                "--full-every",
                "50",
            ],
            check=True,
        )
        env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = str(folder / "bytecode")
        walls, cpus, passes = [], [], []
        for run in range(args.repeats + 1):
            out = folder / f"abstraction{run}"
            command = ibtree_cli + ["stream", str(bag), "--beta", str(args.beta), "--out", str(out), "--no-progress"]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if not run:  # the first run writes the bytecode (and Numba's cache, if empty)
                *first, unequal, count = fresh_and_compare(bag, out, args.beta)
                continue
            walls.append(time.perf_counter() - start)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            # A fresh pass beside each timed run (see the module docstring).
            passes.append(tuple(first) if run == 1 else fresh_solves(bag, args.beta))
        fresh_runs = [wall for wall, _ in passes]
        fresh_cpu = statistics.median(cpu for _, cpu in passes)
        streamed, fresh = statistics.median(walls), statistics.median(fresh_runs)
        ratio = streamed / fresh
        verdict = "holds" if ratio <= 0.1 and unequal == 0 else "MISSED"
        print(
            f"{args.map.name}, {count} messages, beta {args.beta:g}, medians of {args.repeats}: ibtree stream "
            f"{streamed:.2f} s wall (process start included; runs {', '.join(f'{w:.2f}' for w in walls)}); "
            f"fresh solves {fresh:.2f} s (passes {', '.join(f'{f:.2f}' for f in fresh_runs)}); ratio {ratio:.4f} "
            f"(target <= 0.1: {verdict}); messages unequal to the fresh solve: {unequal}; CPU: stream "
            f"{statistics.median(cpus):.2f} s, fresh {fresh_cpu:.2f} s, ratio {statistics.median(cpus) / fresh_cpu:.4f}"
        )
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
