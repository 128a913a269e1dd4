"""Speed of exact incremental updates (:class:`ibtree.LiveAbstraction`) against a fresh
``q_tree_search`` of the same map, measured in the same run.

* A 64 x 64 patch on a smooth 4096² map at a beta giving about 50,000 leaves: median update
  time over random patches (the map's own values, perturbed) / median fresh solve time.
  Target: <= 0.01 (aim 0.002).
* A single cell on a smooth 8192² map at the same beta: median update / fresh solve.
  Target: <= 0.001.

The fresh solves run with Numba loaded (the fused level pass), as a process that solves
maps would; the update times include everything ``update`` does (the ancestors' sums, Q,
the interior status and the list of changed leaves). After the updates the live tree is
checked against a fresh search of the final map (same leaves). Each size runs in its own
subprocess; its peak RSS is printed too.

Usage: ``python benchmarks/live.py [--updates N] [--sizes 4096,8192]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

from memory import peak_rss
from solve import smooth_occupancy

TARGETS = {4096: (64, 0.01), 8192: (1, 0.001)}


def beta_for_leaves(levels, leaves: int) -> float:
    """The smallest beta (to 1e-9 relative, bisection in log beta) whose tree has at least
    ``leaves`` leaves (the tree may jump past it: a smooth map's root opens many nodes at once)."""
    import math

    import ibtree

    low, high = 1e-3, 1e6
    for _ in range(30):
        middle = math.sqrt(low * high)
        if ibtree.q_tree_search(levels, middle).n_leaves > leaves:
            high = middle
        else:
            low = middle
    return high


def measure(side: int, updates: int) -> dict:
    import numpy as np

    import ibtree

    ibtree.core.kernels.KERNELS.compiled()
    patch, target = TARGETS[side]
    occupancy = smooth_occupancy(side)
    problem = ibtree.Problem.from_occupancy(occupancy)
    beta = beta_for_leaves(ibtree.compute_levels(problem), 50_000)
    live = ibtree.LiveAbstraction(problem, beta=beta)
    rng = np.random.default_rng(1)
    times, fresh, leaves = [], [], 0
    # Fresh solves and blocks of updates alternate, so that both see the same machine load.
    for block in range(4):
        start = time.perf_counter()
        tree = ibtree.q_tree_search(problem, beta)
        fresh.append(time.perf_counter() - start)
        leaves = tree.n_leaves
        del tree
        if block == 3:
            break
        for _ in range(updates // 3):
            row, col = (int(v) for v in rng.integers(0, side - patch + 1, size=2))
            noise = rng.normal(0, 0.05, (patch, patch))
            values = np.clip(occupancy[row : row + patch, col : col + patch] + noise, 0, 1)
            start = time.perf_counter()
            live.update((row, col), values)
            times.append(time.perf_counter() - start)
    final = ibtree.q_tree_search(live.problem, beta)
    equal = bool(final.leaves.shape == live.leaves.shape and (final.leaves == live.leaves).all())
    update, solve = statistics.median(times), statistics.median(fresh)
    return {
        "side": side,
        "patch": patch,
        "beta": beta,
        "leaves": leaves,
        "update_s": update,
        "fresh_s": solve,
        "ratio": update / solve,
        "target": target,
        "equal": equal,
        "peak_rss_gib": peak_rss() / 2**30,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--sizes", default="4096,8192")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.updates)))
        return
    for side in (int(s) for s in args.sizes.split(",")):
        result = subprocess.run(
            [sys.executable, __file__, "--one", str(side), "--updates", str(args.updates)],
            capture_output=True,
            text=True,
            check=True,
        )
        r = json.loads(result.stdout.strip().splitlines()[-1])
        verdict = "holds" if r["ratio"] <= r["target"] and r["equal"] else "MISSED"
        print(
            f"{side}^2, {r['patch']}x{r['patch']} patch, beta {r['beta']:.4g} ({r['leaves']} leaves): "
            f"update median {1000 * r['update_s']:.3f} ms, fresh q_tree_search median {r['fresh_s']:.3f} s, "
            f"ratio {r['ratio']:.5f} (target <= {r['target']}: {verdict}); final tree equal to a fresh one: "
            f"{r['equal']}; peak RSS {r['peak_rss_gib']:.2f} GiB"
        )


if __name__ == "__main__":
    main()
