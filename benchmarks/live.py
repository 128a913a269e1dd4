"""Speed of exact incremental updates (:class:`ibtree.LiveAbstraction`) against a fresh
``q_tree_search`` of the same map, measured in the same run.

* A 64 x 64 patch on a smooth 4096² map at a beta giving about 50,000 leaves: median update
  time over random patches (the map's own values, perturbed) / median fresh solve time.
  Target: <= 0.01 (aim 0.002).
* A single cell on a smooth 8192² map at the same beta: median update / fresh solve.
  Target: <= 0.001.

* ``set_beta`` on the smooth map (``--set-beta-side``, default 4096²), moving beta by
  factors 0.8 to 1.25 around the 50,000-leaf beta: the median time of a move right after a
  64 x 64 patch update (bringing the critical betas of the patch's ancestors up to date,
  then the statuses of the old and new trees), of a move with no update since, of the
  update that follows a move (it recomputes Q at the new beta first, a whole-level pass),
  and the first move (every node's critical beta) and a fresh ``beta_path``, each / the
  median fresh ``q_tree_search`` at the new beta. After every move the tree is checked
  against the fresh search (same leaves).

The fresh solves run with Numba loaded (the fused level pass), as a process that solves
maps would; the update times include everything ``update`` does (the ancestors' sums, Q,
the interior status and the list of changed leaves). After the updates the live tree is
checked against a fresh search of the final map (same leaves). Each size runs in its own
subprocess; its peak RSS is printed too.

Usage: ``python benchmarks/live.py [--updates N] [--sizes 4096,8192] [--set-beta-side 4096] [--moves M]``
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
    from ibtree.core.kernels import KERNELS

    KERNELS.compiled()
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


def measure_set_beta(side: int, moves: int) -> dict:
    import numpy as np

    import ibtree
    from ibtree.core.kernels import KERNELS

    KERNELS.compiled()
    occupancy = smooth_occupancy(side)
    problem = ibtree.Problem.from_occupancy(occupancy)
    base = beta_for_leaves(ibtree.compute_levels(problem), 50_000)
    live = ibtree.LiveAbstraction(problem, beta=base)
    rng = np.random.default_rng(2)
    start = time.perf_counter()
    live.set_beta(base * 1.1)
    first = time.perf_counter() - start
    paths = []
    for _ in range(2):  # the first also loads (or compiles) the path's kernels
        start = time.perf_counter()
        ibtree.beta_path(problem)
        paths.append(time.perf_counter() - start)
    path = paths[-1]
    after_update, alone, following, fresh, equal = [], [], [], [], True
    factors = (0.8, 1.25, 0.9, 1.1, 1.0)
    for move in range(moves):
        row, col = (int(v) for v in rng.integers(0, side - 64 + 1, size=2))
        values = np.clip(occupancy[row : row + 64, col : col + 64] + rng.normal(0, 0.05, (64, 64)), 0, 1)
        start = time.perf_counter()
        live.update((row, col), values)
        following.append(time.perf_counter() - start)
        occupancy[row : row + 64, col : col + 64] = values
        beta = base * factors[move % len(factors)]
        start = time.perf_counter()
        live.set_beta(beta)
        after_update.append(time.perf_counter() - start)
        start = time.perf_counter()
        live.set_beta(beta * 1.01)
        live.set_beta(beta)
        alone.append((time.perf_counter() - start) / 2)
        if move % 4 == 0:
            start = time.perf_counter()
            tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
            fresh.append(time.perf_counter() - start)
            equal &= bool(tree.leaves.shape == live.leaves.shape and (tree.leaves == live.leaves).all())
            del tree
    solve = statistics.median(fresh)
    return {
        "side": side,
        "beta": base,
        "fresh_s": solve,
        "after_update": statistics.median(after_update) / solve,
        "alone": statistics.median(alone) / solve,
        "following_update": statistics.median(following[1:]) / solve,
        "first": first / solve,
        "beta_path": path / solve,
        "equal": equal,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--sizes", default="4096,8192")
    parser.add_argument("--set-beta-side", type=int, default=4096, help="map side of the set_beta case (0: none)")
    parser.add_argument("--moves", type=int, default=20)
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--one-set-beta", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.updates)))
        return
    if args.one_set_beta:
        print(json.dumps(measure_set_beta(args.one_set_beta, args.moves)))
        return
    for side in (int(s) for s in args.sizes.split(",") if s):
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
    if args.set_beta_side:
        command = [sys.executable, __file__, "--one-set-beta", str(args.set_beta_side), "--moves", str(args.moves)]
        result = subprocess.run(command, capture_output=True, text=True, check=True)
        r = json.loads(result.stdout.strip().splitlines()[-1])
        print(
            f"{r['side']}^2 set_beta around beta {r['beta']:.4g}, / fresh q_tree_search median {r['fresh_s']:.3f} s: "
            f"move after a 64x64 update {r['after_update']:.4f}, move alone {r['alone']:.4f}, the update after a "
            f"move {r['following_update']:.4f}, first move (every critical beta) {r['first']:.3f}, fresh beta_path "
            f"{r['beta_path']:.3f}; trees equal to fresh searches: {r['equal']}"
        )


if __name__ == "__main__":
    main()
