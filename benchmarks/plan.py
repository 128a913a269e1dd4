"""Planning on abstractions of the MovingAI maps: path cost and time against full resolution.

For every map of ``../shared/data/movingai`` (one fresh subprocess each, so the peak RSS is
that map's alone) it takes every k-th scenario of the map's ``.scen`` (``--per-map`` of them,
evenly spread over the file, so short and long queries alike; the CLI's ``--limit`` would
take the shortest buckets first), builds the exact best tree within each leaf budget
``--max-leaves`` (:func:`ibtree.best_tree` on the map's levels, computed once), planned on
its corridor, then the Q-tree ``beta = inf`` tree planned with the corridor alone, and
exactly, and runs :func:`ibtree.report.plan_bench.bench_plan`:
per query the planner (abstract search + corridor refinement) and, interleaved in the same
run, Dijkstra (``scipy.sparse.csgraph``) on the whole grid's movement graph, built once per
map. ``time_full_s`` bounds that Dijkstra at the query's optimal length, so it settles exactly
what a Dijkstra that stops at the goal settles (the strict baseline); ``time_full_all_s`` has
no bound (the whole reachable region). Timings are medians of ``--repeats`` runs.

Printed: one markdown table per map (budget, leaves, median and 95th-percentile cost ratio,
median time ratio against both baselines) and the peak RSS.

Usage: ``python benchmarks/plan.py [--per-map 60] [--repeats 3] [--maps den520d,arena] [--max-leaves 250,1000]``
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "movingai"


def run_map(name: str, per_map: int, repeats: int, leaf_budgets: list[int]) -> dict:
    import math

    import numpy as np

    import ibtree
    from ibtree.core.budget import best_tree
    from ibtree.core.levels import compute_levels
    from ibtree.io import read_map
    from ibtree.io.scenarios import read_scenarios
    from ibtree.planning.grid import GridGraph, traversable_cells
    from ibtree.report.plan_bench import Budget, bench_plan, bench_summary

    scenarios = read_scenarios(DATA / f"{name}.map.scen")
    step = max(1, len(scenarios) // per_map)
    keep = np.arange(0, len(scenarios), step)[:per_map]
    scenarios = type(scenarios)(
        scenarios.path,
        scenarios.map_name,
        scenarios.map_shape,
        scenarios.bucket[keep],
        scenarios.start[keep],
        scenarios.goal[keep],
        scenarios.optimal[keep],
        scenarios.tolerance[keep],
        scenarios.line[keep],
    )
    data = read_map(scenarios.map_path())
    grid = GridGraph(traversable_cells(data))
    problem = data.to_problem()
    levels = compute_levels(problem)  # once per map, reused by every budget
    full = ibtree.q_tree_search(problem, math.inf)
    # Hard leaf budgets: the exact best tree within K leaves (ibtree.best_tree), planned on
    # its corridor; then the beta = inf tree planned with the corridor alone, and exactly.
    budgets = [
        Budget(f"max_leaves={count}", best_tree(levels, max_leaves=count).abstraction)
        for count in leaf_budgets
        if count < full.n_leaves
    ]
    budgets.append(Budget("beta=inf, corridor only", full, exact=False))
    budgets.append(Budget("beta=inf", full))
    rows = bench_plan(scenarios, grid, budgets, repeats=repeats)
    return {
        "map": name,
        "shape": list(data.shape),
        "scenarios": len(scenarios),
        "summary": bench_summary(rows),
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-map", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--maps", default=None)
    parser.add_argument(
        "--max-leaves",
        default="250,1000,4000,16000,64000",
        help="leaf budgets K (comma-separated); those not below the beta = inf tree's leaves are skipped",
    )
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_map(args.one, args.per_map, args.repeats, [int(k) for k in args.max_leaves.split(",")])))
        return
    names = args.maps.split(",") if args.maps else sorted(p.name[: -len(".map")] for p in DATA.glob("*.map"))
    for name in names:
        output = subprocess.run(
            [
                sys.executable,
                __file__,
                "--one",
                name,
                "--per-map",
                str(args.per_map),
                "--repeats",
                str(args.repeats),
                "--max-leaves",
                args.max_leaves,
            ],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        result = json.loads(output.strip().splitlines()[-1])
        height, width = result["shape"]
        print(
            f"\n{name} ({height} x {width}), {result['scenarios']} scenarios, "
            f"peak RSS {result['peak_rss_mib']:.0f} MiB\n"
        )
        print(
            "| budget | leaves | found | cost ratio median | cost ratio p95 | time ratio median "
            "| time ratio vs whole-region Dijkstra |"
        )
        print("|---|---|---|---|---|---|---|")
        for s in result["summary"]:
            print(
                f"| {s['budget']} | {s['n_leaves']} | {s['found']}/{s['scenarios']} | {s['cost_median']:.4f} | "
                f"{s['cost_p95']:.4f} | {s['time_median']:.3f} | {s['time_all_median']:.3f} |"
            )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
