"""What planning costs before the first path: a fresh process's first query, and a Planner's
construction.

``--first-query`` (the issue's sequence, in ``--runs`` fresh interpreters, Numba's cache
and Python's bytecode caches warmed by one run before): ``import ibtree``, a shared MovingAI map read
(:func:`ibtree.io.read_map`), :func:`ibtree.compute_levels`, :func:`ibtree.best_tree` with
``max_leaves=4000``, ``ibtree.Planner(...)`` and one ``plan`` (fast mode) of the map's
longest scenario. The parent times each whole process, interpreter start and exit included
(wall, and its CPU from ``os.wait4``); the child prints its parts. Interleaved with two
floors measured the same way: ``import numpy`` (any numpy program) and ``import numba`` with
the first call of a cached kernel (any program that runs Numba's compiled code). Printed:
medians, the first query's median wall seconds over the goal (1 s), and in how many runs the
sequence had imported Numba by its answer (a small map's first budget and first query run no
compiled code).

``--construction`` (per map): ``Planner(abstraction, traversable)`` on the
``max_leaves=4000`` tree with its compiled code loaded, ``--repeats`` times, alone and with
its landmarks (``refresh()``: a new planner builds them on its second query; the goal is
about the whole), median wall and CPU seconds, over the goal of 1 s; and the extra peak RSS
of one of each in a fresh process whose compiled code was loaded by planners on a tiny grid
(``/proc/self/clear_refs`` resets the peak to the current RSS first; goal 100 MiB).

Usage: ``python benchmarks/planner_start.py [--first-query] [--construction] [--map
random512-20-0] [--runs 9] [--maps random512-20-0,16room_000,...] [--repeats 5]`` (neither
flag: both).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan import DATA, UNSEEN, unseen_map  # noqa: E402

#: The goals: seconds of the first query (fresh process, import included), seconds and extra
#: MiB of peak RSS of a Planner's construction on a 512 x 512 map.
FIRST_QUERY_GOAL_S = 1.0
CONSTRUCTION_GOAL_S = 1.0
CONSTRUCTION_GOAL_MIB = 100.0

#: The issue's sequence in a fresh interpreter; prints its parts' wall and CPU seconds.
FIRST_QUERY = r"""
import time
clock, cpu = time.perf_counter, time.process_time
marks = [(clock(), cpu())]
import ibtree
marks.append((clock(), cpu()))
from ibtree.io import read_map
data = read_map({map!r})
problem = ibtree.Problem.from_map(data)
traversable = ibtree.traversable_cells(data)
marks.append((clock(), cpu()))
levels = ibtree.compute_levels(problem)
marks.append((clock(), cpu()))
tree = ibtree.best_tree(levels, max_leaves=4000).abstraction
marks.append((clock(), cpu()))
planner = ibtree.Planner(tree, traversable)
marks.append((clock(), cpu()))
result = planner.plan({start!r}, {goal!r})
marks.append((clock(), cpu()))
import json, sys
walls = [b[0] - a[0] for a, b in zip(marks, marks[1:])]
cpus = [b[1] - a[1] for a, b in zip(marks, marks[1:])]
print(json.dumps([walls, cpus, result.found, result.length, cpu(), "numba" in sys.modules]), flush=True)
"""
PARTS = ("import ibtree", "read map", "compute_levels", "best_tree", "Planner", "plan")

#: What any numpy program pays: the interpreter and ``import numpy``.
NUMPY_FLOOR = "import time\nimport numpy\nprint(time.process_time(), flush=True)\n"

#: What any program running Numba's cached machine code pays: ``import numba`` and the first
#: call of a cached kernel (Numba's target set-up; it imports scipy.linalg for its BLAS). Each
#: script prints the CPU seconds of its process so far, last, when done.
NUMBA_FLOOR = r"""
import numba
@numba.njit(cache=True)
def one(x):
    return x + 1
one(1)
import time
print(time.process_time(), flush=True)
"""


def run_process(script: Path, write_bytecode: bool = False) -> tuple[float, float, float, object]:
    """A fresh interpreter running ``script``: wall seconds until it printed its last line
    (its answer) and until it ended, its CPU seconds (user + system) and what it printed
    last (JSON), or None. ``write_bytecode``: Python writes the modules' bytecode caches even
    under ``PYTHONDONTWRITEBYTECODE`` (as installing a package does)."""
    environment = dict(os.environ)
    if write_bytecode:
        environment.pop("PYTHONDONTWRITEBYTECODE", None)
    began = time.perf_counter()
    child = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=environment)
    lines = []
    answered = began
    for line in child.stdout:  # the child prints its answer, then exits
        answered = time.perf_counter()
        lines.append(line)
    _, status, usage = os.wait4(child.pid, 0)
    ended = time.perf_counter()
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"the child failed ({child.returncode})")
    printed = json.loads(lines[-1]) if lines else None
    return (answered if lines else ended) - began, ended - began, usage.ru_utime + usage.ru_stime, printed


def longest_scenario(name: str):
    from ibtree.io.scenarios import read_scenarios

    scenarios = read_scenarios(DATA / f"{name}.map.scen")
    last = int(scenarios.optimal.argmax())
    return tuple(int(v) for v in scenarios.start[last]), tuple(int(v) for v in scenarios.goal[last])


def first_query_main(name: str, runs: int, folder: Path) -> None:
    start, goal = longest_scenario(name)
    codes = {
        "ibtree: the issue's sequence": FIRST_QUERY.format(map=str(DATA / f"{name}.map"), start=start, goal=goal),
        "floor: import numpy": NUMPY_FLOOR,
        "floor: import numba + first cached call": NUMBA_FLOOR,
    }
    scripts = {}
    for i, (key, code) in enumerate(codes.items()):
        scripts[key] = folder / f"process{i}.py"  # a file: Numba caches only a file's kernels
        scripts[key].write_text(code)
        # Numba's cache and Python's bytecode written (pip writes the bytecode of an installed
        # package; an editable install under PYTHONDONTWRITEBYTECODE would compile every module
        # of the sequence in every run, some 0.3 s), files in the page cache.
        run_process(scripts[key], write_bytecode=True)
    measures = ("answer wall", "answer CPU", "process wall", "process CPU")
    times = {key: {measure: [] for measure in measures} for key in scripts}
    parts = []
    for run in range(runs):
        order = list(scripts) if run % 2 == 0 else list(reversed(scripts))
        for key in order:
            answered, ended, cpu, printed = run_process(scripts[key])
            answer_cpu = printed[4] if isinstance(printed, list) else printed
            for measure, value in zip(measures, (answered, answer_cpu, ended, cpu), strict=True):
                times[key][measure].append(value)
            if isinstance(printed, list):
                parts.append(printed)
    found = all(p[2] for p in parts)
    print(
        f"first query in a fresh process, {name}, max_leaves=4000, the longest scenario {start} -> {goal}, "
        f"{runs} runs each, interleaved; load average {os.getloadavg()[0]:.1f} at the end. Answer: from the "
        "process's start to its printed answer (wall: as the parent sees it; CPU: the child's own), process: "
        "to its end (interpreter teardown included)\n"
    )
    print("| process | answer wall s | answer CPU s | process wall s | process CPU s |")
    print("|---|---|---|---|---|")
    for key in scripts:
        medians = " | ".join(f"{statistics.median(times[key][measure]):.3f}" for measure in measures)
        print(f"| {key} | {medians} |")
    print("\n| part of the sequence | wall s | CPU s |")
    print("|---|---|---|")
    for i, part in enumerate(PARTS):
        wall, cpu = (statistics.median(p[column][i] for p in parts) for column in (0, 1))
        print(f"| {part} | {wall:.3f} | {cpu:.3f} |")
    ours = times["ibtree: the issue's sequence"]
    wall, cpu = statistics.median(ours["answer wall"]), statistics.median(ours["answer CPU"])
    print(
        f"\nfirst query (medians): {wall:.3f} s wall from the process's start to the answer (CPU {cpu:.3f} s); "
        f"over the goal of {FIRST_QUERY_GOAL_S:g} s: {wall / FIRST_QUERY_GOAL_S:.3f} "
        f"(CPU {cpu / FIRST_QUERY_GOAL_S:.3f}); "
        f"found in every run: {found}, length {parts[0][3]:.4f}; Numba imported before the answer in "
        f"{sum(bool(p[5]) for p in parts)} of {len(parts)} runs"
    )


#: Planners on a tiny grid, their landmarks and path database built: every kernel of a
#: Planner's construction and queries loaded from Numba's cache.
WARM_UP = """
tiny = np.ones((4, 4), dtype=bool)
small = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((4, 4))), 1.0)
for table in (False, True):
    warm = ibtree.Planner(small, tiny, landmarks=1, path_table=table)
    warm.refresh()
    warm.plan((0, 0), (3, 3))
"""

#: The extra peak RSS (MiB) of one Planner's construction and of its landmarks' build, in a
#: fresh process whose compiled code is loaded (``/proc/self/clear_refs`` resets the peak).
PEAK_RSS = (
    r"""
import gc, json
from pathlib import Path
import numpy as np
import ibtree
tree, traversable = ibtree.load({tree!r}), np.load({free!r})
"""
    + WARM_UP
    + r"""
gc.collect()
def rss_kib(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
Path("/proc/self/clear_refs").write_text("5")
before = rss_kib("VmRSS")
planner = ibtree.Planner(tree, traversable)
constructed = (rss_kib("VmHWM") - before) / 1024
planner.refresh()
print(json.dumps([constructed, (rss_kib("VmHWM") - before) / 1024]), flush=True)
"""
)


def construction_main(names: list[str], repeats: int) -> None:
    import numpy as np

    import ibtree
    from ibtree.io import read_map

    exec(WARM_UP, {"np": np, "ibtree": ibtree})  # the compiled code loaded
    print(
        f"Planner(...) on the max_leaves=4000 tree, compiled code loaded: median of {repeats} (wall and CPU s) of "
        "the construction alone and with its landmarks (refresh(): what a second query would build), extra peak "
        "RSS of one of each in a fresh process; ratios over the goals (1 s, 100 MiB) for the whole\n"
    )
    print(
        "| map | shape | constructor s | CPU s | + landmarks s | CPU s | whole / 1 s | constructor MiB "
        "| + landmarks MiB | whole / 100 MiB |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        if name in UNSEEN:
            traversable = unseen_map(name)
            problem = ibtree.Problem.from_occupancy((~traversable).astype(np.float64))
        else:
            data = read_map(DATA / f"{name}.map")
            traversable = ibtree.traversable_cells(data)
            problem = ibtree.Problem.from_map(data)
        tree = ibtree.best_tree(ibtree.compute_levels(problem), max_leaves=4000).abstraction
        times = {"constructor": ([], []), "whole": ([], [])}
        for _ in range(repeats):
            for key in times:
                began, began_cpu = time.perf_counter(), time.process_time()
                planner = ibtree.Planner(tree, traversable)
                if key == "whole":
                    planner.refresh()
                times[key][0].append(time.perf_counter() - began)
                times[key][1].append(time.process_time() - began_cpu)
        with tempfile.TemporaryDirectory() as folder:
            ibtree.save(tree, Path(folder) / "tree.npz")
            np.save(Path(folder) / "free.npy", traversable)
            script = Path(folder) / "peak.py"
            script.write_text(PEAK_RSS.format(tree=str(Path(folder) / "tree.npz"), free=str(Path(folder) / "free.npy")))
            constructed_mib, whole_mib = run_process(script)[3]
        wall, cpu = (statistics.median(v) for v in times["constructor"])
        whole_wall, whole_cpu = (statistics.median(v) for v in times["whole"])
        print(
            f"| {name} | {traversable.shape[0]} x {traversable.shape[1]} | {wall:.3f} | {cpu:.3f} | {whole_wall:.3f} | "
            f"{whole_cpu:.3f} | {whole_wall / CONSTRUCTION_GOAL_S:.3f} | {constructed_mib:.1f} | {whole_mib:.1f} | "
            f"{whole_mib / CONSTRUCTION_GOAL_MIB:.3f} |"
        )
        sys.stdout.flush()
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-query", action="store_true", help="only the fresh-process first query")
    parser.add_argument("--construction", action="store_true", help="only the Planner's construction")
    parser.add_argument("--map", default="random512-20-0", help="the MovingAI map of --first-query")
    parser.add_argument("--runs", type=int, default=9, help="fresh processes of each kind")
    parser.add_argument(
        "--maps",
        default="random512-20-0,16room_000,AR0011SR,den520d,scattered10,scattered35,rooms,maze,caves",
        help="maps of --construction (MovingAI stems or unseen kinds of benchmarks/plan.py)",
    )
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    both = not (args.first_query or args.construction)
    if args.first_query or both:
        with tempfile.TemporaryDirectory() as folder:
            first_query_main(args.map, args.runs, Path(folder))
    if args.construction or both:
        if both:
            print()
        construction_main(args.maps.split(","), args.repeats)


if __name__ == "__main__":
    main()
