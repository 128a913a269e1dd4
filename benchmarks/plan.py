"""The planner against nano-astar on the MovingAI maps and on maps it has never seen.

For every map (one fresh subprocess each) it takes the longer half of the scenarios (by
optimal length; every ``--every``-th of them), builds the exact best tree within each leaf
budget ``--max-leaves`` (:func:`ibtree.best_tree` on the map's levels, computed once) and runs
:func:`ibtree.report.plan_bench.bench_plan`: per budget one :class:`ibtree.Planner` (its
construction timed, its allocations traced), then per query nano-astar (C++ A*, octile
heuristic, 8-connected, no corner cutting; the ``bench`` extra) and the planner in both modes,
interleaved. Timings are medians of ``--repeats`` runs; time ratios are the planner's median
query time over nano-astar's.

The unseen maps (``--unseen``, 512 x 512, made here from a seed): scattered obstacles at 10 %
and 35 %, rooms joined by doors, a maze of corridors, smooth caves. Their queries are random
pairs of cells of the largest component, the longer half kept, optimal lengths from
nano-astar (which reproduces the MovingAI lengths).

Each subprocess also measures, on its map, the construction of one :class:`ibtree.Planner`
(middle budget) with the compiled code loaded, its landmarks included (``refresh()``; a new
planner builds them otherwise on its second query): the median of ``--repeats`` constructions, and
the extra peak RSS of one (``/proc/self/clear_refs`` resets the peak to the current RSS
first); and a fresh interpreter's first query, process start included: ``import ibtree``, the
abstraction and the grid read from files (saved beforehand: no tree is built and no compiled
code runs before), the Planner's construction and one ``plan`` call.

``--first-query``: that fresh-process measurement alone, ``--first-query-runs`` times,
interleaved with the same for nano-astar (``import numpy, nano_astar``, the grid read, one
query), with what ibtree's compiled code costs before any Planner (``import ibtree`` and
Numba's first call of a cached kernel) and with a floor (``import numpy`` and the grid read);
medians, and the planner's import, construction and query parts.

Printed: one markdown table per map, then the issue's goals: per map the fast mode at the
best budget whose median cost ratio is <= 1.01 and 95th percentile <= 1.05, the geometric
mean of those time ratios, the exact mode's worst time ratio over the budgets, the
construction's median seconds and extra peak RSS, and the first query's seconds.

Usage: ``python benchmarks/plan.py [--every 4] [--repeats 3] [--maps den520d,arena] [--unseen]
[--max-leaves 1000,2000,4000,8000,16000]`` or ``python benchmarks/plan.py --first-query
[--first-query-map random512-20-0] [--first-query-runs 7]`` or ``python benchmarks/plan.py
--update`` (``Planner.update`` after ``LiveAbstraction.update`` of a 16 x 16 patch, against
a fresh Planner, same run).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "movingai"
UNSEEN = ("scattered10", "scattered35", "rooms", "maze", "caves")


def unseen_map(name: str, seed: int = 7):
    """A 512 x 512 traversable grid of the kind ``name`` (see the module docstring)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    size = 512
    if name.startswith("scattered"):
        return rng.random((size, size)) >= int(name[len("scattered") :]) / 100
    if name == "rooms":
        free = np.ones((size, size), dtype=bool)
        for line in range(0, size, 32):
            free[line, :] = free[:, line] = False
        for room_row in range(0, size, 32):  # a door in each wall of each room
            for room_col in range(0, size, 32):
                door = rng.integers(4, 28, size=2)
                free[room_row, room_col + door[0]] = free[room_row + door[1], room_col] = True
        return free
    if name == "maze":
        cells = size // 8
        free = np.zeros((size, size), dtype=bool)
        seen = np.zeros((cells, cells), dtype=bool)
        stack = [(0, 0)]
        seen[0, 0] = True
        while stack:  # depth-first maze on 8-cell corridors, 4-cell walls
            r, c = stack[-1]
            free[r * 8 + 2 : r * 8 + 6, c * 8 + 2 : c * 8 + 6] = True
            options = [
                (r + dr, c + dc)
                for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
                if 0 <= r + dr < cells and 0 <= c + dc < cells and not seen[r + dr, c + dc]
            ]
            if not options:
                stack.pop()
                continue
            nr, nc = options[rng.integers(len(options))]
            free[min(r, nr) * 8 + 2 : max(r, nr) * 8 + 6, min(c, nc) * 8 + 2 : max(c, nc) * 8 + 6] = True
            seen[nr, nc] = True
            stack.append((nr, nc))
        return free
    if name == "caves":
        from ibtree.io.synthetic import synthetic_block

        return synthetic_block((size, size), (0, 0), (size, size), seed=seed) < 128
    raise ValueError(name)


def unseen_scenarios(name: str, free, astar, count: int = 400, seed: int = 11):
    """Random queries in the largest component, the longer half by nano-astar's length."""
    import numpy as np
    from scipy import ndimage

    from ibtree.io.scenarios import ScenarioSet

    rng = np.random.default_rng(seed)
    labels, _ = ndimage.label(free)
    largest = np.argwhere(labels == np.bincount(labels.ravel())[1:].argmax() + 1)
    pairs = largest[rng.integers(0, largest.shape[0], size=(count, 2))]
    blocked = np.ascontiguousarray(~free, dtype=np.uint8)
    optimal = np.array([astar(blocked, a, b)[1] for a, b in pairs])
    keep = np.argsort(optimal, kind="stable")[count // 2 :]
    n = keep.size
    return ScenarioSet(
        Path(f"{name}.scen"),
        f"{name}.map",
        free.shape,
        np.zeros(n, dtype=np.int64),
        pairs[keep, 0].astype(np.int64),
        pairs[keep, 1].astype(np.int64),
        optimal[keep],
        np.full(n, 1e-6),
        np.arange(n, dtype=np.int64) + 2,
    )


def rss_kib(field: str) -> int:
    """A field of /proc/self/status (VmRSS, VmHWM) in KiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def run_map(name: str, every: int, repeats: int, leaf_budgets: list[int]) -> dict:
    import numpy as np

    import ibtree
    from ibtree.io.read import read_map
    from ibtree.io.scenarios import read_scenarios
    from ibtree.planning.grid import GridGraph, traversable_cells
    from ibtree.report.plan_bench import Budget, bench_plan, bench_summary, load_astar, select_scenarios

    astar = load_astar()
    if name in UNSEEN:
        free = unseen_map(name)
        scenarios = unseen_scenarios(name, free, astar)  # already the longer half
        problem = ibtree.Problem.from_occupancy((~free).astype(np.float64))
    else:
        scenarios = select_scenarios(read_scenarios(DATA / f"{name}.map.scen"), longer_half=True, every=every)
        data = read_map(scenarios.map_path())
        free = traversable_cells(data)
        problem = ibtree.Problem.from_map(data)
    grid = GridGraph(free)
    levels = ibtree.compute_levels(problem)  # once per map, reused by every budget
    budgets = [
        Budget(f"max_leaves={count}", ibtree.best_tree(levels, max_leaves=count).abstraction) for count in leaf_budgets
    ]
    rows = bench_plan(scenarios, grid, budgets, repeats=repeats)
    middle = budgets[len(budgets) // 2]
    construction_s, construction_cpu_s = construction(middle.abstraction, grid, repeats)
    query = (tuple(int(v) for v in scenarios.start[-1]), tuple(int(v) for v in scenarios.goal[-1]))
    with tempfile.TemporaryDirectory() as folder:
        saved = save_query(Path(folder), middle.abstraction, free, query)
        first = fresh_process(IBTREE_FIRST_QUERY, saved)
        # In a fresh process: here the allocator keeps the memory of the planners before.
        extra_peak_mib = fresh_process(PEAK_RSS, saved)["printed"][0]
    return {
        "map": name,
        "shape": list(free.shape),
        "scenarios": len(scenarios),
        "summary": bench_summary(rows),
        "construction_s": construction_s,
        "construction_cpu_s": construction_cpu_s,
        "extra_peak_rss_mib": extra_peak_mib,
        "rss_budget": middle.label,
        "first_query_s": first,
    }


def construction(abstraction, grid, repeats: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``repeats`` constructions of a Planner (compiled code
    loaded by the benchmark before; the CPU seconds say what a loaded machine hides)."""
    import ibtree

    seconds, cpu = [], []
    for _ in range(max(1, repeats)):
        began, began_cpu = time.perf_counter(), time.process_time()
        ibtree.Planner(abstraction, grid).refresh()  # the landmarks too, built otherwise by the second query
        seconds.append(time.perf_counter() - began)
        cpu.append(time.process_time() - began_cpu)
    return statistics.median(seconds), statistics.median(cpu)


def save_query(folder: Path, abstraction, free, query) -> dict:
    """The abstraction, the grid and a query in files, for the fresh processes."""
    import numpy as np

    import ibtree

    ibtree.save(abstraction, folder / "tree.npz")
    np.save(folder / "free.npy", free)
    return {"tree": str(folder / "tree.npz"), "free": str(folder / "free.npy"), "query": query}


#: A fresh interpreter's first query: import, the files read, the Planner, one plan; it prints
#: the parts' seconds (the parent times the whole process).
IBTREE_FIRST_QUERY = r"""
import time
began = time.perf_counter()
import json
import numpy as np
import ibtree
imported = time.perf_counter()
tree, free = ibtree.load({tree!r}), np.load({free!r})
loaded = time.perf_counter()
planner = ibtree.Planner(tree, free)
built = time.perf_counter()
result = planner.plan(*{query!r})
done = time.perf_counter()
print(json.dumps([imported - began, loaded - imported, built - loaded, done - built, result.length]))
"""

#: The extra peak RSS (MiB) of one Planner's construction in a fresh process, its compiled
#: code loaded before by a planner on a tiny grid (``/proc/self/clear_refs`` resets the peak).
PEAK_RSS = r"""
import gc, json
from pathlib import Path
import numpy as np
import ibtree
tree, free = ibtree.load({tree!r}), np.load({free!r})
tiny = np.ones((4, 4), dtype=bool)
small = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((4, 4))), 1.0)
for table in (False, True):
    warm = ibtree.Planner(small, tiny, landmarks=1, path_table=table)
    warm.refresh()
    warm.plan((0, 0), (3, 3))
gc.collect()
def rss_kib(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
Path("/proc/self/clear_refs").write_text("5")
before = rss_kib("VmRSS")
planner = ibtree.Planner(tree, free)
planner.refresh()
print(json.dumps([(rss_kib("VmHWM") - before) / 1024]))
"""

#: The same for nano-astar, as its users call it.
ASTAR_FIRST_QUERY = r"""
import json
import numpy as np
from nano_astar import astar
free = np.load({free!r})
path, length = astar(np.ascontiguousarray(~free, dtype=np.uint8), *{query!r})
print(json.dumps([length]))
"""

#: What any first query through ibtree's compiled code pays before the Planner: ``import
#: ibtree`` and Numba's first call of a cached kernel (Numba's import and start-up).
NUMBA_FLOOR = r"""
import numpy as np
import ibtree
from ibtree.planning.search_kernels import KERNELS
free = np.load({free!r})
cell = np.zeros(9, dtype=np.uint8)
cell[4] = 1
KERNELS.compiled().label_components(cell, 3, np.empty(9, dtype=np.int32), np.empty(9, dtype=np.int64))
"""

#: What any process of numpy pays: the interpreter, ``import numpy``, the grid read.
FLOOR = r"""
import numpy as np
free = np.load({free!r})
"""


def fresh_process(script: str, saved: dict) -> dict:
    """Run ``script`` (filled from ``saved``) in a fresh interpreter: the wall seconds of the
    whole process and what it printed (JSON)."""
    began = time.perf_counter()
    output = subprocess.run(
        [sys.executable, "-c", script.format(**saved)], check=True, capture_output=True, text=True
    ).stdout
    seconds = time.perf_counter() - began
    lines = output.strip().splitlines()
    return {"process_s": seconds, "printed": json.loads(lines[-1]) if lines else None}


def first_query_main(name: str, runs: int, budget: int) -> None:
    """``--first-query``: fresh processes of the planner, nano-astar and the floor, interleaved."""
    import numpy as np

    import ibtree
    from ibtree.io.read import read_map
    from ibtree.io.scenarios import read_scenarios

    if name in UNSEEN:
        free = unseen_map(name)
        problem = ibtree.Problem.from_occupancy((~free).astype(np.float64))
        cells = np.argwhere(free)
        query = (tuple(int(v) for v in cells[0]), tuple(int(v) for v in cells[-1]))
    else:
        scenarios = read_scenarios(DATA / f"{name}.map.scen")
        data = read_map(scenarios.map_path())
        free = ibtree.traversable_cells(data)
        problem = ibtree.Problem.from_map(data)
        query = (tuple(int(v) for v in scenarios.start[-1]), tuple(int(v) for v in scenarios.goal[-1]))
    tree = ibtree.best_tree(ibtree.compute_levels(problem), max_leaves=budget).abstraction
    scripts = {
        "ibtree": IBTREE_FIRST_QUERY,
        "ibtree import + Numba start-up": NUMBA_FLOOR,
        "nano-astar": ASTAR_FIRST_QUERY,
        "floor": FLOOR,
    }
    times = {key: [] for key in scripts}
    parts = []
    with tempfile.TemporaryDirectory() as folder:
        saved = save_query(Path(folder), tree, free, query)
        fresh_process(IBTREE_FIRST_QUERY, saved)  # the compiled code's cache is written once
        for run in range(runs):
            order = list(scripts)
            if run % 2:
                order.reverse()
            for key in order:
                result = fresh_process(scripts[key], saved)
                times[key].append(result["process_s"])
                if key == "ibtree":
                    parts.append(result["printed"][:4])
                    planner_length = result["printed"][4]
                elif key == "nano-astar":
                    astar_length = result["printed"][0]
    median = {key: statistics.median(values) for key, values in times.items()}
    imported, loaded, built, planned = (statistics.median(column) for column in zip(*parts, strict=True))
    print(
        f"first query in a fresh process, {name} {free.shape[0]} x {free.shape[1]}, max_leaves={budget}, "
        f"{runs} runs (medians, process start included):\n"
    )
    print("| process | seconds | over nano-astar | over the floor |")
    print("|---|---|---|---|")
    for key in scripts:
        print(
            f"| {key} | {median[key]:.3f} | {median[key] / median['nano-astar']:.2f} "
            f"| {median[key] / median['floor']:.2f} |"
        )
    print(
        f"\nibtree's parts (in-process medians): import {imported:.3f} s, files {loaded:.3f} s, "
        f"Planner {built:.3f} s (its compiled code loaded from the cache), first plan {planned:.3f} s; "
        f"lengths {planner_length:.4f} (ibtree) and {astar_length:.4f} (nano-astar)"
    )


def update_main(name: str, runs: int, budget: int, patch: int = 16) -> None:
    """``--update``: ``Planner.update`` after ``LiveAbstraction.update`` against a fresh
    Planner on the same tree and grid, same run; each update's exact query checked against
    nano-astar's length."""
    import numpy as np

    import ibtree
    from ibtree.report.plan_bench import load_astar

    astar = load_astar()
    if name in UNSEEN:
        free = unseen_map(name)
    else:
        from ibtree.io.read import read_map

        free = ibtree.traversable_cells(read_map(DATA / f"{name}.map"))
    occupancy = (~free).astype(np.float64)
    live = ibtree.LiveAbstraction.from_occupancy(occupancy, max_leaves=budget)
    planner = ibtree.Planner(live.abstraction, free)
    rng = np.random.default_rng(3)
    update_s, fresh_s, mismatches = [], [], 0
    for run in range(runs):
        corner = tuple(int(v) for v in rng.integers(0, np.array(free.shape) - patch))
        box = tuple(slice(c, c + patch) for c in corner)
        value = float(run % 2 == 0)  # block, then free, in turn
        changes = live.update(corner, np.full((patch, patch), value))
        occupancy[box] = value
        free = occupancy < 0.5
        tree = live.abstraction
        began = time.perf_counter()
        planner.update(tree, free, changes)
        update_s.append(time.perf_counter() - began)
        began = time.perf_counter()
        ibtree.Planner(tree, free)
        fresh_s.append(time.perf_counter() - began)
        cells = np.argwhere(free)
        start, goal = (tuple(int(v) for v in cells[i]) for i in rng.integers(0, cells.shape[0], 2))
        result = planner.plan(start, goal, exact=True)
        answer = astar(np.ascontiguousarray(~free, dtype=np.uint8), start, goal)  # None: no path
        reference = math.inf if answer is None else answer[1]
        if result.found != math.isfinite(reference) or (result.found and abs(result.length - reference) > 1e-6):
            mismatches += 1
    update, fresh = statistics.median(update_s), statistics.median(fresh_s)
    print(
        f"Planner.update after a {patch} x {patch} patch (blocked and freed in turn), {name} "
        f"{free.shape[0]} x {free.shape[1]}, LiveAbstraction max_leaves={budget}, {runs} updates: median "
        f"{update * 1e3:.2f} ms against {fresh * 1e3:.2f} ms for a fresh Planner (ratio {update / fresh:.3f}); "
        f"exact queries after each update that differ from nano-astar: {mismatches}"
    )


def best_fast(summary: list[dict]) -> dict | None:
    """The fast-mode budget with the smallest time ratio among those with median cost ratio
    <= 1.01 and 95th percentile <= 1.05."""
    fit = [s for s in summary if s["mode"] == "fast" and s["cost_median"] <= 1.01 and s["cost_p95"] <= 1.05]
    return min(fit, key=lambda s: s["time_ratio"]) if fit else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--every", type=int, default=4, help="every n-th scenario of the longer half")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--maps", default=None, help="comma-separated map names (MovingAI stems or unseen kinds)")
    parser.add_argument("--unseen", action="store_true", help="also the unseen maps " + ", ".join(UNSEEN))
    parser.add_argument("--max-leaves", default="1000,2000,4000,8000,16000", help="leaf budgets K (comma-separated)")
    parser.add_argument("--first-query", action="store_true", help="only the fresh-process first query")
    parser.add_argument("--update", action="store_true", help="only Planner.update against a fresh Planner")
    parser.add_argument("--first-query-map", default="random512-20-0", help="the map of --first-query and --update")
    parser.add_argument("--first-query-runs", type=int, default=7)
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    budgets = [int(k) for k in args.max_leaves.split(",")]
    if args.update:
        update_main(args.first_query_map, args.first_query_runs, budgets[len(budgets) // 2])
        return
    if args.first_query:
        first_query_main(args.first_query_map, args.first_query_runs, budgets[len(budgets) // 2])
        return
    if args.one:
        print(json.dumps(run_map(args.one, args.every, args.repeats, budgets)))
        return
    names = args.maps.split(",") if args.maps else sorted(p.name[: -len(".map")] for p in DATA.glob("*.map"))
    if args.unseen:
        names += [name for name in UNSEEN if name not in names]
    goals = []
    for name in names:
        began = time.perf_counter()
        output = subprocess.run(
            [
                sys.executable,
                __file__,
                "--one",
                name,
                "--every",
                str(args.every),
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
            f"\n{name} ({height} x {width}), {result['scenarios']} scenarios (longer half), "
            f"{time.perf_counter() - began:.0f} s; one Planner ({result['rss_budget']}): construction "
            f"{result['construction_s']:.3f} s (median; CPU {result['construction_cpu_s']:.3f} s), "
            f"extra peak RSS {result['extra_peak_rss_mib']:.1f} MiB; "
            f"fresh process, import + files + Planner + first query: {result['first_query_s']['process_s']:.2f} s\n"
        )
        print(
            "| budget | mode | leaves | found | cost median | cost p95 | planner ms | nano-astar ms | time ratio "
            "| preprocessing s | preprocessing MiB |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for s in result["summary"]:
            print(
                f"| {s['budget']} | {s['mode']} | {s['n_leaves']} | {s['found']}/{s['scenarios']} | "
                f"{s['cost_median']:.4f} | {s['cost_p95']:.4f} | {s['time_plan_median_s'] * 1e3:.3f} | "
                f"{s['time_astar_median_s'] * 1e3:.3f} | {s['time_ratio']:.3f} | {s['preprocessing_s']:.3f} | "
                f"{s['preprocessing_mib']:.1f} |"
            )
        sys.stdout.flush()
        goals.append((name, result))
    print("\nGoals\n")
    print(
        "| map | fast: best budget | cost median / p95 | time ratio | exact: worst time ratio | "
        "Planner s (median) | Planner CPU s | extra peak RSS MiB | fresh process + first query s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    ratios = []
    for name, result in goals:
        best = best_fast(result["summary"])
        exact = max(s["time_ratio"] for s in result["summary"] if s["mode"] == "exact")
        fast = (
            ("none fits", "", "")
            if best is None
            else (best["budget"], f"{best['cost_median']:.4f} / {best['cost_p95']:.4f}", f"{best['time_ratio']:.3f}")
        )
        if best is not None:
            ratios.append(best["time_ratio"])
        print(
            f"| {name} | {fast[0]} | {fast[1]} | {fast[2]} | {exact:.3f} | {result['construction_s']:.3f} | "
            f"{result['construction_cpu_s']:.3f} | "
            f"{result['extra_peak_rss_mib']:.1f} | {result['first_query_s']['process_s']:.2f} |"
        )
    if ratios:
        geometric = math.exp(sum(math.log(r) for r in ratios) / len(ratios))
        print(
            f"\nfast mode: geometric mean of the time ratios over {len(ratios)} maps: {geometric:.4f}; "
            f"largest {max(ratios):.4f}"
        )


if __name__ == "__main__":
    main()
