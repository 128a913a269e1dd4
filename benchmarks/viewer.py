"""Speed and size of the interactive viewer (``ibtree view``), measured in the browser.

For each map it writes the viewer page (``ibtree view MAP --algorithm both``, in a fresh
subprocess: wall time and peak RSS of the command), then opens the page ``--repeats`` times
in Debian's chromium (headless, through Playwright) and reports medians of

* load: from navigation to ``window.ibtree.ready`` (decoding every array and the first
  drawing of the tree, the readouts and both curves), against a floor measured in the same
  run, interleaved: loading a page of the same size whose only content is the same amount of
  inert base64 text (what any offline page of that size costs the browser to read);
* redraw: ``window.ibtree.redraw()`` (the tree at cell resolution, the map view, the readouts
  and the markers), against a floor: one ``putImageData`` + scaled ``drawImage`` of a
  canvas of the map's size (the blit every redraw ends with).

Maps: ``--maps`` (any ``ibtree view`` input; ROS maps from ../shared/data/ros by default)
and a smooth random 2000 x 2000 map (the worst case: about 1.3 M distinct breakpoints).

Usage: ``python benchmarks/viewer.py [--repeats N] [--maps A.yaml,B.yaml]``
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MAPS = [
    ROOT.parent / "shared" / "data" / "ros" / "turtlebot3_world.yaml",
    ROOT.parent / "shared" / "data" / "ros" / "aws_small_house.yaml",
    ROOT.parent / "shared" / "data" / "ros" / "mit_stata_basement.yaml",
    ROOT.parent / "shared" / "data" / "ros" / "f1tenth_spa.yaml",
]
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

BUILD = r"""
import json, resource, sys, time
from ibtree.cli import main
start = time.perf_counter()
try:
    main(["view", sys.argv[1], "--out", sys.argv[2]])
except SystemExit as exit:
    assert exit.code == 0, exit.code
print(json.dumps({"seconds": time.perf_counter() - start,
                  "rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

FLOOR_REDRAW = """([width, height]) => {
    const source = document.createElement('canvas');
    source.width = width; source.height = height;
    const image = source.getContext('2d').createImageData(width, height);
    new Uint32Array(image.data.buffer).fill(0xff336699);
    const screen = document.createElement('canvas');
    screen.width = 860; screen.height = 640;
    const start = performance.now();
    source.getContext('2d').putImageData(image, 0, 0);
    screen.getContext('2d').drawImage(source, 0, 0, 640, 640);
    screen.getContext('2d').getImageData(0, 0, 1, 1);  // wait for the drawing
    return performance.now() - start;
}"""


def smooth_map(path: Path, side: int = 2000) -> Path:
    import numpy as np
    from scipy.ndimage import gaussian_filter

    noise = gaussian_filter(np.random.default_rng(0).standard_normal((side, side)), 8.0)
    np.save(path, 1.0 / (1.0 + np.exp(-3.0 * noise / noise.std())))
    return path


def floor_page(path: Path, size: int) -> Path:
    """An inert page of ``size`` bytes: base64-like text in a data script, then ready."""
    head = '<!DOCTYPE html><html><body><script type="application/octet-stream">'
    tail = "</script><script>window.ibtree = {ready: true};</script></body></html>"
    path.write_text(head + "A" * max(0, size - len(head) - len(tail)) + tail, encoding="ascii")
    return path


def load_seconds(context, path: Path) -> float:
    page = context.new_page()
    start = time.perf_counter()
    page.goto(path.resolve().as_uri())
    page.wait_for_function("() => window.ibtree && window.ibtree.ready", timeout=300_000, polling=10)
    seconds = time.perf_counter() - start
    page.close()
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--maps", default=None, help="comma-separated map files")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    work = Path(tempfile.mkdtemp(prefix="ibtree-viewer-bench-"))
    maps = [Path(p) for p in args.maps.split(",")] if args.maps else [p for p in DEFAULT_MAPS if p.is_file()]
    maps.append(smooth_map(work / "smooth_2000.npy"))
    chromium = shutil.which("chromium")
    rows = []
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=chromium,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 820},
        )
        for source in maps:
            page_path = work / (source.stem + ".html")
            built = subprocess.run(
                [sys.executable, "-c", BUILD, str(source), str(page_path)], capture_output=True, text=True, check=True
            )
            build = json.loads(built.stdout.strip().splitlines()[-1])
            size = page_path.stat().st_size
            floor = floor_page(work / (source.stem + ".floor.html"), size)
            loads, floors = [], []
            for _ in range(args.repeats):  # interleaved
                loads.append(load_seconds(context, page_path))
                floors.append(load_seconds(context, floor))
            page = context.new_page()
            page.goto(page_path.resolve().as_uri())
            page.wait_for_function("() => window.ibtree && window.ibtree.ready", timeout=300_000)
            shape = page.evaluate("window.ibtree.meta.shape")
            state = page.evaluate("window.ibtree.state()")
            redraws, blits = [], []
            for _ in range(args.repeats):
                redraws.append(page.evaluate("window.ibtree.redraw()"))
                blits.append(page.evaluate(FLOOR_REDRAW, [shape[1], shape[0]]))
            heap = page.evaluate("performance.memory ? performance.memory.usedJSHeapSize / 2**20 : null")
            page.close()
            row = {
                "map": source.name,
                "cells": f"{shape[0]}x{shape[1]}",
                "breakpoints": state["n_breakpoints"],
                "file_mib": size / 2**20,
                "build_s": build["seconds"],
                "build_rss_mib": build["rss_mib"],
                "load_s": statistics.median(loads),
                "load_floor_s": statistics.median(floors),
                "redraw_ms": statistics.median(redraws),
                "blit_ms": statistics.median(blits),
                "js_heap_mib": heap,
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
        context.close()
    print()
    print("| map | cells | breakpoints (Q-tree) | file | load | load / same-size page | redraw | redraw / blit |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['map']} | {r['cells']} | {r['breakpoints']} | {r['file_mib']:.1f} MiB | {r['load_s']:.2f} s | "
            f"{r['load_s'] / r['load_floor_s']:.1f} | {r['redraw_ms']:.0f} ms | {r['redraw_ms'] / r['blit_ms']:.1f} |"
        )


if __name__ == "__main__":
    main()
