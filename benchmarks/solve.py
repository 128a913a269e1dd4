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

Usage: ``python benchmarks/solve.py [--repeats N] [--sizes 1024,4096,8192]``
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="1024,4096,8192")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.child, args.repeats)))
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
