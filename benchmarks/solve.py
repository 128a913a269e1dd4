"""Speed and memory of ``q_tree_search(Problem.from_occupancy(occ), 100)``.

For smooth random occupancy maps of 1024², 4096² and 8192² cells it prints the median time
of the whole solve (problem construction, the level pass, the search and the result), the
median time of one vectorised ``scipy.special.xlogy`` pass over the float64 p(x, y) of the
same map measured in the same run (the floor any exact method pays: every measure needs
``p log p`` of every cell), their ratio, and the solve's extra peak RSS relative to the bytes
of that p(x, y). Targets: ratio <= 3 and extra peak RSS <= 4x at 4096² and 8192².

ibtree's own ``v log v`` uses numpy's vectorised ``log``, which is faster per element than
``xlogy``; so that the comparison flatters nothing, a second floor is printed too: one pass
of ``v * log(v)`` with numpy over the same array (``log(max(v, tiny)) * v``, in place in one
new array, as ``xlogy`` writes one), and the solve's ratio to it.

Each size runs in a fresh subprocess so that peak RSS is that size's alone.

With ``--discrete``: discrete maps of ``--discrete-side``² cells (8192²) given as integers, a
binary rooms-and-discs bool map, the smooth map at 256 grey levels (uint8, ``levels=255``) and
cut into 6 class labels, each solved by ``q_tree_search(problem, 100)`` (the counting level
pass); the median solve time against one xlogy pass over a float64 (2, side, side) p(x, y)
and against one ``np.count_nonzero`` over the uint8 grid, interleaved in the same process;
and the median time of the first read of the solved tree's per-leaf arrays (rows, p(t),
p(y|t); built on first read, not by the solve). Then the peak RSS of a ``--memory-side``²
(32768²) bool map solved in memory, in a process of its own (the map is 1 GiB). Goals
of the counting pass: binary <= 0.1 of xlogy and <= 25 (aim 10) of count_nonzero; 256
levels and labels <= 0.2 of the binary map's xlogy; peak RSS <= 2 GiB.

The levels and labels goal is against THAT SAME xlogy floor, the binary map's: their own
floors are dearer (about 1.9x), because scipy's ``xlogy`` skips the log where x == 0 and the
binary p(x, y) is half zeros. So their rows also time one xlogy pass over the binary map's
p(x, y), interleaved in the same run, and print the solve's ratio to it ("vs binary"): that
ratio is the one the goal reads (<= 0.2); the "ratio" column beside their own floor is for
information.

Usage: ``python benchmarks/solve.py [--repeats N] [--sizes 1024,4096,8192]``,
``python benchmarks/solve.py --discrete [--discrete-side 8192] [--memory-side 32768]
[--kinds binary,levels,labels]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

from memory import peak_rss, touch_memory


def smooth_occupancy(side: int, seed: int = 0):
    """Smooth random occupancy: coarse noise upsampled bilinearly, through a sigmoid."""
    import numpy as np
    from scipy.ndimage import zoom

    rng = np.random.default_rng(seed)
    coarse = rng.normal(size=(side // 64 + 1, side // 64 + 1)) * 3.0
    field = zoom(coarse, side / coarse.shape[0], order=1)[:side, :side]
    return 1.0 / (1.0 + np.exp(-field))


def measure(side: int, repeats: int) -> dict:
    import numpy as np
    from scipy.special import xlogy

    import ibtree

    # A process that solves maps keeps Numba loaded: its start (about a second, even with
    # cached machine code) is left out, and the fused level pass is used from 2**18 cells.
    ibtree.core.kernels.KERNELS.compiled()

    occupancy = smooth_occupancy(side)
    joint_bytes = 2 * occupancy.size * 8
    # The floors' own input, built before the baseline so that it is not counted as the
    # solve's extra memory (the solve builds its own p(x, y) inside Problem).
    joint = np.stack([1.0 - occupancy, occupancy], axis=-1) / occupancy.size
    base_rss = peak_rss()
    # The three measurements alternate within every repeat, so that all of them see the
    # same state of the machine (these VMs make the first touch of fresh memory costly).
    # A first, untimed solve gives the peak RSS before any floor has run (ru_maxrss is the
    # process's peak so far) and warms both the code and the allocator.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100)
    result = (tree.n_leaves, tree.I_TY, tree.I_XY)
    del tree
    solve_rss = peak_rss()
    floor_times, log_times, solve_times = [], [], []
    tiny = np.nextafter(0.0, 1.0)  # max(v, tiny) keeps v > 0 and makes 0 log 0 = 0 * log(tiny) = 0
    # Before each measurement the same memory state: 3x p(x, y) covers what any of them allocates.
    for _ in range(repeats):
        touch_memory(3 * joint_bytes)
        start = time.perf_counter()
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 100)
        solve_times.append(time.perf_counter() - start)
        del tree
        touch_memory(3 * joint_bytes)
        start = time.perf_counter()
        xlogy(joint, joint)
        floor_times.append(time.perf_counter() - start)
        touch_memory(3 * joint_bytes)
        start = time.perf_counter()
        # One new array, as xlogy's output (temporaries of 1 GiB would time page faults).
        values = np.maximum(joint, tiny)
        np.log(values, out=values)
        values *= joint
        del values
        log_times.append(time.perf_counter() - start)
    floor, solve = statistics.median(floor_times), statistics.median(solve_times)
    log_floor = statistics.median(log_times)
    return {
        "side": side,
        "floor_s": floor,
        "solve_s": solve,
        "ratio": solve / floor,
        "log_floor_s": log_floor,
        "log_ratio": solve / log_floor,
        "extra_rss_x": (solve_rss - base_rss) / joint_bytes,
        "joint_mib": joint_bytes / 2**20,
        "n_leaves": result[0],
        "I_TY/I_XY": result[1] / result[2],
    }


# -- the --discrete section (pasted into benchmarks/solve.py) ----------------------------------------
def rooms_and_discs(side: int, seed: int = 0):
    """A MovingAI-like binary map (bool): walls on a 16 x 16 grid of rooms with doors, and
    random filled discs."""
    import numpy as np

    rng = np.random.default_rng(seed)
    occupied = np.zeros((side, side), dtype=bool)
    step = max(side // 16, 64)
    for k in range(0, side, step):
        occupied[k : k + 3, :] = True
        occupied[:, k : k + 3] = True
    for k in range(0, side, step):
        for j in range(0, side, step):
            door = int(rng.integers(8, step - 40))
            occupied[k : k + 3, j + door : j + door + 32] = False
            occupied[k + door : k + door + 32, j : j + 3] = False
    for _ in range(200):
        row, col = rng.integers(0, side, size=2)
        radius = int(rng.integers(5, max(side // 40, 6)))
        rows = slice(max(0, row - radius), min(side, row + radius + 1))
        cols = slice(max(0, col - radius), min(side, col + radius + 1))
        y = np.arange(rows.start, rows.stop)[:, None] - row
        x = np.arange(cols.start, cols.stop)[None, :] - col
        occupied[rows, cols] |= y * y + x * x <= radius * radius
    return occupied


def discrete_map(kind: str, side: int):
    """The benchmark's discrete maps: ``binary`` (bool rooms and discs), ``levels`` (the smooth
    map quantised to 0-255, uint8) and ``labels`` (the smooth map cut into 6 classes, uint8)."""
    import numpy as np

    if kind == "binary":
        return rooms_and_discs(side)
    smooth = smooth_occupancy(side)
    if kind == "levels":
        return np.rint(smooth * 255.0).astype(np.uint8)
    return np.minimum((smooth * 6.0).astype(np.uint8), 5)


def discrete_problem(kind: str, grid):
    import ibtree

    if kind == "labels":
        return ibtree.Problem.from_labels(grid, 6)
    if kind == "levels":
        return ibtree.Problem.from_occupancy(grid, levels=255)
    return ibtree.Problem.from_occupancy(grid)


def measure_discrete(kind: str, side: int, repeats: int) -> dict:
    """Median solve time of a discrete map against one xlogy pass over a float64 (2, side,
    side) p(x, y) (the map's occupancy, a label map's classes scaled to [0, 1]) and one
    ``np.count_nonzero`` over the uint8 grid, interleaved."""
    import numpy as np
    from scipy.special import xlogy

    import ibtree
    from ibtree.core.count_kernels import KERNELS as COUNT_KERNELS

    # A process that solves maps keeps Numba loaded (its start, about a second, left out).
    ibtree.core.kernels.KERNELS.compiled()
    COUNT_KERNELS.compiled()
    warm = discrete_map(kind, 512)
    warm.flags.writeable = False
    ibtree.q_tree_search(discrete_problem(kind, warm), 100)

    grid = discrete_map(kind, side)
    grid.flags.writeable = False  # kept by the Problem as it is (a caller's array would be copied)
    as_bytes = grid.view(np.uint8)
    # A valid p(x, y) of shape (2, side, side) for every map: a label map's classes scaled to
    # [0, 1] (its labels as they are would make 1 - occupancy negative, and xlogy of negative
    # values takes its slower NaN path, a floor too high).
    scale = {"levels": 255.0, "labels": 5.0}.get(kind, 1.0)
    occupancy = grid / scale
    joint = np.stack([1.0 - occupancy, occupancy]) / occupancy.size
    del occupancy
    # The goal's floor for every map: one xlogy pass over the binary map's p(x, y).
    binary_joint = None
    if kind != "binary":
        binary = rooms_and_discs(side).astype(np.float64)
        binary_joint = np.stack([1.0 - binary, binary]) / binary.size
        del binary
    levels = ibtree.compute_levels(discrete_problem(kind, grid))
    counted = levels.counts is not None
    tree = ibtree.q_tree_search(levels, 100)
    result = (tree.n_leaves, tree.I_TY, tree.I_XY)
    del tree, levels
    floor_times, count_times, solve_times, read_times, binary_times = [], [], [], [], []
    for _ in range(repeats):
        touch_memory(joint.nbytes)
        start = time.perf_counter()
        tree = ibtree.q_tree_search(discrete_problem(kind, grid), 100)
        solve_times.append(time.perf_counter() - start)
        # The per-leaf arrays are built on first read: what a caller reading them pays more.
        start = time.perf_counter()
        arrays = (tree.leaves, tree.p_t, tree.p_y_given_t)
        read_times.append(time.perf_counter() - start)
        del tree, arrays
        touch_memory(joint.nbytes)
        start = time.perf_counter()
        xlogy(joint, joint)
        floor_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        np.count_nonzero(as_bytes)
        count_times.append(time.perf_counter() - start)
        if binary_joint is not None:
            touch_memory(binary_joint.nbytes)
            start = time.perf_counter()
            xlogy(binary_joint, binary_joint)
            binary_times.append(time.perf_counter() - start)
    solve, floor, count, read = (statistics.median(t) for t in (solve_times, floor_times, count_times, read_times))
    binary_floor = statistics.median(binary_times) if binary_times else floor
    return {
        "kind": kind,
        "side": side,
        "solve_s": solve,
        "xlogy_s": floor,
        "count_nonzero_s": count,
        "xlogy_ratio": solve / floor,
        "binary_xlogy_s": binary_floor,
        "binary_ratio": solve / binary_floor,
        "count_ratio": solve / count,
        "read_s": read,
        "counted": counted,
        "n_leaves": result[0],
        "I_TY/I_XY": result[1] / result[2],
    }


def measure_discrete_memory(side: int) -> dict:
    """Peak RSS of solving a ``side``^2 bool map in memory (this process holds nothing else)."""
    import ibtree

    grid = rooms_and_discs(side)
    grid.flags.writeable = False
    before = peak_rss()
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(grid), 100)
    return {
        "side": side,
        "map_gib": grid.nbytes / 2**30,
        "peak_rss_gib": peak_rss() / 2**30,
        "before_solve_gib": before / 2**30,
        "n_leaves": tree.n_leaves,
    }


def run_discrete(args) -> None:
    """The --discrete section: the three maps at ``--discrete-side``, then the memory run."""
    print(
        f"{'map':>8} {'cells':>11} {'solve':>8} {'xlogy':>8} {'ratio':>6} {'count_nonzero':>14} "
        f"{'ratio':>7} {'leaves':>9} {'read':>7} counted {'bin xlogy':>9} {'vs binary':>9}  (medians of "
        f"{args.repeats}, same run; read: first read of the leaves' rows, p(t), p(y|t); vs binary: solve / the "
        "binary map's xlogy floor, the goal's ratio)"
    )
    for kind in args.kinds.split(","):
        row = json.loads(
            subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--discrete-child",
                    kind,
                    "--discrete-side",
                    str(args.discrete_side),
                    "--repeats",
                    str(args.repeats),
                ],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )
        side = row["side"]
        print(
            f"{kind:>8} {side:>5}x{side:<5} {row['solve_s']:>7.3f}s {row['xlogy_s']:>7.3f}s "
            f"{row['xlogy_ratio']:>6.3f} {row['count_nonzero_s'] * 1e3:>12.2f}ms {row['count_ratio']:>7.1f} "
            f"{row['n_leaves']:>9} {row['read_s']:>6.3f}s {row['counted']!s:>7} {row['binary_xlogy_s']:>8.3f}s "
            f"{row['binary_ratio']:>9.3f}"
        )
    if args.memory_side:
        row = json.loads(
            subprocess.run(
                [sys.executable, __file__, "--memory-child", str(args.memory_side)],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )
        print(
            f"bool map {row['side']}^2 in memory: peak RSS {row['peak_rss_gib']:.2f} GiB "
            f"(map {row['map_gib']:.2f} GiB, {row['before_solve_gib']:.2f} GiB before the solve), "
            f"{row['n_leaves']} leaves"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="1024,4096,8192")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    parser.add_argument(
        "--discrete",
        action="store_true",
        help="discrete maps (bool, 256 levels, 6 labels) solved by counting, and the memory run",
    )
    parser.add_argument("--discrete-side", type=int, default=8192)
    parser.add_argument("--kinds", default="binary,levels,labels", help="discrete maps to measure")
    parser.add_argument("--memory-side", type=int, default=32768, help="side of the memory run (0: none)")
    parser.add_argument("--discrete-child", help=argparse.SUPPRESS)
    parser.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.child, args.repeats)))
        return
    if args.discrete_child:
        print(json.dumps(measure_discrete(args.discrete_child, args.discrete_side, args.repeats)))
        return
    if args.memory_child:
        print(json.dumps(measure_discrete_memory(args.memory_child)))
        return
    if args.discrete:
        run_discrete(args)
        return
    print(
        f"{'cells':>11} {'p(x,y)':>9} {'xlogy floor':>12} {'solve':>9} {'ratio':>6} "
        f"{'np.log floor':>13} {'ratio':>6} {'extra RSS':>10} {'leaves':>9}  (medians of {args.repeats})"
    )
    for side in (int(s) for s in args.sizes.split(",")):
        output = subprocess.run(
            [sys.executable, __file__, "--child", str(side), "--repeats", str(args.repeats)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        row = json.loads(output)
        print(
            f"{side:>5}x{side:<5} {row['joint_mib']:>6.0f}MiB {row['floor_s']:>11.3f}s "
            f"{row['solve_s']:>8.3f}s {row['ratio']:>6.2f} {row['log_floor_s']:>12.3f}s "
            f"{row['log_ratio']:>6.2f} {row['extra_rss_x']:>9.2f}x "
            f"{row['n_leaves']:>9}"
        )


if __name__ == "__main__":
    main()
