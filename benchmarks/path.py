"""Speed and memory of ``beta_path(problem)`` against one ``q_tree_search(problem, 100)``.

For smooth random occupancy maps of 2048² and 4096² cells (Gaussian-filtered white noise,
sigma 8 cells, through a sigmoid; fixed seed) it prints the median of ``--repeats`` timings
of

* ``q_tree_search(problem, 100)``: the level pass, the search and the result for one beta,
* ``beta_path(problem)``: the same level pass, then the critical beta of every node (group
  merging) and the breakpoint table (every distinct critical value with its tree's leaves,
  I(T;X) and I(T;Y)),

both from the same ``Problem`` in the same process, interleaved, and their ratio (target:
at most 5). The Numba kernels are compiled by a warm-up call on a tiny map before
any timing, so compile time is excluded. Also printed: the split of ``beta_path`` into the
level pass and the rest, the number of interior nodes and breakpoints, and the peak RSS of
the process after the first search and after the first path (each size runs in a fresh
subprocess, so the figures are that size's alone).

Usage: ``python benchmarks/path.py [--repeats N] [--sizes 2048,4096]``
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time


def smooth_occupancy(side: int, seed: int = 0):
    """Gaussian-filtered white noise (sigma 8 cells) through a sigmoid: p(y=1|x) in (0, 1)."""
    import numpy as np
    from scipy.ndimage import gaussian_filter

    noise = gaussian_filter(np.random.default_rng(seed).standard_normal((side, side)), 8.0)
    return 1.0 / (1.0 + np.exp(-3.0 * noise / noise.std()))


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def measure(side: int, repeats: int) -> dict:
    import numpy as np

    import ibtree

    # Warm-up: load Numba and compile its kernels (excluded from every timing); a map of
    # 2**18 cells or more takes the fused level pass and the compiled Q pass too.
    ibtree.core.kernels.KERNELS.compiled()
    ibtree.beta_path(ibtree.Problem.from_occupancy(np.random.default_rng(1).random((8, 7))))
    ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.random.default_rng(1).random((600, 500))), 100)
    problem = ibtree.Problem.from_occupancy(smooth_occupancy(side))
    search_times, path_times, level_times, rest_times = [], [], [], []
    rss_after_search = rss_after_path = None
    for _ in range(repeats):
        start = time.perf_counter()
        tree = ibtree.q_tree_search(problem, 100)
        search_times.append(time.perf_counter() - start)
        rss_after_search = rss_after_search or peak_rss_mib()
        n_leaves = tree.n_leaves
        del tree
        start = time.perf_counter()
        path = ibtree.beta_path(problem)
        path_times.append(time.perf_counter() - start)
        rss_after_path = rss_after_path or peak_rss_mib()
        n_breakpoints = len(path.breakpoints)
        n_nodes = sum(level.size for level in path.beta_star)
        del path
    for _ in range(repeats):  # the split of beta_path: level pass, then the rest
        start = time.perf_counter()
        levels = ibtree.compute_levels(problem)
        middle = time.perf_counter()
        ibtree.beta_path(levels)
        rest_times.append(time.perf_counter() - middle)
        level_times.append(middle - start)
        del levels
    search, path = statistics.median(search_times), statistics.median(path_times)
    return {
        "side": side,
        "q_tree_search_s": search,
        "beta_path_s": path,
        "ratio": path / search,
        "levels_s": statistics.median(level_times),
        "path_after_levels_s": statistics.median(rest_times),
        "interior_nodes": n_nodes,
        "breakpoints": n_breakpoints,
        "leaves_at_100": n_leaves,
        "peak_rss_after_search_mib": rss_after_search,
        "peak_rss_after_path_mib": rss_after_path,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timings per measure (median; >= 3)")
    parser.add_argument("--sizes", default="2048,4096", help="comma-separated map sides")
    parser.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        print(json.dumps(measure(args.one, args.repeats)))
        return
    print(
        f"median of {args.repeats} runs; Numba compile time excluded (warm-up call first); "
        "both timings include the level pass"
    )
    header = (
        f"{'map':>10} {'q_tree_search':>14} {'beta_path':>10} {'ratio':>6} {'(levels':>8} "
        f"{'+ path)':>8} {'nodes':>9} {'breakpoints':>11} {'peak RSS search / path':>24}"
    )
    print(header)
    for side in (int(s) for s in args.sizes.split(",")):
        output = subprocess.run(
            [sys.executable, __file__, "--one", str(side), "--repeats", str(args.repeats)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        r = json.loads(output.splitlines()[-1])
        print(
            f"{side}²".rjust(10)
            + f" {r['q_tree_search_s']:>12.3f} s {r['beta_path_s']:>8.3f} s {r['ratio']:>6.2f}"
            + f" {r['levels_s']:>6.3f} s {r['path_after_levels_s']:>6.3f} s"
            + f" {r['interior_nodes']:>9} {r['breakpoints']:>11}"
            + f" {r['peak_rss_after_search_mib']:>10.0f} / {r['peak_rss_after_path_mib']:.0f} MiB"
        )


if __name__ == "__main__":
    main()
