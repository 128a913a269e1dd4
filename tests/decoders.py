"""Hand-written decoders of the file formats the writers produce, for independent checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_pgm_by_hand(path: Path) -> np.ndarray:
    """Parse a binary P5 PGM (maxval 255) without any imaging library."""
    data = path.read_bytes()
    tokens, position = [], 0
    while len(tokens) < 4:
        while data[position : position + 1].isspace():
            position += 1
        if data[position : position + 1] == b"#":
            position = data.index(b"\n", position) + 1
            continue
        end = position
        while not data[end : end + 1].isspace():
            end += 1
        tokens.append(data[position:end])
        position = end
    position += 1  # the single whitespace byte after maxval
    magic, width, height, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    assert magic == b"P5" and maxval == 255
    return np.frombuffer(data, dtype=np.uint8, count=width * height, offset=position).reshape(height, width)
