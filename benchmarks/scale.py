"""Cost that follows the map, not its bounding cube (levels cropped to the grid): time and peak RSS.

Every measurement runs in a fresh subprocess (so that its peak RSS is its own), which first
loads its input, then solves once untimed (the peak RSS of a solve, and warm code), then
alternates timed solves with a floor measured in the same process: one vectorised
``scipy.special.xlogy`` pass over the float64 p(x, y) of the map's cells (the floor any exact
method pays). Times are medians; "extra RSS" is the solve's peak RSS above the process's RSS
just before it (input loaded). A solve is ``q_tree_search(Problem.from_occupancy(occupancy,
prior), 100)``: problem construction, the level pass, the search and the result.

Cases:

* ``geb079``: the OctoMap ``geb079.bt`` at its finest depth (487 x 187 x 39 voxels, known
  voxels weighted as ``ibtree solve`` does), solved as it is (levels cropped to the nodes
  that meet the grid) and embedded by hand in a zero-prior 512^3 cube (what ibtree did
  before levels were cropped: every side padded to the same power of two). The cropped map is also
  solved in a process that never loads Numba (what a fresh ``ibtree solve`` does below
  ``FUSED_LOADS_NUMBA_FROM`` cells, because loading it costs about a second).
* ``thin``: smooth random occupancy of 8192 x 1024 against 2896 x 2896 (the same number of
  cells to 0.02 %, a square that is itself not a power of two).

Usage: ``python benchmarks/scale.py [--repeats N] [--rounds R] [--cases geb079,thin]``
(``geb079`` needs ``../shared/data/octomap/geb079.bt`` and the ``octomap`` extra).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from memory import peak_rss, touch_memory

HERE = Path(__file__).resolve().parent
GEB079 = HERE.parent.parent / "shared" / "data" / "octomap" / "geb079.bt"


def current_rss() -> int:
    """Resident set size now, in bytes (Linux)."""
    with open("/proc/self/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * resource.getpagesize()


def measure(inputs: str, repeats: int, inside=None, numba: bool = True) -> dict:
    """Child process: solve ``inputs`` (an .npz with occupancy and optional prior).

    ``inside``: the shape of the map a cube embeds; leaves are also counted that meet it.
    ``numba``: load the compiled kernels first (else the process runs as ``ibtree solve``
    does for maps below ``ibtree.core.levels.FUSED_LOADS_NUMBA_FROM`` cells: numpy only).
    """
    import numpy as np
    from scipy.special import xlogy

    import ibtree

    if numba:
        # A process that solves maps keeps Numba loaded: its start (about a second, even
        # with cached machine code) is left out, and the fused level pass is used from
        # 2**18 cells.
        ibtree.core.kernels.KERNELS.compiled()

    with np.load(inputs) as archive:
        occupancy = archive["occupancy"]
        prior = archive["prior"] if "prior" in archive.files else None
    weight = np.ones(occupancy.shape) if prior is None else prior
    weight = weight / weight.sum()
    # The floor's own p(x, y) over the cells, built before the baseline.
    joint = np.stack([(1.0 - occupancy) * weight, occupancy * weight], axis=-1)
    del weight
    base = current_rss()
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 100)
    solve_peak = peak_rss()
    result = {"n_leaves": tree.n_leaves, "I_TY": tree.I_TY, "I_TX": tree.I_TX}
    if inside is not None:
        lower, _upper = tree.leaf_boxes()
        result["n_leaves"] = int((lower < np.asarray(inside)).all(axis=1).sum())
    del tree
    solve_times, floor_times = [], []
    for _ in range(repeats):
        touch_memory(3 * joint.nbytes)
        start = time.perf_counter()
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 100)
        solve_times.append(time.perf_counter() - start)
        del tree
        touch_memory(3 * joint.nbytes)
        start = time.perf_counter()
        xlogy(joint, joint)
        floor_times.append(time.perf_counter() - start)
    solve, floor = statistics.median(solve_times), statistics.median(floor_times)
    import sys

    return {
        "numba": "numba" in sys.modules,
        "shape": list(occupancy.shape),
        "cells": int(occupancy.size),
        "solve_s": solve,
        "floor_s": floor,
        "ratio": solve / floor,
        "peak_rss_mib": solve_peak / 2**20,
        "extra_rss_mib": (solve_peak - base) / 2**20,
        **result,
    }


def run_child(inputs: Path, repeats: int, inside=None, numba: bool = True) -> dict:
    extra = ["--inside", ",".join(map(str, inside))] if inside else []
    if not numba:
        extra.append("--no-numba")
    output = subprocess.run(
        [sys.executable, __file__, "--child", str(inputs), "--repeats", str(repeats), *extra],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(output)


def median_row(rows: list[dict]) -> dict:
    """One row of several processes' rows of the same map: the median of every number."""
    merged = dict(rows[0])
    for key, value in rows[0].items():
        if isinstance(value, float):
            merged[key] = statistics.median(row[key] for row in rows)
    merged["ratio"] = merged["solve_s"] / merged["floor_s"]
    return merged


def prepare(case: str, folder: Path) -> None:
    """Write a case's inputs in a subprocess: a child inherits its parent's peak RSS
    (``ru_maxrss`` survives fork and exec), so the parent never holds a large array."""
    subprocess.run([sys.executable, __file__, "--prepare", case, "--folder", str(folder)], check=True)


def smooth_occupancy(shape, seed: int = 0):
    """Smooth random occupancy: coarse noise upsampled bilinearly, through a sigmoid."""
    import numpy as np
    from scipy.ndimage import zoom

    rng = np.random.default_rng(seed)
    coarse = rng.normal(size=tuple(s // 64 + 2 for s in shape)) * 3.0
    field = zoom(coarse, [s / c * 1.02 for s, c in zip(shape, coarse.shape)], order=1)
    field = field[tuple(slice(0, s) for s in shape)]
    return 1.0 / (1.0 + np.exp(-field))


def geb079_inputs(folder: Path) -> tuple[Path, Path]:
    """The map as it is, and embedded in a zero-prior 512^3 cube (two .npz files)."""
    import numpy as np

    from ibtree.io import read_map

    data = read_map(GEB079)
    occupancy = data.occupancy
    prior = np.ones(occupancy.shape) if data.p_x is None else data.p_x
    cropped = folder / "geb079.npz"
    np.savez(cropped, occupancy=occupancy, prior=prior)
    side = 1 << max(int(s) - 1 for s in occupancy.shape).bit_length()
    cube_occupancy = np.zeros((side,) * 3)
    cube_prior = np.zeros((side,) * 3)
    inside = tuple(slice(0, s) for s in occupancy.shape)
    cube_occupancy[inside] = occupancy
    cube_prior[inside] = prior
    padded = folder / "geb079-cube.npz"
    np.savez(padded, occupancy=cube_occupancy, prior=cube_prior)
    return cropped, padded


def print_pair(title: str, first_name: str, first: dict, second_name: str, second: dict) -> None:
    print(title)
    print(
        f"  {'case':<28} {'cells':>11} {'solve':>8} {'xlogy':>8} {'/xlogy':>7} {'peak RSS':>10} "
        f"{'extra RSS':>10} {'leaves':>8}"
    )
    for name, row in ((first_name, first), (second_name, second)):
        print(
            f"  {name:<28} {row['cells']:>11} {row['solve_s']:>7.3f}s {row['floor_s']:>7.3f}s "
            f"{row['ratio']:>7.2f} {row['peak_rss_mib']:>7.0f}MiB {row['extra_rss_mib']:>7.0f}MiB "
            f"{row['n_leaves']:>8}"
        )
    print(
        f"  {second_name} / {first_name}: time {second['solve_s'] / first['solve_s']:.2f}x "
        f"(against each run's own floor {second['ratio'] / first['ratio']:.2f}x), peak RSS "
        f"{second['peak_rss_mib'] / first['peak_rss_mib']:.2f}x, extra RSS "
        f"{second['extra_rss_mib'] / first['extra_rss_mib']:.2f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cases", default="geb079,thin")
    parser.add_argument("--rounds", type=int, default=3, help="alternating processes per map (thin)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--inside", help=argparse.SUPPRESS)
    parser.add_argument("--no-numba", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--prepare", help=argparse.SUPPRESS)
    parser.add_argument("--folder", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        inside = tuple(int(v) for v in args.inside.split(",")) if args.inside else None
        print(json.dumps(measure(args.child, args.repeats, inside, numba=not args.no_numba)))
        return
    if args.prepare:
        import numpy as np

        folder = Path(args.folder)
        if args.prepare == "geb079":
            geb079_inputs(folder)
        else:
            for shape in ((8192, 1024), (2896, 2896)):
                np.savez(folder / f"smooth-{shape[0]}x{shape[1]}.npz", occupancy=smooth_occupancy(shape))
        return

    cases = args.cases.split(",")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        if "geb079" in cases:
            if not GEB079.exists():
                print(f"geb079: skipped, {GEB079} not found")
            else:
                prepare("geb079", folder)
                cropped, padded = folder / "geb079.npz", folder / "geb079-cube.npz"
                first = run_child(cropped, args.repeats)
                second = run_child(padded, max(1, args.repeats // 2), inside=first["shape"])
                print_pair(
                    f"geb079.bt at its finest depth, beta 100 (medians of {args.repeats} and "
                    f"{max(1, args.repeats // 2)})",
                    "cropped 487x187x39",
                    first,
                    "zero-prior cube 512^3",
                    second,
                )
                same = first["n_leaves"] == second["n_leaves"] and all(
                    abs(first[key] - second[key]) <= 1e-9 * max(1.0, abs(first[key])) for key in ("I_TY", "I_TX")
                )
                print(f"  same tree (leaves meeting the map, I(T;Y), I(T;X) within 1e-9): {same}")
                plain = run_child(cropped, args.repeats, numba=False)
                print(
                    f"  without Numba (as a fresh `ibtree solve` runs maps below 2**24 cells: "
                    f"loading it costs about a second): solve {plain['solve_s']:.3f}s, xlogy "
                    f"{plain['floor_s']:.3f}s, ratio {plain['ratio']:.2f}, peak RSS "
                    f"{plain['peak_rss_mib']:.0f}MiB (Numba loaded in that process: {plain['numba']})"
                )
        if "thin" in cases:
            prepare("thin", folder)
            paths = {shape: folder / f"smooth-{shape[0]}x{shape[1]}.npz" for shape in ((8192, 1024), (2896, 2896))}
            # The two maps alternate, child after child, so that both see the same load.
            runs = {shape: [] for shape in paths}
            for _ in range(args.rounds):
                for shape, path in paths.items():
                    runs[shape].append(run_child(path, args.repeats))
            rows = {shape: median_row(found) for shape, found in runs.items()}
            print_pair(
                f"non-square against square, same cell count (medians of {args.rounds} alternating "
                f"processes x {args.repeats} solves)",
                "square 2896x2896",
                rows[(2896, 2896)],
                "thin 8192x1024",
                rows[(8192, 1024)],
            )


if __name__ == "__main__":
    main()
