"""Reading an OctoMap ``.bt``: ibtree's numpy parser against pyoctomap (OctoMap's C++ reader).

Prints medians of 7 runs for: pyoctomap's ``readBinary`` alone (the native parse, a floor no
Python reader beats), the old path through pyoctomap (``readBinary`` plus the walk over its
leaves that densifying needs), ibtree's parser alone and ``ibtree.io.read_map`` whole (parse
and densify), with ratios against the native parse measured in the same run.

Usage: ``python benchmarks/read_octomap.py [FILE.bt]`` (default ``tests/data/octomap/geb079.bt``).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from ibtree.io import read_map
from ibtree.io.octomap import parse_octree, read_octomap_header

REPEATS = 7


def _median(function) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    path = (
        Path(sys.argv[1])
        if len(sys.argv) > 1
        else Path(__file__).resolve().parents[1] / "tests" / "data" / "octomap" / "geb079.bt"
    )
    import pyoctomap

    def native():
        tree = pyoctomap.OcTree(0.1)
        tree.readBinary(str(path))
        return tree

    def native_with_leaves():
        tree = native()
        for leaf in tree.begin_leafs():
            leaf.getCoordinate(), leaf.getDepth(), tree.isNodeOccupied(leaf.current_node)

    def ours_parse():
        size, _resolution, offset = read_octomap_header(path)
        parse_octree(path.read_bytes()[offset:], size)

    rows = [
        ("pyoctomap readBinary (native parse)", _median(native)),
        ("pyoctomap readBinary + leaf walk", _median(native_with_leaves)),
        ("ibtree parse_octree", _median(ours_parse)),
        ("ibtree read_map (parse + densify)", _median(lambda: read_map(path))),
    ]
    floor = rows[0][1]
    print(f"{path.name}: median of {REPEATS} runs")
    for name, seconds in rows:
        print(f"  {name:<38} {seconds * 1000:9.1f} ms   {seconds / floor:6.2f} x native parse")


if __name__ == "__main__":
    main()
