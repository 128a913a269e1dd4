"""Out-of-core solve: a 32768² synthetic zarr map chunk by chunk, serially and on Dask.

Writes two synthetic maps with ``ibtree synth`` (same generator and seed): 8192² and 32768²
(1.07e9 cells, uint8). Then, in rounds, each measurement in a fresh subprocess so that its
peak RSS is its own:

* ``memory``: the 8192² map read whole into memory, then the in-memory solve
  ``q_tree_search(Problem.from_occupancy(occupancy), beta)`` (timed alone, as in
  benchmarks/solve.py: Numba loaded and one untimed solve first; the median of three);
* ``chunked``: ``solve_chunked`` on the 32768² store, chunks of 2048², one after the other
  in one process, the leaves written to a zarr leaf table (reading and writing included,
  and loading Numba);
* ``dask``: the same on a ``dask.distributed`` LocalCluster of 2 worker processes (one
  thread each); its time includes neither starting nor stopping the cluster, its peak RSS
  is that of every process: client and scheduler, nannies, workers.

It prints each measurement's median time per cell, the ratio to the in-memory solve's time
per cell measured in the same run (target: at most 2), and peak RSS (target: at most 3 GB).
The maps are deleted at the end.

``--binary``: both maps thresholded to free / occupied (0 or 255, ``v >= 128``), so that the
in-memory solve is the counting pass of a bool map (``Problem.from_occupancy(occupancy >=
128)``) and every chunk is counted from its bytes (:func:`ibtree.scale.chunks.read_chunk`):
the ratio is then chunked counting against in-memory counting. ``--no-dask`` skips the
Dask rows.

``--maps SMALL BIG``: use two existing stores (e.g. written by an earlier run with
``--keep``) instead of writing new ones; they are not deleted.

Usage: ``python benchmarks/outofcore.py [--rounds 3] [--side 32768] [--beta 100] [--dir DIR]
[--binary] [--no-dask] [--keep] [--maps SMALL BIG]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from memory import peak_rss

CHUNK = 2048


def measure_memory(path: str, beta: float) -> dict:
    import numpy as np
    import zarr

    import ibtree

    values = zarr.open_group(path, mode="r")["occupancy"][...]
    binary = set(np.unique(values[:: max(1, values.shape[0] // 64)]).tolist()) <= {0, 255}
    occupancy = values >= 128 if binary else values / 255.0
    # As in benchmarks/solve.py: Numba loaded and the code warm (one untimed solve), so that
    # the floor is the solve alone; the chunked runs pay their loading, a harder comparison.
    ibtree.core.kernels.KERNELS.compiled()
    ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
    times = []
    for _ in range(3):  # the median of three solves: a steadier floor than one
        start = time.perf_counter()
        tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)
        times.append(time.perf_counter() - start)
    return {
        "seconds": statistics.median(times),
        "cells": occupancy.size,
        "rss": peak_rss(),
        "n_leaves": tree.n_leaves,
        "I_TY": tree.I_TY,
    }


def measure_chunked(path: str, beta: float, scratch: str, use_dask: bool) -> dict:
    from ibtree.io.rasters import open_raster
    from ibtree.scale import ZarrLeafWriter, solve_chunked

    source = open_raster(path)
    out = Path(scratch) / f"leaves-{os.getpid()}.zarr"
    rss = {}
    if use_dask:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
            Client(cluster) as client,
        ):
            # Untimed warm-up: the workers import ibtree and numpy's code paths once.
            import numpy as np

            from ibtree.io.rasters import ArraySource

            solve_chunked(ArraySource(np.zeros((64, 64))), beta, chunk_side=16, scheduler=client)
            start = time.perf_counter()
            solution = solve_chunked(source, beta, chunk_side=CHUNK, scheduler=client, sink=ZarrLeafWriter(out))
            elapsed = time.perf_counter() - start
            workers = client.run(peak_rss)
            nannies = client.run(peak_rss, nanny=True)
            rss = {"workers": sum(workers.values()), "nannies": sum(nannies.values())}
    else:
        start = time.perf_counter()
        solution = solve_chunked(source, beta, chunk_side=CHUNK, sink=ZarrLeafWriter(out))
        elapsed = time.perf_counter() - start
    shutil.rmtree(out, ignore_errors=True)
    rss["client"] = peak_rss()
    return {
        "seconds": elapsed,
        "cells": solution.n_cells,
        "rss": sum(rss.values()),
        "rss_parts": rss,
        "n_leaves": solution.n_leaves,
        "I_TY": solution.I_TY,
    }


def child(kind: str, path: str, beta: float, scratch: str) -> dict:
    if kind == "memory":
        return measure_memory(path, beta)
    return measure_chunked(path, beta, scratch, use_dask=(kind == "dask"))


def run_child(kind: str, path: Path, beta: float, scratch: Path) -> dict:
    output = subprocess.run(
        [sys.executable, __file__, "--child", kind, "--map", str(path), "--beta", str(beta), "--dir", str(scratch)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(output.strip().splitlines()[-1])


def synth(path: Path, side: int) -> dict:
    start = time.perf_counter()
    subprocess.run(
        [
            str(Path(sys.executable).parent / "ibtree"),
            "synth",
            "--shape",
            f"{side},{side}",
            "--out",
            str(path),
            "--seed",
            "0",
        ],
        check=True,
        capture_output=True,
    )
    elapsed = time.perf_counter() - start
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return {"seconds": elapsed, "bytes": size, "max_child_rss": children}


def zarr_side(path: Path) -> int:
    """The first side of a store's occupancy."""
    import zarr

    return int(zarr.open_group(str(path), mode="r")["occupancy"].shape[0])


def binarise(path: Path) -> None:
    """Threshold a synthetic map in place, slab by slab: 255 where ``v >= 128``, else 0."""
    import numpy as np
    import zarr

    array = zarr.open_group(str(path), mode="r+")["occupancy"]
    rows = array.chunks[0]
    for start in range(0, array.shape[0], rows):
        slab = array[start : start + rows]
        array[start : start + rows] = np.where(slab >= 128, 255, 0).astype(np.uint8)


def summarise(results: dict, args, rounds: int) -> None:
    """Print the medians so far (after every round, so that a cut-short run still reports)."""
    per_cell = {kind: statistics.median(r["seconds"] / r["cells"] for r in rows) for kind, rows in results.items()}
    maps = "binary maps (counting)" if args.binary else "256-level maps"
    print(f"\nmedians over {rounds} round(s), {maps}, beta {args.beta:g}, chunks {CHUNK}²")
    print(f"{'solve':>34} {'cells':>14} {'ns/cell':>8} {'/ memory':>9} {'peak RSS':>10}")
    labels = {
        "memory": f"in-memory {args.memory_side}²",
        "chunked": f"chunked zarr {args.side}²",
        "dask": f"dask LocalCluster 2 workers {args.side}²",
    }
    for kind, rows in results.items():
        rss = max(r["rss"] for r in rows)
        print(
            f"{labels[kind]:>34} {rows[0]['cells']:>14.3e} {per_cell[kind] * 1e9:>8.2f} "
            f"{per_cell[kind] / per_cell['memory']:>9.2f} {rss / 2**30:>8.2f} GiB",
            flush=True,
        )
    for kind in ("chunked", "dask"):
        if kind in per_cell:
            ratio = per_cell[kind] / per_cell["memory"]
            print(f"goal {kind}: time per cell / in-memory = {ratio:.2f} (<= 2: {'holds' if ratio <= 2 else 'fails'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--side", type=int, default=32768)
    parser.add_argument("--memory-side", type=int, default=8192)
    parser.add_argument("--beta", type=float, default=100.0)
    parser.add_argument("--dir", default=None, help="Folder for the maps (default: a new temporary folder).")
    parser.add_argument("--binary", action="store_true", help="Threshold both maps to 0/255 (counting passes).")
    parser.add_argument("--no-dask", action="store_true", help="Skip the Dask rows.")
    parser.add_argument("--maps", nargs=2, default=None, help="Existing small and big stores to use.")
    parser.add_argument("--keep", action="store_true", help="Keep the maps written (their folder is printed).")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--map", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.map, args.beta, args.dir)))
        return
    scratch = Path(tempfile.mkdtemp(prefix="ibtree-outofcore-", dir=args.dir))
    try:
        if args.maps:
            small, big = (Path(path) for path in args.maps)
            args.memory_side = zarr_side(small)
            args.side = zarr_side(big)
        else:
            free = shutil.disk_usage(scratch).free
            need = 3 * args.side**2 // 4 + (1 << 30)
            if free < need:
                sys.exit(f"need about {need / 2**30:.1f} GiB free in {scratch}, have {free / 2**30:.1f} GiB")
            small, big = scratch / "memory.zarr", scratch / "big.zarr"
            for path, side in ((small, args.memory_side), (big, args.side)):
                info = synth(path, side)
                if args.binary:
                    binarise(path)
                print(
                    f"synth {side}x{side}: {info['seconds']:.1f} s, {info['bytes'] / 2**20:.0f} MiB on disk, "
                    f"peak RSS {info['max_child_rss'] / 2**20:.0f} MiB (largest so far)",
                    flush=True,
                )
            if args.keep:
                print(f"maps kept: {small} {big}", flush=True)
        results = {"memory": [], "chunked": []} if args.no_dask else {"memory": [], "chunked": [], "dask": []}
        kinds = (("memory", small), ("chunked", big), ("memory", small), ("dask", big))
        for round_number in range(args.rounds):
            for kind, path in kinds[:2] if args.no_dask else kinds:
                row = run_child(kind, path, args.beta, scratch)
                results[kind].append(row)
                print(
                    f"round {round_number + 1} {kind:>8}: {row['seconds']:8.2f} s, "
                    f"{row['seconds'] / row['cells'] * 1e9:6.2f} ns/cell, peak RSS {row['rss'] / 2**30:.2f} GiB"
                    + (
                        f" {json.dumps({k: round(v / 2**20) for k, v in row['rss_parts'].items()})} MiB"
                        if "rss_parts" in row
                        else ""
                    )
                    + f", {row['n_leaves']} leaves",
                    flush=True,
                )
            summarise(results, args, round_number + 1)
    finally:
        if args.keep and not args.maps:
            for path in scratch.iterdir():
                if path.name not in ("memory.zarr", "big.zarr"):
                    shutil.rmtree(path, ignore_errors=True)
        else:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
