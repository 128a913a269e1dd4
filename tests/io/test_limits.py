"""The cell budget and header claims: every reader takes the budget and refuses one cell more;
header bombs refused before allocating (``ibtree/io/limits.py``)."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from handmade import YAML, npy_header
from ibtree import InputError
from ibtree.io import read_map
from ibtree.io.limits import DEFAULT_MAX_CELLS


def _png(width, height, stream, colour=0):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))

    header = struct.pack(">IIBBBBB", width, height, 8, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def test_the_default_budget_is_2_to_29_cells_so_a_20000_square_map_fits():
    assert DEFAULT_MAX_CELLS == 2**29 and 20000 * 20000 <= DEFAULT_MAX_CELLS


def _write_formats(folder, pixels):
    """The same small map in every in-memory format; returns their paths."""
    paths = {}
    np.save(folder / "m.npy", 1.0 - pixels / 255.0)
    paths["npy"] = folder / "m.npy"
    np.savez_compressed(folder / "m.npz", p_y_given_x=np.stack([pixels / 255.0, 1.0 - pixels / 255.0], axis=-1))
    paths["npz"] = folder / "m.npz"
    for ext in ("png", "pgm", "bmp", "tif"):
        Image.fromarray(pixels).save(folder / f"m.{ext}")
        paths[ext] = folder / f"m.{ext}"
    (folder / "m.yaml").write_text(YAML.format(image="m.pgm"))
    paths["yaml"] = folder / "m.yaml"
    rows = b"\n".join(bytes(np.where(row < 128, ord("@"), ord(".")).astype(np.uint8)) for row in pixels)
    (folder / "m.map").write_bytes(b"type octile\nheight %d\nwidth %d\nmap\n" % pixels.shape + rows + b"\n")
    paths["map"] = folder / "m.map"
    return paths


@pytest.mark.parametrize("kind", ["npy", "npz", "png", "pgm", "bmp", "tif", "yaml", "map"])
def test_every_reader_takes_the_budget_and_refuses_one_cell_more(tmp_path, kind):
    pixels = (np.arange(6 * 7).reshape(6, 7) * 6).astype(np.uint8)
    path = _write_formats(tmp_path, pixels)[kind]
    assert read_map(path, max_cells=42).shape == (6, 7)
    with pytest.raises(InputError, match=r"6 x 7 .*42 cells.*cell budget of 41"):
        read_map(path, max_cells=41)


@pytest.mark.parametrize("value", [0, -1, 2.5, "10", True])
def test_the_budget_must_be_a_positive_integer(tmp_path, value):
    np.save(tmp_path / "m.npy", np.zeros((2, 2)))
    with pytest.raises(InputError, match="max_cells"):
        read_map(tmp_path / "m.npy", max_cells=value)


@pytest.mark.parametrize(
    "name, content, words",
    [
        ("bomb.npy", npy_header("<f8", (200000, 200000)) + bytes(64), "200000 x 200000 = 40000000000 cells"),
        ("lie.npy", npy_header("<f8", (1000, 1000)) + bytes(800), "claims 8000128 bytes"),
        ("bomb.pgm", b"P5\n100000 100000\n255\n", "100000 x 100000"),
        (
            "lie.pgm",
            b"P5\n4000 3000\n255\n" + bytes(1000),
            "claims 12000017 bytes of header and pixel data, the file holds 1017",
        ),
        ("plain.pgm", b"P2\n4000 3000\n255\n" + b"0 " * 100, "pixel text"),
        ("bomb.png", _png(200000, 200000, zlib.compress(bytes(2000))), "200000 x 200000"),
        ("short.png", _png(20000, 20000, zlib.compress(bytes(200000))), "inflates to 200000 of 400020000 bytes"),
        ("filter.png", _png(10, 10, zlib.compress(b"\x07" * 110)), "filter type 7"),
        ("bomb.map", b"type octile\nheight 100000\nwidth 100000\nmap\n", "100000 x 100000"),
    ],
)
def test_header_bombs_are_refused_before_allocating(tmp_path, name, content, words):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError) as error:
        read_map(path)
    assert words in str(error.value) and "\n" not in str(error.value)
