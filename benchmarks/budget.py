"""Benchmark: the exact K-leaf tree by the tree-knapsack DP (``ibtree.best_tree``) against HiGHS.

For 512 x 512 maps and K from 100 to 10,000 it solves the same instance both ways in the same
run, interleaved, each in its own subprocess (so that peak RSS is the measurement's own):

* the DP: ``best_tree(levels, max_leaves=K)`` from precomputed levels (median of repeats,
  after a warm-up call that loads the compiled Numba kernels);
* HiGHS (highspy): the 0/1 program ``max sum a x`` s.t. ``x_child <= x_parent`` and
  ``sum (leaf change) x <= K - 1`` over the nodes with a gain below them (the same pruning the
  DP uses), from the same levels, zero gap tolerance, with a time limit. When HiGHS reaches the
  limit the ratio is a lower bound (marked ``>=``).

First the goal: HiGHS time / DP time at K = 3000 on the smooth and rooms maps, the median of
``--rounds`` rounds (each round one DP process, itself the median of ``--repeats`` calls, then
one HiGHS process: interleaved), with whether both found the same optimum. Then (unless
``--quick``) the table for K = 100 .. 10,000, with HiGHS's I(T;Y) relative to the DP's
(HiGHS's tolerances can leave it a few 1e-8 below the exact optimum), and the DP alone on a
2048 x 2048 map, as a ratio to one ``q_tree_search(problem, 100)`` of that map (both from the
Problem, level pass included).

    python benchmarks/budget.py [--time-limit 120] [--repeats 15] [--rounds 5] [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def smooth_occupancy(side: int, seed: int = 0):
    """Smooth random occupancy: coarse noise upsampled bilinearly, through a sigmoid (as in
    benchmarks/solve.py)."""
    import numpy as np
    from scipy.ndimage import zoom

    rng = np.random.default_rng(seed)
    coarse = rng.normal(size=(side // 64 + 1, side // 64 + 1)) * 3.0
    field = zoom(coarse, side / coarse.shape[0], order=1)[:side, :side]
    return 1.0 / (1.0 + np.exp(-field))


def rooms_occupancy(side: int, seed: int = 0):
    """An indoor-like binary map: walls on a coarse grid with doors, and random boxes."""
    import numpy as np

    rng = np.random.default_rng(seed)
    occupancy = np.zeros((side, side))
    step = side // 8
    for k in range(0, side, step):
        occupancy[k : k + 2, :] = 1.0
        occupancy[:, k : k + 2] = 1.0
    for k in range(0, side, step):
        for j in range(0, side, step):
            door = int(rng.integers(4, step - 12))
            occupancy[k : k + 2, j + door : j + door + 8] = 0.0
            occupancy[k + door : k + door + 8, j : j + 2] = 0.0
    for _ in range(side // 4):
        r, c = rng.integers(0, side - 10, size=2)
        h, w = rng.integers(2, 10, size=2)
        occupancy[r : r + h, c : c + w] = 1.0
    return occupancy


MAPS = {"smooth": smooth_occupancy, "rooms": rooms_occupancy}


def _problem(kind: str, side: int):
    import ibtree

    return ibtree.Problem.from_occupancy(MAPS[kind](side))


def _highs_leaf_budget(levels, max_leaves: int, time_limit: float):
    """Solve the K-leaf program with highspy; returns (I(T;Y), optimal?, seconds)."""
    import highspy
    import numpy as np

    from ibtree.core.milp import precedence_pairs, quiet_highs
    from ibtree.core.structure import tree_structure

    structure = tree_structure(levels)
    sizes = [n.size for n in structure.nodes]
    count = int(sum(sizes))
    gain = np.concatenate(structure.gain)
    # Leaf change of expanding a node: its children meeting the grid, minus itself (1).
    kids_inside = [structure.shift[k] + (structure.children[k] >= 0).sum(axis=1) for k in range(levels.depth)]
    leaf_change = np.concatenate(kids_inside) - 1.0
    child_cols, parent_cols = precedence_pairs(structure)
    n_prec = child_cols.size
    lp = highspy.HighsLp()
    lp.num_col_ = count
    lp.num_row_ = n_prec + 1
    lp.col_cost_ = gain / gain.max()
    lp.col_lower_ = np.zeros(count)
    lp.col_upper_ = np.ones(count)
    lp.row_lower_ = np.full(n_prec + 1, -highspy.kHighsInf)
    lp.row_upper_ = np.concatenate([np.zeros(n_prec), [max_leaves - 1.0]])
    lp.sense_ = highspy.ObjSense.kMaximize
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.concatenate([2 * np.arange(n_prec + 1), [2 * n_prec + count]]).astype(np.int32)
    lp.a_matrix_.index_ = np.concatenate(
        [np.column_stack([child_cols, parent_cols]).reshape(-1), np.arange(count)]
    ).astype(np.int32)
    lp.a_matrix_.value_ = np.concatenate([np.tile([1.0, -1.0], n_prec), leaf_change])
    lp.integrality_ = [highspy.HighsVarType.kInteger] * count
    solver = quiet_highs(highspy)
    solver.setOptionValue("output_flag", False)
    solver.setOptionValue("mip_rel_gap", 0.0)
    solver.setOptionValue("mip_abs_gap", 0.0)
    solver.setOptionValue("time_limit", float(time_limit))
    solver.setOptionValue("threads", 1)
    started = time.perf_counter()
    solver.passModel(lp)
    solver.run()
    seconds = time.perf_counter() - started
    status = solver.getModelStatus()
    x = np.asarray(solver.getSolution().col_value) > 0.5
    value = float(gain[x].sum()) if x.size == count else float("nan")
    return value, status == highspy.HighsModelStatus.kOptimal, seconds, count


def one(args) -> None:
    """Run one measurement in this process and print it as JSON (with peak RSS)."""
    import resource
    import statistics

    import ibtree

    problem = _problem(args.map, args.side)
    result = {"map": args.map, "side": args.side, "k": args.k, "what": args.what}
    if args.what == "dp":
        levels = ibtree.compute_levels(problem)
        ibtree.best_tree(ibtree.Problem.from_occupancy([[0.0, 1.0], [1.0, 0.5]]), max_leaves=3)  # load kernels
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            tree = ibtree.best_tree(levels, max_leaves=args.k).abstraction
            times.append(time.perf_counter() - started)
        result.update(seconds=statistics.median(times), I_TY=tree.I_TY, n_leaves=tree.n_leaves, I_XY=tree.I_XY)
    elif args.what == "highs":
        levels = ibtree.compute_levels(problem)
        value, optimal, seconds, count = _highs_leaf_budget(levels, args.k, args.time_limit)
        result.update(seconds=seconds, I_TY=value, optimal=optimal, variables=count)
    elif args.what == "dp_full":  # from the Problem, level pass included
        ibtree.best_tree(ibtree.Problem.from_occupancy([[0.0, 1.0], [1.0, 0.5]]), max_leaves=3)
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            tree = ibtree.best_tree(problem, max_leaves=args.k).abstraction
            times.append(time.perf_counter() - started)
        result.update(seconds=statistics.median(times), I_TY=tree.I_TY, n_leaves=tree.n_leaves)
    else:  # "qtree": one q_tree_search from the Problem
        ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0]]), 100)
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            ibtree.q_tree_search(problem, 100)
            times.append(time.perf_counter() - started)
        result.update(seconds=statistics.median(times))
    result["rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(result))


def measure(what: str, kind: str, side: int, k: int, args) -> dict:
    command = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--one",
        what,
        "--map",
        kind,
        "--side",
        str(side),
        "--k",
        str(k),
        "--repeats",
        str(args.repeats),
        "--time-limit",
        str(args.time_limit),
    ]
    output = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", dest="what", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--map", default="smooth", help=argparse.SUPPRESS)
    parser.add_argument("--side", type=int, default=512, help=argparse.SUPPRESS)
    parser.add_argument("--k", type=int, default=3000, help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=15, help="DP calls per process (median)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved DP/HiGHS rounds of the goal")
    parser.add_argument("--time-limit", type=float, default=120.0, help="HiGHS seconds per instance")
    parser.add_argument("--quick", action="store_true", help="the goal only")
    args = parser.parse_args()
    if args.what:
        one(args)
        return

    print(f"Goal: 512 x 512 maps, K = 3000: HiGHS time / DP time, median of {args.rounds} interleaved rounds")
    print("| map | DP ms | HiGHS ms | HiGHS / DP | same optimum | goal >= 50 |")
    print("|---|---|---|---|---|---|")
    for kind in ["smooth", "rooms"]:
        dps, highss = [], []
        for _ in range(args.rounds):
            dps.append(measure("dp", kind, 512, 3000, args))
            highss.append(measure("highs", kind, 512, 3000, args))
        dp_time = statistics.median(r["seconds"] for r in dps)
        highs_time = statistics.median(r["seconds"] for r in highss)
        # HiGHS's tolerances may leave it a few 1e-8 below the exact optimum.
        same = all(h["optimal"] and abs(h["I_TY"] / d["I_TY"] - 1) <= 1e-7 for h, d in zip(highss, dps))
        ratio = highs_time / dp_time
        print(
            f"| {kind} | {dp_time * 1e3:.2f} | {highs_time * 1e3:.0f} | {ratio:.0f} | {'yes' if same else 'NO'} | "
            f"{'holds' if ratio >= 50 and same else 'fails'} |",
            flush=True,
        )
    if args.quick:
        return
    print()
    budgets = [100, 1000, 3000, 10000]
    kinds = ["smooth", "rooms"]
    print(f"512 x 512 maps: DP vs HiGHS (highspy, 1 thread, time limit {args.time_limit:g} s), same run")
    print(
        "| map | K | DP leaves | I(T;Y)/I(X;Y) | HiGHS / DP time | HiGHS I(T;Y) / DP - 1 "
        "| DP peak RSS | HiGHS peak RSS | HiGHS variables |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for kind in kinds:
        for k in budgets:
            dp = measure("dp", kind, 512, k, args)
            highs = measure("highs", kind, 512, k, args)
            bound = "" if highs["optimal"] else ">= "
            same = f"{highs['I_TY'] / dp['I_TY'] - 1:.1e}" + ("" if highs["optimal"] else " (limit)")
            print(
                f"| {kind} | {k} | {dp['n_leaves']} | {dp['I_TY'] / dp['I_XY']:.4f} | "
                f"{bound}{highs['seconds'] / dp['seconds']:.0f} | {same} | {dp['rss_mib']:.0f} MiB | "
                f"{highs['rss_mib']:.0f} MiB | {highs['variables']} |",
                flush=True,
            )
    print()
    print("2048 x 2048 maps: the DP alone, as a ratio to one q_tree_search(problem, 100), both from the Problem")
    print("| map | K | DP / q_tree_search | DP peak RSS | q_tree_search peak RSS |")
    print("|---|---|---|---|---|")
    for kind in kinds:
        for k in [1000, 10000]:
            dp = measure("dp_full", kind, 2048, k, args)
            qtree = measure("qtree", kind, 2048, k, args)
            print(
                f"| {kind} | {k} | {dp['seconds'] / qtree['seconds']:.1f} | {dp['rss_mib']:.0f} MiB | "
                f"{qtree['rss_mib']:.0f} MiB |",
                flush=True,
            )


if __name__ == "__main__":
    main()
