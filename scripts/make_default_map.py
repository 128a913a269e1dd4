"""Build ``src/ibtree/report/data/default_map.npy``, the 128 x 128 environment of ``ibtree demo``.

Source: ``shared/data/ros/aws_small_house.pgm`` (AWS RoboMaker Small House, MIT-0; see
``src/ibtree/report/data/README.md``), a 500 x 500 ROS map_server image at 0.05 m per pixel.

Construction (re-run with ``python scripts/make_default_map.py [PGM]``):

1. Classify every pixel with the map's own YAML thresholds (trinary mode, negate 0):
   ``p = (255 - v) / 255``; occupied if ``p > 0.65``, free if ``p < 0.196``, else unknown.
2. Crop the 384 x 384 window ``rows 40:424, columns 60:444`` (it holds the whole house,
   whose known pixels span rows 139-364 and columns 63-439).
3. Split the window into 3 x 3 pixel blocks (0.15 m cells) and give each block the fraction
   of its *known* pixels that are occupied: a graded occupancy probability.
4. A block with no known pixel (outside the house, inside furniture the scanner could not
   see) gets ``p = 0.5``: unknown space is maximally uncertain, neither free nor occupied.

Array row 0 is the top row of the image (largest map y), column 0 its left edge: the same
orientation as the PGM, so ``render_image`` shows the map as any image viewer does.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT.parent / "shared" / "data" / "ros" / "aws_small_house.pgm"
TARGET = ROOT / "src" / "ibtree" / "report" / "data" / "default_map.npy"

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196
ROWS = slice(40, 424)
COLUMNS = slice(60, 444)
BLOCK = 3
UNKNOWN_VALUE = 0.5


def build(pixels: np.ndarray) -> np.ndarray:
    """The 128 x 128 occupancy probabilities from the 500 x 500 greyscale image."""
    p = (255.0 - pixels.astype(np.float64)) / 255.0
    occupied = p > OCCUPIED_THRESH
    free = p < FREE_THRESH
    known = occupied | free
    window = (ROWS, COLUMNS)
    n = (ROWS.stop - ROWS.start) // BLOCK

    def block_sum(mask: np.ndarray) -> np.ndarray:
        return mask[window].reshape(n, BLOCK, n, BLOCK).sum(axis=(1, 3)).astype(np.float64)

    n_known = block_sum(known)
    n_occupied = block_sum(occupied)
    occupancy = np.full((n, n), UNKNOWN_VALUE)
    np.divide(n_occupied, n_known, out=occupancy, where=n_known > 0)
    return occupancy


def main(argv: list[str]) -> None:
    source = Path(argv[1]) if len(argv) > 1 else SOURCE
    with Image.open(source) as image:
        pixels = np.asarray(image.convert("L"))
    if pixels.shape != (500, 500):
        raise SystemExit(f"{source}: expected a 500 x 500 image, got {pixels.shape}")
    occupancy = build(pixels)
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    np.save(TARGET, occupancy)
    digest = hashlib.sha256(TARGET.read_bytes()).hexdigest()
    print(f"wrote {TARGET} {occupancy.shape}, sha256 {digest}")
    print(
        f"p = 0: {np.mean(occupancy == 0):.1%}, p = 0.5 (unknown): {np.mean(occupancy == 0.5):.1%}, "
        f"graded: {np.mean((occupancy > 0) & (occupancy < 1) & (occupancy != 0.5)):.1%}, "
        f"p = 1: {np.mean(occupancy == 1):.1%}"
    )


if __name__ == "__main__":
    main(sys.argv)
