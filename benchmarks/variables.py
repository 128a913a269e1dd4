"""Speed of a several-variable solve against the one-variable solve of the same map.

At 4096² (by default) it times, in the same process and alternating within every repeat:

* the one-variable solve ``q_tree_search(Problem.from_occupancy(occupancy), 100)`` (2 class
  columns: what every existing map runs),
* the same map as one K = 2 variable through ``Problem.from_conditional`` (2 columns, the
  ``(*grid, K)`` input form the several-variable API takes),
* three variables, occupancy (K = 2) and terrain (K = 3) relevant, people (K = 2) private:
  ``q_tree_search(Problem.from_variables(...), 100)``, 7 class columns,

each from the input arrays to the finished tree (validation, the level pass, the search and
the result), and prints the medians and the ratio of the three-variable solve to each
one-variable solve. The goal's denominator is the ``from_occupancy`` solve (the one a user
runs on an occupancy map); the ``from_conditional`` one is printed beside it. Goal: <= 3.5
(the ratio of columns, 7 / 2), aim <= 2. Process CPU time (both threads) is timed too: on a
machine others load, it is the steadier of the two. Peak RSS of the whole run is printed
(one process).

Usage: ``python benchmarks/variables.py [--repeats N] [--side 4096]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from memory import peak_rss, touch_memory


def smooth(side: int, seed: int, channels: int = 1):
    """Smooth random fields in (0, 1): coarse noise upsampled bilinearly, through a sigmoid."""
    import numpy as np
    from scipy.ndimage import zoom

    rng = np.random.default_rng(seed)
    coarse = rng.normal(size=(channels, side // 64 + 1, side // 64 + 1)) * 3.0
    field = zoom(coarse, (1, side / coarse.shape[1], side / coarse.shape[2]), order=1)[:, :side, :side]
    return 1.0 / (1.0 + np.exp(-field))


def maps(side: int):
    """Occupancy (side, side) and the three variables' ``(side, side, K)`` arrays."""
    import numpy as np

    occupancy = smooth(side, 0)[0]
    as_classes = np.stack([1.0 - occupancy, occupancy], axis=-1)
    scores = smooth(side, 1, 3)
    terrain = np.moveaxis(scores / scores.sum(axis=0), 0, -1).copy()
    people = smooth(side, 2)[0]
    people = np.stack([1.0 - people, people], axis=-1)
    return occupancy, as_classes, terrain, people


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--side", type=int, default=4096)
    args = parser.parse_args()

    import ibtree
    from ibtree.core.kernels import KERNELS

    KERNELS.compiled()  # Numba loaded, as in any process that solves maps
    occupancy, as_classes, terrain, people = maps(args.side)

    frozen = [array.copy() for array in (as_classes, terrain, people)]
    for array in frozen:
        array.setflags(write=False)
    solves = {
        "one variable, from_occupancy (2 columns)": lambda: ibtree.Problem.from_occupancy(occupancy),
        "one variable, from_conditional (2 columns)": lambda: ibtree.Problem.from_conditional(as_classes),
        "three variables, from_variables (7 columns)": lambda: ibtree.Problem.from_variables(
            relevant={"occupancy": as_classes, "terrain": terrain},
            private={"people": people},
            weights={"terrain": 0.5, "people": 0.5},
        ),
        # The same, with inputs the caller made read-only: kept as views, not copied.
        "three variables, read-only inputs (7 columns)": lambda: ibtree.Problem.from_variables(
            relevant={"occupancy": frozen[0], "terrain": frozen[1]},
            private={"people": frozen[2]},
            weights={"terrain": 0.5, "people": 0.5},
        ),
    }
    results = {}
    for name, build in solves.items():  # warm code and allocator, and check what is solved
        tree = ibtree.q_tree_search(build(), 100)
        results[name] = (tree.n_leaves, {k: round(v, 4) for k, v in tree.information.items()})
        del tree
    times = {name: [] for name in solves}
    cpu = {name: [] for name in solves}
    scratch = 3 * as_classes.nbytes
    for _ in range(args.repeats):
        for name, build in solves.items():
            touch_memory(scratch)
            start, start_cpu = time.perf_counter(), time.process_time()
            tree = ibtree.q_tree_search(build(), 100)
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
            del tree
    medians = {name: statistics.median(values) for name, values in times.items()}
    cpu_medians = {name: statistics.median(values) for name, values in cpu.items()}
    several = medians["three variables, from_variables (7 columns)"]
    several_cpu = cpu_medians["three variables, from_variables (7 columns)"]
    print(f"{args.side}x{args.side}, beta = 100, medians of {args.repeats} (alternating)")
    for name, value in medians.items():
        leaves, information = results[name]
        ratio = several / value
        print(
            f"  {name:<46} {value:7.3f} s (CPU {cpu_medians[name]:6.3f} s)   three-variable / this = "
            f"{ratio:5.2f} (CPU {several_cpu / cpu_medians[name]:5.2f})   {leaves} leaves, I(T;V) {information}"
        )
    goal = several / medians["one variable, from_occupancy (2 columns)"]
    goal_cpu = several_cpu / cpu_medians["one variable, from_occupancy (2 columns)"]
    print(
        f"  goal: three-variable / one-variable (from_occupancy) = {goal:.2f} <= 3.5 (aim <= 2); "
        f"CPU time {goal_cpu:.2f}"
    )
    print(f"  peak RSS of the run: {peak_rss() / 2**30:.2f} GiB")


if __name__ == "__main__":
    main()
