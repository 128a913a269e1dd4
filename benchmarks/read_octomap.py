"""Reading an OctoMap ``.bt``: ibtree's numpy parser against pyoctomap (OctoMap's C++ reader).

Two parts, each with ratios against the native parse measured in the same run:

* **Fresh processes** (the goal): the ``read`` time that ``ibtree solve FILE --beta 100
  --verbose`` prints (read and problem built, imports excluded), median over ``--processes``
  (default 7, at least 5) new interpreters, against pyoctomap's ``readBinary`` in as many new
  interpreters (its import excluded too), and the CPU time of the same read (which load does
  not stretch). The goal: read <= 0.3 s.
* **One process, warm** (medians of 7 runs): pyoctomap's ``readBinary`` alone (the native
  parse, a floor no Python reader beats), the old path through pyoctomap (``readBinary`` plus
  the walk over its leaves that densifying needs), ibtree's parser alone and
  ``ibtree.io.read_map`` whole (parse and densify).

Usage: ``python benchmarks/read_octomap.py [FILE.bt] [--processes N]`` (default
``tests/data/octomap/geb079.bt``; the shared copy is the same file).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from ibtree.io import read_map
from ibtree.io.octomap import parse_octree, read_octomap_header

REPEATS = 7
#: The goal for the read of ``ibtree solve FILE --beta 100`` in a fresh process (seconds).
GOAL_S = 0.3
_NATIVE = (
    "import sys, time, pyoctomap\n"
    "start = time.perf_counter()\n"
    "tree = pyoctomap.OcTree(0.1)\n"
    "assert tree.readBinary(sys.argv[1])\n"
    "print(time.perf_counter() - start)\n"
)


# What the solve command times as its read (read_map and the problem), in CPU seconds too:
# the machine's load stretches the wall clock, not the work.
_OURS_CPU = (
    "import sys, time\n"
    "from ibtree.cli.solve import build_problem\n"
    "from ibtree.io.read import read_map\n"
    "wall, cpu = time.perf_counter(), time.process_time()\n"
    "build_problem(read_map(sys.argv[1]), None)\n"
    "print(time.perf_counter() - wall, time.process_time() - cpu)\n"
)


def _median(function) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _fresh_reads(path: Path, processes: int) -> tuple[list[float], list[float], list[float]]:
    """Read seconds of ``ibtree solve --verbose``, of pyoctomap's readBinary and the CPU
    seconds of the same read, each in ``processes`` new interpreters (alternated, so that load
    changes hit them alike)."""
    command = [sys.executable, "-m", "ibtree", "solve", str(path), "--beta", "100", "--verbose"]
    ours, native, cpu = [], [], []
    environment = dict(os.environ)
    for _ in range(processes):
        run = subprocess.run(
            [sys.executable, "-c", _OURS_CPU, str(path)], capture_output=True, text=True, check=True, env=environment
        )
        cpu.append(float(run.stdout.split()[1]))
        run = subprocess.run(command, capture_output=True, text=True, check=True, env=environment)
        found = re.search(r"read ([0-9.]+) s", run.stdout + run.stderr)
        if found is None:
            raise SystemExit(f"no read time in the output of {' '.join(command)}:\n{run.stdout}{run.stderr}")
        ours.append(float(found.group(1)))
        run = subprocess.run(
            [sys.executable, "-c", _NATIVE, str(path)], capture_output=True, text=True, check=True, env=environment
        )
        native.append(float(run.stdout.strip()))
    return ours, native, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "file", nargs="?", default=str(Path(__file__).resolve().parents[1] / "tests" / "data" / "octomap" / "geb079.bt")
    )
    parser.add_argument("--processes", type=int, default=7)
    arguments = parser.parse_args()
    path = Path(arguments.file)
    processes = max(5, arguments.processes)
    import pyoctomap

    ours, native, cpu = _fresh_reads(path, processes)
    read, floor = statistics.median(ours), statistics.median(native)
    print(f"{path.name}: fresh processes, median of {processes} each")
    print(f"  ibtree solve --beta 100 --verbose: read {read * 1000:8.1f} ms   {read / floor:6.2f} x native parse")
    print(f"  pyoctomap readBinary (native)    : {floor * 1000:8.1f} ms")
    print(f"  the same read, CPU time          : {statistics.median(cpu) * 1000:8.1f} ms (load-independent)")
    verdict = "holds" if read <= GOAL_S else "does not hold"
    print(f"  goal read <= {GOAL_S:g} s: {read:.3f} s, {read / GOAL_S:.2f} of the goal ({verdict})")

    def native_parse():
        tree = pyoctomap.OcTree(0.1)
        tree.readBinary(str(path))
        return tree

    def native_with_leaves():
        tree = native_parse()
        for leaf in tree.begin_leafs():
            leaf.getCoordinate(), leaf.getDepth(), tree.isNodeOccupied(leaf.current_node)

    def ours_parse():
        size, _resolution, offset = read_octomap_header(path)
        parse_octree(path.read_bytes()[offset:], size)

    rows = [
        ("pyoctomap readBinary (native parse)", _median(native_parse)),
        ("pyoctomap readBinary + leaf walk", _median(native_with_leaves)),
        ("ibtree parse_octree", _median(ours_parse)),
        ("ibtree read_map (parse + densify)", _median(lambda: read_map(path))),
    ]
    floor = rows[0][1]
    print(f"{path.name}: one process, median of {REPEATS} runs")
    for name, seconds in rows:
        print(f"  {name:<38} {seconds * 1000:9.1f} ms   {seconds / floor:6.2f} x native parse")


if __name__ == "__main__":
    main()
