"""A 15000 x 14000 PGM map against a 4096 x 4096 crop of it: ``ibtree solve --beta 100``,
time per cell and peak RSS, each in a fresh process.

The map tiles a ROS map of ``tests/data/ros`` (the MIT Stata basement, 1730 x 1300;
mirrored every other tile, so no two neighbouring tiles repeat an edge) to 15000 x 14000
pixels (2.1e8 cells, over Pillow's own bomb limit of 1.8e8); the crop is its top-left
4096 x 4096 corner. Both are solved by the command line as a user would. Printed: wall and
CPU time (user + system, of the child) per cell, medians over the runs, and the ratio of
the large map's time per cell to the crop's, measured in the same run (the goal: at most
1.5). CPU time is the one to read on a loaded machine.

Usage: ``python benchmarks/huge_map.py [--repeats N] [--big-repeats M] [--folder DIR]``
(the two maps take 226 MB of disk; the large solve some 13 GB of memory).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SHAPE = (14000, 15000)  # rows, columns: a 15000 x 14000 (width x height) image
CROP = 4096
_TILE = Path(__file__).resolve().parents[1] / "tests" / "data" / "ros" / "mit_stata_basement.pgm"


def _read_pgm(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("L"))


def _write_pgm(path: Path, pixels: np.ndarray) -> None:
    rows, columns = pixels.shape
    with open(path, "wb") as handle:
        handle.write(b"P5\n%d %d\n255\n" % (columns, rows))
        handle.write(np.ascontiguousarray(pixels, dtype=np.uint8).tobytes())


def build_maps(folder: Path, tile_path: Path = _TILE) -> tuple[Path, Path]:
    """Write ``large.pgm`` (the tiled map) and ``crop.pgm`` (its corner) into ``folder``."""
    large, crop = folder / "large.pgm", folder / "crop.pgm"
    if large.exists() and crop.exists():
        return large, crop
    tile = _read_pgm(tile_path)
    flipped = (tile, tile[:, ::-1], tile[::-1, :], tile[::-1, ::-1])
    rows = -(-SHAPE[0] // tile.shape[0])
    columns = -(-SHAPE[1] // tile.shape[1])
    band = [np.concatenate([flipped[(r % 2) * 2 + c % 2] for c in range(columns)], axis=1) for r in range(rows)]
    pixels = np.concatenate(band, axis=0)[: SHAPE[0], : SHAPE[1]]
    _write_pgm(large, pixels)
    _write_pgm(crop, pixels[:CROP, :CROP])
    return large, crop


def solve_once(path: Path) -> tuple[float, float, int]:
    """Wall seconds, CPU seconds (user + system) and peak RSS (bytes) of one ``ibtree solve``."""
    command = [sys.executable, "-m", "ibtree", "solve", str(path), "--beta", "100"]
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"{path.name}: exit {process.returncode}: {process.stderr.read().decode()[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of the crop")
    parser.add_argument("--big-repeats", type=int, default=1, help="runs of the large map")
    parser.add_argument("--tile", default=str(_TILE), help="the PGM map to tile")
    parser.add_argument("--folder", default=None, help="keep the maps here (default: a temporary folder)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ibtree-huge-") as temporary:
        folder = Path(args.folder or temporary)
        folder.mkdir(parents=True, exist_ok=True)
        large, crop = build_maps(folder, Path(args.tile))
        print(f"load {os.getloadavg()[0]:.2f} before; maps in {folder}", flush=True)
        solve_once(crop)  # warms the Numba cache and the file cache
        rows = {}
        for name, path, cells, repeats in (
            ("crop 4096 x 4096", crop, CROP * CROP, args.repeats),
            ("map 15000 x 14000", large, SHAPE[0] * SHAPE[1], args.big_repeats),
        ):
            runs = [solve_once(path) for _ in range(repeats)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            rss = max(r[2] for r in runs)
            rows[name] = (wall / cells, cpu / cells)
            print(
                f"{name:<18} {cells:>10} cells  wall {wall:8.2f} s ({wall / cells * 1e9:6.1f} ns/cell)  "
                f"cpu {cpu:8.2f} s ({cpu / cells * 1e9:6.1f} ns/cell)  "
                f"peak RSS {rss / 2**20:8.0f} MiB  ({repeats} runs)",
                flush=True,
            )
        (small_wall, small_cpu), (big_wall, big_cpu) = rows.values()
        print(
            f"time per cell, large map / crop: wall {big_wall / small_wall:.2f}, cpu {big_cpu / small_cpu:.2f} "
            f"(goal <= 1.5); load {os.getloadavg()[0]:.2f} after"
        )


if __name__ == "__main__":
    main()
